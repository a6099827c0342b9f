"""What a newcomer meets on the command line: ``crossval check FILE`` telling the kind of file
from its content, file errors without placeholder fields, an ``--out`` folder held by one
command at a time, the sweep's worst cases naming their quantity, and a line before the exact
reference compiles. Hand-made files and stubbed work only: the whole file takes a few seconds.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from crossval import cli
from crossval.errors import ParameterError
from crossval.families.closed_loop import oracle as closed_loop
from crossval.families.scenarios import oracle as trajectories
from crossval.foundations import native as shared
from crossval.foundations.outputs import LOCK_NAME, folder_lock
from crossval.oracle import cli as oracle_cli
from crossval.oracle import files

ROOT = Path(__file__).resolve().parents[1]


def _main(capsys, *argv) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``crossval ARGV`` in this process."""
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


# =============================================================================================
# crossval check FILE
# =============================================================================================
def _trajectory_csv(tmp_path: Path, name="mine.csv", units="rad, R, s", n=3) -> Path:
    """The first ``n`` samples of double_half's quick reference, in the oracle's CSV format."""
    from crossval.grading import reference as ref

    traj, _ = ref.scenario_reference("double_half", True)
    lines = [f"# my simulator; scenario=double_half; units: {units}",
             ",".join(trajectories.REQUIRED_COLUMNS)]
    for k in range(n):
        lines.append(",".join(repr(float(v)) for v in [traj.t[k], *traj.q[k]]))
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _closed_loop_log(tmp_path: Path, name="log.csv", comment="# my sim; scenario=line; "
                     f"units: {closed_loop.UNITS}") -> Path:
    lines = [comment, ",".join(closed_loop.COLUMNS)]
    lines += [",".join([repr(k / 100)] + ["0"] * (len(closed_loop.COLUMNS) - 1))
              for k in (1, 2, 3)]
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _matrices_json(tmp_path: Path, name="mats.json") -> Path:
    """Two configurations with a wrong M (the identity) and zero bias and gravity."""
    eye = [[float(i == j) for j in range(9)] for i in range(9)]
    conf = [{"name": f"c{k}", "q": [0.1 * k, 1.2, 0, 0, 0, 0.3, 0, 0, 0], "qd": [0.0] * 9,
             "M": eye, "bias": [0.0] * 9, "gravity": [0.0] * 9} for k in range(2)]
    p = tmp_path / name
    p.write_text(json.dumps({"configurations": conf}))
    return p


def test_file_kind_reads_the_kind_from_the_content(tmp_path):
    assert oracle_cli.file_kind(_trajectory_csv(tmp_path)) == "trajectory"
    assert oracle_cli.file_kind(_closed_loop_log(tmp_path)) == "closed-loop"
    assert oracle_cli.file_kind(_matrices_json(tmp_path)) == "matrices"

    def write(name: str, text: str) -> Path:
        (tmp_path / name).write_text(text)
        return tmp_path / name

    # columns decide; with no telling column (t, x, y only) the units comment does
    assert oracle_cli.file_kind(write("a.csv", "t,phi,theta\n0,0,0\n")) == "trajectory"
    assert oracle_cli.file_kind(write("b.csv", "t,gyro_x\n")) == "closed-loop"
    assert oracle_cli.file_kind(write("c.csv", "# units: rad, R, s\nt,x,y\n")) == "trajectory"
    assert oracle_cli.file_kind(write("d.csv", "# units: rad, rad/s, R, s\nt,x,y\n")) == "closed-loop"
    # a JSON the matrices reader has to report (its row and column) is still matrices
    assert oracle_cli.file_kind(write("e.json", '{"configurations": [1,,]}')) == "matrices"
    for name, text in [("f.txt", "hello\n"), ("g.json", '{"checks": []}'), ("h.csv", "a,b\n1,2\n"),
                       ("i.csv", "t,phi,gyro_x\n"), ("j.csv", "")]:
        assert oracle_cli.file_kind(write(name, text)) is None, name


def test_check_file_is_the_matrices_or_trajectory_check(tmp_path, capsys):
    """``crossval check FILE`` prints and exits as the flag for its kind does (real checks: a
    wrong M fails, the reference's own samples pass)."""
    mats = _matrices_json(tmp_path)
    as_file, as_flag = _main(capsys, "check", mats), _main(capsys, "check", "--matrices", mats)
    assert as_file == as_flag and as_file[0] == 1 and "FAIL mass_matrix" in as_file[1]
    traj = _trajectory_csv(tmp_path)
    argv = ("--quick", "--tier", "contact")
    as_file = _main(capsys, "check", traj, *argv)
    assert as_file == _main(capsys, "check", "--trajectory", traj, *argv)
    assert as_file[0] == 0 and "PASS trajectory:double_half" in as_file[1]
    assert _main(capsys, "check", "--json", mats) == _main(capsys, "check", "--json",
                                                           "--matrices", mats)


def test_check_file_is_the_closed_loop_sub_command(tmp_path, capsys, monkeypatch):
    """A closed-loop log: checked as ``crossval check closed-loop FILE --scenario NAME`` (the
    scenario from its header unless --scenario); options that do not apply are refused."""
    from crossval.oracle.checks import OracleCheck, Report

    calls = []

    def recorder(path, scenario, *, tier=None, t_end=None):
        calls.append((str(path), scenario, tier, t_end))
        return Report(implementation=str(path), checks=[OracleCheck("closed_loop:path", "pass")])

    monkeypatch.setattr(files, "check_closed_loop_file", recorder)
    log = _closed_loop_log(tmp_path)
    assert _main(capsys, "check", log, "--tier", "contact") == \
        _main(capsys, "check", "closed-loop", log, "--scenario", "line", "--tier", "contact")
    assert _main(capsys, "check", "--scenario", "turn", log, "--json")[0] == 0
    assert calls == [(str(log), "line", "contact", None)] * 2 + [(str(log), "turn", None, None)]
    bare = _closed_loop_log(tmp_path, "bare.csv", comment="# no scenario")
    code, out, err = _main(capsys, "check", bare)
    assert (code, out) == (2, "") and err == (
        f"crossval: {bare}: a closed-loop log with no scenario: give --scenario NAME or a header "
        "line '# ... scenario=NAME ...'\n")
    code, _, err = _main(capsys, "check", log, "--quick", "--params", "x.toml")
    assert code == 2 and err.startswith(f"crossval: {log}: a closed-loop log: --quick, --params "
                                        "do not apply to it (crossval check closed-loop")
    assert len(calls) == 3


def test_a_file_of_no_known_kind_is_one_line_naming_it_and_the_flags(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("my results\n")
    code, out, err = _main(capsys, "check", notes)
    assert (code, out) == (2, "") and err.count("\n") == 1
    assert err.startswith(f"crossval: {notes}: not a trajectory CSV (columns t,phi,...), "
                          "closed-loop log (t,x,y,z,encoder1,...) or matrices JSON")
    for flag in ("--trajectory FILE.csv", "--matrices FILE.json", "--impl MODULE:OBJECT",
                 "closed-loop FILE.csv --scenario NAME"):
        assert flag in err, flag
    # nothing to check at all names FILE too; a second FILE is refused by the parser
    code, _, err = _main(capsys, "check")
    assert code == 2 and err.startswith("crossval: check: give FILE (a trajectory CSV, "
                                        "closed-loop log or matrices JSON), --trajectory")
    with pytest.raises(SystemExit) as exc:
        cli.main(["check", str(notes), str(notes)])
    assert exc.value.code == 2 and "one FILE at a time" in capsys.readouterr().err


def test_the_explicit_forms_are_unchanged(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["check", "closed-loop", str(tmp_path / "log.csv")])
    assert exc.value.code == 2 and capsys.readouterr().err == (
        "crossval check closed-loop: the following arguments are required: --scenario (see "
        "crossval check closed-loop --help)\n")
    traj = _trajectory_csv(tmp_path)  # a CSV given as matrices is read as JSON
    code, _, err = _main(capsys, "check", "--matrices", traj)
    assert code == 2 and err == (f"crossval: {traj}: row 1, column 1: not valid JSON "
                                 "(Expecting value)\n")


# =============================================================================================
# file errors without placeholder fields
# =============================================================================================
@pytest.mark.parametrize("form", [(), ("--trajectory",), ("--matrices",)],
                         ids=["FILE", "trajectory", "matrices"])
def test_a_missing_file_is_one_line_without_row_or_column(form, tmp_path, capsys):
    missing = tmp_path / "nope.csv"
    code, out, err = _main(capsys, "check", *form, missing)
    assert (code, out) == (2, "")
    assert err == f"crossval: {missing}: cannot read the file (No such file or directory)\n"


def test_messages_keep_the_row_and_column_they_have(tmp_path, capsys):
    traj = _trajectory_csv(tmp_path)
    lines = traj.read_text().splitlines()
    cells = lines[2].split(",")
    cells[trajectories.REQUIRED_COLUMNS.index("x")] = "abc"  # x of the t = 0 row, the file's row 3
    lines[2] = ",".join(cells)
    traj.write_text("\n".join(lines) + "\n")
    assert _main(capsys, "check", traj)[2] == (
        f"crossval: {traj}: row 3, column x: 'abc' is not a number\n")
    units = _trajectory_csv(tmp_path, "deg.csv", units="deg, m, s")
    assert _main(capsys, "check", "--trajectory", units)[2].startswith(
        f"crossval: {units}: row 1: units header says 'deg, m, s'")
    empty = tmp_path / "empty.json"
    empty.write_text("{}")
    assert _main(capsys, "check", "--matrices", empty)[2].startswith(
        f"crossval: {empty}: column configurations: expected an object")


# =============================================================================================
# one command at a time into an --out folder
# =============================================================================================
HOLDER = """
import os, sys, time
from crossval.foundations.outputs import folder_lock
with folder_lock(sys.argv[1], "--out"):
    if len(sys.argv) > 2:  # a forked worker that outlives its parent
        r, w = os.pipe()
        child = os.fork()
        if child == 0:
            os.write(w, b"x")  # running (its after-fork hooks have run)
            time.sleep(60)
            os._exit(0)
        os.read(r, 1)
        print(child, flush=True)
        os.kill(os.getpid(), 9)
    print("held", flush=True)
    time.sleep(60)
"""


def _hold(folder: Path, *extra) -> subprocess.Popen:
    """A process holding ``folder``'s lock (a crossval command in the middle of its work)."""
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder), *extra], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    return proc


class Reached(Exception):
    """Raised by a stubbed command body: the command went past its lock."""


def _stub_work(monkeypatch, folder: Path) -> list:
    """The three commands' work after the lock, stubbed: each records who holds the lock while
    it runs (the message of a second attempt to take it) and raises Reached."""
    from crossval.studies.sweep import cli as sweep_cli

    export = importlib.import_module("crossval.oracle.export")  # the package has a function
    ran = []

    def work(*args, **kwargs):
        try:
            with folder_lock(folder, "--out"):
                ran.append("not held")
        except ParameterError as exc:
            ran.append(str(exc))
        raise Reached

    monkeypatch.setattr(cli, "_run_into", work)
    monkeypatch.setattr(sweep_cli, "_sweep_into", work)
    monkeypatch.setattr(export, "export", work)
    return ran


def _commands(folder: Path) -> dict:
    return {"run": (["run", "--quick", "--out", folder], f"--out {folder}"),
            "sweep": (["sweep", "-n", "1", "--scheduler", "serial", "--out", folder],
                      f"--out {folder}"),
            "oracle export": (["oracle", "export", folder, "--quick"], f"oracle export {folder}")}


def test_an_out_folder_in_use_is_refused_at_once_and_free_after_a_crash(tmp_path, capsys,
                                                                       monkeypatch):
    folder = tmp_path / "reports"
    folder.mkdir()
    ran = _stub_work(monkeypatch, folder)
    holder = _hold(folder)
    try:
        assert holder.stdout.readline() == "held\n"
        for name, (argv, where) in _commands(folder).items():
            t0 = time.perf_counter()
            try:
                code, out, err = _main(capsys, *argv)
            except Reached:
                pytest.fail(f"crossval {name} went on into {folder} while pid {holder.pid} "
                            "held it")
            assert (code, out) == (2, ""), name
            assert err == f"crossval: {where}: in use by another crossval run (pid {holder.pid})\n"
            assert time.perf_counter() - t0 < 5.0, name
        assert ran == []
    finally:
        holder.kill()  # a crash: the lock file stays, with nobody holding it
        holder.wait()
        holder.stdout.close()
    assert (folder / LOCK_NAME).read_text() == f"{holder.pid}\n"
    for name, (argv, _) in _commands(folder).items():
        with pytest.raises(Reached):
            cli.main([str(a) for a in argv])
        assert not (folder / LOCK_NAME).exists(), name  # removed when the command ends
    assert ran == [f"--out {folder}: in use by another crossval run (pid {os.getpid()})"] * 3


def test_a_forked_worker_does_not_keep_its_parents_lock(tmp_path):
    """The holder forks a worker, then is killed: the lock goes with it while the worker lives
    on (a pool's worker orphaned by a crash does not hold the folder)."""
    holder = _hold(tmp_path, "fork")
    worker = int(holder.stdout.readline())
    try:
        holder.wait(timeout=30)
        os.kill(worker, 0)  # still alive
        with folder_lock(tmp_path, "--out"):
            assert (tmp_path / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    finally:
        os.kill(worker, signal.SIGKILL)
        holder.stdout.close()
    with folder_lock(tmp_path, "--out"):  # and again, after the first was released
        pass
    assert list(tmp_path.iterdir()) == []


def test_a_lock_file_with_no_holder_is_not_in_use(tmp_path):
    (tmp_path / LOCK_NAME).write_text("12345\n")
    with folder_lock(tmp_path, "--out") as held:
        assert held == tmp_path
        with pytest.raises(ParameterError) as info:  # another open of the file: refused
            with folder_lock(tmp_path, "--out"):
                pass
        assert str(info.value) == (f"--out {tmp_path}: in use by another crossval run "
                                   f"(pid {os.getpid()})")
    assert not (tmp_path / LOCK_NAME).exists()


# =============================================================================================
# the sweep's worst cases name their quantity
# =============================================================================================
def test_worst_case_lines_name_the_quantity():
    from crossval.families.common.rows import make_row, sort_rows
    from crossval.families.scenarios.sweep import Case
    from crossval.studies.sweep import summary as sm

    case = Case(seed=11, q0=(0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                omega=(0.0, 0.0, 0.0), alpha_d=(0.0,) * 4, tau=(0.0,) * 4, t_end=1.0, index=0)
    rows = sort_rows([
        make_row(case, "mujoco", "pass", worst_ratio=0.5, contact_path=1e-8,
                 bound_contact_path=1e-5, slip=5e-7, bound_slip=1e-6),
        make_row(case, "drake", "fail", failing="penetration", worst_ratio=2.0, slip=1e-5,
                 bound_slip=1e-4, penetration=6e-5, bound_penetration=3e-5),
        make_row(case, "pybullet", "error", message="ValueError: boom"),
    ])
    text = sm.format_summary(sm.sweep_summary({"settings": {"t_end": 1.0}, "rows": rows}))
    lines = text.split("worst cases:\n")[1].splitlines()
    assert lines[0] == "  case 0 pybullet error  ValueError: boom"
    assert lines[2] == "  case 0 drake fail 2x the penetration bound penetration"
    assert lines[4] == "  case 0 mujoco pass 0.5x the slip bound pass"
    assert [sm.worst_quantity(r) for r in rows] == ["", "penetration", "slip"]
    # a worst case without worst_quantity (a hand-written summary): the ratio alone
    old = {"worst": [{"case": 0, "engine": "mujoco", "status": "pass", "failing": "",
                      "flag": "", "worst_ratio": 0.5, "message": "", "command": "c"}]}
    assert sm._worst_lines(old)[1] == "  case 0 mujoco pass 0.5x bound pass\n    c"


# =============================================================================================
# a line before the exact reference compiles
# =============================================================================================
def _fake_compiler(tmp_path: Path, sleep_s: float = 0.0) -> Path:
    """A compiler that writes an empty output file (``-o OUT``) after ``sleep_s`` seconds."""
    path = tmp_path / "fakecxx"
    path.write_text("#!/bin/sh\n"
                    'if [ "$1" = "--version" ]; then echo "fakecxx 1.0"; exit 0; fi\n'
                    'out=""\nprev=""\nfor a in "$@"; do\n'
                    '  if [ "$prev" = "-o" ]; then out="$a"; fi\n  prev="$a"\ndone\n'
                    f'sleep {sleep_s}\n: > "$out"\n')
    path.chmod(0o755)
    return path


def test_a_build_is_announced_once_and_a_warm_cache_is_silent(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CROSSVAL_CACHE_DIR", str(tmp_path / "cache"))
    cc = _fake_compiler(tmp_path, sleep_s=0.3)
    command = [str(cc), "{src}", "-o", "{out}"]
    libs = []
    threads = [threading.Thread(target=lambda: libs.append(shared.build(
        "demo", "int f(void) { return 1; }", command, announce="compiling demo..."))
    ) for _ in range(2)]  # two at once: one compiles, the other waits and says nothing
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(libs) == 2 and libs[0] == libs[1] and libs[0].is_file()
    assert capsys.readouterr().err == "compiling demo...\n"
    assert shared.build("demo", "int f(void) { return 1; }", command,
                        announce="compiling demo...") == libs[0]
    assert capsys.readouterr().err == ""
    shared.build("demo", "int f(void) { return 2; }", command)  # no announce: silent
    assert capsys.readouterr().err == ""


def test_the_rolling_reference_announces_its_compile(tmp_path, monkeypatch, capsys):
    """The exact reference's build (a fake compiler, a fresh cache) prints the line before the
    compile, and nothing once the cache has it; the real cache, built before the tests, is
    warm: nothing either."""
    pytest.importorskip("pinocchio")
    from crossval.engines import native

    try:
        monkeypatch.setenv("CROSSVAL_CACHE_DIR", str(tmp_path / "cache"))
        monkeypatch.setenv("CROSSVAL_CXX", str(_fake_compiler(tmp_path)))
        native._build()
        assert capsys.readouterr().err == (
            "crossval: compiling the exact rolling reference (once per machine, about a "
            "minute)...\n") == native.COMPILING + "\n"
        native._build()
        assert capsys.readouterr().err == ""
        monkeypatch.undo()
        native.reset()
        if shutil.which(native._compiler()) is None:
            pytest.skip(f"no C++ compiler {native._compiler()!r}")
        native.library()  # built by tests/conftest.py before any test
        native._build()
        assert capsys.readouterr().err == ""
    finally:
        native.reset()
