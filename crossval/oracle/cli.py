"""Command line: ``crossval oracle export DIR`` and ``crossval check ...``.

Wire with ``from .oracle.cli import add_cli; add_cli(sub)`` in crossval/cli.py's build_parser.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping


def _export(args: argparse.Namespace) -> int:
    import sys
    import time

    from crossval.foundations.outputs import folder_lock, writable_folder
    from crossval.foundations.params import resolve_params
    from crossval.foundations.progress import ProgressBar
    from crossval.oracle.export import export

    started = time.perf_counter()
    params = resolve_params(params_file=args.params)
    out = writable_folder(args.directory, "oracle export DIRECTORY")
    with folder_lock(out, "oracle export"):  # one export (or run) at a time into a folder
        bar = ProgressBar(sys.stderr)
        files = export(args.directory, quick=args.quick, table1=args.table1,
                       verify=args.verify, params=params, progress=bar)
        bar.close()
    total = sum(p.stat().st_size for p in files)
    doc = json.loads(files[0].read_text())
    print(f"wrote {len(files)} files ({total / 1e6:.2f} MB) to {args.directory}: oracle.json, "
          f"oracle.schema.json and trajectories/<scenario>.csv, robot {params.name!r}, in "
          f"{time.perf_counter() - started:.1f} s")
    print(f"verified: {doc['generator']['source']}")
    for name, why in doc["scenarios_not_exported"].items():
        print(f"not exported: {name}: {why}")
    return 0


def load_implementation(spec: str):
    """``package.module:object`` -> an implementation (a class or factory is called with no
    arguments). ParameterError (one line) when it cannot be loaded."""
    import importlib
    import os
    import sys

    from crossval.errors import ParameterError

    mod_name, sep, attr = spec.partition(":")
    if not sep or not mod_name or not attr:
        raise ParameterError(f"--crossval-impl / --impl: {spec!r}: expected package.module:object")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        obj = importlib.import_module(mod_name)
    except Exception as exc:
        raise ParameterError(f"{spec}: cannot import {mod_name} ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ParameterError(f"{spec}: {mod_name} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, type) or (callable(obj) and not hasattr(obj, "mass_matrix")):
        try:
            obj = obj()
        except Exception as exc:
            raise ParameterError(f"{spec}: calling {attr}() failed ({type(exc).__name__}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    from crossval.oracle.checks import missing_methods

    missing = missing_methods(obj)
    if missing:
        raise ParameterError(f"{spec}: not a crossval.oracle.Implementation (missing "
                             f"{', '.join(missing)})")
    return obj


def file_kind(path) -> str | None:
    """The kind of a file to check, from its content (:func:`crossval.oracle.files.file_kind`):
    ``"matrices"``, ``"trajectory"``, ``"closed-loop"`` or another registered family's kind;
    None when it is none of them."""
    from crossval.oracle.files import file_kind as kind_of

    return kind_of(path)


#: The flags and the sub-command of ``crossval check`` that name what they check, and with FILE
#: (its kind read from its content) everything it can be given, named in its errors.
CHECK_FLAGS = ("--trajectory FILE.csv [--scenario NAME], --matrices FILE.json, --impl "
               "MODULE:OBJECT or closed-loop FILE.csv --scenario NAME")
CHECK_INPUTS = "FILE (a trajectory CSV, closed-loop log or matrices JSON), " + CHECK_FLAGS


def _check_file(args: argparse.Namespace, path: str) -> int | None:
    """``crossval check FILE``: the file's kind read from its content (:func:`file_kind`), and
    the file put where the flag for that kind puts it (``args.trajectory``, ``args.matrices``,
    ``args.derivatives``; a kind of a plugin family, which has no flag, as ``args.plugin_file``,
    checked by its family's ``check_file`` with the scenario, quick, tier and params options;
    None: :func:`_check` goes on) or checked as ``crossval check closed-loop FILE`` is (its exit
    status)."""
    from crossval.errors import ParameterError

    kind = file_kind(path)
    if kind is None:
        raise ParameterError(f"{path}: not a trajectory CSV (columns t,phi,...), closed-loop log "
                             "(t,x,y,z,encoder1,...) or matrices JSON ({\"configurations\": "
                             f"...}}) by its content; name what it is: {CHECK_FLAGS}")
    if kind == "closed-loop":
        given = [flag for flag, value in (
            ("--trajectory", args.trajectory), ("--matrices", args.matrices),
            ("--impl", args.impl), ("--quick", args.quick), ("--params", args.params),
            ("--html", getattr(args, "html", None))) if value]
        if given:
            raise ParameterError(f"{path}: a closed-loop log: {', '.join(given)} "
                                 f"{'does' if len(given) == 1 else 'do'} not apply to it "
                                 "(crossval check closed-loop FILE.csv --scenario NAME "
                                 "[--tier T] [--t-end S] [--json])")
        scenario = args.scenario
        if scenario is None:
            from crossval.oracle.files import file_scenario

            scenario = file_scenario(path, kind)
            if scenario is None:
                raise ParameterError(f"{path}: a closed-loop log with no scenario: give "
                                     "--scenario NAME or a header line '# ... scenario=NAME ...'")
        return _check_closed_loop(argparse.Namespace(
            file=path, scenario=scenario, tier=getattr(args, "tier", None), t_end=None,
            json=getattr(args, "json", False)))
    if kind not in ("trajectory", "derivatives", "matrices"):  # a kind of a plugin family
        args.plugin_file = (kind, path)
        return None
    flag = kind
    if getattr(args, flag):
        raise ParameterError(f"{path}: a {kind} file, and --{flag} {getattr(args, flag)} too: "
                             f"one {kind} file at a time")
    setattr(args, flag, path)
    return None


def _check(args: argparse.Namespace) -> int:
    from crossval.errors import ParameterError
    from crossval.foundations.params import resolve_params
    from crossval.grading.tiers import reports_json
    from crossval.oracle.checks import check, format_report
    from crossval.oracle.files import check_file, check_matrices_file, check_trajectory_file

    if getattr(args, "file", None) is not None:
        status = _check_file(args, args.file)
        if status is not None:
            return status
    tier = getattr(args, "tier", None)
    html = getattr(args, "html", None)
    if html:  # before any work: an unwritable folder is a one-line error, not a lost run
        from crossval.foundations.outputs import writable_folder

        html = writable_folder(html, "--html")
    params = resolve_params(params_file=getattr(args, "params", None))
    reports, samples = [], {}
    if args.trajectory:  # no --scenario: the file header's scenario=NAME
        reports.append(check_trajectory_file(args.trajectory, args.scenario or None,
                                             quick=args.quick, tier=tier, params=params))
        if html:
            from crossval.oracle.conformance import samples_from_trajectory_file

            samples[reports[-1].implementation] = samples_from_trajectory_file(
                args.trajectory, args.scenario or None)
    if args.matrices:
        reports.append(check_matrices_file(args.matrices, params=params))
    if getattr(args, "derivatives", None):
        reports.append(check_file(args.derivatives, "derivatives", tier=tier, params=params))
    if getattr(args, "plugin_file", None):
        kind, path = args.plugin_file
        reports.append(check_file(path, kind, scenario=args.scenario or None, quick=args.quick,
                                  tier=tier, params=params))
    if args.impl:
        impl = load_implementation(args.impl)
        if html:  # keep what simulate returns, for the contact-path figures
            from crossval.oracle.conformance import RecordingImplementation

            impl = RecordingImplementation(impl)
        reports.append(check(impl, quick=args.quick, tier=tier, params=params))
        if html:
            samples[reports[-1].implementation] = impl.samples
    if not reports:
        raise ParameterError(f"check: give {CHECK_INPUTS}")
    if getattr(args, "json", False):
        print(reports_json(reports))
    else:
        for r in reports:
            print(format_report(r))
    if html:
        import sys

        from crossval.oracle.conformance import write_conformance

        page = write_conformance(reports, html, params=params, tier=tier, samples=samples)
        print(f"wrote {page}", file=sys.stderr if getattr(args, "json", False) else sys.stdout)
    return 0 if all(r.passed for r in reports) else 1


def _check_closed_loop(args: argparse.Namespace) -> int:
    from crossval.grading.tiers import reports_json
    from crossval.oracle.checks import format_report
    from crossval.oracle.files import check_closed_loop_file

    report = check_closed_loop_file(args.file, args.scenario, tier=args.tier, t_end=args.t_end)
    print(reports_json([report]) if args.json else format_report(report))
    return 0 if report.passed else 1


class _AnyWord(Mapping):
    """The sub-command parsers by name (a live view of ``parsers``), as argparse's ``choices``,
    that admit any other word too (a FILE): argparse's "invalid choice" never applies."""

    def __init__(self, parsers: dict):
        self._parsers = parsers

    def __getitem__(self, name):
        return self._parsers[name]

    def __iter__(self):
        return iter(self._parsers)

    def __len__(self) -> int:
        return len(self._parsers)

    def __contains__(self, word) -> bool:
        return True


class _FileOrCommand(argparse._SubParsersAction):
    """``crossval check``'s positional: the sub-command ``closed-loop`` with its arguments, or
    any other word as FILE (``args.file``; its kind is read from its content by :func:`_check`),
    the rest of the line parsed as ``check``'s options."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.choices = _AnyWord(self._name_parser_map)  # add_parser fills the map

    def __call__(self, parser, namespace, values, option_string=None):
        if values[0] in self._name_parser_map:  # a sub-command
            return super().__call__(parser, namespace, values, option_string)
        if getattr(namespace, "file", None) is not None:
            parser.error(f"one FILE at a time (got {namespace.file} and {values[0]})")
        namespace.file = values[0]
        _, rest = parser.parse_known_args(values[1:], namespace)
        if rest:
            vars(namespace).setdefault(argparse._UNRECOGNIZED_ARGS_ATTR, []).extend(rest)


def _add_closed_loop_cli(check_parser) -> None:
    """``crossval check closed-loop FILE --scenario NAME [--tier T] [--t-end S] [--json]``, and
    ``crossval check FILE`` in the same place (:class:`_FileOrCommand`)."""
    from crossval.closedloop.scenarios import SCENARIOS
    from crossval.grading.tiers import DEFAULT_TIER, TIERS

    sub = check_parser.add_subparsers(
        dest="check_command", metavar="FILE | closed-loop", action=_FileOrCommand,
        help="FILE: a file to check, its kind read from its content (a trajectory CSV, a "
             "closed-loop log or a matrices JSON), checked as --trajectory FILE, closed-loop "
             "FILE or --matrices FILE would check it; closed-loop: the sub-command")
    cl = sub.add_parser("closed-loop", help="check a closed-loop log (CSV of the 100-Hz control "
                        "ticks: t,x,y,z,encoder1..4,encoder_rate1..4,gyro_x..z,accel_x..z) "
                        "against the exact reference (crossval/families/closed_loop/oracle.py)")
    cl.add_argument("file", metavar="FILE.csv")
    cl.add_argument("--scenario", required=True, metavar="NAME",
                    help="the closed-loop scenario the log ran (" + ", ".join(SCENARIOS) + ")")
    cl.add_argument("--tier", choices=TIERS, default=None,
                    help=f"pass/fail tier of the path and sensor checks (default {DEFAULT_TIER}; "
                         "every check reports its grade and each tier's horizon)")
    cl.add_argument("--t-end", type=float, default=None, metavar="S",
                    help="the horizon the log must reach (default: the scenario's end; a "
                         "shorter log fails closed_loop:completed)")
    cl.add_argument("--json", action="store_true",
                    help="print the report as JSON (exit status unchanged)")
    cl.set_defaults(func=_check_closed_loop)


PARAMS_HELP = ("a robot parameter file (TOML, the fields of RobotParams, e.g. "
               "crossval/presets/prototype.toml) instead of the paper preset")


def add_cli(subparsers) -> None:
    """Register ``oracle export`` and ``check`` on the crossval subcommand parsers."""
    o = subparsers.add_parser("oracle", help="reference test oracle: export its data")
    osub = o.add_subparsers(dest="oracle_command", required=True)
    e = osub.add_parser("export", help="write oracle.json, its schema and one CSV per scenario")
    e.add_argument("directory")
    e.add_argument("--quick", action="store_true",
                   help="10 configurations, horizons capped at 0.5 s")
    e.add_argument("--params", metavar="FILE.toml", help=PARAMS_HELP)
    e.add_argument("--verify", choices=("samples", "integration", "none"), default="samples",
                   help="samples (default): Pinocchio's matrices at the configurations and its "
                        "equations of motion at every exported sample, plus the energy-work "
                        "balance (~1 s per scenario); integration: also Pinocchio's own "
                        "integration of every scenario (~12 s per scenario); none")
    e.add_argument("--table1", action="store_true",
                   help="add the paper's Table 1 (~50 s; no oracle check uses it; "
                        "'crossval table --json' gives the same numbers)")
    e.set_defaults(func=_export)
    c = subparsers.add_parser("check", help="check another implementation against the oracle")
    c.add_argument("--trajectory", metavar="FILE.csv", help="trajectory CSV (oracle format)")
    c.add_argument("--scenario", metavar="NAME",
                   help="scenario of --trajectory or FILE (default: the file header's "
                        "scenario=NAME)")
    c.add_argument("--matrices", metavar="FILE.json", help="M, bias, G at configurations (JSON)")
    c.add_argument("--derivatives", metavar="FILE.json",
                   help="dqdd/dq, dqdd/dqd, dqdd/dtau (and dM/dq) at configurations (JSON; the "
                        "export's oracle.json is one), graded on the tiers (--tier)")
    c.add_argument("--impl", metavar="MODULE:OBJECT", help="a Python implementation")
    c.add_argument("--quick", action="store_true", help="0.5-s horizons, 10 configurations")
    c.add_argument("--params", metavar="FILE.toml",
                   help="the robot the implementation models (" + PARAMS_HELP[2:] + "; default "
                        "the paper preset)")
    from crossval.grading.tiers import DEFAULT_TIER, TIERS

    c.add_argument("--tier", choices=TIERS, default=None,
                   help=f"pass/fail tier of the trajectory checks (default {DEFAULT_TIER}; every "
                        "check reports its grade and each tier's horizon)")
    c.add_argument("--json", action="store_true",
                   help="print the whole report as JSON (exit status unchanged)")
    c.add_argument("--html", metavar="DIR",
                   help="also write a conformance report, DIR/index.html (verdict, every check "
                        "with its grade, error figures, diagnoses) and DIR/conformance.json "
                        "(exit status unchanged)")
    c.set_defaults(func=_check)
    _add_closed_loop_cli(c)
