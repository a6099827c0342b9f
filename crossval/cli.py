"""The ``crossval`` command line.

    crossval models build [--check]     write (or check) the committed model files
    crossval models check [-n N]        engine parity with the parameters, lint, freshness
    crossval run [--quick] [--jobs N]   the whole validation and its HTML report
    crossval table [--json]             the paper's Table 1, computed (exit 1: engine cross-check failed)
    crossval oracle export DIR          reference data for other implementations
    crossval check --trajectory F.csv --scenario NAME | --matrices F.json | --impl mod:obj
    crossval sweep -n N [--scheduler ADDRESS]   randomized cases on Dask
    crossval compare OLD NEW            what differs between two results (exit 1 if anything)
    crossval conformance [--quick]      outside libraries through the oracle: the matrix page

Errors the user can cause (a bad argument, an unwritable output folder, bad input data) print
one line ``crossval: <message>`` and exit with status 2; output folders are checked before any
work. Ctrl-C stops with one line and status 130, leaving earlier output as it was.
"""

from __future__ import annotations

import argparse
import os
import sys

from crossval.errors import CrossvalError, ModelError
from crossval.foundations.progress import ProgressBar


def _models_build(args: argparse.Namespace) -> int:
    from crossval import models
    from crossval.foundations.outputs import writable_folder
    from crossval.foundations.params import resolve_params

    params = None if args.params is None else resolve_params(params_file=args.params)
    out = None if args.out is None else writable_folder(args.out, "--out")
    if params is not None and out is None:
        raise ModelError("--params: another robot's files go to a folder of their own: give "
                         "--out DIR (models/ holds the presets' committed files)")
    stale = models.build(check=args.check, params=params, out=out)
    if args.check:
        if stale:
            for p in stale:
                print(f"stale: {p} differs from what 'crossval models build' writes")
            return 1
        print("all model files are fresh")
        return 0
    for p in stale:
        print(f"wrote {p}")
    if not stale:
        print("model files already up to date")
    return 0


def _models_check(args: argparse.Namespace) -> int:
    from crossval.checks import model_parity as modelcheck
    from crossval.foundations.params import get_preset

    presets = None if args.preset is None else [get_preset(p) for p in args.preset]
    report = modelcheck.run(presets=presets, n_samples=args.n, seed=args.seed)
    print(modelcheck.format_report(report))
    return 0 if report.ok else 1


#: Where ``crossval run --quick`` writes unless ``--out`` says otherwise (never over the full
#: report in reports/).
QUICK_OUT = "reports/quick"


def _run(args: argparse.Namespace) -> int:
    import time

    started = time.perf_counter()
    from crossval.foundations.outputs import folder_lock, writable_folder
    from crossval.studies import run as run_module

    options = run_module.RunOptions(
        engines=tuple(args.engines) if args.engines else None,
        scenarios=tuple(args.scenarios) if args.scenarios else None,
        preset=args.preset, params_file=args.params, jobs=args.jobs, quick=args.quick,
        seed=args.seed,
        closed_loop=None if args.closed_loop is None else tuple(args.closed_loop),
    )
    options.validate()
    out = writable_folder(args.out or (QUICK_OUT if args.quick else "reports"), "--out")
    with folder_lock(out, "--out"):  # one run at a time into a folder
        return _run_into(options, out, started)


def _run_into(options, out, started: float) -> int:
    """``crossval run``'s work and report, into the folder ``out`` (held by :func:`_run`)."""
    import time

    from crossval.studies import run as run_module

    bar = ProgressBar(sys.stderr)
    last = [0, 1]

    def progress(label: str, done: int, total: int) -> None:  # one more step: the report
        last[:] = [done, total]
        bar(label, done, total + 1)

    from crossval.report import write_outputs

    svgs: dict = {}  # the report's figures, drawn in the run's jobs by the families' functions
    results = run_module.run_validation(options, progress=progress, svgs=svgs)
    results["sweep"] = run_module.load_sweep(out)
    bar("report: figures, index.html, results.json", last[1], last[1] + 1)
    json_path, html_path = write_outputs(results, out, svgs)
    bar("report written", last[1] + 1, last[1] + 1)
    bar.close()
    for area, v in results["summary"]["areas"].items():
        print(f"{area}: {v['passed']} passed, {v['failed']} failed")
    for name, why in results["summary"]["engines_missing"].items():
        print(f"NOT RUN: {name} ({why})")
    for name, why in results["summary"].get("scenarios_not_run", {}).items():
        print(f"NOT RUN: scenario {name} ({why})")
    total = results["summary"]["total"]
    print(f"wrote {html_path} and {json_path} in {time.perf_counter() - started:.1f} s "
          f"(the checks {results['timings_s']['total']:.1f} s, then the report)")
    print(f"{total['passed']} passed, {total['failed']} failed")
    return 0 if results["summary"]["ok"] else 1


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``crossval <command>: <message>`` on stderr, status 2
    (argparse's own print the whole usage first).

    A sub-command parser may be filled on first use (``_fill``, see :func:`_add_lazy`): its
    arguments are added just before it parses or prints its usage or help."""

    _fill = None

    def _filled(self) -> None:
        if self._fill is not None:
            self._fill()

    def parse_known_args(self, args=None, namespace=None):
        self._filled()
        return super().parse_known_args(args, namespace)

    def format_usage(self) -> str:
        self._filled()
        return super().format_usage()

    def format_help(self) -> str:
        self._filled()
        return super().format_help()

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


class _Registered:
    """Stands in for the sub-command parsers in a module's ``add_cli(subparsers)``:
    ``add_parser(name, help=...)`` returns the parser already registered under that name (with
    that help, which must be the same)."""

    def __init__(self, parsers: dict[str, _Parser], helps: dict[str, str]):
        self.parsers, self.helps = parsers, helps

    def add_parser(self, name: str, **kwargs) -> _Parser:
        if kwargs != {"help": self.helps[name]}:
            raise RuntimeError(f"crossval/cli.py registers {name!r} with help "
                               f"{self.helps[name]!r}; its add_cli passes {kwargs!r}")
        return self.parsers[name]


#: The sub-commands whose parsers are filled on first use, in the order of ``crossval --help``:
#: (the module whose ``add_cli`` fills them, {command: help}). Their modules import scipy, the
#: Lagrangian, the sweep and the engines: a command (or help) that does not need them does not
#: pay for them.
_LAZY_COMMANDS = (
    ("crossval.studies.table1.cli", {"table": "the paper's Table 1, computed and checked"}),
    ("crossval.oracle.cli", {"oracle": "reference test oracle: export its data",
                             "check": "check another implementation against the oracle"}),
    ("crossval.studies.sweep.cli",
     {"sweep": "seeded random cases on Dask against the Lagrangian"}),
    ("crossval.studies.compare", {"compare": "what differs between two runs' results"}),
    ("crossval.conformance.cli",
     {"conformance": "outside libraries through the oracle: the conformance matrix page"}),
)


def _add_lazy(sub, module: str, helps: dict[str, str]) -> None:
    """Register the commands ``helps`` (name -> help) now, their arguments (``module``'s
    ``add_cli``) when one of them first parses or prints its help."""
    parsers = {name: sub.add_parser(name, help=text) for name, text in helps.items()}

    def fill() -> None:
        import importlib

        for p in parsers.values():
            p._fill = None
        importlib.import_module(module).add_cli(_Registered(parsers, helps))

    for p in parsers.values():
        p._fill = fill


PARAMS_HELP = ("a robot parameter file (TOML, the fields of RobotParams; see crossval/presets/"
               "prototype.toml) instead of a preset")
SEED_HELP = "seed of every random draw (default %(default)s): the same seed, the same numbers"


def build_parser() -> argparse.ArgumentParser:
    from crossval import __version__
    from crossval.foundations.params import PRESETS
    from crossval.foundations.scenarios import SCENARIOS

    parser = _Parser(prog="crossval", description="crossval: cross-validation of multibody "
                     "dynamics libraries on the four-pendulum spherical robot of DeJong et al. "
                     "(2016)", epilog=f"presets: {', '.join(PRESETS)}. scenarios: "
                     f"{', '.join(SCENARIOS)}.")
    parser.add_argument("--version", action="version", version=f"crossval {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    models_p = sub.add_parser("models", help="model files: build, check")
    msub = models_p.add_subparsers(dest="models_command", required=True)
    b = msub.add_parser("build", help="write the URDF/MJCF files from the parameter presets")
    b.add_argument("--check", action="store_true", help="write nothing; exit 1 if any file is stale")
    b.add_argument("--params", metavar="FILE.toml", help=PARAMS_HELP)
    b.add_argument("--out", metavar="DIR", help="write the robot's files into DIR/urdf/ and "
                   "DIR/mjcf/ (default: every preset's committed files in models/)")
    b.set_defaults(func=_models_build)
    c = msub.add_parser("check", help="engine parity with params, lint, freshness")
    c.add_argument("-n", type=int, default=50,
                   help="random pendulum-angle sets per engine (default 50)")
    c.add_argument("--seed", type=int, default=20161, help=SEED_HELP)
    c.add_argument("--preset", action="append",
                   help=f"preset to check ({', '.join(PRESETS)}; repeatable; default all)")
    c.set_defaults(func=_models_check)
    r = sub.add_parser("run", help="the whole validation; writes reports/index.html and results.json")
    r.add_argument("--engines", nargs="+", metavar="NAME",
                   help="registered engines to run (default: every one that loads; one that does "
                        "not is named in the report and never counted as a pass)")
    r.add_argument("--scenarios", nargs="+", metavar="NAME",
                   help=f"subset of the named scenarios ({', '.join(SCENARIOS)})")
    robot = r.add_mutually_exclusive_group()
    robot.add_argument("--preset", default="paper",
                       help=f"robot preset ({', '.join(PRESETS)}; default paper)")
    robot.add_argument("--params", metavar="FILE.toml", help=PARAMS_HELP)
    r.add_argument("--out", default=None, help=f"output folder (default reports/; {QUICK_OUT}/ "
                   "with --quick), checked before any work")
    r.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="scenarios in N parallel processes (default: 2, or 1 on a 1-core machine)")
    r.add_argument("--quick", action="store_true",
                   help=f"the paper's three scenarios (unless --scenarios) at 1-s horizons, 20 "
                        f"configurations, three known-answer cases, no Table 1 and no closed loop; into "
                        f"{QUICK_OUT}/")
    r.add_argument("--closed-loop", nargs="*", metavar="NAME",
                   help="the closed-loop scenarios to run (line, turn, stop, disturbance; "
                        "default: all, none with --quick; no name: none)")
    r.add_argument("--seed", type=int, default=20161, help=SEED_HELP)
    r.set_defaults(func=_run)
    for module, helps in _LAZY_COMMANDS:
        _add_lazy(sub, module, helps)
    return parser


def main(argv: list[str] | None = None) -> int:
    from crossval.foundations.interrupt import latched, pending

    try:
        with latched():  # from the start: parsing a lazy command imports its module
            args = build_parser().parse_args(argv)
            from crossval.foundations.workers import single_thread_blas

            with single_thread_blas():  # tiny linear algebra: threads only cost
                return args.func(args)
    except CrossvalError as exc:
        if pending():  # an error that a Ctrl-C caused is the Ctrl-C
            return _interrupted()
        print(f"crossval: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return _interrupted()
    except Exception:
        # a Ctrl-C inside a C extension's import or call can surface as another exception
        # (e.g. ImportError "initialization failed"): once a SIGINT arrived, it is the Ctrl-C
        if pending():
            return _interrupted()
        raise


INTERRUPTED = "crossval: interrupted; earlier output left as it was"


def _interrupted() -> int:
    print(INTERRUPTED, file=sys.stderr)
    return 130


#: The status after the reader of crossval's output went away (``crossval compare A B | head``):
#: 128 + SIGPIPE, as a shell reports a command that a closed pipe stopped.
CLOSED_PIPE = 141


def entry() -> None:
    """The ``crossval`` command: :func:`main`'s status as the process's. After a Ctrl-C the
    process exits at once (``os._exit``, output flushed): the worker pool it stopped can leave
    concurrent.futures' exit handler waiting on a queue a killed worker held. When the reader
    of its output closes the pipe it stops quietly with :data:`CLOSED_PIPE` (no traceback; the
    rest of its output has nowhere to go)."""
    try:
        status = main()
        sys.stdout.flush()
    except KeyboardInterrupt:  # a Ctrl-C outside main's latch (after it returned)
        status = _interrupted()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no flush error at exit
        os._exit(CLOSED_PIPE)
    if status == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    entry()
