"""The Pinocchio reference's integrators: the chart map against high-precision math, the two
integrators against each other, and the options' one-line errors."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

from crossval.engines import pinocchio_ as pm
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER


@pytest.fixture(scope="module")
def eng():
    return pm.PinocchioEngine(PAPER)


def _jr_inverse(w) -> np.ndarray:
    """SO(3)'s right-Jacobian inverse at w, in 40-digit arithmetic:
    I + [w]x / 2 + (1/t^2 - (1 + cos t) / (2 t sin t)) [w]x^2, t = |w|."""
    mp.mp.dps = 40
    w = [mp.mpf(float(x)) for x in w]
    W = mp.matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    t = mp.sqrt(sum(x * x for x in w))
    out = mp.eye(3) + W / 2 + (1 / t**2 - (1 + mp.cos(t)) / (2 * t * mp.sin(t))) * W * W
    return np.array(out.tolist(), dtype=float)


@pytest.mark.parametrize("angle", [0.3, 1e-2, 3e-3, 1e-3, 3e-4, 1e-5])
def test_chart_rate_is_the_exact_dexp_inverse(angle):
    """For a pure rotation u6 = (0, w), Jexp6 is diag(Jr, Jr): both halves of the chart rate
    are Jr(w)^-1 v. Within 2e-13 at every angle (measured <= 5.8e-14, at 3e-4 rad, where
    Pinocchio's Jexp6 cancels a little); the closed form Jlog6(exp6(u)) misses by 1e-10 near
    1e-3 rad in Pinocchio 4.1, which this bound would catch."""
    rng = np.random.default_rng(11)
    w = rng.normal(size=3)
    w *= angle / np.linalg.norm(w)
    v6 = rng.normal(size=6)
    got = pm.chart_rate(np.concatenate([np.zeros(3), w]), v6)
    Jinv = _jr_inverse(w)
    assert np.max(np.abs(got[:3] - Jinv @ v6[:3])) < 2e-13
    assert np.max(np.abs(got[3:] - Jinv @ v6[3:])) < 2e-13


def test_chart_rate_inverts_pinocchios_jacobian():
    import pinocchio as pin

    rng = np.random.default_rng(5)
    for _ in range(20):
        u6, v6 = rng.normal(size=6) * 0.3, rng.normal(size=6)
        assert np.max(np.abs(pin.Jexp6(u6) @ pm.chart_rate(u6, v6) - v6)) < 1e-14


def test_the_two_integrators_agree(eng):
    """DOP853 (rtol 1e-12) and RKMK4 (dt 5e-4, error ~ dt^4) integrate the same equations in
    the same charts with different tableaus; over 1 s of double_half they agree to 1e-10
    (measured 2e-12 on q; a wrong chart rate or stage time in either would show)."""
    a = eng.simulate("double_half", 1.0, n_samples=101)
    b = eng.simulate("double_half", 1.0, n_samples=101, integrator="rkmk4")
    assert np.max(np.abs(a.q - b.q)) < 1e-10
    assert np.max(np.abs(a.qd - b.qd)) < 1e-9
    assert np.max(np.abs(a.normal_force - b.normal_force)) < 1e-8
    assert a.meta["nfev"] < b.meta["nfev"] / 3  # the point of the adaptive one


@pytest.mark.parametrize("kw, field", [
    ({"integrator": "rk45"}, "integrator"),
    ({"integrator": "DOP853", "dt": 1e-3}, "dt"),
    ({"rtol": 0.0}, "rtol"),
    ({"rtol": float("nan")}, "rtol"),
    ({"atol": -1e-9}, "atol"),
    ({"atol": True}, "atol"),
])
def test_bad_integrator_options_are_one_line_errors(eng, kw, field):
    with pytest.raises(ParameterError, match=f"^{field}: ") as exc:
        eng.simulate("double_half", 0.02, n_samples=3, **kw)
    assert "\n" not in str(exc.value)
