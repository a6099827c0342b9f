"""The oracle names the mistake a failing check shows (crossval/grading/diagnose.py,
diagnose_search.py): each fake of tests/oracle_fakes.py.DIAGNOSES plants one mistake in the
exact Lagrangian and must get exactly its diagnosis (name and parameters) and no other; the
correct model gets none; ambiguity names every explanation; an unexplained error gets its
structure."""

from __future__ import annotations

import time

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.families.matrices import oracle as matrices_oracle
from crossval.families.scenarios import oracle as scenarios_oracle
from crossval.grading import reference as ref
from crossval.oracle import checks
from crossval.oracle.adapters import LagrangianImplementation
from tests import oracle_fakes as fakes

QUICK = ref.configurations(quick=True)
KINDS = ("mass_matrix", "bias", "gravity", "energy", "constraint")


def _value(impl, kind, c):
    fn = getattr(impl, matrices_oracle.SPECS[kind].method)
    q, qd = np.array(c.q), np.array(c.qd)
    return fn(q, qd) if kind in ("bias", "energy") else fn(q)


def _configs(impl, configs=QUICK):
    """The configurations the fake can evaluate (a model reading x as theta is at gimbal lock
    where x = 0, as the oracle would report)."""
    out = []
    for c in configs:
        try:
            impl.mass_matrix(np.array(c.q))
            out.append(c)
        except Exception:
            pass
    assert len(out) >= 6
    return out


def _check(impl, kind, configs=QUICK):
    cfg = _configs(impl, configs)
    return matrices_oracle.matrix_check(kind, [_value(impl, kind, c) for c in cfg], cfg)


CASES = [(f, k) for f, by_kind in fakes.DIAGNOSES.items() for k in by_kind]


@pytest.mark.parametrize("fake,kind", CASES)
def test_fake_gets_exactly_its_diagnosis(fake, kind):
    name, extras = fakes.DIAGNOSES[fake][kind]
    chk = _check(getattr(fakes, fake)(), kind)
    assert chk.status == "fail"
    got = chk.details["diagnoses"]
    assert [d["name"] for d in got] == [name], chk.diagnosis
    (d,) = got
    assert d["text"] == chk.diagnosis and d["residual"] <= 1e-6
    assert "error_structure" not in chk.details
    for key, want in extras.items():
        if key == "fitted":
            assert d[key] == pytest.approx(want, rel=1e-6)
        else:
            assert d[key] == want, (key, d)


def test_other_checks_of_the_fakes_pass():
    """A fake's mistake shows only where DIAGNOSES says (e.g. G has no x component: a flipped
    x axis leaves it right)."""
    for fake in ("FlippedXModel", "GravitySignModel", "GravityMissingModel", "WrongGModel"):
        impl = getattr(fakes, fake)()
        expected = fakes.DIAGNOSES.get(fake, {"bias": 1, "gravity": 1, "energy": 1})
        for kind in KINDS:
            assert (_check(impl, kind).status == "fail") == (kind in expected), (fake, kind)


def test_the_drake_order_is_named_as_such():
    chk = _check(fakes.DrakeOrderModel(), "mass_matrix")
    assert "[x, y, phi, theta, psi, a1..a4]" in chk.diagnosis and "Drake" in chk.diagnosis
    assert chk.details["diagnoses"][0]["order"][:3] == ["x", "y", "phi"]


def test_a_scrambled_gravity_is_found_up_to_what_g_cannot_tell():
    """G_phi = G_x = G_y = 0 and G depends on neither: the slots of phi, x, y are
    interchangeable; every other slot is the planted one."""
    chk = _check(fakes.ScrambledCoordinatesModel(), "gravity")
    (d,) = chk.details["diagnoses"]
    assert d["name"] == "permuted_coordinates" and d["equivalent_permutations"] == 6
    planted = fakes.ScrambledCoordinatesModel.PERM
    for k, j in enumerate(planted):
        if j in (0, 3, 4):
            assert d["permutation"][k] in (0, 3, 4)
        else:
            assert d["permutation"][k] == j


def test_a_general_output_order_is_a_block_layout():
    perm = [2, 0, 1, 4, 3, 8, 5, 6, 7]
    values = [L.mass_matrix(c.q)[np.ix_(perm, perm)] for c in QUICK]
    chk = matrices_oracle.matrix_check("mass_matrix", values, QUICK)
    (d,) = chk.details["diagnoses"]
    assert d["name"] == "block_layout" and d["permutation"] == perm
    assert "[psi, phi, theta, y, x, a4, a1, a2, a3]" in chk.diagnosis


@pytest.mark.parametrize("kind", KINDS)
def test_the_correct_model_gets_no_diagnosis(kind):
    chk = _check(LagrangianImplementation(), kind)
    assert chk.status == "pass" and chk.diagnosis == "" and "diagnoses" not in chk.details


def test_two_explanations_are_both_named_with_their_residuals():
    """G is m g r_p times a function of the orientation (the motor axes sum to zero, so r_m
    drops out): a wrong g is also a wrong m or r_p; the bias (V depends on m and r_p, not g)
    singles g out."""
    g = fakes.WrongGModel().params.g
    chk = _check(fakes.WrongGModel(), "gravity")
    got = {d["parameter"]: d for d in chk.details["diagnoses"]}
    assert [d["name"] for d in chk.details["diagnoses"]] == ["wrong_parameter"] * 3
    assert set(got) == {"m", "r_p", "g"}
    assert got["g"]["fitted"] == pytest.approx(g, rel=1e-9)
    assert got["m"]["fitted"] == pytest.approx(0.25 * g / 9.81, rel=1e-9)
    assert chk.diagnosis.count(" | ") == 2 and chk.diagnosis.count("(residual ") == 3
    bias = _check(fakes.WrongGModel(), "bias")
    assert [(d["name"], d["parameter"]) for d in bias.details["diagnoses"]] == \
        [("wrong_parameter", "g")]
    assert bias.details["diagnoses"][0]["fitted"] == pytest.approx(g, rel=1e-9)


def test_an_unrecognised_mistake_gets_its_error_structure():
    rng = np.random.default_rng(3)
    values = []
    for c in QUICK:
        M = L.mass_matrix(c.q)
        d = rng.normal() * 0.1
        M[1, 6] += d
        M[6, 1] += d
        values.append(M)
    chk = matrices_oracle.matrix_check("mass_matrix", values, QUICK)
    assert chk.status == "fail" and chk.details["diagnoses"] == []
    es = chk.details["error_structure"]
    assert es["entries_off"] == [[1, 6]] and es["rows_off"] == [1, 6] and es["pattern"] == ""
    assert chk.diagnosis == ("no recognised pattern; error structure: M rows/columns 1, 6 "
                             "(theta, a2) off: entries (1,6), not a constant factor or offset")
    assert "likely cause: no recognised pattern; error structure: M rows/columns 1, 6" in \
        checks.format_report(checks.Report("x", [chk]))


def test_a_constant_factor_on_some_rows_is_reported():
    values = []
    for c in QUICK:
        G = L.gravity(c.q)
        G[[2, 5, 6, 7]] *= 0.5
        values.append(G)
    chk = matrices_oracle.matrix_check("gravity", values, QUICK)
    assert chk.details["error_structure"]["entries_off"] == [2, 5, 6, 7]
    assert chk.diagnosis == ("no recognised pattern; error structure: G rows 2, 5..7 "
                             "(psi, a1, a2, a3) off by a constant factor 0.5")


def test_a_time_shift_is_fitted():
    chk = checks.run_check(fakes.TimeShiftModel(), "trajectory:paper_free", quick=True)
    assert chk.status == "fail"
    (d,) = chk.details["diagnoses"]
    assert d["name"] == "time_shift"
    assert d["shift_s"] == pytest.approx(fakes.TIME_SHIFT_S, abs=1e-6)
    assert "0.013 s" in chk.diagnosis


def test_an_unrecognised_trajectory_names_the_states():
    tr, n = ref.scenario_reference("paper_free", quick=True)
    Q = tr.q[:n].copy()
    Q[:, 6] += 0.02 * np.arange(n) / n  # a2 drifts
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t[:n], Q, None, tr, n)
    assert chk.status == "fail" and chk.details["diagnoses"] == []
    assert chk.details["error_structure"]["states_off"] == ["a2"]
    assert chk.diagnosis.startswith("no recognised pattern; error structure: states a2 (max")
    # "from t =": the first sample above the tolerance named with it (the larger of the tier's
    # bound and a thousandth of the worst error: the drift 0.02 k / n first exceeds it at k = 1)
    st = chk.details["error_structure"]["states"]["a2"]
    tol = max(1e-7, 1e-3 * chk.value)
    assert st["first_above_s"] == tr.t[1] and st["max_error"] == pytest.approx(0.02 * (n - 1) / n)
    assert f"(max {st['max_error']:.2g}; above {tol:.2g} from t = {tr.t[1]:.3g} s" in chk.diagnosis


def test_a_failing_matrix_diagnosis_is_fast_on_all_configurations():
    cfg = _configs(fakes.DrakeOrderModel(), ref.configurations())
    for kind in ("mass_matrix", "gravity", "bias"):
        values = [_value(fakes.DrakeOrderModel(), kind, c) for c in cfg]
        t0 = time.perf_counter()
        chk = matrices_oracle.matrix_check(kind, values, cfg)
        assert chk.details["diagnoses"][0]["name"] == "permuted_coordinates"
        assert time.perf_counter() - t0 < 4.0, kind  # ~0.2-0.5 s measured; 2 cores busy


# -- floating-base conversions of real engines' own matrices -------------------------------------
class _EngineMatrices:
    """An engine's paper-coordinate matrices (a submission wrapping a library)."""

    def __init__(self, eng):
        self.eng = eng

    def mass_matrix(self, q):
        return self.eng.mass_matrix(q)

    def bias(self, q, qd):
        return self.eng.bias(q, qd)

    def gravity(self, q):
        return self.eng.gravity(q)


def _names(chk) -> list[tuple]:
    return [(d["name"], {k: d[k] for k in ("representation", "library", "mapped_as") if k in d})
            for d in chk.details.get("diagnoses", [])]


def test_the_bias_without_the_velocity_maps_derivative_is_named():
    """MuJoCo's bias mapped to paper coordinates without T^T M Tdot qd (the planted adapter
    of the mutation score, crossval.engines.adapter_mutants): "velocity_map_derivative" for
    the free joint's representation (MuJoCo's), and the mass matrix is right."""
    from crossval.engines.adapter_mutants import mutant
    from crossval.foundations.params import PAPER

    impl = _EngineMatrices(mutant("missing_coriolis", PAPER))
    assert matrices_oracle.run_matrix_check(impl, "mass_matrix", quick=True).passed
    chk = matrices_oracle.run_matrix_check(impl, "bias", quick=True)
    assert not chk.passed
    assert ("velocity_map_derivative", {"representation": "free_joint"}) in _names(chk)
    assert "the velocity map's time derivative is missing from the bias" in chk.diagnosis


def _mapped(M_lib, q, angular: str, linear_in_body: bool):
    """T^T M_lib T with T: qd -> [v, omega, a_d], omega by E_W ("world") or E_B ("body"), v the
    centre's velocity (xd, yd, 0), in the world frame or (linear_in_body) the body frame."""
    from crossval.foundations import conventions as cv

    T = np.zeros((10, 9))
    T[0, 3] = T[1, 4] = 1.0
    if linear_in_body:
        T[0:3] = cv.euler_zxz_to_matrix(*q[:3]).T @ T[0:3]
    T[3:6, 0:3] = (cv.euler_rates_to_world_omega_matrix(q[0], q[1]) if angular == "world"
                   else cv.euler_rates_to_body_omega_matrix(q[1], q[2]))
    T[6:, 5:] = np.eye(4)
    return T.T @ M_lib @ T


def test_a_body_fixed_base_mapped_as_mixed_is_named():
    """Pinocchio's free-flyer M ([B_v, B_omega], body-fixed) mapped with the mixed map
    ([W_v, W_omega]): "velocity_representation", library body, mapped as mixed."""
    from crossval.engines import get_engine

    pin = get_engine("pinocchio")

    class Mixed:
        def mass_matrix(self, q):
            q = np.asarray(q, float)
            return _mapped(pin.floating_mass_matrix(q), q, "world", linear_in_body=False)

    # the body-fixed map itself gives the paper M (the fake's conversion is right otherwise)
    q = np.array(QUICK[0].q)
    assert np.max(np.abs(_mapped(pin.floating_mass_matrix(q), q, "body", True)
                         - L.mass_matrix(q))) < 1e-12
    chk = matrices_oracle.run_matrix_check(Mixed(), "mass_matrix", quick=True)
    assert ("velocity_representation", {"library": "body", "mapped_as": "mixed"}) in _names(chk)


def test_a_world_angular_velocity_mapped_with_the_body_euler_map_is_named():
    """The opposite of omega_frame: a base whose angular velocity is the world one (MuJoCo's M
    rotated to [W_v, W_omega]) mapped with E_B: library mixed, mapped as a free joint's."""
    from crossval.engines import get_engine
    from crossval.foundations import conventions as cv

    mj = get_engine("mujoco")

    class BodyMap:
        def mass_matrix(self, q):
            q = np.asarray(q, float)
            D = np.eye(10)
            D[3:6, 3:6] = cv.euler_zxz_to_matrix(*q[:3]).T  # B_omega = W_R_B^T W_omega
            return _mapped(D.T @ mj.floating_mass_matrix(q) @ D, q, "body", False)

    chk = matrices_oracle.run_matrix_check(BodyMap(), "mass_matrix", quick=True)
    assert ("velocity_representation", {"library": "mixed", "mapped_as": "free_joint"}) in _names(chk)
