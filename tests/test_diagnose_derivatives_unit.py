"""The derivative diagnoses' pieces (crossval/grading/diagnose_derivatives.py) on a robot that is
not the paper's (shell radius 2, rolling and motor damping non-zero), so that every use of the
robot's parameters, of the shell radius and of the damping shows in the numbers.

Expectations are the module docstring's formulas worked here: the measure's scaling in shell
radii, the blocks' scales, the KKT derivatives with one term left out assembled by the test's own
dense solve, central and forward differences written out, and planted submissions (one
hypothesis' values, differences at a chosen step) whose diagnosis the docstring names.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.foundations.params import RobotParams
from crossval.grading import diagnose_derivatives as dd
from crossval.grading import reference as ref
from crossval.lagrangian import derivatives as D

#: a robot unlike the paper's: R = 2 (x, y are not shell radii), damping on both kinds of joint
BIG = RobotParams("big_damped", R=2.0, M=1.5, m=0.3, r_m=1.1, r_p=1.6, g=9.81, b_roll=0.3,
                  b_motor=0.2)
CONFIG = ref.configurations(True)[6]  # random_00: a generic state
TAU = np.array([0.3, -0.2, 0.5, 0.1])
BOUND, TOL = 1e-6, 1e-7  # the derivatives_diagnosis bound and the check's tolerance


def _state():
    return (np.array(CONFIG.q, float), np.array(CONFIG.qd, float), TAU.copy())


def kkt(q, qd, tau, params, drop=""):
    """dqdd/dq, dqdd/dqd, dqdd/dtau by the test's own dense implicit differentiation of
    [[M, -A^T], [A, 0]] [qdd; lam] = [F - h; -c] with the term ``drop`` left out ("dh_dq",
    "dM_dq", "dh_dqd" or "constraint": dA, dc/dq, dc/dqd)."""
    t = D.terms(q, qd, params)
    F = np.zeros(9)
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    K = np.block([[t.M, -t.A.T], [t.A, np.zeros((2, 2))]])
    z = np.linalg.solve(K, np.concatenate([F - t.h, -t.c]))
    qdd, lam = z[:9], z[9:]
    dMq = np.einsum("kjl,j->kl", t.dM, qdd)
    Dq = (0 if drop == "dM_dq" else dMq) + (0 if drop == "dh_dq" else t.dh_dq)
    dA = 0 * t.dA if drop == "constraint" else t.dA
    dc_dq = 0 * t.dc_dq if drop == "constraint" else t.dc_dq
    dc_dqd = 0 * t.dc_dqd if drop == "constraint" else t.dc_dqd
    dh_dqd = 0 * t.dh_dqd if drop == "dh_dqd" else t.dh_dqd
    dF_dqd = -np.diag([0, 0, 0, params.b_roll, params.b_roll] + [params.b_motor] * 4)
    rhs_q = np.vstack([-Dq + np.einsum("jkl,j->kl", dA, lam),
                       -(np.einsum("jkl,k->jl", dA, qdd) + dc_dq)])
    rhs_qd = np.vstack([dF_dqd - dh_dqd, -dc_dqd])
    rhs_tau = np.vstack([np.zeros((5, 4)), np.eye(4), np.zeros((2, 4))])
    Ki = np.linalg.inv(K)
    return {"dqdd_dq": (Ki @ rhs_q)[:9], "dqdd_dqd": (Ki @ rhs_qd)[:9],
            "dqdd_dtau": (Ki @ rhs_tau)[:9], "qdd": qdd}


def differences(block, q, qd, tau, h, scheme, params):
    """The block by the test's own differences of lagrangian.accelerations."""
    x = [np.array(q, float), np.array(qd, float), np.array(tau, float)]
    v = {"dqdd_dq": 0, "dqdd_dqd": 1, "dqdd_dtau": 2}[block]
    cols = []
    for ll in range(len(x[v])):
        plus, minus = [a.copy() for a in x], [a.copy() for a in x]
        plus[v][ll] += h
        minus[v][ll] -= h
        if scheme == "central":
            cols.append((L.accelerations(*plus, params) - L.accelerations(*minus, params)) / (2 * h))
        else:
            cols.append((L.accelerations(*plus, params) - L.accelerations(*x, params)) / h)
    return np.column_stack(cols)


def angular(block, X, R):
    """The docstring's scaling: rows 3, 4 / R; columns 3, 4 * R except dqdd/dtau's."""
    X = np.array(X, float)
    X[3:5] = X[3:5] / R
    if block != "dqdd_dtau":
        X[:, 3:5] = X[:, 3:5] * R
    return X


SCALES = {"dqdd_dq": 9.81 / 2.0, "dqdd_dqd": math.sqrt(9.81 / 2.0),
          "dqdd_dtau": 1.0 / ((1.5 + 4 * 0.3) * 2.0 ** 2)}


# -- the measure ----------------------------------------------------------------------------------
def test_the_scales_are_the_documented_ones_of_the_robot():
    for b, s in SCALES.items():
        assert dd._scale(b, BIG) == pytest.approx(s, rel=1e-14), b
    wide = RobotParams("wide", R=3.0, M=1.5, m=0.3, r_m=1.1, r_p=1.6)
    assert dd._scale("dqdd_dtau", wide) == pytest.approx(1.0 / (2.7 * 9.0), rel=1e-14)


@pytest.mark.parametrize("block", dd.BLOCKS)
def test_angular_takes_x_and_y_in_shell_radii(block):
    """An integer array (a submission's zeros, say) is measured as floats."""
    n = dd.SHAPES[block][1]
    X = np.arange(9 * n).reshape(9, n)
    got = dd._angular(block, X, BIG)
    assert got.dtype == float
    np.testing.assert_array_equal(got, angular(block, X, 2.0))
    np.testing.assert_array_equal(X, np.arange(9 * n).reshape(9, n))  # the input untouched


@pytest.mark.parametrize("block, at", [("dqdd_dq", (3, 4)), ("dqdd_dqd", (0, 3)),
                                       ("dqdd_dtau", (4, 2)), ("dqdd_dq", (7, 1))])
def test_block_error_is_the_largest_angular_difference_over_the_scaled_largest_entry(block, at):
    n = dd.SHAPES[block][1]
    exact = np.linspace(-3.0, 5.0, 9 * n).reshape(9, n)
    got = exact.copy()
    got[at] += 0.25
    expected = (np.abs(angular(block, got, 2.0) - angular(block, exact, 2.0)).max()
                / (np.abs(angular(block, exact, 2.0)).max() + SCALES[block]))
    e, where = dd.block_error(block, got, exact, BIG)
    assert e == pytest.approx(expected, rel=1e-13) and where == at


def test_block_error_of_a_non_finite_entry_is_infinite_at_the_first_one():
    exact = np.ones((9, 9))
    got = exact.copy()
    got[2, 5], got[6, 7] = np.nan, np.inf
    assert dd.block_error("dqdd_dq", got, exact, BIG) == (math.inf, (2, 5))


def test_worst_names_the_first_configuration_of_equal_errors():
    exact = {b: np.ones(dd.SHAPES[b]) for b in dd.BLOCKS}
    off = {**exact, "dqdd_dqd": exact["dqdd_dqd"].copy()}
    off["dqdd_dqd"][1, 2] += 0.5
    e, k, b, at, per = dd.worst([exact, off, off], [exact] * 3, BIG)
    expected = 0.5 / (1.0 * 2.0 + SCALES["dqdd_dqd"])  # largest angular entry: R (columns 3, 4)
    assert (k, b, at) == (1, "dqdd_dqd", (1, 2)) and e == pytest.approx(expected, rel=1e-13)
    assert per == {"dqdd_dq": 0.0, "dqdd_dqd": e, "dqdd_dtau": 0.0}


def test_reference_blocks_carry_the_accelerations():
    q, qd, tau = _state()
    r = dd.reference_blocks(q, qd, tau, BIG)
    mine = kkt(q, qd, tau, BIG)
    np.testing.assert_allclose(r["qdd"], L.accelerations(q, qd, tau, BIG), rtol=0, atol=1e-12)
    for b in dd.BLOCKS:
        np.testing.assert_allclose(r[b], mine[b], rtol=0, atol=1e-10 * np.abs(mine[b]).max())


# -- the hypotheses -------------------------------------------------------------------------------
@pytest.mark.parametrize("term", ["dh_dq", "dM_dq", "dh_dqd", "constraint"])
def test_a_dropped_term_is_the_kkt_derivatives_without_it(term):
    q, qd, tau = _state()
    h = dd._dropped(term, BIG)
    assert (h.name, h.extras) == ("dropped_term", {"term": term})
    assert h.text == "dropped term: " + dd.DROPPED[term]
    got = h.value(q, qd, tau, None)
    mine = kkt(q, qd, tau, BIG, drop=term)
    assert set(got) == {"dqdd_dq", "dqdd_dqd"}
    for b in got:
        np.testing.assert_allclose(got[b], mine[b], rtol=0, atol=1e-10 * np.abs(mine[b]).max())
    # and the term matters: leaving it out changes a block by far more than rounding
    full = kkt(q, qd, tau, BIG)
    assert max(np.abs(got[b] - full[b]).max() for b in got) > 1e-3


def test_unprojected_is_the_free_dynamics_differentiated():
    q, qd, tau = _state()
    h = dd._unprojected(BIG)
    got = h.value(q, qd, tau, None)
    t = D.terms(q, qd, BIG)
    F = np.concatenate([[0, 0, 0], -0.3 * qd[3:5], tau - 0.2 * qd[5:]])
    qdd = np.linalg.solve(t.M, F - t.h)
    Mi = np.linalg.inv(t.M)
    dF_dqd = -np.diag([0, 0, 0, 0.3, 0.3, 0.2, 0.2, 0.2, 0.2])
    mine = {"dqdd_dq": -Mi @ (np.einsum("kjl,j->kl", t.dM, qdd) + t.dh_dq),
            "dqdd_dqd": Mi @ (dF_dqd - t.dh_dqd), "dqdd_dtau": Mi[:, 5:]}
    for b in dd.BLOCKS:
        np.testing.assert_allclose(got[b], mine[b], rtol=0, atol=1e-10 * np.abs(mine[b]).max())
    assert h.name == "unprojected"
    assert h.text.startswith("constraint projection missing: the derivatives are those of the "
                             "unconstrained dynamics qdd = M^-1 (F - h) (the robot without the "
                             "ground: crossval.lagrangian.derivatives."
                             "free_acceleration_derivatives); differentiate the KKT system "
                             "[[M, -A^T], [A, 0]] [qdd; lambda] = [F - h; -Adot qd] instead")
    assert h.text.endswith("instead")


def test_transposed_names_its_blocks_in_the_text_and_extras():
    one, both = dd._transposed(("dqdd_dqd",)), dd._transposed(("dqdd_dq", "dqdd_dqd"))
    assert one.text.startswith("transposed: dqdd/dqd is the transpose of the reference's; ")
    assert both.text.startswith("transposed: dqdd/dq and dqdd/dqd are the transpose of the "
                                "reference's; ")
    assert one.extras == {"blocks": ["dqdd_dqd"]}
    assert both.extras == {"blocks": ["dqdd_dq", "dqdd_dqd"]}
    ex = {"dqdd_dq": np.arange(81.0).reshape(9, 9), "dqdd_dqd": np.arange(81.0).reshape(9, 9) + 1}
    v = both.value(None, None, None, ex)
    np.testing.assert_array_equal(v["dqdd_dq"], ex["dqdd_dq"].T)
    np.testing.assert_array_equal(v["dqdd_dqd"], ex["dqdd_dqd"].T)


def test_the_listed_hypotheses_in_order():
    hs = dd.hypotheses(BIG)
    assert [h.name for h in hs] == (["transposed"] * 3 + ["unprojected"] + ["dropped_term"] * 4
                                    + ["velocity_map_derivative"] * 3)
    assert [h.extras.get("blocks") for h in hs[:3]] == [["dqdd_dq"], ["dqdd_dqd"],
                                                         ["dqdd_dq", "dqdd_dqd"]]
    assert [h.extras["term"] for h in hs[4:8]] == ["dh_dq", "dM_dq", "dh_dqd", "constraint"]


# -- finite differences and the fitted step -------------------------------------------------------
@pytest.mark.parametrize("block", dd.BLOCKS)
def test_finite_difference_is_central_by_default_and_forward_on_request(block):
    q, qd, tau = _state()
    central = dd.finite_difference(block, q, qd, tau, 1e-3, params=BIG)
    forward = dd.finite_difference(block, q, qd, tau, 1e-3, "forward", BIG)
    np.testing.assert_allclose(central, differences(block, q, qd, tau, 1e-3, "central", BIG),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(forward, differences(block, q, qd, tau, 1e-3, "forward", BIG),
                               rtol=0, atol=1e-12)


def test_fit_step_recovers_a_forward_step_to_first_order():
    """Forward differences at h = 2e-2 (truncation O(h)): the fit from h0 = 1e-3 is h."""
    q, qd, tau = _state()
    r = dd.reference_blocks(q, qd, tau, BIG)
    v = {**r, "dqdd_dqd": differences("dqdd_dqd", q, qd, tau, 2e-2, "forward", BIG)}
    h = dd.fit_step("dqdd_dqd", [v], [r], [(q, qd, tau)], "forward", BIG)
    assert h == pytest.approx(2e-2, rel=1e-6)


def test_fit_step_stops_at_its_start_when_that_is_the_fixed_point(monkeypatch):
    """A submission that is the reference's differences at h0 is fitted in one evaluation."""
    q, qd, tau = _state()
    r = dd.reference_blocks(q, qd, tau, BIG)
    v = {**r, "dqdd_dq": dd.finite_difference("dqdd_dq", q, qd, tau, 1e-3, "central", BIG)}
    calls = []
    real = dd.finite_difference

    def counted(*a, **k):
        calls.append(a[0])
        return real(*a, **k)

    monkeypatch.setattr(dd, "finite_difference", counted)
    assert dd.fit_step("dqdd_dq", [v], [r], [(q, qd, tau)], "central", BIG) == 1e-3
    assert calls == ["dqdd_dq"]


def test_fit_step_without_a_difference_to_fit_is_none():
    """References that equal the differences at h0: no truncation to measure against."""
    q, qd, tau = _state()
    fd = dd.finite_difference("dqdd_dq", q, qd, tau, 1e-3, "central", BIG)
    r = {"dqdd_dq": fd}
    v = {"dqdd_dq": fd + 1e-3}
    assert dd.fit_step("dqdd_dq", [v], [r], [(q, qd, tau)], "central", BIG) is None


def test_fit_step_rejects_a_step_of_one_or_more():
    """e = k d(h0) gives h0 sqrt(k) after one central iteration: 1.5 is out of range."""
    q, qd, tau = _state()
    r = dd.reference_blocks(q, qd, tau, BIG)
    d = dd.finite_difference("dqdd_dq", q, qd, tau, 1e-3, "central", BIG) - r["dqdd_dq"]
    v = {**r, "dqdd_dq": r["dqdd_dq"] + 1500.0 ** 2 * d}
    assert dd.fit_step("dqdd_dq", [v], [r], [(q, qd, tau)], "central", BIG,
                       iterations=1) is None
    v = {**r, "dqdd_dq": r["dqdd_dq"] + 500.0 ** 2 * d}
    assert dd.fit_step("dqdd_dq", [v], [r], [(q, qd, tau)], "central", BIG,
                       iterations=1) == pytest.approx(0.5, rel=1e-9)


# -- the match and the diagnosis ------------------------------------------------------------------
@pytest.mark.parametrize("e, err_ref, bound, named", [
    (0.5, 100.0, 0.5, True),     # at the bound: within it
    (0.6, 100.0, 0.5, False),    # over the bound, though far closer than the reference
    (0.05, 10.0, 1.0, True),     # 200 times closer
    (0.01, 1.0, 1.0, False),     # exactly 100 times closer: not more
    (0.5, 1.0, 1.0, False),      # within the bound but only twice closer
])
def test_match_needs_the_bound_and_a_hundred_times_closer(e, err_ref, bound, named):
    got = dd._match(lambda v, h: e, None, None, err_ref, bound)
    assert got == (e if named else None)


def test_match_of_a_failing_hypothesis_is_none():
    def boom(v, h):
        raise FloatingPointError("a hypothesis failing at a state")
    assert dd._match(boom, None, None, 1.0, 1.0) is None


# -- the diagnosis of planted submissions ---------------------------------------------------------
def _one_state():
    q, qd, tau = _state()
    return [(q, qd, tau)], [dd.reference_blocks(q, qd, tau, BIG)]


def _diagnose(values, refs, states, tol=TOL, bound=BOUND):
    err = max(_measure(v, r) for v, r in zip(values, refs))
    return dd.diagnose_acceleration(values, refs, states, err, bound=bound, check_tol=tol,
                                    params=BIG), err


def _measure(v, r, blocks=dd.BLOCKS):
    """The docstring's measure, worked with the test's own scaling (R = 2)."""
    return max(np.abs(angular(b, v[b], 2.0) - angular(b, r[b], 2.0)).max()
               / (np.abs(angular(b, r[b], 2.0)).max() + SCALES[b]) for b in blocks)


def _planted(states, refs, scheme, h, blocks):
    return [{**r, **{b: differences(b, *s, h, scheme, BIG) for b in blocks}}
            for s, r in zip(states, refs)]


def test_a_central_step_too_large_is_fitted_and_named():
    """Central differences at h = 1e-2 (dqdd/dqd's are exact: qdd is quadratic in qd)."""
    states, refs = _one_state()
    d, err = _diagnose(_planted(states, refs, "central", 1e-2, ["dqdd_dq"]), refs, states)
    (found,) = d.diagnoses
    assert found["name"] == "fd_step_too_large" and found["scheme"] == "central"
    assert list(found["steps"]) == ["dqdd_dq"]
    assert found["steps"]["dqdd_dq"] == pytest.approx(1e-2, rel=1e-6)
    assert 0 <= found["residual"] <= BOUND and found["residual"] < 1e-2 * err
    assert ("truncation error of central differences (dqdd/dq h = 0.01; fitted" in found["text"])
    assert found["text"].endswith("use a step near 6e-06 (eps^(1/3)) or exact derivatives")
    assert str(d) == found["text"]


@pytest.mark.parametrize("blocks", [["dqdd_dq"], ["dqdd_dq", "dqdd_dqd"]])
def test_a_forward_step_too_large_is_named_after_the_central_fit_fails(blocks):
    """Forward differences at h = 1e-3: the central fit fails (dqdd/dqd) or its differences
    do not match (dqdd/dq alone), the forward one names both steps."""
    states, refs = _one_state()
    d, _ = _diagnose(_planted(states, refs, "forward", 1e-3, blocks), refs, states)
    (found,) = d.diagnoses
    assert found["name"] == "fd_step_too_large" and found["scheme"] == "forward"
    assert list(found["steps"]) == blocks
    for b in blocks:
        assert found["steps"][b] == pytest.approx(1e-3, rel=1e-6)
    what = ", ".join(f"{b.replace('dqdd_', 'dqdd/')} h = 0.001" for b in blocks)
    assert f"truncation error of forward differences ({what}; fitted" in found["text"]
    assert found["text"].endswith("use a step near 1e-08 (sqrt(eps)) or exact derivatives")
    assert "residual" in found


def test_the_failing_blocks_are_those_above_the_tolerance_by_the_robots_measure():
    """Forward differences at 1e-3 in dqdd/dq and dqdd/dqd, both off by more than 2.2e-4 in
    this robot's shell radii (x, y lengths over R = 2), though by less at R = 1."""
    states, refs = _one_state()
    values = _planted(states, refs, "forward", 1e-3, ["dqdd_dq", "dqdd_dqd"])
    tol = 2.2e-4
    for b in ("dqdd_dq", "dqdd_dqd"):
        assert _measure(values[0], refs[0], [b]) > tol
        unscaled = (np.abs(values[0][b] - refs[0][b]).max()
                    / (np.abs(refs[0][b]).max() + {"dqdd_dq": 9.81,
                                                   "dqdd_dqd": math.sqrt(9.81)}[b]))
        assert unscaled < tol
    d, _ = _diagnose(values, refs, states, tol=tol)
    assert [x["name"] for x in d.diagnoses] == ["fd_step_too_large"]
    assert list(d.diagnoses[0]["steps"]) == ["dqdd_dq", "dqdd_dqd"]


def test_a_block_at_the_tolerance_is_not_failing():
    """The step-too-large submission with the tolerance at its own error: nothing is above it
    (not a failing block, no entry off)."""
    states, refs = _one_state()
    values = _planted(states, refs, "central", 1e-2, ["dqdd_dq"])
    tol = dd.worst(values, refs, BIG)[4]["dqdd_dq"]
    d, _ = _diagnose(values, refs, states, tol=tol)
    assert d.diagnoses == []
    assert str(d) == ("no recognised pattern; error structure: no single entry off by more "
                      "than the bound")


def test_dtau_at_the_tolerance_still_lets_the_step_be_fitted():
    """dqdd/dtau off by exactly the tolerance is not failing: the step is still fitted."""
    states, refs = _one_state()
    values = _planted(states, refs, "central", 1e-2, ["dqdd_dq"])
    values[0]["dqdd_dtau"] = refs[0]["dqdd_dtau"].copy()
    values[0]["dqdd_dtau"][0, 0] += 1e-9
    tol = dd.worst(values, refs, BIG)[4]["dqdd_dtau"]
    assert 1e-12 < tol < 1e-8
    d, _ = _diagnose(values, refs, states, tol=tol)
    assert [x["name"] for x in d.diagnoses] == ["fd_step_too_large"]


def test_a_step_too_large_with_dtau_failing_is_not_named_noise():
    """dqdd/dtau off too (a structured error, 5 % of dqdd/dq's): no step is fitted as too
    large (differences in tau have no truncation to fit), and the truncation pattern of
    dqdd/dq explains more than half the error, so it is not rounding noise either."""
    states, refs = _one_state()
    values = _planted(states, refs, "central", 1e-2, ["dqdd_dq"])
    err_dq = _measure(values[0], refs[0], ["dqdd_dq"])
    values[0]["dqdd_dtau"] = refs[0]["dqdd_dtau"].copy()
    values[0]["dqdd_dtau"][2, 1] += 5e-2 * err_dq * (np.abs(refs[0]["dqdd_dtau"]).max()
                                                     + SCALES["dqdd_dtau"])
    d, _ = _diagnose(values, refs, states)
    assert d.diagnoses == [] and str(d).startswith("no recognised pattern; error structure: ")
    assert set(d.error_structure) == {"dqdd_dq", "dqdd_dtau"}
    assert d.error_structure["dqdd_dtau"] == {"rows_off": [2], "columns_off": [1]}


def test_a_step_too_small_is_rounding_noise_of_its_size():
    """Central differences at h = 1e-13 of this robot's accelerations, every block."""
    states, refs = _one_state()
    d, err = _diagnose(_planted(states, refs, "central", 1e-13, dd.BLOCKS), refs, states)
    (found,) = d.diagnoses
    assert found["name"] == "fd_step_too_small" and found["residual"] == err
    assert 1e-14 <= found["step"] <= 1e-12 and found["signature"]["step"] == found["step"]
    assert found["text"].endswith("use a step near 6e-06 (central, eps^(1/3)) or exact "
                                  "derivatives")


def test_noise_at_the_tolerance_is_not_failing():
    """The step-too-small submission with the tolerance at its largest block error."""
    states, refs = _one_state()
    values = _planted(states, refs, "central", 1e-13, dd.BLOCKS)
    tol = max(dd.worst(values, refs, BIG)[4].values())
    d, _ = _diagnose(values, refs, states, tol=tol)
    assert d.diagnoses == []


def test_an_unlisted_error_gets_the_structure_by_the_robots_measure():
    """One entry of column x off: measured times R = 2 it is off, by R = 1's measure not."""
    states, refs = _one_state()
    values = [{**refs[0], "dqdd_dq": refs[0]["dqdd_dq"].copy()}]
    values[0]["dqdd_dq"][0, 3] += 0.05
    mine = _measure(values[0], refs[0])
    at_one = 0.05 / (np.abs(refs[0]["dqdd_dq"]).max() + 9.81)
    assert mine > 1.5 * at_one
    d, _ = _diagnose(values, refs, states, tol=math.sqrt(mine * at_one))
    assert d.diagnoses == []
    assert d.error_structure == {"dqdd_dq": {"rows_off": [0], "columns_off": [3]}}
    assert str(d) == (f"no recognised pattern; error structure: dqdd/dq rows "
                      f"{ref.COORDINATES[0]}, columns {ref.COORDINATES[3]}")


def _hypothesis(name, change, extras=None):
    def value(q, qd, tau, ex):
        if change is None:
            raise np.linalg.LinAlgError("singular at this state")
        return {"dqdd_dq": change(ex["dqdd_dq"])}
    return dd.DerivativeHypothesis(name, f"{name} text", value, extras or {})


def test_hypotheses_within_the_bound_of_one_named_are_its_equivalents(monkeypatch):
    """A failing hypothesis is skipped; one matching the named one within the bound is listed
    as its equivalent; one matching the submission but not the named one is named too."""
    states, refs = _one_state()
    values = [{**refs[0], "dqdd_dq": refs[0]["dqdd_dq"] + 0.3}]
    scale = np.abs(angular("dqdd_dq", values[0]["dqdd_dq"], 2.0)).max() + SCALES["dqdd_dq"]
    eta = 0.6e-6 * scale  # entry (1, 1): neither row nor column scaled

    def at11(delta):
        def change(ex):
            out = ex + 0.3
            out[1, 1] += delta
            return out
        return change

    monkeypatch.setattr(dd, "hypotheses", lambda params: [
        _hypothesis("fails", None), _hypothesis("first", at11(eta)),
        _hypothesis("second", at11(eta), {"k": 2}), _hypothesis("third", at11(0.9 * eta)),
        _hypothesis("fourth", at11(-eta))])
    d, err = _diagnose(values, refs, states)
    first, fourth = d.diagnoses
    hv = values[0]["dqdd_dq"].copy()
    hv[1, 1] += eta
    r1 = eta / (np.abs(angular("dqdd_dq", hv, 2.0)).max() + SCALES["dqdd_dq"])
    assert first["name"] == "first" and fourth["name"] == "fourth"
    assert [e["name"] for e in first["equivalent"]] == ["second", "third"]
    assert first["equivalent"][0]["k"] == 2
    assert all("text" not in e and "residual" in e for e in first["equivalent"])
    assert first["text"] == ("first text (equally: second, the same derivatives for this robot)"
                             " (equally: third, the same derivatives for this robot)")
    assert str(d) == first["text"] + " | fourth text"
    assert first["residual"] == pytest.approx(r1, rel=1e-9)


def test_hypotheses_equal_to_the_named_one_are_equivalent_at_a_bound_of_zero(monkeypatch):
    states, refs = _one_state()
    values = [{**refs[0], "dqdd_dq": refs[0]["dqdd_dq"] * 2.0}]
    monkeypatch.setattr(dd, "hypotheses", lambda params: [
        _hypothesis("one", lambda ex: ex * 2.0), _hypothesis("two", lambda ex: ex * 2.0)])
    d, _ = _diagnose(values, refs, states, bound=0.0)
    (one,) = d.diagnoses
    assert one["residual"] == 0.0 and [e["name"] for e in one["equivalent"]] == ["two"]


def test_a_named_hypothesis_is_not_also_a_finite_difference_step(monkeypatch):
    """A listed mistake that matches is the diagnosis, though differences would match too."""
    states, refs = _one_state()
    values = _planted(states, refs, "central", 1e-2, ["dqdd_dq"])
    monkeypatch.setattr(dd, "hypotheses", lambda params: [
        _hypothesis("planted", lambda ex: values[0]["dqdd_dq"].copy())])
    d, _ = _diagnose(values, refs, states)
    assert [x["name"] for x in d.diagnoses] == ["planted"]
