"""``crossval compare OLD NEW``: what differs between the results of two runs.

OLD and NEW are each a ``results.json`` (``crossval run``), a sweep's rows file
(``sweep_results.csv``) or its summary (``sweep_summary.json``), or a folder holding any of them
(the files of the same name are compared). One line is printed for

* every check, named (engine, quantity, where), whose value, bound or pass/fail differs, and
  every check present in one file only;
* every other place of a results.json or sweep summary whose numbers, texts or flags differ (a
  check's details, the trajectories, Table 1, ...), list positions folded into ``[]``: how many
  of its entries differ, the first one and the largest difference (the findings are named by
  their id, whatever their order);
* every row value of a sweep that differs (a row named by its case, seed, model and closed-loop
  check), every row and every column present in one file only.

Numbers are compared as doubles, bit for bit: NaN equals NaN, 0.0 and -0.0 differ, an integer
equals the float of the same double (integers with each other exactly). The non-finite numbers
of the project's JSON policy (the strings "inf", "-inf", "nan") are numbers here. A dict keyed by
absolute file paths (the checkout's location) is compared with its keys relative to their
common folder. Not compared: timings, dates, versions and provenance (:data:`IGNORED_KEYS`,
:data:`IGNORED_PATHS`, :data:`IGNORED_COLUMNS`).

Exit status: 0 when nothing differs, 1 when anything does, 2 with one line ``crossval: ...``
naming the file for a file that cannot be read or is none of these.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

from crossval.errors import DataFileError

RESULTS_NAME = "results.json"
#: The sweep's two files (the names :mod:`crossval.studies.sweep.summary` writes).
ROWS_NAME = "sweep_results.csv"
SUMMARY_NAME = "sweep_summary.json"
#: The file names a folder argument is searched for, in the order they are compared.
NAMES = (RESULTS_NAME, ROWS_NAME, SUMMARY_NAME)
#: Keys not compared wherever they are: when and where a run was made, what it ran on, how
#: long it took (the sweep summary's ``execution`` is its scheduler, workers and wall times).
IGNORED_KEYS = frozenset({"created", "date", "machine", "versions", "timings_s", "wall_time_s",
                          "wall_s", "execution"})
#: Places not compared: the library versions Table 1 records beside its numbers.
IGNORED_PATHS = frozenset({("table1", "meta", "numpy"), ("table1", "meta", "scipy"),
                           ("table1", "meta", "python")})
#: Sweep row columns not compared (each model's wall time).
IGNORED_COLUMNS = frozenset({"wall_s"})
#: A check's fields compared on its own line; its other fields but ``DERIVED`` are compared as
#: other values (the details, the reason, the area).
CHECK_FIELDS = ("value", "bound", "expect_above", "passed")
CHECK_KEY = ("engine", "quantity", "where")
DERIVED = ("severity", "message")  # from value and bound
#: The rows' naming columns (a column missing from a file is left out of its rows' names).
ROW_KEY = ("case", "seed", "engine", "closed_loop_check")
NONFINITE = ("inf", "-inf", "nan")  # crossval.foundations.jsonio's names of non-finite floats
IGNORED_TEXT = ("timings, dates, versions and provenance: the keys "
                + ", ".join(sorted(IGNORED_KEYS)) + " wherever they are, "
                + ", ".join(".".join(p) for p in sorted(IGNORED_PATHS))
                + ", and the sweep rows' " + ", ".join(sorted(IGNORED_COLUMNS)))


# -- values -----------------------------------------------------------------------------------
def as_double(x) -> float | None:
    """The double a JSON or CSV value stands for (None: not a number)."""
    if isinstance(x, bool):
        return None
    if isinstance(x, int):
        try:
            return float(x)
        except OverflowError:
            return None
    if isinstance(x, float):
        return x
    if isinstance(x, str) and x in NONFINITE:
        return float(x)
    return None


def same(a, b) -> bool:
    """Equal as :mod:`crossval.studies.compare` compares: doubles bit for bit, NaN = NaN."""
    if isinstance(a, int) and isinstance(b, int) and not isinstance(a, bool) \
            and not isinstance(b, bool):
        return a == b
    da, db = as_double(a), as_double(b)
    if da is not None and db is not None:
        if math.isnan(da) and math.isnan(db):
            return True
        return struct.pack("<d", da) == struct.pack("<d", db)
    return type(a) is type(b) and a == b


def show(x) -> str:
    """A value as printed: floats by their shortest round-trip repr (the last bit shows)."""
    if isinstance(x, str) and x not in NONFINITE:
        return repr(x) if len(x) <= 80 else repr(x[:77]) + "..."
    if isinstance(x, float):
        return repr(x)
    text = json.dumps(x) if isinstance(x, (dict, list, bool)) or x is None else str(x)
    return text if len(text) <= 80 else text[:77] + "..."


def _difference(a, b) -> float | None:
    da, db = as_double(a), as_double(b)
    if da is None or db is None or not (math.isfinite(da) and math.isfinite(db)):
        return None
    return abs(db - da)


# -- one comparison's findings ----------------------------------------------------------------
@dataclass
class Comparison:
    """The lines of one pair of files: ``differences`` (each a finding) and what was compared."""

    name: str
    differences: list[str] = field(default_factory=list)
    compared: dict[str, int] = field(default_factory=dict)

    def count(self, what: str, n: int = 1) -> None:
        self.compared[what] = self.compared.get(what, 0) + n

    def lines(self) -> list[str]:
        what = ", ".join(f"{n} {w}" for w, n in self.compared.items()) or "nothing"
        if not self.differences:
            return [f"{self.name}: identical ({what} compared)"]
        n = len(self.differences)
        return ([f"{self.name}: {n} difference{'s' * (n != 1)} ({what} compared)"]
                + [f"  {d}" for d in self.differences])


def _path_text(path: tuple) -> str:
    """``a.b[3].c``; a folded position (None) ``[]``, the positions from i on ``[i:]``."""
    out = ""
    for p in path:
        if p is None:
            out += "[]"
        elif isinstance(p, int):
            out += f"[{p}]"
        elif isinstance(p, slice):
            out += f"[{p.start}:]"
        else:
            out += f".{p}" if out else str(p)
    return out or "(top)"


def _pattern(path: tuple) -> tuple:
    return tuple(None if isinstance(p, (int, slice)) else p for p in path)


def _relative_keys(d: dict) -> dict:
    """A dict keyed by absolute paths, keyed relative to the paths' common folder."""
    keys = list(d)
    if not keys or not all(isinstance(k, str) and os.path.isabs(k) for k in keys):
        return d
    try:
        base = os.path.commonpath([os.path.dirname(k) for k in keys])
    except ValueError:  # mixed drives
        return d
    return {os.path.relpath(k, base): v for k, v in d.items()}


def _kept(d: dict, path: tuple) -> dict:
    """``d`` without its ignored keys and places, absolute-path keys made relative."""
    return {k: v for k, v in _relative_keys(d).items()
            if k not in IGNORED_KEYS and (*path, k) not in IGNORED_PATHS}


def _size(obj, path: tuple = ()) -> int:
    """How many values (numbers, texts, flags, empty containers) ``obj`` holds."""
    if isinstance(obj, dict) and obj:
        return sum(_size(v, (*path, k)) for k, v in _kept(obj, path).items())
    if isinstance(obj, list) and obj:
        return sum(_size(v) for v in obj)
    return 1


@dataclass
class _Walk:
    """What walking two trees side by side found: the value pairs at the places both have,
    and the parts one of them has only (side, path, number of values)."""

    pairs: list = field(default_factory=list)
    only: list = field(default_factory=list)

    def walk(self, a, b, path: tuple = ()) -> None:
        if isinstance(a, dict) and isinstance(b, dict) and (a or b):
            a, b = _kept(a, path), _kept(b, path)
            for k in list(a) + [k for k in b if k not in a]:
                if k in a and k in b:
                    self.walk(a[k], b[k], (*path, k))
                else:
                    side, v = ("OLD", a[k]) if k in a else ("NEW", b[k])
                    self.only.append((side, (*path, k), _size(v, (*path, k))))
        elif isinstance(a, list) and isinstance(b, list) and (a or b):
            n = min(len(a), len(b))
            for i in range(n):
                self.walk(a[i], b[i], (*path, i))
            if len(a) != len(b):
                side, rest = ("OLD", a[n:]) if len(a) > n else ("NEW", b[n:])
                self.only.append((side, (*path, slice(n, None)), _size(rest)))
        else:
            self.pairs.append((path, a, b))


def compare_trees(old, new, result: Comparison, root: tuple = ()) -> None:
    """Every place where ``old`` and ``new`` differ, one line per folded place (see module)."""
    w = _Walk()
    w.walk(old, new, root)
    result.count("other values", len(w.pairs))
    groups: dict[tuple, dict] = {}
    for p, x, y in w.pairs:
        g = groups.setdefault(_pattern(p), {"n": 0, "diff": []})
        g["n"] += 1
        if not same(x, y):
            g["diff"].append((p, x, y))
    for pattern, g in groups.items():
        if g["diff"]:
            result.differences.append(_group_line(pattern, g))
    only: dict[tuple, list] = {}
    for side, p, n in w.only:
        only.setdefault((side, _pattern(p)), []).append((p, n))
    for (side, pattern), found in only.items():
        n = sum(k for _, k in found)
        where = (_path_text(found[0][0]) if len(found) == 1
                 else f"{_path_text(pattern)} at {len(found)} places, first "
                      f"{_path_text(found[0][0])}")
        result.differences.append(f"only in {side}: {where} ({n} value{'s' * (n != 1)})")


def _group_line(pattern: tuple, g: dict) -> str:
    p, x, y = g["diff"][0]
    if None not in pattern:
        return f"{_path_text(p)}: {show(x)} -> {show(y)}"
    gaps = [d for d in (_difference(x, y) for _, x, y in g["diff"]) if d is not None]
    largest = f"; largest |difference| {max(gaps):.3g}" if gaps else ""
    at = "".join(f"[{i}]" for i in p if isinstance(i, int))
    return (f"{_path_text(pattern)}: {len(g['diff'])} of {g['n']} differ; first at {at}: "
            f"{show(x)} -> {show(y)}{largest}")


# -- results.json ----------------------------------------------------------------------------
def _keyed(items: list[dict], label) -> dict:
    """{name: item}; a name repeated gets ``#2``, ``#3``, ... in order."""
    out: dict = {}
    for item in items:
        name, k = label(item), 1
        while (name if k == 1 else f"{name} #{k}") in out:
            k += 1
        out[name if k == 1 else f"{name} #{k}"] = item
    return out


def _checks(doc: dict, path: Path) -> dict[str, dict]:
    checks = doc.get("checks")
    if not isinstance(checks, list):
        raise DataFileError(f"{path}: not a results.json: no list of checks")
    for i, c in enumerate(checks):
        missing = [f for f in (*CHECK_KEY, "value", "bound", "passed")
                   if not isinstance(c, dict) or f not in c]
        if missing:
            raise DataFileError(f"{path}: check {i} has no {missing[0]!r}")
    return _keyed(checks, lambda c: f"({c['engine']}, {c['quantity']}, {c['where']})")


def _check_line(name: str, old: dict, new: dict) -> str | None:
    changes = [f"{f} {show(old.get(f))} -> {show(new.get(f))}" for f in CHECK_FIELDS
               if not same(old.get(f), new.get(f))]
    return f"check {name}: {'; '.join(changes)}" if changes else None


def compare_results(old: dict, new: dict, paths: tuple[Path, Path], result: Comparison) -> None:
    """The checks by name (value, bound, pass/fail), then every other value of the file."""
    a, b = _checks(old, paths[0]), _checks(new, paths[1])
    result.count("checks", len(set(a) & set(b)))
    rest_a, rest_b = {}, {}
    for name in list(a) + [n for n in b if n not in a]:
        if name not in b or name not in a:
            c = a.get(name) or b[name]
            result.differences.append(f"check only in {'OLD' if name in a else 'NEW'} {name}: "
                                      f"value {show(c['value'])}, bound {show(c['bound'])}, "
                                      f"passed {show(c['passed'])}")
            continue
        line = _check_line(name, a[name], b[name])
        if line:
            result.differences.append(line)
        drop = (*CHECK_FIELDS, *CHECK_KEY, *DERIVED)
        rest_a[name] = {k: v for k, v in a[name].items() if k not in drop}
        rest_b[name] = {k: v for k, v in b[name].items() if k not in drop}
    compare_trees(rest_a, rest_b, result, root=("checks",))
    compare_trees(_by_id(old), _by_id(new), result)


def _by_id(doc: dict) -> dict:
    """The results but their checks, with the findings keyed by id (their order is the report's
    layout: the families' order)."""
    out = {k: v for k, v in doc.items() if k != "checks"}
    if isinstance(out.get("findings"), list):
        out["findings"] = _keyed(out["findings"], lambda f: str(f.get("id", "?")))
    return out


# -- sweep rows ------------------------------------------------------------------------------
def _cell(text: str):
    """A CSV cell as the value it was written from: an integer, a double, else the text."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _row_name(row: dict) -> str:
    parts = [f"{k} {row[k]}" for k in ROW_KEY if row.get(k) not in (None, "", "nan")]
    return "row " + ", ".join(parts)


def compare_rows(old: tuple[list, list], new: tuple[list, list], result: Comparison) -> None:
    """Rows by name; every differing value, every row and column in one file only."""
    (cols_a, rows_a), (cols_b, rows_b) = old, new
    a, b = _keyed(rows_a, _row_name), _keyed(rows_b, _row_name)
    for col in [c for c in cols_a if c not in cols_b]:
        result.differences.append(f"column only in OLD: {col}")
    for col in [c for c in cols_b if c not in cols_a]:
        result.differences.append(f"column only in NEW: {col}")
    common = [c for c in cols_a if c in cols_b and c not in IGNORED_COLUMNS]
    result.count("rows", len(set(a) & set(b)))
    for name in list(a) + [n for n in b if n not in a]:
        if name not in a or name not in b:
            row = a.get(name) or b[name]
            result.differences.append(f"{name} only in {'OLD' if name in a else 'NEW'}: "
                                      f"status {row.get('status')}")
            continue
        for col in common:
            x, y = _cell(a[name][col]), _cell(b[name][col])
            if not same(x, y):
                result.differences.append(f"{name}: {col} {show(x)} -> {show(y)}")


# -- files -----------------------------------------------------------------------------------
def _text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataFileError(f"{path}: no such file or folder") from None
    except UnicodeDecodeError:
        raise DataFileError(f"{path}: not a text file (not UTF-8)") from None
    except OSError as exc:
        raise DataFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None


def read_rows(path: Path) -> tuple[list[str], list[dict]]:
    """(columns, rows) of a sweep's rows file (DataFileError naming the file and row)."""
    lines = _text(path).splitlines()
    reader = csv.reader(lines)
    try:
        header = next(reader)
    except StopIteration:
        raise DataFileError(f"{path}: empty (no header row)") from None
    except csv.Error as exc:
        raise DataFileError(f"{path}: not CSV ({exc})") from None
    missing = [k for k in ("case", "engine") if k not in header]
    if missing:
        raise DataFileError(f"{path}: not a sweep's rows file: no column {missing[0]!r}")
    rows = []
    try:
        for cells in reader:
            if len(cells) != len(header):
                raise DataFileError(f"{path}: row {reader.line_num} has {len(cells)} cells, "
                                    f"the header {len(header)}")
            rows.append(dict(zip(header, cells)))
    except csv.Error as exc:
        raise DataFileError(f"{path}: row {reader.line_num}: not CSV ({exc})") from None
    return header, rows


def read_document(path: Path) -> tuple[str, object]:
    """(kind, content) of one file: kind one of :data:`NAMES` (what the file is, whatever its
    name), content a dict or (columns, rows)."""
    if path.suffix.lower() == ".csv":
        return ROWS_NAME, read_rows(path)
    text = _text(path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataFileError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if isinstance(doc, dict) and "checks" in doc:
        _checks(doc, path)
        return RESULTS_NAME, doc
    if isinstance(doc, dict) and "counts" in doc and "distributions" in doc:
        return SUMMARY_NAME, doc
    raise DataFileError(f"{path}: neither a results.json (no 'checks') nor a sweep summary "
                        f"(no 'counts' and 'distributions')")


def _in_folder(folder: Path) -> dict[str, Path]:
    found = {n: folder / n for n in NAMES if (folder / n).is_file()}
    if not found:
        raise DataFileError(f"{folder}: holds none of {', '.join(NAMES)}")
    return found


def pairs(old: Path, new: Path) -> tuple[list[tuple[str, Path | None, Path | None]], dict]:
    """[(name, old file, new file)] to compare (None: that side has no such file), and the
    documents read while pairing them ({path: (kind, content)})."""
    if old.is_dir() and new.is_dir():
        a, b = _in_folder(old), _in_folder(new)
        if not set(a) & set(b):
            raise DataFileError(f"{new}: holds {', '.join(b)}, and {old} {', '.join(a)}: "
                                f"nothing to compare")
        return [(n, a.get(n), b.get(n)) for n in NAMES if n in a or n in b], {}
    if old.is_dir() or new.is_dir():
        file, folder = (new, old) if old.is_dir() else (old, new)
        read = {file: read_document(file)}
        name = read[file][0]
        other = _in_folder(folder).get(name)
        if other is None:
            raise DataFileError(f"{folder}: holds no {name} to compare with {file}")
        return [(name, other, file) if old.is_dir() else (name, file, other)], read
    read = {old: read_document(old), new: read_document(new)}
    if read[old][0] != read[new][0]:
        raise DataFileError(f"{new}: a {read[new][0]}, and {old} a {read[old][0]}: "
                            f"nothing to compare")
    return [(read[old][0], old, new)], read


def compare(old: Path, new: Path) -> list[Comparison]:
    """The comparisons of two results (files or folders, see the module)."""
    todo, read = pairs(Path(old), Path(new))
    out = []
    for name, a, b in todo:
        result = Comparison(name)
        out.append(result)
        if a is None or b is None:
            result.differences.append(f"only in {'OLD' if b is None else 'NEW'}: {a or b}")
            continue
        (kind, x), (kind_b, y) = read.get(a) or read_document(a), read.get(b) or read_document(b)
        if kind_b != kind:
            raise DataFileError(f"{b}: a {kind_b}, and {a} a {kind}: nothing to compare")
        if kind == RESULTS_NAME:
            compare_results(x, y, (a, b), result)
        elif kind == ROWS_NAME:
            compare_rows(x, y, result)
        else:
            compare_trees(x, y, result)
    return out


# -- command line ----------------------------------------------------------------------------
def _cli(args: argparse.Namespace) -> int:
    results = compare(Path(args.old), Path(args.new))
    for r in results:
        print("\n".join(r.lines()))
    print(f"not compared: {IGNORED_TEXT}")
    return 1 if any(r.differences for r in results) else 0


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register ``crossval compare OLD NEW``."""
    p = subparsers.add_parser("compare", help="what differs between two runs' results")
    p.description = ("Print every check (engine, quantity, where) whose value, bound or "
                     "pass/fail differs between OLD and NEW, every check in one of them only, "
                     "every other value of the files that differs, and for sweeps every row "
                     "value that differs. Numbers are compared as doubles, bit for bit (NaN "
                     "equal to NaN). Exit status 0 when nothing differs, 1 when anything does, "
                     "2 for a file that cannot be read.")
    p.epilog = f"Not compared: {IGNORED_TEXT}."
    p.add_argument("old", metavar="OLD", help=f"a {RESULTS_NAME}, a sweep's {ROWS_NAME} or "
                   f"{SUMMARY_NAME}, or a folder holding them")
    p.add_argument("new", metavar="NEW", help="the same kind of file, or a folder (its file of "
                   "the same kind)")
    p.set_defaults(func=_cli)
    return p
