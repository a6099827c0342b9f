"""Any robot: a TOML parameter file goes through models build, the engines, the oracle export,
crossval check and crossval run.

The third robot (tests/data/third_robot.toml, also the README's example) differs from both
presets in every field that matters: R = 0.2 m, m / M = 0.4, a longer rod (r_p / R = 0.75).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.errors import CrossvalError, ModelError, ParameterError
from crossval.foundations.params import (
    FIELDS,
    PAPER,
    PRESETS,
    PRESETS_DIR,
    PROTOTYPE,
    REQUIRED_FIELDS,
    RobotParams,
    load_params,
    params_toml,
    resolve_params,
)
from crossval.foundations.scenarios import SCENARIOS, resolve, scaled_state

ROOT = Path(__file__).resolve().parent.parent
THIRD = ROOT / "tests" / "data" / "third_robot.toml"
Q = np.array([0.3, 1.1, -0.7, 0.5, -0.2, 0.1, 0.2, 0.3, 0.4])


@pytest.fixture(scope="module")
def third() -> RobotParams:
    return load_params(THIRD)


# -- the parameter file ------------------------------------------------------------------------
def test_third_robot_is_another_robot(third):
    assert (third.name, third.R) == ("third_robot", 0.2)
    assert (third.m / third.M, third.r_p / third.R) == (pytest.approx(0.4, abs=1e-15),
                                                        pytest.approx(0.75, abs=1e-15))
    assert all(third != p.replace(name="third_robot") for p in PRESETS.values())


def test_presets_are_their_files_to_the_last_bit():
    """The presets are the files in crossval/presets/, holding the documented expressions'
    doubles exactly (the TOML numbers are the shortest round-trip strings)."""
    assert sorted(p.stem for p in PRESETS_DIR.glob("*.toml")) == sorted(PRESETS)
    assert PAPER == RobotParams(name="paper", R=1.0, M=1.0, m=0.25, r_m=1.0 / math.sqrt(3.0),
                                r_p=math.sqrt(2.0 / 3.0))
    assert PROTOTYPE == RobotParams(name="prototype", R=0.165, M=2.6, m=0.4,
                                    r_m=0.165 / math.sqrt(3.0), r_p=0.10)
    for name, p in PRESETS.items():
        assert load_params(PRESETS_DIR / f"{name}.toml") == p


@pytest.mark.parametrize("seed", range(5))
def test_toml_round_trip_is_exact(tmp_path, seed):
    rng = np.random.default_rng(seed)
    R = float(rng.uniform(0.05, 2.0))
    p = RobotParams(name=f"r{seed}", R=R, M=float(rng.uniform(0.1, 9)),
                    m=float(rng.uniform(0.01, 2)), r_m=float(R * rng.uniform(0, 0.6)),
                    r_p=float(R * rng.uniform(0.05, 0.7)), g=float(rng.uniform(1, 20)),
                    static_inertia=("solid_sphere", "thin_shell")[seed % 2],
                    bob_inertia=float(rng.uniform(1e-12, 1e-3)),
                    b_roll=float(rng.uniform(0, 1)), b_motor=float(rng.uniform(0, 1)))
    path = tmp_path / "p.toml"
    path.write_text(params_toml(p, "a comment\non two lines"))
    assert load_params(path) == p
    text = path.read_text()
    assert all(f"{k} = " in text for k in FIELDS) and text.startswith("# a comment\n")


def _write(tmp_path, text) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


GOOD = 'name = "x"\nR = 0.2\nM = 1.5\nm = 0.6\nr_m = 0.1\nr_p = 0.15\n'


@pytest.mark.parametrize("edit, message", [
    (GOOD.replace("R = 0.2", "R = -0.2"), "field 'R': -0.2 must be > 0"),
    (GOOD + "mass = 3\n", "field 'mass': unknown field (known: name, R, M"),
    (GOOD.replace("r_p = 0.15\n", ""), "field 'r_p': missing (required: "
                                        + ", ".join(REQUIRED_FIELDS) + ")"),
    (GOOD.replace("M = 1.5", 'M = "heavy"'), "field 'M': 'heavy' is not a number"),
    (GOOD.replace('name = "x"', "name = 3"), "field 'name': 3 is not a string"),
    (GOOD.replace("M = 1.5", "M = true"), "field 'M': True is not a number"),
    (GOOD.replace("r_p = 0.15", "r_p = 0.19"), "field 'r_p': bob at distance"),
    (GOOD + 'static_inertia = "hollow"\n', "field 'static_inertia': 'hollow' is not one of"),
    (GOOD + "g = nan\n", "field 'g': nan is not finite"),
    (GOOD.replace('name = "x"', 'name = "my robot"'), "field 'name': 'my robot' must be"),
    ('name = "x\nR = 1\n', "not valid TOML: "),
])
def test_bad_parameter_file_is_one_line_naming_file_and_field(tmp_path, edit, message):
    path = _write(tmp_path, edit)
    with pytest.raises(ParameterError) as exc:
        load_params(path)
    text = str(exc.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text


def test_unreadable_parameter_file(tmp_path):
    with pytest.raises(ParameterError, match=r"nothere.toml: cannot read the parameter file "
                                             r"\(FileNotFoundError\)"):
        load_params(tmp_path / "nothere.toml")
    assert resolve_params("prototype") is PROTOTYPE and resolve_params(None) is PAPER
    assert resolve_params("paper", THIRD).name == "third_robot"


# -- scenarios for another radius ------------------------------------------------------------------
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_named_scenarios_roll_for_any_radius(third, name):
    """x, y and their rates are in shell radii: scaled to R they satisfy A(q0) qd0 = 0 for the
    robot's R (exactly: the scaled rows are R times the R = 1 rows)."""
    sc = SCENARIOS[name]
    for p in (PAPER, PROTOTYPE, third):
        _, q0, qd0, tau, t_end = resolve(name, params=p)
        assert np.array_equal(q0[[0, 1, 2, 5, 6, 7, 8]], sc.q0[[0, 1, 2, 5, 6, 7, 8]])
        assert np.array_equal(qd0[3:5], sc.qd0[3:5] * p.R) and np.array_equal(tau, sc.tau)
        assert np.max(np.abs(L.constraint_matrix(q0, p) @ qd0)) <= 1e-15 * max(1.0, p.R)
    q, qd = scaled_state(sc.q0, sc.qd0, 1.0)
    assert np.array_equal(q, sc.q0) and np.array_equal(qd, sc.qd0)
    _, q0, qd0, *_ = resolve(name)  # no robot: the scenario as written
    assert np.array_equal(qd0, sc.qd0)


def test_stop_at_lift_off_keeps_the_doubles_before_it():
    """paper_free lifts off at 0.431 s: the stopped run has the same samples before it and the
    first sample after it (so lift_off_time is unchanged), and nothing later."""
    t = np.arange(101) / 100
    full = L.simulate("paper_free", t_end=1.0, t_eval=t)
    cut = L.simulate("paper_free", t_end=1.0, t_eval=t, stop_at_lift_off=True)
    k = len(cut.t)
    assert k == 45 and cut.lift_off_time == full.lift_off_time == 0.44
    assert np.array_equal(cut.q[:k - 1], full.q[:k - 1])
    assert np.max(np.abs(cut.q[k - 1] - full.q[k - 1])) < 1e-10
    never = L.simulate("free_slow", t_end=0.2, t_eval=t[:21], stop_at_lift_off=True)
    assert len(never.t) == 21


# -- model files and engines -----------------------------------------------------------------------
def test_models_build_writes_another_robots_files(tmp_path, third, capsys):
    from crossval import cli, models

    out = tmp_path / "m"
    assert cli.main(["models", "build", "--params", str(THIRD), "--out", str(out)]) == 0
    written = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.*"))
    assert written == ["mjcf/four_pendulum_sphere_third_robot.xml",
                       "urdf/four_pendulum_sphere_third_robot.urdf",
                       "urdf/four_pendulum_sphere_third_robot_paper_coords.urdf"]
    assert (out / written[1]).read_text() == models.urdf_text(third, "floating")
    assert cli.main(["models", "build", "--params", str(THIRD), "--out", str(out),
                     "--check"]) == 0
    assert cli.main(["models", "build", "--params", str(THIRD)]) == 2  # not into models/
    assert "give --out DIR" in capsys.readouterr().err
    with pytest.raises(ModelError, match="is not a preset"):
        models.build(params=third)


def test_every_engine_loads_another_robot_exactly(third):
    """get_engine(name, params) for a robot that is no preset: files generated on the fly
    (ModelFiles.for_params), M, V + G and G within 1e-12 of the Lagrangian."""
    from crossval.checks.metrics import relative_error
    from crossval.engines import available_engines, get_engine
    from crossval.engines.base import ModelFiles

    files = ModelFiles.for_params(third)
    assert files.mjcf.is_file() and "third_robot" in files.mjcf.parent.name
    assert ModelFiles.for_params(third) == files  # written once per process
    assert ModelFiles.for_params(PAPER.replace(b_motor=0.1)) == ModelFiles.committed(PAPER)
    qd = np.linspace(-1, 1, 9)
    ran = []
    for name, why in available_engines().items():
        if why is not None:
            continue
        eng = get_engine(name, third)
        G = L.gravity(Q, third)
        for kind, got, want in (("mass_matrix", eng.mass_matrix(Q), L.mass_matrix(Q, third)),
                                ("bias", eng.bias(Q, qd), L.coriolis(Q, qd, third) + G),
                                ("gravity", eng.gravity(Q), G)):
            assert relative_error(kind, got, want, G, third) <= 1e-12, (name, kind)
        ran.append(name)
        eng.close()
    assert {"pinocchio", "mujoco", "pybullet"} <= set(ran)


# -- the oracle: export and check -------------------------------------------------------------------
@pytest.fixture(scope="module")
def third_export(tmp_path_factory):
    from crossval import cli

    out = tmp_path_factory.mktemp("third_export")
    assert cli.main(["oracle", "export", str(out), "--params", str(THIRD), "--quick"]) == 0
    return out


def test_export_of_another_robot(third_export, third):
    doc = json.loads((third_export / "oracle.json").read_text())
    assert doc["params"] == third.as_dict()
    c = doc["configurations"][3]
    assert np.array_equal(np.array(c["M"]), L.mass_matrix(np.array(c["q"]), third))
    for name, sc in doc["scenarios"].items():
        q0, qd0 = scaled_state(SCENARIOS[name].q0, SCENARIOS[name].qd0, third.R)
        assert sc["qd0"] == qd0.tolist() and sc["q0"] == q0.tolist()
        v = sc["verification"]
        assert v["mode"] == "samples" and v["samples_verified"] == sc["n_samples"]
        assert v["max_acceleration_error"] <= 1e-9 and v["energy_work_balance"] <= 1e-9
    head = (third_export / "trajectories" / "double_half.csv").read_text().splitlines()[:3]
    assert head[2].startswith("# robot 'third_robot': R=0.2, M=1.5, m=0.6,")


def test_check_against_another_robot(third_export, capsys):
    from crossval import cli

    m, tr = third_export / "oracle.json", third_export / "trajectories" / "double_half.csv"
    assert cli.main(["check", "--matrices", str(m), "--params", str(THIRD)]) == 0
    out = capsys.readouterr().out
    assert "against robot 'third_robot': 5 passed, 0 failed" in out
    assert cli.main(["check", "--trajectory", str(tr), "--params", str(THIRD), "--quick"]) == 0
    assert "1 passed, 0 failed" in capsys.readouterr().out
    # the same files against the paper robot: refused, naming the robots
    for args in (["--matrices", str(m)], ["--trajectory", str(tr)]):
        assert cli.main(["check", *args]) == 2
        err = capsys.readouterr().err
        assert "third_robot" in err and "'paper'" in err and "--params" in err


def test_python_check_with_params(third):
    from crossval.oracle import check
    from crossval.oracle.adapters import LagrangianImplementation

    rep = check(LagrangianImplementation(third), quick=True, scenarios=["double_half"],
                params=third, derivatives=False)
    from crossval.families.known.oracle import KNOWN_CHECKS

    assert rep.passed and rep.robot == "third_robot"
    assert len(rep.checks) == 6 + len(KNOWN_CHECKS)
    matrices = [c for c in rep.checks if ":" not in c.name]
    assert len(matrices) == 5 and all(c.value <= 1e-12 for c in matrices)
    # the known answers of the third robot: the quick ones pass at exact, the rest are skipped
    known = {c.name: c for c in rep.checks if c.name.startswith("known:")}
    assert all(known[f"known:{k}"].status == "pass" for k in ("straight_line", "slope"))
    assert all(c.status in ("pass", "skip") for c in known.values())
    wrong = check(LagrangianImplementation(third), quick=True, scenarios=[])  # paper reference
    assert not wrong.passed and wrong["mass_matrix"].value > 0.1


def test_export_refuses_a_broken_energy_balance(monkeypatch, tmp_path):
    import importlib

    from crossval.grading import reference as ref

    export_mod = importlib.import_module("crossval.oracle.export")
    real = ref.reference_trajectory

    def broken(name, t_end, variant="corrected", params=PAPER):
        tr = real(name, t_end, variant, params)
        out = type(tr)(**{k: getattr(tr, k) for k in tr.__dataclass_fields__})
        out.energy = tr.energy.copy()
        out.energy[len(out.energy) // 2] += 1e-6 * params.total_mass * params.g * params.R
        return out

    monkeypatch.setattr(ref, "reference_trajectory", broken)
    with pytest.raises(CrossvalError, match="'free_slow' breaks the energy-work balance"):
        export_mod.export(tmp_path / "x", quick=True, scenarios=("free_slow",), jobs=1)
    assert not (tmp_path / "x" / "oracle.json").exists()


def test_scenarios_that_start_off_the_ground(tmp_path):
    """A robot on which a scenario starts off the ground (a 5-cm, 0.3-kg robot under the paper's
    1 N m torque: its pendulum kicks the shell off at once, N(0) = -25.6 N against a weight of
    2.9 N): the export leaves it out with the reason, the run names it as not run, and neither
    counts it; the oracle's check of it is a skip."""
    from crossval.families.scenarios.run import checkable_scenarios
    from crossval.oracle import check
    from crossval.oracle.adapters import LagrangianImplementation
    from crossval.oracle.export import build

    tiny = PAPER.replace(name="tiny", R=0.05, M=0.1, m=0.05, r_m=0.05 / math.sqrt(3.0),
                         r_p=0.05 * math.sqrt(2.0 / 3.0))
    kept, not_run = checkable_scenarios(("paper_single", "double_half"), tiny)
    assert kept == ("double_half",) and list(not_run) == ["paper_single"]
    assert "normal force at t = 0 is -25.6 < 0.1 weight" in not_run["paper_single"]
    doc, csvs = build(quick=True, scenarios=("paper_single",), params=tiny, jobs=1)
    assert doc["scenarios"] == {} and csvs == {}
    assert "lift-off at 0 s" in doc["scenarios_not_exported"]["paper_single"]
    rep = check(LagrangianImplementation(tiny), quick=True, scenarios=["paper_single"],
                params=tiny)
    assert rep["trajectory:paper_single"].status == "skip" and rep.passed


# -- the run -----------------------------------------------------------------------------------------
def test_run_with_a_parameter_file(tmp_path):
    """crossval run --params FILE (quick, two engines, one scenario) in a fresh process: the
    results hold the file's robot and the matrix checks are within 1e-12."""
    out = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-m", "crossval.cli", "run", "--params", str(THIRD),
                           "--quick", "--engines", "pinocchio", "mujoco", "--scenarios",
                           "double_half", "--out", str(out), "--jobs", "1"],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr
    res = json.loads((out / "results.json").read_text())
    assert res["params"]["name"] == "third_robot" and res["params"]["R"] == 0.2
    assert res["options"]["params_file"] == str(THIRD)
    mat = [c for c in res["checks"] if c["area"] == "matrices"
           and c["quantity"] in ("mass_matrix", "bias", "gravity")]
    assert len(mat) == 6 and all(c["value"] <= 1e-12 and c["passed"] for c in mat)
    assert all("generated for 'third_robot'" in k for k in res["model_hashes"])
    assert "third_robot" in (out / "index.html").read_text()
