"""Derivatives of the constrained rolling dynamics (crossval/lagrangian/derivatives.py), the
engines' (crossval/engines/derivatives_.py), and the locked robot's linearization.

Independent checks:

* complex step: the generated numeric M, V, G, A and Adot qd (``_generated/lagrangian_<variant>.py``,
  the model's own code, not the derivative file) evaluated with :mod:`cmath` at q + i h e_l,
  h = 1e-30, and the KKT system solved in complex arithmetic: Im(.)/h is the derivative with no
  subtraction, so exact to rounding;
* Pinocchio's analytic RNEA and ABA derivatives and Drake's AutoDiffXd through its
  MultibodyPlant (the engines' own algorithms, sharing the parameters and the rolling
  constraint's kinematics);
* the rocking frequencies of the known-answer cases, omega^2 = M_t g d / (I_G,k + M_t (R - d)^2)
  (crossval/known/cases.py, from textbook inertias), against the eigenvalues of the linearized
  locked robot, on three robots.
"""

from __future__ import annotations

import functools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.checks.tolerances import TOLERANCES, tolerance
from crossval.errors import ParameterError, SingularConfiguration
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER, PROTOTYPE, load_params
from crossval.lagrangian import derivatives as D

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "crossval" / "lagrangian" / "_generated"
THIRD = ROOT / "tests" / "data" / "third_robot.toml"
SEED = int(os.environ.get("CROSSVAL_SEED", "20161"))
#: Bounds from the one tolerance table (reasons and measurements there).
TOL = {"complex_step": TOLERANCES[("derivatives_complex_step", "lagrangian", "*")].bound,
       "pinocchio": TOLERANCES[("derivatives", "pinocchio", "*")].bound,
       "drake": TOLERANCES[("derivatives", "drake", "*")].bound}
H = 1e-30  #: complex step
#: The configurations of the default run, and of the slow sweep.
N_FAST, N_SLOW = 3, 100


def _robots():
    return {"paper": PAPER, "prototype": PROTOTYPE, "third": load_params(THIRD)}


def _damped(p):
    return p.replace(b_roll=0.3, b_motor=0.05)


def _states(n: int, seed: int = SEED):
    """n seeded (q, qd, tau): angles anywhere, theta in [0.3, pi - 0.3] (away from gimbal
    lock), rates and torques O(1)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = rng.uniform(-math.pi, math.pi, 9)
        q[1] = rng.uniform(0.3, math.pi - 0.3)
        q[3:5] = rng.normal(size=2)
        out.append((q, rng.normal(size=9), rng.normal(size=4)))
    return out


def rel(got, ref) -> float:
    """max |got - ref| / max |ref| over a block (max |ref| = 0: the absolute error)."""
    got, ref = np.asarray(got), np.asarray(ref)
    scale = float(np.max(np.abs(ref))) if ref.size else 0.0
    err = float(np.max(np.abs(got - ref))) if ref.size else 0.0
    return err / scale if scale > 0 else err


# -- the complex-step reference -------------------------------------------------------------------
@functools.cache
def _complex_model(variant: str) -> dict:
    """The model's generated module executed with cmath's sin, cos and sqrt."""
    src = (GENERATED / f"lagrangian_{variant}.py").read_text()
    assert "from math import cos, sin, sqrt\n" in src
    ns: dict = {}
    exec(compile(src.replace("from math import cos, sin, sqrt\n",
                             "from cmath import cos, sin, sqrt\n"), f"complex_{variant}", "exec"), ns)
    return ns


def _complex_terms(variant, q, qd, P):
    M, V, G, A, c = _complex_model(variant)["dynamics"](list(q), list(qd), P)
    return (np.array(M).reshape(9, 9), np.array(V) + np.array(G), np.array(A).reshape(2, 9),
            np.array(c))


def _complex_qdd(variant, q, qd, tau, params, locked):
    """qdd of the KKT system solved in complex arithmetic (F of Eq. 30 written out here)."""
    M, h, A, c = _complex_terms(variant, q, qd, L._ptuple(params))
    n = 15 if locked else 11
    K = np.zeros((n, n), dtype=complex)
    K[:9, :9], K[:9, 9:11], K[9:11, :9] = M, -A.T, A
    if locked:
        K[5:9, 11:] = -np.eye(4)
        K[11:, 5:9] = np.eye(4)
    F = np.zeros(9, dtype=complex)
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    b = np.zeros(n, dtype=complex)
    b[:9], b[9:11] = F - h, -c
    return np.linalg.solve(K, b)[:9]


def _cs(fn, x):
    """Columns Im fn(x + i H e_l) / H."""
    return np.array([np.imag(fn(x + 1j * H * e)) / H for e in np.eye(x.size)]).T


def complex_step_errors(q, qd, tau, params, variant, locked) -> dict[str, float]:
    """Each derivative block's error (:func:`rel`) against the complex step."""
    P = L._ptuple(params)
    t = D.terms(q, qd, params, variant)
    d = D.acceleration_derivatives(q, qd, tau, params, variant, locked=locked)
    real = _complex_terms(variant, q, qd, P)
    ref = {
        "M": (t.M, real[0].real), "h": (t.h, real[1].real), "A": (t.A, real[2].real),
        "c": (t.c, real[3].real),
        "dM": (t.dM, _cs(lambda x: _complex_terms(variant, x, qd, P)[0].ravel(), q)
               .reshape(9, 9, 9)),
        "dh_dq": (t.dh_dq, _cs(lambda x: _complex_terms(variant, x, qd, P)[1], q)),
        "dh_dqd": (t.dh_dqd, _cs(lambda x: _complex_terms(variant, q, x, P)[1], qd)),
        "dA": (t.dA, _cs(lambda x: _complex_terms(variant, x, qd, P)[2].ravel(), q)
               .reshape(2, 9, 9)),
        "dc_dq": (t.dc_dq, _cs(lambda x: _complex_terms(variant, x, qd, P)[3], q)),
        "dc_dqd": (t.dc_dqd, _cs(lambda x: _complex_terms(variant, q, x, P)[3], qd)),
        "qdd": (d.qdd, L.accelerations(q, qd, tau, params, variant) if not locked else
                _complex_qdd(variant, q, qd, tau, params, locked).real),
        "dqdd_dq": (d.dqdd_dq, _cs(lambda x: _complex_qdd(variant, x, qd, tau, params, locked), q)),
        "dqdd_dqd": (d.dqdd_dqd, _cs(lambda x: _complex_qdd(variant, q, x, tau, params, locked), qd)),
        "dqdd_dtau": (d.dqdd_dtau, _cs(lambda x: _complex_qdd(variant, q, qd, x, params, locked),
                                       np.asarray(tau, dtype=float))),
    }
    return {k: rel(a, b) for k, (a, b) in ref.items()}


def test_complex_step_sees_a_wrong_term():
    """The complex-step reference is not blind: M_00 given a planted dependence on phi,
    M_00 (1 + 1e-6 phi), moves its complex-step derivative far beyond the bound."""
    q, qd, _ = _states(1)[0]
    P = L._ptuple(PAPER)
    good = _cs(lambda x: _complex_terms("corrected", x, qd, P)[0][0], q)
    bad = _cs(lambda x: _complex_terms("corrected", x, qd, P)[0][0] * (1 + 1e-6 * x[0]), q)
    assert rel(bad, good) > 1e3 * TOL["complex_step"]


@pytest.mark.parametrize("variant", L.VARIANTS)
@pytest.mark.parametrize("locked", [False, True], ids=["rolling", "locked"])
def test_exact_derivatives_match_the_complex_step(variant, locked, n=N_FAST):
    """Every block (the terms, dM/dq, dh/dq, dh/dqd, dA/dq, dc/dq, dc/dqd, qdd and its three
    Jacobians) within the bound of the complex step, on the paper robot and a damped one."""
    worst = {}
    for params in (PAPER, _damped(PROTOTYPE)):
        for q, qd, tau in _states(n):
            for k, v in complex_step_errors(q, qd, tau, params, variant, locked).items():
                worst[k] = max(worst.get(k, 0.0), v)
    assert max(worst.values()) <= TOL["complex_step"], worst


@pytest.mark.parametrize("variant", L.VARIANTS)
def test_compiled_terms_are_the_generated_python_bit_for_bit(variant):
    assert D.backend(variant).startswith(("compiled C", "python"))
    for q, qd, _ in _states(20, seed=SEED + 1):
        a, b = D.terms(q, qd, PAPER, variant), D.terms(q, qd, PAPER, variant, compiled=False)
        for name in a.__dataclass_fields__:
            assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_without_the_compiler_the_python_terms_are_used(monkeypatch):
    from crossval.foundations import native

    q, qd, tau = _states(1)[0]
    fast = D.acceleration_derivatives(q, qd, tau)
    monkeypatch.setattr(D, "_CACHE", {})
    monkeypatch.setenv(native.SWITCH_ENV, "0")
    assert D.backend() == "python (CROSSVAL_NATIVE=0)"
    slow = D.acceleration_derivatives(q, qd, tau)
    assert np.array_equal(fast.dqdd_dq, slow.dqdd_dq) and np.array_equal(fast.qdd, slow.qdd)


def test_the_terms_are_the_models_terms():
    """M, h, A, c of the derivative file are the model's (lagrangian.mass_matrix, coriolis +
    gravity, constraint_matrix, constraint_drift): one derivation."""
    for q, qd, _ in _states(5, seed=SEED + 2):
        t = D.terms(q, qd)
        assert rel(t.M, L.mass_matrix(q)) <= TOL["complex_step"]
        assert rel(t.h, L.coriolis(q, qd) + L.gravity(q)) <= TOL["complex_step"]
        assert np.array_equal(t.A, L.constraint_matrix(q))
        assert rel(t.c, L.constraint_drift(q, qd)) <= TOL["complex_step"]


def test_free_dynamics_derivatives_match_the_complex_step():
    q, qd, tau = _states(1, seed=SEED + 3)[0]
    P = L._ptuple(PAPER)
    f = D.free_acceleration_derivatives(q, qd, tau)

    def qdd(x, v, t):
        M, h, _, _ = _complex_terms("corrected", x, v, P)
        F = np.zeros(9, dtype=complex)
        F[5:] = t
        return np.linalg.solve(M, F - h)

    assert rel(f.dqdd_dq, _cs(lambda x: qdd(x, qd, tau), q)) <= TOL["complex_step"]
    assert rel(f.dqdd_dqd, _cs(lambda x: qdd(q, x, tau), qd)) <= TOL["complex_step"]
    assert rel(f.dqdd_dtau, _cs(lambda x: qdd(q, qd, x), tau)) <= TOL["complex_step"]


def test_bad_input_is_one_line_of_crossvals_errors():
    q, qd, tau = _states(1)[0]
    with pytest.raises(ParameterError, match="^variant: unknown variant 'nope'"):
        D.acceleration_derivatives(q, qd, tau, variant="nope")
    with pytest.raises(ParameterError, match="^tau"):
        D.acceleration_derivatives(q, qd, tau[:3])
    q0 = q.copy()
    q0[1] = 0.0
    with pytest.raises(SingularConfiguration, match="gimbal lock"):
        D.acceleration_derivatives(q0, qd, tau)


# -- the engines -----------------------------------------------------------------------------------
@functools.cache
def _engine(name: str, robot: str = "paper"):
    pytest.importorskip({"pinocchio": "pinocchio", "drake": "pydrake"}[name])
    from crossval.engines import get_engine

    return get_engine(name, _robots()[robot])


def engine_errors(name: str, n: int, robots=("paper",), seed: int = SEED) -> dict[str, float]:
    """The worst error (:func:`rel`) of each of the engine's derivative blocks against the
    exact ones over n seeded states per robot, rolling and locked (locked at rest)."""
    from crossval.engines import derivatives_ as ED

    worst: dict[str, float] = {}

    def note(key, got, ref):
        worst[key] = max(worst.get(key, 0.0), rel(got, ref))

    for robot in robots:
        eng = _engine(name, robot)
        p = eng.params
        for q, qd, tau in _states(n, seed):
            for locked, v, u in ((False, qd, tau), (True, np.zeros(9), np.zeros(4))):
                got = ED.acceleration_derivatives(eng, q, v, u, locked=locked)
                ref = D.acceleration_derivatives(q, v, u, p, locked=locked)
                for blk in ("qdd", "dqdd_dq", "dqdd_dqd", "dqdd_dtau"):
                    note(f"{blk}{'_locked' if locked else ''}", getattr(got, blk), getattr(ref, blk))
            got, ref = ED.term_derivatives(eng, q, qd), D.terms(q, qd, p)
            for blk in ("dM", "dh_dq", "dh_dqd"):
                note(blk, got[blk], getattr(ref, blk))
            if name == "pinocchio":
                got = ED.pinocchio_free_derivatives(eng, q, qd, tau)
                ref = D.free_acceleration_derivatives(q, qd, tau, p)
                for blk in ("qdd", "dqdd_dq", "dqdd_dqd", "dqdd_dtau"):
                    note(f"aba_{blk}", getattr(got, blk), getattr(ref, blk))
    return worst


def test_pinocchio_derivatives_match_the_exact_ones():
    """Pinocchio's RNEA derivatives assembled through the KKT elimination, its dM/dq and dh,
    and its ABA derivatives of the free dynamics, against the exact ones."""
    worst = engine_errors("pinocchio", N_FAST)
    assert max(worst.values()) <= TOL["pinocchio"], worst


def test_drake_derivatives_match_the_exact_ones():
    """Drake's AutoDiffXd M, h and their derivatives assembled through the KKT elimination."""
    worst = engine_errors("drake", N_FAST)
    assert max(worst.values()) <= TOL["drake"], worst


def test_an_engine_without_derivatives_is_named():
    from crossval.engines import derivatives_ as ED

    class Other:
        name = "other"

    with pytest.raises(ParameterError, match="^engine 'other': no derivatives here"):
        ED.acceleration_derivatives(Other(), np.zeros(9), np.zeros(9))


@pytest.mark.slow  # 100 states x 3 robots per engine (~1 min)
@pytest.mark.parametrize("name", ["pinocchio", "drake"])
def test_engine_derivatives_on_many_states(name):
    worst = engine_errors(name, N_SLOW, robots=("paper", "prototype", "third"), seed=SEED + 7)
    assert max(worst.values()) <= TOL[name], worst


@pytest.mark.slow  # 40 states x 2 variants x 2 modes of complex steps (~1 min)
def test_exact_derivatives_match_the_complex_step_on_many_states():
    for variant in L.VARIANTS:
        for locked in (False, True):
            test_exact_derivatives_match_the_complex_step(variant, locked, n=20)


# -- the linearization about the resting equilibrium -------------------------------------------
def _linearization(model: str, params, q0):
    if model == "lagrangian":
        return D.linearization(q0, np.zeros(9), params=params, locked=True)[0]
    from crossval.engines import derivatives_ as ED

    robot = {v.name: k for k, v in _robots().items()}[params.name]
    return ED.linearization(_engine(model, robot), q0, np.zeros(9), locked=True)[0]


def rocking_errors(model: str, robot: str) -> dict[str, float]:
    """{case: |omega - formula| / formula} for rocking_1 and rocking_2: omega from the
    eigenvalue pair whose mode rotates the shell about world x, the axis the case rocks about
    (the case's rate is W_omega = (A omega, 0, 0)); also checks that the linearization has
    exactly two oscillatory pairs, purely imaginary, and nothing else away from zero."""
    from crossval.known import cases

    params = _robots()[robot]
    out = {}
    for case in ("rocking_1", "rocking_2"):
        s = cases.setup(case, params, "exact")
        q0, omega = s.runs[0][0], s.expected["omega"]
        A_x = _linearization(model, params, q0)
        floor = 1e-4 * math.sqrt(params.g / params.R)
        lam, vec = np.linalg.eig(A_x)
        big = np.abs(lam) > floor
        assert big.sum() == 4, lam[big]
        assert np.max(np.abs(lam[big].real)) <= 1e-12 * omega, lam[big]
        E_W = euler_rates_to_world_omega_matrix(q0[0], q0[1])
        about_x = []
        for k in np.flatnonzero(big & (lam.imag > 0)):
            w = np.abs(E_W @ vec[:3, k])
            if w[0] > 0.999 * np.linalg.norm(w):
                about_x.append(lam[k].imag)
        assert len(about_x) == 1, (case, lam[big])
        out[case] = abs(about_x[0] - omega) / omega
    return out


@pytest.mark.parametrize("robot", ["paper", "prototype", "third"])
@pytest.mark.parametrize("model", ["lagrangian", "pinocchio", "drake"])
def test_linearization_gives_the_rocking_frequencies(model, robot):
    """The eigenvalues of the locked robot's linearization at rest against the closed forms,
    within the model's known-answer bound for each case."""
    if model != "lagrangian":
        _engine(model, robot)
    for case, err in rocking_errors(model, robot).items():
        assert err <= tolerance("known_answer", model, case).bound, (case, err)


# -- the generated file ----------------------------------------------------------------------------
@pytest.mark.parametrize("variant", L.VARIANTS)
def test_generated_derivatives_file_header_and_imports(variant):
    text = (GENERATED / f"derivatives_{variant}.py").read_text()
    assert text.startswith("# DO NOT EDIT. THIS FILE IS AUTOMATICALLY GENERATED by "
                           "crossval.lagrangian.symbolic (sympy ")
    assert "\nfrom math import cos, sin, sqrt\n" in text and "\nimport " not in text


@pytest.mark.slow  # regenerates both variants from the sympy derivation (45 s on 2 cores, 98 s loaded)
def test_generated_derivatives_are_fresh():
    """``--check`` regenerates both files in memory and compares, under another hash seed
    (the output must not depend on set or dict ordering)."""
    pytest.importorskip("sympy")
    proc = subprocess.run([sys.executable, "-m", "crossval.lagrangian.symbolic.derivatives_codegen",
                           "--check"], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONHASHSEED="4242"))
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow  # regenerates one variant (~25 s)
def test_the_derivatives_check_fails_on_a_stale_file(tmp_path):
    pytest.importorskip("sympy")
    f = tmp_path / "derivatives_corrected.py"
    f.write_text((GENERATED / "derivatives_corrected.py").read_text().replace("t1 = ", "t1 = 1.0 + ", 1))
    proc = subprocess.run([sys.executable, "-m", "crossval.lagrangian.symbolic.derivatives_codegen",
                           "--check", "--variant", "corrected", "--directory", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1 and "stale" in proc.stdout
