"""The compiled exact rolling reference (crossval/engines/native: rolling.cpp through ctypes)
against the Python one it replaces (PinocchioEngine._Dop853Segments and the sample loop of
_simulate_dop853): the same model, the same trajectories to round-off, the same step control,
the same errors; and the build's fallbacks (CROSSVAL_NATIVE, a compiler that fails).

The first test to run builds the library into the cache (about a minute, once per source and
compiler; ``$CROSSVAL_CACHE_DIR``). Without any C++ compiler the tests that need it are skipped.
"""

from __future__ import annotations

import dataclasses
import shutil
import threading

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from crossval.engines import native  # noqa: E402
from crossval.engines import pinocchio_ as pm  # noqa: E402
from crossval.errors import CrossvalError, EngineNotAvailable  # noqa: E402
from crossval.foundations.params import PAPER  # noqa: E402
from crossval.foundations.scenarios import get_scenario  # noqa: E402

pytestmark = pytest.mark.xdist_group("pinocchio_native")

needs_compiler = pytest.mark.skipif(shutil.which(native._compiler()) is None,
                                    reason=f"no C++ compiler {native._compiler()!r}")


@pytest.fixture(scope="module")
def eng():
    return pm.PinocchioEngine(PAPER)


@pytest.fixture(scope="module")
def lib():
    if shutil.which(native._compiler()) is None:
        pytest.skip(f"no C++ compiler {native._compiler()!r}")
    return native.library()  # a build failure fails here, with the compiler's first error


@pytest.fixture
def fresh_build(monkeypatch, tmp_path):
    """This process's build state forgotten before and after (a test may break the build)."""
    native.reset()
    monkeypatch.setenv("CROSSVAL_CACHE_DIR", str(tmp_path / "cache"))
    yield tmp_path
    monkeypatch.undo()
    native.reset()


def _random_q(model, rng):
    q = np.zeros(model.nq)
    q[:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(-3.0, 3.0, model.nq - 7)
    return q


# -- the model ------------------------------------------------------------------------------------
def test_the_compiled_model_is_the_python_model(eng, lib):
    """rs_model_new rebuilds the free-flyer model from the loaded one: crba and
    forwardDynamics (3 rolling rows, and the 7 of a locked run) equal Pinocchio's Python
    results at random configurations: bit for bit (measured 0), to 1e-14 asserted. The KKT
    solve the integrator uses (crba + nonLinearEffects instead of computeAllTerms) agrees to
    round-off (measured 2.9e-15 relative)."""
    model, data = eng.fmodel, eng.fmodel.createData()
    nm = native.NativeModel(model)
    rng = np.random.default_rng(3)
    worst = {"crba": 0.0, "fd": 0.0, "fd_crba": 0.0}
    for k in range(30):
        q = _random_q(model, rng)
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)
        M = pin.crba(model, data, q).copy()
        assert np.isfinite(M).all()
        worst["crba"] = max(worst["crba"], np.max(np.abs(nm.crba(q) - M)) / np.max(np.abs(M)))
        rows = 3 if k % 2 else 7
        J, gamma = rng.normal(size=(rows, model.nv)), rng.normal(size=rows)
        a = pin.forwardDynamics(model, data, q, v, tau, J, gamma, 0.0).copy()
        lam = data.lambda_c.copy()
        scale = np.max(np.abs(a))
        a0, l0 = nm.forward_dynamics(q, v, tau, J, gamma, native.KKT_FORWARD_DYNAMICS)
        a1, _ = nm.forward_dynamics(q, v, tau, J, gamma, native.KKT_CRBA)
        worst["fd"] = max(worst["fd"], np.max(np.abs(a0 - a)) / scale,
                          np.max(np.abs(l0 - lam)) / np.max(np.abs(lam)))
        worst["fd_crba"] = max(worst["fd_crba"], np.max(np.abs(a1 - a)) / scale)
    assert worst["crba"] < 1e-14 and worst["fd"] < 1e-14, worst
    assert worst["fd_crba"] < 1e-13, worst


def test_the_model_copy_follows_gravity_and_other_revolute_joints(eng, lib):
    model = eng.fmodel
    saved = model.gravity.linear.copy()
    try:
        model.gravity.linear = np.array([0.5, -0.3, -9.7])
        data = model.createData()
        q, v = _random_q(model, np.random.default_rng(1)), np.zeros(model.nv)
        nle = pin.nonLinearEffects(model, data, q, v).copy()
        J, g = np.eye(3, model.nv), np.zeros(3)
        a = pin.forwardDynamics(model, data, q, v, np.zeros(model.nv), J, g, 0.0).copy()
        got, _ = native.NativeModel(model).forward_dynamics(q, v, np.zeros(model.nv), J, g)
        assert np.max(np.abs(got - a)) < 1e-14 * np.max(np.abs(nle))
    finally:
        model.gravity.linear = saved
    # the other joint types it copies: revolute about x, y and an unaligned axis, in a chain
    pin.seed(7)
    chain = pin.Model()
    parent = chain.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Random(), "root")
    chain.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for k, jm in enumerate((pin.JointModelRX(), pin.JointModelRY(),
                            pin.JointModelRevoluteUnaligned(axis))):
        parent = chain.addJoint(parent, jm, pin.SE3.Random(), f"j{k}")
        chain.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Random())
    data, nm = chain.createData(), native.NativeModel(chain)
    q, v = _random_q(chain, np.random.default_rng(2)), np.random.default_rng(4).normal(size=9)
    M = pin.crba(chain, data, q).copy()
    J, g = np.eye(3, chain.nv), np.zeros(3)
    a = pin.forwardDynamics(chain, data, q, v, np.zeros(chain.nv), J, g, 0.0).copy()
    assert np.max(np.abs(nm.crba(q) - M)) < 1e-14 * np.max(np.abs(M))
    got, _ = nm.forward_dynamics(q, v, np.zeros(chain.nv), J, g)
    assert np.max(np.abs(got - a)) < 1e-13 * np.max(np.abs(a))
    other = pin.Model()
    other.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(EngineNotAvailable, match="JointModelSpherical"):
        native.model_arrays(other)


# -- simulate: native against Python ----------------------------------------------------------
DAMPED = dataclasses.replace(PAPER, b_roll=0.3, b_motor=0.05)
CASES = {
    "paper_single": (PAPER, ("paper_single", 2.0), {}),
    "double_half": (PAPER, ("double_half", 2.0), {"n_samples": 201}),
    "locked": (PAPER, ("paper_free", 1.0), {"locked": True, "n_samples": 51}),
    "gravity": (PAPER, ("free_slow", 1.0), {"gravity": [0.5, -0.3, -9.7], "n_samples": 51}),
    "damped": (DAMPED, ("paper_double", 1.0), {"n_samples": 51}),
    "no_projection": (PAPER, ("paper_free", 0.5), {"project": False, "n_samples": 26}),
}
_ENGINES: dict = {}


def _engine(params):
    if params not in _ENGINES:
        _ENGINES[params] = pm.PinocchioEngine(params)
    return _ENGINES[params]


@pytest.mark.parametrize("case", list(CASES))
def test_native_simulate_is_the_python_simulate(case, lib, monkeypatch):
    """Every output within 1e-12 (q, qd; measured <= 7e-14 over these runs), the same charts,
    and the step control of scipy's DOP853: the same steps to within 2, the same right-hand-side
    count to within two steps' 12 evaluations. Not always equal: at rtol 1e-12 the error
    estimate is round-off (double_half's, at a fixed 0.01-s step: 0.07, 0.43, 2.1), so the
    last-bit differences of numpy's BLAS sums against the compiled loops move a step: the
    Python integrator itself, with psi(0) moved by 1e-15 rad, takes 218 steps (3030
    evaluations) on double_half instead of 219 (3042), as the compiled one does (measured)."""
    params, args, kw = CASES[case]
    e = _engine(params)
    monkeypatch.setenv("CROSSVAL_NATIVE", "0")
    a = e.simulate(*args, **kw)
    monkeypatch.setenv("CROSSVAL_NATIVE", "require")
    b = e.simulate(*args, **kw)
    assert a.settings["backend"] == "python (CROSSVAL_NATIVE=0)"
    assert b.settings["backend"].startswith("native (C++ rolling.cpp")
    assert {k: v for k, v in a.settings.items() if k != "backend"} == \
        {k: v for k, v in b.settings.items() if k != "backend"}
    assert np.max(np.abs(a.q - b.q)) < 1e-12 and np.max(np.abs(a.qd - b.qd)) < 1e-12
    scale = max(1.0, np.max(np.abs(a.energy)))
    assert np.max(np.abs(a.energy - b.energy)) < 1e-11 * scale
    assert np.max(np.abs(a.work - b.work)) < 1e-11 * scale
    for field in ("normal_force", "tangential_force", "constraint_residual", "height"):
        x, y = getattr(a, field), getattr(b, field)
        assert np.max(np.abs(x - y)) < 1e-10 * max(1.0, np.max(np.abs(x))), field
    assert a.meta["charts"] == b.meta["charts"]
    assert abs(a.meta["steps"] - b.meta["steps"]) <= 2
    assert abs(a.meta["nfev"] - b.meta["nfev"]) <= 24
    assert b.meta["nfev"] >= 12 * b.meta["steps"]


def test_the_planted_rolling_mutant_runs_compiled_and_stays_wrong(lib, monkeypatch):
    """FlippedRolling changes CONTACT_OFFSET only, which the compiled segments read: they run it,
    agreeing with its Python run (and not with the correct model)."""
    from crossval.engines.adapter_mutants import mutant

    bad = mutant("flipped_rolling_sign", PAPER)
    monkeypatch.setenv("CROSSVAL_NATIVE", "0")
    a = bad.simulate("paper_single", 0.5, n_samples=26)
    monkeypatch.setenv("CROSSVAL_NATIVE", "require")
    b = bad.simulate("paper_single", 0.5, n_samples=26)
    good = _engine(PAPER).simulate("paper_single", 0.5, n_samples=26)
    assert b.settings["backend"].startswith("native")
    assert np.max(np.abs(a.q - b.q)) < 1e-12
    assert np.max(np.abs(good.q - b.q)) > 1e-3


def test_an_overridden_method_or_a_callable_torque_runs_python(eng, lib, monkeypatch):
    monkeypatch.setenv("CROSSVAL_NATIVE", "require")
    tr = eng.simulate("double_half", 0.05, n_samples=3, tau=lambda t, q, qd: np.zeros(4))
    assert tr.settings["backend"] == "python (a callable torque)"
    real = eng._project
    monkeypatch.setattr(eng, "_project", lambda q, v: real(q, v))
    tr = eng.simulate("double_half", 0.05, n_samples=3)
    assert tr.settings["backend"] == "python (_project is overridden)"
    tr = eng.simulate("double_half", 0.05, n_samples=3, integrator="rkmk4")
    assert tr.settings["backend"].startswith("python (rkmk4")


def test_failures_name_the_time_as_in_python(eng, lib):
    """A pendulum rate of 1e200: DOP853 shrinks the step to its minimum and fails, naming the
    time, after the same evaluations; a non-finite state is scipy's ValueError."""
    sc = get_scenario("double_half")
    q, v = eng.floating_state(sc.q0, sc.qd0)
    for bad, exc, match in ((1e200, CrossvalError, r"DOP853 failed at t = 0\.3 s \(failed\)"),
                            (np.nan, ValueError, "must be finite")):
        v_bad = v.copy()
        v_bad[7] = bad
        counts = []
        for cls in (pm._Dop853Segments, native.NativeSegments):
            seg = cls(eng, None, np.zeros(4), False, 1e-12, 1e-14, True, eng._project)
            seg.h_next = 1e-3
            with pytest.raises(exc, match=match):
                seg.advance(q, v_bad, 0.0, 0.3, 0.31)
            counts.append((seg.nfev, seg.steps))
        assert counts[0] == counts[1]


def test_gimbal_lock_is_the_same_error(eng, lib, monkeypatch):
    """A start at theta = 5e-7 rad: the first sample's paper coordinates (computed in C++ in the
    compiled loop) raise SingularConfiguration with the Python message."""
    from crossval.errors import SingularConfiguration

    q0 = get_scenario("free_slow").q0.copy()
    q0[1] = 5e-7
    messages = []
    for mode in ("0", "require"):
        monkeypatch.setenv("CROSSVAL_NATIVE", mode)
        with pytest.raises(SingularConfiguration) as info:
            eng.simulate((q0, np.zeros(9)), 0.02, n_samples=3)
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    assert messages[0].startswith("pinocchio t = 0 s: theta = 5.000e-07 rad is at gimbal lock")


# -- the closed-loop plant ------------------------------------------------------------------------
def test_the_plant_runs_compiled_as_in_python(eng, lib, monkeypatch):
    sc = get_scenario("free_slow")
    states = []
    for mode in ("0", "require"):
        monkeypatch.setenv("CROSSVAL_NATIVE", mode)
        plant = eng.closed_loop_plant(sc.q0, sc.qd0)
        for k in range(20):
            plant.advance(np.array([0.2, -0.1, 0.05 * k, 0.0]), 0.01)
        states.append((plant.state(), plant.settings()))
    (a, sa), (b, sb) = states
    assert sa["backend"] == "python (CROSSVAL_NATIVE=0)" and sb["backend"].startswith("native")
    assert abs(sa["nfev"] - sb["nfev"]) <= 24
    assert a.t == b.t == pytest.approx(0.2)
    for name in ("W_p", "W_R_B", "W_v", "B_omega", "alpha", "alpha_d"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert np.max(np.abs(x - y)) < 1e-12, name


# -- the build ------------------------------------------------------------------------------------
def _fake_compiler(tmp_path, body: str):
    path = tmp_path / "fakecxx"
    path.write_text("#!/bin/sh\n"
                    'if [ "$1" = "--version" ]; then echo "fakecxx 1.0"; exit 0; fi\n' + body)
    path.chmod(0o755)
    return path


def test_a_broken_compiler_falls_back_or_fails_in_one_line(eng, fresh_build, monkeypatch):
    tmp = fresh_build
    cxx = _fake_compiler(tmp, 'echo "rolling.cpp: In function f:" >&2\n'
                              'echo "rolling.cpp:3:1: error: boom" >&2\nexit 1\n')
    monkeypatch.setenv("CROSSVAL_CXX", str(cxx))
    monkeypatch.setenv("CROSSVAL_NATIVE", "require")
    with pytest.raises(EngineNotAvailable) as info:
        eng.simulate("double_half", 0.02, n_samples=3)
    msg = str(info.value)
    assert "\n" not in msg and "rolling.cpp:3:1: error: boom" in msg and str(cxx) in msg
    native.reset()
    monkeypatch.setenv("CROSSVAL_NATIVE", "auto")
    tr = eng.simulate("double_half", 0.02, n_samples=3)
    assert tr.settings["backend"] == f"python ({msg})"
    native.reset()
    monkeypatch.setenv("CROSSVAL_CXX", str(tmp / "no-such-compiler"))
    tr = eng.simulate("double_half", 0.02, n_samples=3)
    assert tr.settings["backend"].startswith("python (native rolling reference: compiler")
    assert "no-such-compiler" in tr.settings["backend"]
    assert not list((tmp / "cache").rglob("*.tmp"))


@needs_compiler
def test_concurrent_builds_compile_once(lib, fresh_build, monkeypatch):
    """Two builders at once (threads here; xdist workers in a run): one compile under the lock,
    the other finds the library. The fake compiler copies the real library and counts calls."""
    tmp = fresh_build
    real = lib
    count = tmp / "count"
    cxx = _fake_compiler(tmp, 'out=""\nprev=""\nfor a in "$@"; do\n'
                              '  if [ "$prev" = "-o" ]; then out="$a"; fi\n  prev="$a"\ndone\n'
                              f'echo x >> {count}\nsleep 1\ncp "{real._name}" "$out"\n')
    monkeypatch.setenv("CROSSVAL_CXX", str(cxx))
    paths, errors = [], []

    def build():
        try:
            paths.append(native._build()[0])
        except Exception as exc:  # noqa: BLE001 - reported by the assert
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(paths) == 2 and paths[0] == paths[1]
    assert count.read_text().count("x") == 1
    assert paths[0].name == native.LIBRARY_NAME and paths[0].parent.parent == tmp / "cache"
    assert not list(paths[0].parent.glob("*.tmp"))
    native.library()  # the copied library loads and runs
    assert native.backend().startswith("native (C++ rolling.cpp, fakecxx 1.0")


def test_crossval_native_0_is_python_and_other_values_are_refused(eng, monkeypatch):
    from crossval.errors import ParameterError

    monkeypatch.setenv("CROSSVAL_NATIVE", "off")
    with pytest.raises(ParameterError, match="^CROSSVAL_NATIVE: 'off' must be one of"):
        eng.simulate("double_half", 0.02, n_samples=3)
    monkeypatch.setenv("CROSSVAL_NATIVE", "0")
    tr = eng.simulate("double_half", 0.02, n_samples=3)
    assert tr.settings["backend"] == "python (CROSSVAL_NATIVE=0)"
    assert eng.closed_loop_plant(np.zeros(9), np.zeros(9)).settings()["backend"] == \
        "python (CROSSVAL_NATIVE=0)"
