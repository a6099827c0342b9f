"""crossval/oracle/cli.py, adapters.py and __init__.py in this process, with the computations
they hand over to replaced by recorders (no check, export or simulation runs).

The expectations are the documented contract, written out here: the ``--help`` texts of
``crossval check``, ``crossval check closed-loop`` and ``crossval oracle export`` (what
docs/oracle.md and README point to), the one-line errors naming the file or the spec, the lines
``crossval oracle export`` prints (file count and size recomputed from the files written), the
exit statuses (0 pass, 1 a failing result, 2 an error), and the values each option hands on as
typed; for the adapters, the oracle protocol (``simulate(scenario, t) -> (len(t), 18)`` sampled at
``t``; an engine's own simulator only on a uniform grid from 0) and the factories' engine names.
"""

from __future__ import annotations

import importlib
import json
import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import crossval.oracle as oracle_pkg
from crossval.engines import derivatives_
from crossval.foundations.params import PAPER
from crossval.oracle import adapters

export_mod = importlib.import_module("crossval.oracle.export")  # the package's `export` is a function


# =================================================================================================
# adapters
# =================================================================================================
class _Trajectory:
    def __init__(self, n):
        self.q = np.arange(9.0 * n).reshape(n, 9)
        self.qd = -np.arange(9.0 * n).reshape(n, 9)


class _Caps:
    def __init__(self, energy=True, constraint_matrix=True):
        self.energy, self.constraint_matrix = energy, constraint_matrix
        self.kind, self.friction = "contact", 0.7


class _Engine:
    """An engine adapter that records every call and answers tagged values."""

    def __init__(self, name, params, caps=None):
        self.name, self.params, self.calls = name, params, []
        self.capabilities = caps or _Caps()

    def mass_matrix(self, q):
        self.calls.append(("mass_matrix", q))
        return ("M", q)

    def bias(self, q, qd):
        self.calls.append(("bias", q, qd))
        return ("bias", q, qd)

    def gravity(self, q):
        self.calls.append(("gravity", q))
        return ("G", q)

    def energy(self, q, qd):
        self.calls.append(("energy", q, qd))
        return ("E", q, qd)

    def constraint_matrix(self, q):
        self.calls.append(("A", q))
        return ("A", q)

    def simulate(self, *args, **kwargs):
        self.calls.append(("simulate", args, kwargs))
        n = len(kwargs["t_eval"]) if kwargs.get("t_eval") is not None else kwargs["n_samples"]
        return _Trajectory(n)


@pytest.fixture
def engines(monkeypatch):
    """adapters.get_engine replaced: every engine built is recorded ({"made": [...]})."""
    made = []

    def get_engine(name, params=PAPER):
        made.append(_Engine(name, params))
        return made[-1]

    monkeypatch.setattr(adapters, "get_engine", get_engine)
    monkeypatch.setattr(adapters, "reference_engine", lambda: "the_reference")
    return made


@pytest.mark.parametrize("factory, name", [("pinocchio", "pinocchio"), ("mujoco", "mujoco"),
                                           ("drake", "drake"), ("pybullet", "pybullet")])
def test_each_factory_is_its_engine_on_the_paper_robot(engines, factory, name):
    impl = getattr(adapters, factory)()
    assert isinstance(impl, adapters.EngineImplementation)
    assert [(e.name, e.params) for e in engines] == [(name, PAPER)]
    assert impl.name == name and impl.engine is engines[0] and impl.params is PAPER


def test_engine_is_any_registered_engine_by_name(engines):
    impl = adapters.engine("my_plugin_engine")
    assert impl.name == "my_plugin_engine" and engines[0].name == "my_plugin_engine"
    other = adapters.EngineImplementation("e", params="other robot")
    assert other.params == "other robot" and engines[1].params == "other robot"


def test_the_lagrangian_is_the_registered_reference(engines):
    impl = adapters.lagrangian()
    assert isinstance(impl, adapters.LagrangianImplementation)
    assert [(e.name, e.params) for e in engines] == [("the_reference", PAPER)]
    other = adapters.LagrangianImplementation(params="other robot")
    assert other.params == "other robot" and engines[1].params == "other robot"


def test_the_matrices_are_the_engine_s_at_the_same_arguments(engines):
    q, qd = np.full(9, 0.1), np.full(9, 0.2)
    for impl in (adapters.LagrangianImplementation(), adapters.EngineImplementation("e")):
        assert impl.mass_matrix(q) == ("M", q)
        assert impl.bias(q, qd) == ("bias", q, qd)
        assert impl.gravity(q) == ("G", q)
        assert impl.energy(q, qd) == ("E", q, qd)
        assert impl.constraint_matrix(q) == ("A", q)


def test_an_engine_without_energy_or_constraint_offers_neither(monkeypatch):
    monkeypatch.setattr(adapters, "get_engine", lambda name, params=PAPER: _Engine(
        name, params, _Caps(energy=False, constraint_matrix=False)))
    impl = adapters.EngineImplementation("bare")
    assert not hasattr(impl, "energy") and not hasattr(impl, "constraint_matrix")
    assert (impl.kind, impl.friction) == ("contact", 0.7)
    assert not hasattr(impl, "acceleration_derivatives")
    assert not hasattr(impl, "mass_matrix_derivative")


def test_an_engine_with_a_derivatives_route_offers_it(engines, monkeypatch):
    calls = []
    monkeypatch.setitem(derivatives_.DERIVATIVES, "routed", None)
    monkeypatch.setattr(derivatives_, "acceleration_derivatives",
                        lambda *a: calls.append(("acc", *a)) or "acc")
    monkeypatch.setattr(derivatives_, "term_derivatives",
                        lambda *a: calls.append(("terms", *a)) or {"dM": "dM of q", "dh": 0})
    impl = adapters.EngineImplementation("routed")
    q, qd, tau = np.full(9, 0.1), np.full(9, 0.2), np.full(4, 0.3)
    assert impl.acceleration_derivatives(q, qd, tau) == "acc"
    assert calls[-1][0] == "acc" and calls[-1][1] is impl.engine
    assert calls[-1][2] is q and calls[-1][3] is qd and calls[-1][4] is tau
    assert impl.mass_matrix_derivative(q) == "dM of q"
    assert calls[-1][:3] == ("terms", impl.engine, q)
    assert np.array_equal(calls[-1][3], np.zeros(9)) and len(calls[-1]) == 4


def test_the_lagrangian_simulates_at_the_given_times(engines):
    impl = adapters.LagrangianImplementation()
    t = [0, 1, 3]  # any grid, whole seconds too: the engine gets float times
    out = impl.simulate("paper_free", t)
    (_, args, kwargs), = engines[0].calls
    assert args == ("paper_free",) and kwargs["t_end"] == 3.0
    assert isinstance(kwargs["t_end"], float) and set(kwargs) == {"t_end", "t_eval"}
    assert kwargs["t_eval"].dtype == float and np.array_equal(kwargs["t_eval"], t)
    tr = _Trajectory(3)
    assert np.array_equal(out, np.concatenate([tr.q, tr.qd], axis=1))


def test_the_lagrangian_simulates_the_locked_robot(engines):
    impl = adapters.LagrangianImplementation()
    q0, qd0, t = np.zeros(9), np.ones(9), [0, 1, 3]
    out = impl.simulate_locked(q0, qd0, t, gravity=(0.0, 1.0, -9.0))
    (_, args, kwargs), = engines[0].calls
    assert args[0][0] is q0 and args[0][1] is qd0 and args[1:] == (3.0,)
    assert isinstance(args[1], float)
    assert kwargs["locked"] is True and kwargs["gravity"] == (0.0, 1.0, -9.0)
    assert kwargs["t_eval"].dtype == float and np.array_equal(kwargs["t_eval"], t)
    assert out.shape == (3, 18)
    impl.simulate_locked(q0, qd0, t)
    assert engines[0].calls[-1][2]["gravity"] is None


def test_an_engine_simulates_on_its_uniform_grid(engines):
    impl = adapters.EngineImplementation("e")
    out = impl.simulate("paper_free", np.linspace(0.0, 0.5, 6))
    (_, args, kwargs), = engines[0].calls
    assert args == ("paper_free",) and kwargs == {"t_end": 0.5, "n_samples": 6}
    tr = _Trajectory(6)
    assert np.array_equal(out, np.concatenate([tr.q, tr.qd], axis=1))
    out = impl.simulate_locked(np.zeros(9), np.ones(9), [0, 1, 2, 3], gravity="g")
    _, args, kwargs = engines[0].calls[-1]
    assert args[1] == 3.0 and isinstance(args[1], float)
    assert kwargs == {"n_samples": 4, "locked": True, "gravity": "g"}
    assert out.shape == (4, 18)
    impl.simulate_locked(np.zeros(9), np.ones(9), [0, 1, 2, 3])
    assert engines[0].calls[-1][2]["gravity"] is None


@pytest.mark.parametrize("t", [
    [0.0, 0.1, 0.3],                       # not uniform
    [0.1, 0.2, 0.3],                       # uniform, not from 0
    [0.0, 0.1 + 1e-9, 0.2],                # off a uniform grid by 1e-9 (the bound: 1e-12)
    [0.0, 1.0, 2.0, 3.0, 5.0],             # a later step larger
], ids=["uneven", "not-from-0", "off-by-1e-9", "last-step"])
def test_an_engine_refuses_another_grid(engines, t):
    impl = adapters.EngineImplementation("e")
    with pytest.raises(ValueError) as e:
        impl.simulate("paper_free", t)
    assert str(e.value) == "EngineImplementation.simulate needs a uniform grid from 0"
    with pytest.raises(ValueError) as e:
        impl.simulate_locked(np.zeros(9), np.zeros(9), t)
    assert str(e.value) == "EngineImplementation.simulate_locked needs a uniform grid from 0"
    assert engines[0].calls == []


def test_a_grid_within_1e_12_of_uniform_is_accepted(engines):
    t = np.linspace(0.0, 2.0, 5)
    t[2] += 5e-13
    impl = adapters.EngineImplementation("e")
    assert impl.simulate("s", t).shape == (5, 18)
    assert impl.simulate_locked(np.zeros(9), np.zeros(9), t).shape == (5, 18)


# =================================================================================================
# crossval.oracle: the families' functions by name
# =================================================================================================
class _Part:
    def __init__(self, public):
        self._public = public

    def public(self):
        return dict(self._public)


def _families(monkeypatch, *publics):
    from crossval.families import registry

    fams = [types.SimpleNamespace(oracle=_Part(p)) for p in publics]
    monkeypatch.setattr(registry, "with_part", lambda part: tuple(fams) if part == "oracle"
                        else pytest.fail(f"asked for the {part!r} part"))


def _f():
    pass


def _g():
    pass


def test_public_functions_are_every_family_s_in_family_order(monkeypatch):
    _families(monkeypatch, {"a": _f, "b": _f}, {}, {"b": _g})
    assert oracle_pkg.public_functions() == {"a": _f, "b": _g}


def test_a_family_function_is_an_attribute_of_the_package(monkeypatch):
    _families(monkeypatch, {"check_thing": _f})
    assert oracle_pkg.check_thing is _f
    from crossval.oracle import check_thing

    assert check_thing is _f


def test_the_real_families_add_their_functions():
    from crossval.families.closed_loop.oracle import check_controller

    assert oracle_pkg.check_controller is check_controller


def test_an_unknown_name_is_python_s_attribute_error(monkeypatch):
    _families(monkeypatch, {"check_thing": _f})
    plain = types.ModuleType("crossval.oracle")
    with pytest.raises(AttributeError) as expected:
        plain.no_such_name  # noqa: B018
    with pytest.raises(AttributeError) as e:
        oracle_pkg.no_such_name  # noqa: B018
    assert str(e.value) == str(expected.value)


def test_a_dunder_lookup_does_not_ask_the_families(monkeypatch):
    """Tools probe modules for dunders (``__wrapped__``, ``__path__`` of submodules, copy and
    pickle hooks): those never load the family registry."""
    monkeypatch.setattr(oracle_pkg, "public_functions",
                        lambda: pytest.fail("the families were asked for a dunder"))
    assert not hasattr(oracle_pkg, "__no_such_dunder__")
    with pytest.raises(AttributeError, match="has no attribute '__no_such_dunder__'"):
        oracle_pkg.__no_such_dunder__  # noqa: B018


def test_dir_lists_the_module_s_names_and_the_families_functions(monkeypatch):
    _families(monkeypatch, {"zz_family_fn": _f, "aa_family_fn": _g})
    names = dir(oracle_pkg)
    assert names == sorted(names)
    assert {"aa_family_fn", "zz_family_fn", "check", "export", "add_cli",
            "public_functions"} <= set(names)
    assert len(names) == len(set(names))
    assert set(names) == set(vars(oracle_pkg)) | {"aa_family_fn", "zz_family_fn"}


# =================================================================================================
# the command line: --help
# =================================================================================================
TIERS = "{exact,tight_contact,contact,qualitative}"


def _help(monkeypatch, capsys, *argv) -> str:
    """``crossval ARGV --help`` on a terminal wide enough for no line to wrap, whitespace
    collapsed."""
    from crossval import cli as main_cli

    monkeypatch.setenv("COLUMNS", "1000")
    with pytest.raises(SystemExit) as e:
        main_cli.main([*argv, "--help"])
    assert e.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def _flat(*parts: str) -> str:
    return " ".join(" ".join(parts).split())


def test_check_help(monkeypatch, capsys):
    assert _help(monkeypatch, capsys, "check") == _flat(
        "usage: crossval check [-h] [--trajectory FILE.csv] [--scenario NAME] [--matrices "
        "FILE.json] [--derivatives FILE.json] [--impl MODULE:OBJECT] [--quick] [--params "
        f"FILE.toml] [--tier {TIERS}] [--json] [--html DIR] FILE | closed-loop ...",
        "positional arguments:",
        "FILE | closed-loop FILE: a file to check, its kind read from its content (a trajectory "
        "CSV, a closed-loop log or a matrices JSON), checked as --trajectory FILE, closed-loop "
        "FILE or --matrices FILE would check it; closed-loop: the sub-command",
        "closed-loop check a closed-loop log (CSV of the 100-Hz control ticks: "
        "t,x,y,z,encoder1..4,encoder_rate1..4,gyro_x..z,accel_x..z) against the exact reference "
        "(crossval/families/closed_loop/oracle.py)",
        "options:",
        "-h, --help show this help message and exit",
        "--trajectory FILE.csv trajectory CSV (oracle format)",
        "--scenario NAME scenario of --trajectory or FILE (default: the file header's "
        "scenario=NAME)",
        "--matrices FILE.json M, bias, G at configurations (JSON)",
        "--derivatives FILE.json dqdd/dq, dqdd/dqd, dqdd/dtau (and dM/dq) at configurations "
        "(JSON; the export's oracle.json is one), graded on the tiers (--tier)",
        "--impl MODULE:OBJECT a Python implementation",
        "--quick 0.5-s horizons, 10 configurations",
        "--params FILE.toml the robot the implementation models (robot parameter file (TOML, "
        "the fields of RobotParams, e.g. crossval/presets/prototype.toml) instead of the paper "
        "preset; default the paper preset)",
        f"--tier {TIERS} pass/fail tier of the trajectory checks (default exact; every check "
        "reports its grade and each tier's horizon)",
        "--json print the whole report as JSON (exit status unchanged)",
        "--html DIR also write a conformance report, DIR/index.html (verdict, every check with "
        "its grade, error figures, diagnoses) and DIR/conformance.json (exit status unchanged)")


def test_check_closed_loop_help(monkeypatch, capsys):
    assert _help(monkeypatch, capsys, "check", "closed-loop") == _flat(
        f"usage: crossval check closed-loop [-h] --scenario NAME [--tier {TIERS}] [--t-end S] "
        "[--json] FILE.csv",
        "positional arguments: FILE.csv",
        "options:",
        "-h, --help show this help message and exit",
        "--scenario NAME the closed-loop scenario the log ran (line, turn, stop, disturbance)",
        f"--tier {TIERS} pass/fail tier of the path and sensor checks (default exact; every "
        "check reports its grade and each tier's horizon)",
        "--t-end S the horizon the log must reach (default: the scenario's end; a shorter log "
        "fails closed_loop:completed)",
        "--json print the report as JSON (exit status unchanged)")


def test_oracle_and_oracle_export_help(monkeypatch, capsys):
    assert _help(monkeypatch, capsys, "oracle") == _flat(
        "usage: crossval oracle [-h] {export} ...",
        "positional arguments: {export}",
        "export write oracle.json, its schema and one CSV per scenario",
        "options: -h, --help show this help message and exit")
    assert _help(monkeypatch, capsys, "oracle", "export") == _flat(
        "usage: crossval oracle export [-h] [--quick] [--params FILE.toml] [--verify "
        "{samples,integration,none}] [--table1] directory",
        "positional arguments: directory",
        "options:",
        "-h, --help show this help message and exit",
        "--quick 10 configurations, horizons capped at 0.5 s",
        "--params FILE.toml a robot parameter file (TOML, the fields of RobotParams, e.g. "
        "crossval/presets/prototype.toml) instead of the paper preset",
        "--verify {samples,integration,none} samples (default): Pinocchio's matrices at the "
        "configurations and its equations of motion at every exported sample, plus the "
        "energy-work balance (~1 s per scenario); integration: also Pinocchio's own integration "
        "of every scenario (~12 s per scenario); none",
        "--table1 add the paper's Table 1 (~50 s; no oracle check uses it; 'crossval table "
        "--json' gives the same numbers)")


# =================================================================================================
# the command line: oracle export
# =================================================================================================
def _main(capsys, *argv) -> tuple[int, str, str]:
    """(status, stdout, stderr) of ``crossval ARGV`` in this process."""
    from crossval import cli as main_cli

    code = main_cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


THIRD = Path(__file__).resolve().parent / "data" / "third_robot.toml"


@pytest.fixture
def exports(monkeypatch):
    """export.export replaced: it writes oracle.json (2 345 001 bytes in all with the two other
    files), reports progress twice and returns the three paths; each call is recorded."""
    calls = []

    def export(directory, *, quick, table1, verify, params, progress):
        calls.append({"directory": directory, "quick": quick, "table1": table1,
                      "verify": verify, "params": params})
        out = Path(directory)
        (out / "trajectories").mkdir(parents=True, exist_ok=True)
        doc = {"generator": {"source": "the exact Lagrangian, verified against a stand-in"},
               "scenarios_not_exported": {"far_one": "beyond the horizon", "other": "why not"}}
        files = [out / "oracle.json", out / "oracle.schema.json",
                 out / "trajectories" / "a.csv"]
        files[0].write_text(json.dumps(doc))
        files[1].write_text("{}")
        rest = 2_345_001 - files[0].stat().st_size - files[1].stat().st_size
        files[2].write_text("x" * rest)
        progress("scenarios", 1, 2)
        progress("scenarios", 2, 2)
        return files

    monkeypatch.setattr(export_mod, "export", export)
    return calls


def test_export_prints_what_it_wrote_and_what_it_left_out(exports, tmp_path, capsys):
    out = tmp_path / "o"
    code, text, err = _main(capsys, "oracle", "export", out)
    assert code == 0
    assert exports == [{"directory": str(out), "quick": False, "table1": False,
                        "verify": "samples", "params": PAPER}]
    lines = text.splitlines()
    head = (f"wrote 3 files (2.35 MB) to {out}: oracle.json, oracle.schema.json and "
            "trajectories/<scenario>.csv, robot 'paper', in ")
    assert lines[0].startswith(head) and lines[0].endswith(" s")
    seconds = lines[0][len(head):-2]
    assert len(seconds.split(".")[1]) == 1 and 0.0 <= float(seconds) < 60.0
    assert lines[1:] == ["verified: the exact Lagrangian, verified against a stand-in",
                         "not exported: far_one: beyond the horizon",
                         "not exported: other: why not"]
    assert err.splitlines() == [f"[{'#' * 14}{'.' * 14}] 1/2 scenarios",
                                f"[{'#' * 28}] 2/2 scenarios"]
    assert sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) == 2_345_001


def test_export_options_and_robot_reach_export(exports, tmp_path, capsys):
    code, text, _ = _main(capsys, "oracle", "export", tmp_path / "o", "--quick", "--table1",
                          "--verify", "integration", "--params", THIRD)
    assert code == 0 and "robot 'third_robot'" in text.splitlines()[0]
    (call,) = exports
    assert (call["quick"], call["table1"], call["verify"]) == (True, True, "integration")
    assert call["params"].name == "third_robot" and call["params"].R == 0.2


def test_export_into_a_file_is_one_line_before_any_work(exports, tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("")
    code, text, err = _main(capsys, "oracle", "export", target)
    assert code == 2 and exports == [] and text == ""
    assert err.splitlines() == [f"crossval: oracle export DIRECTORY: cannot write to {target} "
                                "(it exists and is not a folder)"]


def test_export_into_a_folder_in_use_is_one_line(exports, tmp_path, capsys):
    import os

    from crossval.foundations.outputs import folder_lock

    out = tmp_path / "o"
    out.mkdir()
    with folder_lock(out, "another"):
        code, _, err = _main(capsys, "oracle", "export", out)
    assert code == 2 and exports == []
    assert err.splitlines() == [f"crossval: oracle export {out}: in use by another crossval "
                                f"run (pid {os.getpid()})"]


# =================================================================================================
# the command line: load_implementation
# =================================================================================================
@pytest.fixture
def user_dir(tmp_path, monkeypatch):
    """An empty current folder, not on sys.path, whose modules are forgotten afterwards."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    before = set(sys.modules)
    yield tmp_path
    for name in set(sys.modules) - before:
        if name.startswith("ocli_user_"):
            del sys.modules[name]


MODEL = """
class Model:
    name = "user_model"
    def mass_matrix(self, q): return q
    def bias(self, q, qd): return q
    def gravity(self, q): return q
"""


def _load(spec):
    from crossval.oracle.cli import load_implementation

    return load_implementation(spec)


def _refused(spec) -> str:
    from crossval.errors import ParameterError

    with pytest.raises(ParameterError) as e:
        _load(spec)
    assert e.value.__context__ is None or e.value.__suppress_context__  # no chained traceback
    return str(e.value)


@pytest.mark.parametrize("spec", ["no_colon", ":Model", "ocli_user_a:", ""])
def test_a_spec_without_module_and_object_is_refused(user_dir, spec):
    assert _refused(spec) == (f"--crossval-impl / --impl: {spec!r}: expected "
                              "package.module:object")


def test_a_class_in_the_current_folder_is_instantiated(user_dir):
    (user_dir / "ocli_user_a.py").write_text(MODEL)
    impl = _load("ocli_user_a:Model")
    assert type(impl).__name__ == "Model" and impl.name == "user_model"
    assert sys.path[0] == str(user_dir)


def test_the_current_folder_comes_before_the_rest_of_the_path(user_dir, tmp_path_factory):
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    (elsewhere / "ocli_user_b.py").write_text("Model = None\n")
    sys.path.insert(0, str(elsewhere))
    (user_dir / "ocli_user_b.py").write_text(MODEL)
    assert _load("ocli_user_b:Model").name == "user_model"


def test_a_factory_is_called_and_an_instance_is_taken_as_it_is(user_dir):
    (user_dir / "ocli_user_c.py").write_text(MODEL + """
made = []
def factory():
    made.append(1)
    return Model()

class CallableModel(Model):
    def __call__(self):
        raise AssertionError("an implementation instance is not called")

instance = CallableModel()

class Holder:
    inner = Model()
""")
    assert _load("ocli_user_c:factory").name == "user_model"
    assert sys.modules["ocli_user_c"].made == [1]
    assert _load("ocli_user_c:instance") is sys.modules["ocli_user_c"].instance
    assert _load("ocli_user_c:Holder.inner") is sys.modules["ocli_user_c"].Holder.inner


def test_a_module_that_does_not_import_is_named_with_its_error_s_first_line(user_dir):
    (user_dir / "ocli_user_d.py").write_text("raise ImportError('needs libfoo\\nsecond line')\n")
    assert _refused("ocli_user_d:Model") == ("ocli_user_d:Model: cannot import ocli_user_d "
                                             "(ImportError: needs libfoo)")
    (user_dir / "ocli_user_e.py").write_text("raise RuntimeError()\n")
    assert _refused("ocli_user_e:Model") == ("ocli_user_e:Model: cannot import ocli_user_e "
                                             "(RuntimeError: )")


def test_a_missing_object_is_named(user_dir):
    (user_dir / "ocli_user_f.py").write_text(MODEL + "class Holder:\n    pass\n")
    assert _refused("ocli_user_f:Nope") == "ocli_user_f:Nope: ocli_user_f has no attribute 'Nope'"
    assert _refused("ocli_user_f:Holder.nope") == (
        "ocli_user_f:Holder.nope: ocli_user_f has no attribute 'Holder.nope'")
    # the module is what comes before the first colon, the object everything after it
    assert _refused("ocli_user_f:Model:x") == (
        "ocli_user_f:Model:x: ocli_user_f has no attribute 'Model:x'")


def test_a_factory_that_fails_is_named_with_its_error_s_first_line(user_dir):
    (user_dir / "ocli_user_g.py").write_text(
        "def broken():\n    raise ValueError('bad robot\\nmore')\n"
        "def silent():\n    raise KeyError()\n")
    assert _refused("ocli_user_g:broken") == ("ocli_user_g:broken: calling broken() failed "
                                              "(ValueError: bad robot)")
    assert _refused("ocli_user_g:silent") == ("ocli_user_g:silent: calling silent() failed "
                                              "(KeyError: )")


def test_an_object_without_the_required_methods_is_named_with_them(user_dir):
    (user_dir / "ocli_user_h.py").write_text(
        "class Half:\n    def mass_matrix(self, q): return q\n")
    assert _refused("ocli_user_h:Half") == ("ocli_user_h:Half: not a crossval.oracle."
                                            "Implementation (missing bias, gravity)")


# =================================================================================================
# the command line: check
# =================================================================================================
def _report(name, status="pass"):
    from crossval.oracle.checks import OracleCheck, Report

    return Report(implementation=name, checks=[OracleCheck(f"{name}:check", status, 0.5, 1.0,
                                                           quantity="q", where="here")])


@pytest.fixture
def handed(monkeypatch):
    """Every computation ``crossval check`` hands over replaced by a recorder: {name: [calls]}
    in the order made; each returns a passing report named after what it checked (a name ending
    in "bad" fails)."""
    from crossval.oracle import checks, conformance, files

    calls: dict[str, list] = {}

    def recorder(name, owner, result):
        def record(*args, **kwargs):
            calls.setdefault(name, []).append((args, kwargs))
            return result(*args, **kwargs)

        monkeypatch.setattr(owner, name, record)

    def report_of(first, *a, **k):
        label = getattr(first, "name", str(first))
        return _report(label, "fail" if label.endswith("bad") else "pass")

    for name in ("check_trajectory_file", "check_matrices_file", "check_file",
                 "check_closed_loop_file"):
        recorder(name, files, report_of)
    recorder("check", checks, report_of)
    recorder("load_implementation", importlib.import_module("crossval.oracle.cli"),
             lambda spec: types.SimpleNamespace(name=spec.split(":")[1]))
    recorder("samples_from_trajectory_file", conformance, lambda path, scenario: {
        "trajectory:from_file": {"path": str(path), "scenario": scenario}})

    class Recording:
        def __init__(self, impl):
            self.impl, self.name = impl, impl.name
            self.samples = {"trajectory:recorded": impl.name}

    recorder("RecordingImplementation", conformance, Recording)
    recorder("write_conformance", conformance, lambda reports, directory, **k: directory /
             "index.html")
    return calls


def _one(calls, name):
    (call,) = calls[name]
    return call


def test_check_trajectory_hands_every_option_on(handed, capsys):
    code, text, _ = _main(capsys, "check", "--trajectory", "t.csv", "--scenario", "paper_free",
                          "--quick", "--tier", "contact", "--params", THIRD)
    assert code == 0 and set(handed) == {"check_trajectory_file"}
    args, kwargs = _one(handed, "check_trajectory_file")
    assert args == ("t.csv", "paper_free") and set(kwargs) == {"quick", "tier", "params"}
    assert kwargs["quick"] is True and kwargs["tier"] == "contact"
    assert kwargs["params"].name == "third_robot"
    from crossval.oracle.checks import format_report

    assert text == format_report(_report("t.csv")) + "\n"


def test_check_trajectory_defaults(handed, capsys):
    code, _, _ = _main(capsys, "check", "--trajectory", "t.csv")
    args, kwargs = _one(handed, "check_trajectory_file")
    assert code == 0 and args == ("t.csv", None)
    assert kwargs == {"quick": False, "tier": None, "params": PAPER}


def test_check_matrices_derivatives_and_impl_hand_their_options_on(handed, capsys):
    code, text, _ = _main(capsys, "check", "--matrices", "m.json", "--derivatives", "d.json",
                          "--impl", "pkg.mod:Model", "--tier", "qualitative", "--quick",
                          "--params", THIRD)
    assert code == 0
    args, kwargs = _one(handed, "check_matrices_file")
    assert args == ("m.json",) and list(kwargs) == ["params"]
    assert kwargs["params"].name == "third_robot"
    args, kwargs = _one(handed, "check_file")
    assert args == ("d.json", "derivatives") and kwargs["tier"] == "qualitative"
    assert kwargs["params"].name == "third_robot" and set(kwargs) == {"tier", "params"}
    assert _one(handed, "load_implementation") == (("pkg.mod:Model",), {})
    args, kwargs = _one(handed, "check")
    assert args[0].name == "Model" and set(kwargs) == {"quick", "tier", "params"}
    assert kwargs["quick"] is True and kwargs["tier"] == "qualitative"
    assert kwargs["params"].name == "third_robot"
    from crossval.oracle.checks import format_report

    assert text == "\n".join(format_report(_report(n)) for n in ("m.json", "d.json", "Model")) \
        + "\n"


def test_check_exits_1_when_any_report_fails(handed, capsys):
    assert _main(capsys, "check", "--matrices", "m.json", "--impl", "pkg:Model")[0] == 0
    assert _main(capsys, "check", "--matrices", "m.json", "--impl", "pkg:bad")[0] == 1
    assert _main(capsys, "check", "--trajectory", "bad", "--impl", "pkg:Model")[0] == 1
    assert _main(capsys, "check", "--derivatives", "bad")[0] == 1
    assert _main(capsys, "check", "--matrices", "bad")[0] == 1


def test_check_json_prints_the_reports_as_one_document(handed, capsys):
    code, text, _ = _main(capsys, "check", "--matrices", "m.json", "--trajectory", "bad",
                          "--json")
    doc = json.loads(text)
    assert code == 1 and doc["passed"] is False
    assert [r["implementation"] for r in doc["reports"]] == ["bad", "m.json"]


def test_check_with_nothing_to_check_names_every_input(handed, capsys):
    code, text, err = _main(capsys, "check", "--quick")
    assert (code, text, handed) == (2, "", {})
    assert err == ("crossval: check: give FILE (a trajectory CSV, closed-loop log or matrices "
                   "JSON), --trajectory FILE.csv [--scenario NAME], --matrices FILE.json, "
                   "--impl MODULE:OBJECT or closed-loop FILE.csv --scenario NAME\n")


def test_check_html_writes_the_page_with_the_samples(handed, tmp_path, capsys):
    page = tmp_path / "page"
    code, text, err = _main(capsys, "check", "--trajectory", "t.csv", "--scenario", "s1",
                            "--impl", "pkg:Model", "--html", page, "--tier", "contact")
    assert code == 0 and page.is_dir()
    assert text.splitlines()[-1] == f"wrote {page / 'index.html'}" and err == ""
    assert _one(handed, "samples_from_trajectory_file") == (("t.csv", "s1"), {})
    (recorded,), _ = _one(handed, "RecordingImplementation")
    assert recorded.name == "Model"
    args, _ = _one(handed, "check")
    assert args[0].impl is recorded  # the recording wrapper is what is checked
    (reports, directory), kwargs = _one(handed, "write_conformance")
    assert [r.implementation for r in reports] == ["t.csv", "Model"]
    assert directory == page and kwargs["tier"] == "contact" and kwargs["params"] is PAPER
    assert kwargs["samples"] == {
        "t.csv": {"trajectory:from_file": {"path": "t.csv", "scenario": "s1"}},
        "Model": {"trajectory:recorded": "Model"}}
    code, text, err = _main(capsys, "check", "--trajectory", "t.csv", "--html", page, "--json")
    assert json.loads(text)["passed"] is True and err == f"wrote {page / 'index.html'}\n"
    assert handed["samples_from_trajectory_file"][-1] == (("t.csv", None), {})


def test_check_without_html_keeps_no_samples(handed, capsys):
    _main(capsys, "check", "--trajectory", "t.csv", "--impl", "pkg:Model")
    assert "samples_from_trajectory_file" not in handed and "write_conformance" not in handed
    assert "RecordingImplementation" not in handed
    assert _one(handed, "check")[0][0].name == "Model"


def test_check_html_into_a_file_is_one_line_before_any_work(handed, tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("")
    code, text, err = _main(capsys, "check", "--trajectory", "t.csv", "--html", target)
    assert (code, text, handed) == (2, "", {})
    assert err == f"crossval: --html: cannot write to {target} (it exists and is not a folder)\n"


def test_check_closed_loop_hands_its_options_on(handed, capsys):
    code, text, _ = _main(capsys, "check", "closed-loop", "log.csv", "--scenario", "turn",
                          "--tier", "contact", "--t-end", "2.5")
    assert code == 0
    args, kwargs = _one(handed, "check_closed_loop_file")
    assert args == ("log.csv", "turn") and kwargs == {"tier": "contact", "t_end": 2.5}
    from crossval.oracle.checks import format_report

    assert text == format_report(_report("log.csv")) + "\n"
    code, text, _ = _main(capsys, "check", "closed-loop", "bad", "--scenario", "line", "--json")
    assert code == 1 and json.loads(text)["reports"][0]["implementation"] == "bad"
    assert handed["check_closed_loop_file"][-1] == (("bad", "line"), {"tier": None,
                                                                      "t_end": None})


def test_check_closed_loop_needs_a_scenario(handed, capsys):
    with pytest.raises(SystemExit) as e:
        _main(capsys, "check", "closed-loop", "log.csv")
    assert e.value.code == 2
    assert "the following arguments are required: --scenario" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _main(capsys, "check", "closed-loop", "log.csv", "--scenario", "line", "--t-end", "x")
    assert "argument --t-end: invalid float value: 'x'" in capsys.readouterr().err


# =================================================================================================
# the command line: check FILE
# =================================================================================================
CLOSED_LOOP_HEADER = ("t,x,y,z,encoder1,encoder2,encoder3,encoder4,encoder_rate1,encoder_rate2,"
                      "encoder_rate3,encoder_rate4,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z")


@pytest.fixture
def kinds(tmp_path):
    """One hand-made file of each kind docs/oracle.md lists for ``crossval check FILE``."""
    out = {"trajectory": tmp_path / "traj.csv", "closed-loop": tmp_path / "log.csv",
           "closed-loop-bare": tmp_path / "bare.csv", "matrices": tmp_path / "m.json",
           "derivatives": tmp_path / "d.json", "unknown": tmp_path / "notes.txt"}
    out["trajectory"].write_text("# mine; scenario=paper_free; units: rad, R, s\n"
                                 "t,phi,theta,psi,x,y,a1,a2,a3,a4\n0,0,0,0,0,0,0,0,0,0\n")
    out["closed-loop"].write_text(f"# mine; scenario=turn; units: rad, rad/s, R, s\n"
                                  f"{CLOSED_LOOP_HEADER}\n")
    out["closed-loop-bare"].write_text(f"# no scenario named\n{CLOSED_LOOP_HEADER}\n")
    out["matrices"].write_text('{"configurations": []}')
    out["derivatives"].write_text('{"derivatives": []}')
    out["unknown"].write_text("my results\n")
    return {k: str(v) for k, v in out.items()}


def test_file_kind_is_the_kind_its_content_says(kinds):
    from crossval.oracle.cli import file_kind

    assert {k: file_kind(p) for k, p in kinds.items()} == {
        "trajectory": "trajectory", "closed-loop": "closed-loop",
        "closed-loop-bare": "closed-loop", "matrices": "matrices",
        "derivatives": "derivatives", "unknown": None}


@pytest.mark.parametrize("kind, flag, handed_to", [
    ("trajectory", "--trajectory", "check_trajectory_file"),
    ("matrices", "--matrices", "check_matrices_file"),
    ("derivatives", "--derivatives", "check_file")])
def test_a_file_is_checked_as_its_kind_s_flag_checks_it(handed, kinds, capsys, kind, flag,
                                                        handed_to):
    argv = ("--tier", "contact", "--quick")
    as_file = _main(capsys, "check", kinds[kind], *argv)
    assert as_file[0] == 0 and list(handed) == [handed_to]
    assert _main(capsys, "check", flag, kinds[kind], *argv) == as_file
    first, second = handed[handed_to]
    assert first == second and first[0][0] == kinds[kind]


def test_options_before_and_after_the_file_are_read(handed, kinds, capsys):
    code, _, _ = _main(capsys, "check", "--scenario", "double_half", kinds["trajectory"],
                       "--quick", "--tier", "contact")
    args, kwargs = _one(handed, "check_trajectory_file")
    assert code == 0 and args == (kinds["trajectory"], "double_half")
    assert kwargs["quick"] is True and kwargs["tier"] == "contact"


def test_a_file_and_its_kind_s_flag_too_is_refused(handed, kinds, capsys):
    code, text, err = _main(capsys, "check", kinds["trajectory"], "--trajectory", "other.csv")
    assert (code, text, handed) == (2, "", {})
    assert err == (f"crossval: {kinds['trajectory']}: a trajectory file, and --trajectory "
                   "other.csv too: one trajectory file at a time\n")
    code, _, err = _main(capsys, "check", kinds["derivatives"], "--derivatives", "o.json")
    assert code == 2 and err == (f"crossval: {kinds['derivatives']}: a derivatives file, and "
                                 "--derivatives o.json too: one derivatives file at a time\n")
    code, _, err = _main(capsys, "check", kinds["matrices"], "--matrices", "o.json")
    assert code == 2 and err == (f"crossval: {kinds['matrices']}: a matrices file, and "
                                 "--matrices o.json too: one matrices file at a time\n")
    assert handed == {}


def test_a_file_with_another_kind_s_flag_checks_both(handed, kinds, capsys):
    code, _, _ = _main(capsys, "check", kinds["matrices"], "--trajectory", "t.csv")
    assert code == 0
    assert _one(handed, "check_matrices_file")[0] == (kinds["matrices"],)
    assert _one(handed, "check_trajectory_file")[0] == ("t.csv", None)


def test_a_closed_loop_log_is_checked_as_check_closed_loop(handed, kinds, capsys):
    log = kinds["closed-loop"]
    as_file = _main(capsys, "check", log, "--tier", "contact", "--json")
    assert as_file[0] == 0 and list(handed) == ["check_closed_loop_file"]
    assert _main(capsys, "check", "closed-loop", log, "--scenario", "turn", "--tier", "contact",
                 "--json") == as_file
    first, second = handed["check_closed_loop_file"]
    assert first == second == ((log, "turn"), {"tier": "contact", "t_end": None})
    code, text, _ = _main(capsys, "check", log, "--scenario", "stop")
    assert code == 0 and not text.startswith("{")
    assert handed["check_closed_loop_file"][-1] == ((log, "stop"), {"tier": None,
                                                                    "t_end": None})
    bad = kinds["closed-loop"].replace("log.csv", "log_bad")
    shutil.copy(log, bad)
    assert _main(capsys, "check", bad)[0] == 1


def test_a_closed_loop_log_without_a_scenario_is_one_line(handed, kinds, capsys):
    bare = kinds["closed-loop-bare"]
    code, text, err = _main(capsys, "check", bare)
    assert (code, text, handed) == (2, "", {})
    assert err == (f"crossval: {bare}: a closed-loop log with no scenario: give --scenario NAME "
                   "or a header line '# ... scenario=NAME ...'\n")
    assert _main(capsys, "check", bare, "--scenario", "line")[0] == 0
    assert _one(handed, "check_closed_loop_file")[0] == (bare, "line")


USAGE = ("(crossval check closed-loop FILE.csv --scenario NAME [--tier T] [--t-end S] "
         "[--json])")


@pytest.mark.parametrize("extra, named", [
    (["--trajectory", "t.csv"], "--trajectory does"),
    (["--matrices", "m.json"], "--matrices does"),
    (["--impl", "pkg:Model"], "--impl does"),
    (["--quick"], "--quick does"),
    (["--params", "p.toml"], "--params does"),
    (["--html", "page"], "--html does"),
    (["--quick", "--matrices", "m.json"], "--matrices, --quick do"),
])
def test_options_that_do_not_apply_to_a_closed_loop_log_are_named(handed, kinds, capsys, extra,
                                                                  named):
    log = kinds["closed-loop"]
    code, text, err = _main(capsys, "check", log, *extra)
    assert (code, text, handed) == (2, "", {})
    assert err == f"crossval: {log}: a closed-loop log: {named} not apply to it {USAGE}\n"


def test_a_file_of_no_known_kind_names_the_flags(handed, kinds, capsys):
    notes = kinds["unknown"]
    code, text, err = _main(capsys, "check", notes)
    assert (code, text, handed) == (2, "", {})
    assert err == (f"crossval: {notes}: not a trajectory CSV (columns t,phi,...), closed-loop "
                   "log (t,x,y,z,encoder1,...) or matrices JSON ({\"configurations\": ...}) by "
                   "its content; name what it is: --trajectory FILE.csv [--scenario NAME], "
                   "--matrices FILE.json, --impl MODULE:OBJECT or closed-loop FILE.csv "
                   "--scenario NAME\n")


def test_a_second_file_and_an_unknown_option_are_refused_by_the_parser(handed, kinds, capsys):
    with pytest.raises(SystemExit) as e:
        _main(capsys, "check", kinds["trajectory"], kinds["matrices"])
    assert e.value.code == 2 and capsys.readouterr().err == (
        f"crossval check: one FILE at a time (got {kinds['trajectory']} and {kinds['matrices']})"
        " (see crossval check --help)\n")
    with pytest.raises(SystemExit) as e:
        _main(capsys, "check", kinds["trajectory"], "--no-such-option")
    assert e.value.code == 2 and capsys.readouterr().err == (
        "crossval: unrecognized arguments: --no-such-option (see crossval --help)\n")
    assert handed == {}


def test_the_sub_command_choices_are_a_live_view_that_admits_any_word():
    from crossval.oracle.cli import _AnyWord

    parsers = {"closed-loop": "its parser"}
    words = _AnyWord(parsers)
    assert list(words) == ["closed-loop"] and len(words) == 1
    assert words["closed-loop"] == "its parser"
    assert "closed-loop" in words and "any/file.csv" in words
    parsers["later"] = "added after"
    assert list(words) == ["closed-loop", "later"] and len(words) == 2
    assert dict(words.items()) == parsers


def test_check_html_keys_each_input_s_samples_by_its_report(handed, tmp_path, capsys):
    page = tmp_path / "page"
    assert _main(capsys, "check", "--impl", "pkg:Model", "--html", page)[0] == 0
    assert _one(handed, "write_conformance")[1]["samples"] == {
        "Model": {"trajectory:recorded": "Model"}}
    assert _main(capsys, "check", "--trajectory", "t.csv", "--matrices", "m.json", "--impl",
                 "pkg:Model", "--html", page)[0] == 0
    (reports, _), kwargs = handed["write_conformance"][-1]
    assert [r.implementation for r in reports] == ["t.csv", "m.json", "Model"]
    assert kwargs["samples"] == {
        "t.csv": {"trajectory:from_file": {"path": "t.csv", "scenario": None}},
        "Model": {"trajectory:recorded": "Model"}}


# =================================================================================================
# the command line: check FILE of a plugin family's kind
# =================================================================================================
@pytest.fixture
def spin_family(monkeypatch):
    """A plugin family ("spin") whose oracle part checks JSON files with a top-level "spin" key,
    registered next to the built-ins; its check_file records each call and passes a file whose
    "spin" value is 1 and fails any other."""
    from crossval.families import registry
    from crossval.families.base import Family, FileChecked, FileFormat, OraclePart
    from crossval.grading.verdict import OracleCheck

    calls = []

    class SpinOracle(OraclePart):
        formats = (FileFormat("spin", json_key="spin"),)

        def check_file(self, kind, path, **options):
            calls.append((kind, str(path), options))
            ok = json.loads(Path(path).read_text())["spin"] == 1
            return FileChecked(implementation="spin file", checks=[OracleCheck(
                name="spin", status="pass" if ok else "fail", value=0.0 if ok else 2.0,
                tolerance=1.0, quantity="spin")])

    fams = (*registry.builtin(), Family("spin", "Spin", oracle=SpinOracle()))
    monkeypatch.setattr(registry, "families", lambda: fams)
    return calls


@pytest.mark.parametrize(("spin", "status", "scenario"), [(1, 0, None), (3, 1, "paper_free")])
def test_check_file_of_a_plugin_kind_is_checked_by_its_family(spin_family, tmp_path, capsys,
                                                              spin, status, scenario):
    """``crossval check FILE`` on a kind no flag names (a plugin family's) hands the file to that
    family's check_file with the check's options, and exits with its verdict: it is not read as
    a matrices file."""
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"spin": spin}))
    code, text, _ = _main(capsys, "check", f, "--tier", "contact", "--quick",
                          *(["--scenario", scenario] if scenario else []))
    assert code == status
    ((kind, path, options),) = spin_family
    assert (kind, path) == ("spin", str(f))
    assert options["tier"] == "contact" and options["quick"] is True
    assert options["scenario"] == scenario and options["params"] == PAPER
    assert ("PASS spin: " if status == 0 else "FAIL spin: ") in text
