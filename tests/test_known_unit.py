"""Unit tests of the known-answer measurements (crossval.known.cases) on synthetic trajectories
whose answers are known exactly: seconds, no engine (the mutation run's selection)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from crossval import lagrangian
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER
from crossval.known import cases


def _traj(t, q, qd, slip=None):
    return SimpleNamespace(t=t, q=q, qd=qd, height=None,
                           constraint_residual=np.zeros(len(t)) if slip is None else slip)


def _straight(v0=1.0, wobble=0.0, speed_error=0.0, n=101):
    s = cases.setup("straight_line", PAPER, "exact")
    q0, qd0 = s.runs[0]
    t = np.linspace(0.0, s.t_end, n)
    q = np.tile(q0, (n, 1))
    qd = np.tile(qd0, (n, 1))
    q[:, 3] = (v0 + speed_error) * t
    q[:, 4] = wobble * np.sin(3 * t)
    q[:, 2] = q0[2] - (v0 + speed_error) * t  # psi_dot = -v0 at the paper pose
    qd[:, 3] = v0 + speed_error
    return s, _traj(t, q, qd)


def test_straight_line_measure_is_zero_on_the_exact_motion_and_sees_errors():
    s, tr = _straight()
    measured, err = cases.measure(s, [tr], PAPER)
    assert err <= 1e-15 and measured["path_error"] <= 1e-15
    assert measured["speed"] == pytest.approx(1.0, rel=1e-15)
    s, tr = _straight(wobble=1e-3)
    measured, err = cases.measure(s, [tr], PAPER)
    assert measured["y_max"] == pytest.approx(1e-3 * np.max(np.abs(np.sin(3 * tr.t))), rel=1e-12)
    assert err == pytest.approx(measured["path_error"]) and 9e-4 < err < 1.1e-3
    s, tr = _straight(speed_error=2e-6)
    measured, err = cases.measure(s, [tr], PAPER)
    # x drifts by 2e-6 t (path error 2e-6 at t_end = 1 s, per v0 t_end = 1) and the spin is
    # still the nominal one (psi_dot from the setup), so the error is the path's
    assert measured["path_error"] == pytest.approx(2e-6, rel=1e-6)
    assert err >= measured["omega_error"]


def test_rocking_frequency_of_a_sine():
    t = np.linspace(0.0, 2.0, 401)
    omega = 2.3
    tr = _traj(t, np.c_[np.zeros((401, 4)), 1e-3 * np.sin(omega * t), np.zeros((401, 4))],
               np.zeros((401, 9)))
    assert cases.rocking_frequency(tr, omega) == pytest.approx(omega, rel=1e-10)
    assert cases.rocking_frequency(tr, 1.1 * omega) == pytest.approx(omega, rel=1e-10)
    # measured from y - y(0): an offset start is not a crossing
    tr.q[:, 4] += 5.0
    assert cases.rocking_frequency(tr, omega) == pytest.approx(omega, rel=1e-10)
    # before the first crossing: NaN
    short = _traj(t[:50], tr.q[:50], tr.qd[:50])
    assert math.isnan(cases.rocking_frequency(short, omega))


def test_rocking_extrapolation_combines_two_amplitudes():
    s = cases.setup("rocking_1", PAPER, "exact")
    w = s.expected["omega"]
    t = np.linspace(0.0, s.t_end, s.n_samples)

    def tr(omega):
        q = np.zeros((len(t), 9))
        q[:, 4] = np.sin(omega * t)
        return _traj(t, q, np.zeros_like(q))

    c = 1e-6  # omega(A) = w (1 - c) at A, w (1 - c / 4) at A / 2
    measured, err = cases.measure(s, [tr(w * (1 - c)), tr(w * (1 - c / 4))], PAPER)
    assert err <= 1e-12 and measured["omega"] == pytest.approx(w, rel=1e-12)
    measured, err = cases.measure(s, [tr(w * (1 + 1e-4)), tr(w * (1 + 1e-4))], PAPER)
    assert err == pytest.approx(1e-4, rel=1e-6)


def test_slope_fit_recovers_the_acceleration():
    s = cases.setup("slope", PAPER, "exact")
    a = s.expected["acceleration"]
    t = np.linspace(0.0, 1.0, 101)
    q = np.zeros((101, 9))
    q[:, 3] = 0.3 + 0.5 * a * t**2
    measured, err = cases.measure(s, [_traj(t, q, np.zeros_like(q))], PAPER)
    assert err <= 1e-13 and measured["acceleration"] == pytest.approx(a, rel=1e-13)
    q[:, 3] = 0.5 * a * (1 + 3e-3) * t**2 + 0.1 * t
    measured, err = cases.measure(s, [_traj(t, q, np.zeros_like(q))], PAPER)
    assert err == pytest.approx(3e-3, rel=1e-9)


def test_sliding_measure_on_an_ideal_coulomb_slide():
    s = cases.setup("sliding", PAPER, "contact", friction=10.0)
    t = np.linspace(0.0, s.t_end, s.n_samples)
    v0, k = s.extra["v0"], s.extra["k"]
    t_star, v_star = s.expected["t_roll"], s.expected["v_roll"]
    slip = np.clip(v0 * (1 - t / t_star), 0.0, None)
    v = np.where(t < t_star, v0 - (v0 - v_star) * t / t_star, v_star)
    qd = np.zeros((len(t), 9))
    qd[:, 3] = v
    measured, err = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, slip)], PAPER)
    assert err <= 1e-12 and measured["t_roll"] == pytest.approx(t_star, rel=1e-12)
    assert measured["v_roll"] == pytest.approx(v0 / (1 + k), rel=1e-12)
    late = np.clip(v0 * (1 - t / (1.1 * t_star)), 0.0, None)
    _, err = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, late)], PAPER)
    assert err == pytest.approx(0.1, rel=1e-9)
    never = np.full(len(t), 0.1 * v0)  # no sliding part to fit: infinitely wrong
    measured, err = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, never)], PAPER)
    assert math.isinf(err) and math.isnan(measured["t_roll"])


def test_routh_measure_is_the_largest_relative_drift():
    s = cases.setup("routh", PAPER, "exact")
    tr = lagrangian.simulate(s.runs[0], 0.3, params=PAPER, n_samples=31, locked=True)
    measured, err = cases.measure(s, [tr], PAPER)
    assert err <= 1e-11 and err == max(measured.values())
    assert set(measured) == {"energy_drift", "jellett_drift", "routh_drift"}
    spun = SimpleNamespace(t=tr.t, q=tr.q, qd=tr.qd * np.linspace(1.0, 1.01, 31)[:, None],
                           height=None, constraint_residual=tr.constraint_residual)
    measured, err = cases.measure(s, [spun], PAPER)
    assert 1e-3 < measured["routh_drift"] < 2e-2 and err > 1e-3


def test_run_case_records_what_ran():
    r = cases.run_case("slope", "lagrangian", PAPER)
    assert r["model"] == "lagrangian" and r["kind"] == "exact" and r["case"] == "slope"
    assert r["settings"]["lock"] != "none"
    assert r["settings"]["gravity"] == pytest.approx(list(cases.setup("slope", PAPER,
                                                                      "exact").gravity))
    assert r["t_end"] == 1.0 and r["wall_time_s"] > 0


def test_applies():
    assert cases.applies("sliding", "contact") and not cases.applies("sliding", "exact")
    assert all(cases.applies(c, "exact") for c in cases.CASES if c != "sliding")
    assert all(cases.applies(c, "contact") for c in cases.CASES)


# -- offsets, scales and thresholds of the measurements (what a mutation of them would change) ----
def test_straight_line_measure_is_relative_to_the_start():
    s, tr = _straight()
    tr.q[:, 3] += 7.0  # started elsewhere on the ground: same motion
    tr.q[:, 4] += -3.0
    _, err = cases.measure(s, [tr], PAPER)
    assert err <= 1e-14
    tr.q[1:, 4] += 1e-4  # a lateral step after the start: seen, relative to v0 t_end (1 R)
    measured, err = cases.measure(s, [tr], PAPER)
    assert measured["path_error"] == pytest.approx(1e-4, rel=1e-9) and err == pytest.approx(1e-4)
    assert measured["y_max"] == pytest.approx(1e-4, rel=1e-9)  # from y(0), not from 0


def test_straight_line_omega_error_is_relative_to_the_nominal_spin():
    s, tr = _straight()
    tr.qd[:, 2] *= 1 + 3e-6  # psi_dot 3e-6 fast: the world spin about y 3e-6 off
    measured, err = cases.measure(s, [tr], PAPER)
    assert measured["omega_error"] == pytest.approx(3e-6, rel=1e-9)
    assert err == pytest.approx(3e-6, rel=1e-9)


def test_straight_line_errors_scale_with_the_robot():
    from crossval.foundations.params import load_params

    third = load_params("tests/data/third_robot.toml")  # R = 0.2 m
    s = cases.setup("straight_line", third, "exact")
    assert s.extra["v0"] == pytest.approx(0.2) and s.expected["omega_y"] == pytest.approx(1.0)
    tr = lagrangian.simulate(s.runs[0], s.t_end, params=third, n_samples=s.n_samples, locked=True)
    tr.q[-1, 4] += 2e-5  # 2e-5 m lateral miss at the end, per v0 t_end = 0.2 m
    measured, err = cases.measure(s, [tr], third)
    assert measured["path_error"] == pytest.approx(1e-4, rel=1e-6)


def test_rocking_crossings_after_the_start_only():
    t = np.linspace(0.0, 2.0, 401)
    q = np.zeros((401, 9))
    q[:, 4] = np.sin(2.0 * t)
    q[:, 4] -= q[0, 4]
    tr = _traj(t, q, np.zeros_like(q))
    # a wrong guess far below omega still measures the crossing, not t = 0
    assert cases.rocking_frequency(tr, 2.0) == pytest.approx(2.0, rel=1e-10)
    # crossings are taken after a quarter of the guessed half period only: a guess 6x too high
    # makes the early window tiny, still not t = 0
    assert cases.rocking_frequency(tr, 12.0) != pytest.approx(2.0, rel=1e-3)


def test_routh_scales_are_the_initial_kinetic_energy_and_integrals():
    from crossval.foundations.conventions import euler_rates_to_world_omega_matrix as E_W
    from crossval.foundations.conventions import euler_zxz_to_matrix as Rm

    s = cases.setup("routh", PAPER, "exact")
    tr = lagrangian.simulate(s.runs[0], 0.3, params=PAPER, n_samples=31, locked=True)
    ints = cases.routh_integrals(tr, s.body, PAPER, PAPER.g)
    q, qd = tr.q[0], tr.qd[0]
    Wr, wW = Rm(*q[:3]), E_W(q[0], q[1]) @ qd[:3]
    K0 = 0.5 * (Wr.T @ wW) @ s.body.inertia_com @ (Wr.T @ wW)
    tr2 = SimpleNamespace(t=tr.t, q=tr.q, qd=tr.qd.copy(), height=None,
                          constraint_residual=tr.constraint_residual)
    tr2.qd[-1] *= 1.001
    measured, err = cases.measure(s, [tr2], PAPER)
    ints2 = cases.routh_integrals(tr2, s.body, PAPER, PAPER.g)
    want = {"energy_drift": np.max(np.abs(ints2["energy"] - ints["energy"][0])) / K0,
            "jellett_drift": np.max(np.abs(ints2["jellett"] - ints["jellett"][0]))
            / abs(ints["jellett"][0]),
            "routh_drift": np.max(np.abs(ints2["routh"] - ints["routh"][0])) / abs(ints["routh"][0])}
    for k, v in want.items():
        assert measured[k] == pytest.approx(v, rel=1e-6), k
    assert err == max(want.values()) or err == pytest.approx(max(want.values()), rel=1e-6)
    # the energy at rest height uses the centre at R when the trajectory has no height column;
    # a height column shifts the potential by M_t g dh
    tr3 = SimpleNamespace(t=tr.t, q=tr.q, qd=tr.qd, height=np.full(31, PAPER.R + 0.01),
                          constraint_residual=tr.constraint_residual)
    e3 = cases.routh_integrals(tr3, s.body, PAPER, PAPER.g)["energy"]
    assert np.allclose(e3 - ints["energy"], s.body.mass * PAPER.g * 0.01, rtol=0, atol=1e-12)
    assert np.array_equal(cases.routh_integrals(tr3, s.body, PAPER, PAPER.g)["jellett"],
                          ints["jellett"])


def test_sliding_measure_thresholds():
    s = cases.setup("sliding", PAPER, "contact", friction=10.0)
    t = np.linspace(0.0, s.t_end, s.n_samples)
    v0, t_star, v_star = s.extra["v0"], s.expected["t_roll"], s.expected["v_roll"]
    slip = np.clip(v0 * (1 - t / t_star), 0.0, None)
    qd = np.zeros((len(t), 9))
    qd[:, 3] = np.where(t <= 1.5 * t_star, v0, v_star)  # the speed counted from 1.5 t* on
    qd[t > 2.5 * t_star, 3] = v_star  # (unchanged) and the same later
    measured, err = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, slip)], PAPER)
    assert measured["v_roll"] == pytest.approx(v_star, rel=1e-12) and err <= 1e-12
    qd[:, 4] = np.where(t > 1.5 * t_star, 1e-3 * v_star, 0.0)  # a sideways speed counts too
    measured, _ = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, slip)], PAPER)
    assert measured["v_roll"] == pytest.approx(v_star * math.hypot(1, 1e-3), rel=1e-12)
    # exactly three samples above 0.2 v0 still give a line; two do not
    for n_above, ok in ((3, True), (2, False)):
        few = np.where(np.arange(len(t)) < n_above, 0.9 * v0 - 0.01 * v0 * np.arange(len(t)), 0.0)
        m, e = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, few)], PAPER)
        assert math.isfinite(e) == ok and math.isnan(m["t_roll"]) != ok
    # a slip at exactly 0.2 v0 is not sliding
    flat = np.where(t < t_star, 0.2 * v0, 0.0)
    m, e = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, flat)], PAPER)
    assert math.isinf(e) and math.isnan(m["t_roll"]) and math.isnan(m["v_roll"])


def test_run_on_models_names_what_it_did_not_run():
    from crossval.engines.base import Capabilities

    plugin = SimpleNamespace(name="plugin", capabilities=Capabilities(exact_rolling=True))
    out = cases.run_on_models("slope", {"lagrangian": "lagrangian", "plugin": plugin}, PAPER)
    assert out["case"] == "slope" and list(out["models"]) == ["lagrangian"]
    assert out["models"]["lagrangian"]["error"] <= 1e-11
    assert out["formula"] == out["models"]["lagrangian"]["formula"]
    assert out["expected"] == cases.setup("slope", PAPER, "exact").expected
    assert out["not_applicable"] == {"plugin": "plugin's simulate has no locked= / gravity= "
                                               "(capabilities.locked_runs is False)"}
    out = cases.run_on_models("sliding", {"lagrangian": "lagrangian"}, PAPER)
    assert out["models"] == {} and "formula" not in out
    assert out["not_applicable"] == {"lagrangian": "applies to contact models only (lagrangian "
                                                   "is exact)"}


def test_body_of_each_case():
    from crossval.known import bodies

    assert cases.body_of("rocking_2", PAPER) is not None
    assert cases.body_of("rocking_1", PAPER).offset == bodies.offset_principal(PAPER)[0].offset
    assert cases.body_of("routh", PAPER) is bodies.routh_body(PAPER)
    for c in ("straight_line", "slope", "sliding"):
        assert cases.body_of(c, PAPER) is bodies.isotropic_centred(PAPER)
        assert cases.setup(c, PAPER, "contact", 10.0).body is cases.body_of(c, PAPER)


# -- what the set-ups state: texts the report prints, starts, horizons, messages ------------------
#: The formulas in words, as the report's known-answers table prints them (README's table names
#: the same formulas; tests/test_report_known.py feeds three of these texts to the report).
FORMULAS = {"straight_line": "x = v0 t, y = 0, omega constant (centred, isotropic body)",
            "rocking_1": "omega^2 = M_t g d / (I_G,k + M_t (R - d)^2)",
            "rocking_2": "omega^2 = M_t g d / (I_G,k + M_t (R - d)^2)",
            "slope": "a = g sin(beta) / (1 + I / (M_t R^2))",
            "routh": "E, Jellett's J and Routh's Q constant",
            "sliding": "t* = v0 k / (mu g (1 + k)), v* = v0 / (1 + k)"}


def test_formulas_expected_values_and_starts():
    for case, text in FORMULAS.items():
        s = cases.setup(case, PAPER, "contact", friction=10.0)
        assert s.formula == text, case
        if case != "routh":  # the rolling cases start with the contact point at the origin
            assert np.all(s.runs[0][0][3:5] == 0.0), case
    # the Routh case's three integrals are expected not to drift at all
    assert cases.setup("routh", PAPER, "exact").expected == {"energy": 0.0, "jellett": 0.0,
                                                              "routh": 0.0}
    # the free parameters a set-up ran with (README: beta = 0.1 rad; amplitudes 2e-3 and 1e-3 rad)
    assert cases.setup("slope", PAPER, "exact").extra["beta"] == 0.1
    s = cases.setup("sliding", PAPER, "contact", friction=10.0)
    assert set(s.extra) == {"v0", "k", "mu"} and s.extra["mu"] == 10.0
    s = cases.setup("rocking_2", PAPER, "exact")
    assert s.extra["amplitudes"] == [2e-3, 1e-3]


def test_rocking_horizon_and_samples():
    """The first crossing of th(t) = A sin(omega t) after the start is at half a period, pi /
    omega: each run lasts 10 % past it (two runs per model and case), sampled at most
    ROCKING_SPACING apart with as few samples as that takes."""
    for case in ("rocking_1", "rocking_2"):
        s = cases.setup(case, PAPER, "exact", amplitude=1e-3)
        omega = s.expected["omega"]
        assert s.t_end == pytest.approx(1.1 * math.pi / omega, rel=1e-14)
        assert s.t_end / (s.n_samples - 1) <= cases.ROCKING_SPACING < s.t_end / (s.n_samples - 2)


def test_routh_start_tilts_towards_motor_axis_1_and_rolls_about_x():
    """Module docstring: the symmetry axis e_3 tilted by ``tilt`` from the downward vertical
    towards motor axis 1 (body z), spinning at ``spin`` about e_3 plus ``roll`` about world x."""
    from crossval.errors import SingularConfiguration
    from crossval.foundations.conventions import euler_rates_to_world_omega_matrix as E_W
    from crossval.foundations.conventions import euler_zxz_to_matrix as Rm

    tilt, spin, roll = 0.3, 2.0, 0.7
    s = cases.setup("routh", PAPER, "exact", tilt=tilt, spin=spin, roll=roll)
    q0, qd0 = s.runs[0]
    W_R_B = Rm(*q0[:3])
    e3, a1 = s.body.com / s.body.offset, np.array([0.0, 0.0, 1.0])
    down = W_R_B.T @ [0.0, 0.0, -1.0]  # the body vector pointing straight down
    assert math.acos(down @ e3) == pytest.approx(tilt, rel=1e-12)
    assert math.acos(down @ a1) == pytest.approx(math.acos(e3 @ a1) - tilt, rel=1e-12)
    w = E_W(q0[0], q0[1]) @ qd0[:3]
    assert np.max(np.abs(w - (spin * (W_R_B @ e3) + [roll, 0.0, 0.0]))) <= 1e-14
    # tilted all the way onto motor axis 1, body z points down: gimbal lock, named
    with pytest.raises(SingularConfiguration, match=r"^routh pose: theta = "):
        cases.setup("routh", PAPER, "exact", tilt=math.acos(e3 @ a1))


def test_setup_messages_name_the_case_and_the_parameter():
    def message(*args, **kw):
        with pytest.raises(ParameterError) as e:
            cases.setup(*args, **kw)
        return str(e.value)

    assert message("bowling", PAPER, "exact") == (
        "known case: unknown case 'bowling'; known: straight_line, rocking_1, rocking_2, slope, "
        "routh, sliding")
    assert message("routh", PAPER, "exact", speed=1.0) == (
        "known case 'routh': unknown parameter 'speed'; it takes: tilt, spin, roll")
    assert message("sliding", PAPER, "contact", friction=1.0, speed=1.0) == (
        "known case 'sliding': unknown parameter 'speed'; it takes: none")
    assert message("slope", PAPER, "exact", beta=math.nan) == (
        "known case 'slope': parameter beta=nan must be a finite number")
    assert message("slope", PAPER, "exact", beta=True) == (
        "known case 'slope': parameter beta=True must be a finite number")
    assert message("slope", PAPER, "exact", beta="0.1") == (
        "known case 'slope': parameter beta='0.1' must be a finite number")
    assert message("sliding", PAPER, "contact") == (
        "known case 'sliding': needs the contact's friction coefficient")
    assert message("sliding", PAPER, "exact", friction=1.0) == (
        "known case 'sliding': applies to contact models only, not to an exact model (the exact "
        "model always rolls)")
    import dataclasses

    s = dataclasses.replace(cases.setup("slope", PAPER, "exact"), case="bowling")
    with pytest.raises(ParameterError, match=r"^known case: unknown case 'bowling'$"):
        cases.measure(s, [None], PAPER)


# -- the measurements' offsets and scales, on motions where each one shows -------------------------
def test_straight_line_errors_per_distance_rolled_and_per_spin():
    """A 2-s run at half speed (v0 = 0.5 R/s, omega = 0.5 rad/s) drifting sideways at 1e-3 R/s:
    the path error is the lateral miss (2e-3 R) per distance rolled (v0 t_end = 1 R), counted
    from the start; a spin 3e-6 fast is 3e-6 of the nominal spin."""
    s = cases.setup("straight_line", PAPER, "exact", speed=0.5)
    q0, qd0 = s.runs[0]
    t = np.linspace(0.0, 2.0, 201)
    q, qd = np.tile(q0, (201, 1)), np.tile(qd0, (201, 1))
    q[:, 3] = 4.0 + 0.5 * t
    q[:, 4] = -1.0 + 1e-3 * t
    q[:, 2] = q0[2] + qd0[2] * t
    qd[:, 2] *= 1 + 3e-6
    measured, err = cases.measure(s, [_traj(t, q, qd)], PAPER)
    assert measured["path_error"] == pytest.approx(2e-3, rel=1e-9)
    assert measured["omega_error"] == pytest.approx(3e-6, rel=1e-6)
    assert measured["y_max"] == pytest.approx(2e-3, rel=1e-9)
    assert measured["speed"] == pytest.approx(0.5, rel=1e-15) and err == measured["path_error"]


def test_slope_reports_the_sideways_motion_from_the_start():
    s = cases.setup("slope", PAPER, "exact")
    a = s.expected["acceleration"]
    t = np.linspace(0.0, 1.0, 101)
    q = np.zeros((101, 9))
    q[:, 3] = 0.5 * a * t**2
    q[:, 4] = 0.7 + 1e-3 * t  # started at y = 0.7, drifting 1e-3 R sideways by t = 1
    q[:, 5] = 5.0
    measured, _ = cases.measure(s, [_traj(t, q, np.zeros_like(q))], PAPER)
    assert set(measured) == {"acceleration", "y_max"}
    assert measured["y_max"] == pytest.approx(1e-3, rel=1e-9)


def test_routh_drifts_are_from_the_first_sample():
    """Two samples perturbed (the second up, the last down): each drift is the largest distance
    from the first sample's value, per the first sample's size (the energy's: the first
    sample's kinetic energy)."""
    from crossval.foundations.conventions import euler_rates_to_world_omega_matrix as E_W
    from crossval.foundations.conventions import euler_zxz_to_matrix as Rm

    s = cases.setup("routh", PAPER, "exact")
    tr = lagrangian.simulate(s.runs[0], 0.3, params=PAPER, n_samples=31, locked=True)
    qd = tr.qd.copy()
    qd[1] *= 1.002
    qd[-1] *= 0.997
    tr2 = SimpleNamespace(t=tr.t, q=tr.q, qd=qd, constraint_residual=tr.constraint_residual)
    measured, err = cases.measure(s, [tr2], PAPER)
    ints = cases.routh_integrals(tr2, s.body, PAPER, PAPER.g)  # no height column: centre at R
    q0 = tr.q[0]
    w0 = Rm(*q0[:3]).T @ E_W(q0[0], q0[1]) @ qd[0, :3]
    scale = {"energy": 0.5 * w0 @ s.body.inertia_com @ w0, "jellett": abs(ints["jellett"][0]),
             "routh": abs(ints["routh"][0])}
    for k, v in ints.items():
        assert measured[f"{k}_drift"] == pytest.approx(np.max(np.abs(v - v[0])) / scale[k],
                                                       rel=1e-9), k
    assert err == max(measured.values())


def test_sliding_rolling_speed_is_the_mean_from_1_5_t_roll():
    """The rolling speed is the mean over every sample after 1.5 t_roll (here t_roll = t*):
    a speed 1e-3 higher only after 2.5 t* counts in the share of those samples it covers."""
    s = cases.setup("sliding", PAPER, "contact", friction=10.0)
    t = np.linspace(0.0, s.t_end, s.n_samples)
    v0, t_star, v_star = s.extra["v0"], s.expected["t_roll"], s.expected["v_roll"]
    slip = np.clip(v0 * (1 - t / t_star), 0.0, None)
    qd = np.zeros((len(t), 9))
    qd[:, 3] = np.where(t > 2.5 * t_star, v_star * (1 + 1e-3), v_star)
    measured, _ = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, slip)], PAPER)
    # 50 of the ~150 samples counted (the one at 1.5 t* is on the edge: 1e-5 covers either)
    late, counted = np.sum(t > 2.5 * t_star), np.sum(t > 1.5 * t_star)
    assert measured["v_roll"] == pytest.approx(v_star * (1 + 1e-3 * late / counted), rel=1e-5)


def test_sliding_that_rolls_too_late_to_average():
    """Rolling only at 2.5 t*: no sample after 1.5 t_roll is left in the 3 t* run, so no rolling
    speed (NaN, no warning), and the error is the time's."""
    import warnings

    s = cases.setup("sliding", PAPER, "contact", friction=10.0)
    t = np.linspace(0.0, s.t_end, s.n_samples)
    v0, t_star = s.extra["v0"], s.expected["t_roll"]
    slip = np.clip(v0 * (1 - t / (2.5 * t_star)), 0.0, None)
    qd = np.zeros((len(t), 9))
    qd[:, 3] = v0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        measured, err = cases.measure(s, [_traj(t, np.zeros_like(qd), qd, slip)], PAPER)
    assert math.isnan(measured["v_roll"]) and measured["t_roll"] == pytest.approx(2.5 * t_star)
    assert err == pytest.approx(1.5, rel=1e-9)


def test_rocking_ignores_crossings_in_the_first_quarter_half_period():
    """y(t) = t (t - 0.5) crosses zero at 0.5 s, before a quarter of the guessed half period
    (pi / 4 s at omega = 1): not a half-period crossing, so no frequency."""
    t = np.linspace(0.0, 0.6, 61)
    q = np.zeros((61, 9))
    q[:, 4] = t * (t - 0.5)
    assert math.isnan(cases.rocking_frequency(_traj(t, q, np.zeros_like(q)), 1.0))
    # guessed 4x faster (window pi / 16 s): it counts, as the half period pi / omega = 0.5 s
    assert cases.rocking_frequency(_traj(t, q, np.zeros_like(q)), 4.0) == pytest.approx(
        2 * math.pi, rel=1e-12)


def test_crossings_strictly_after():
    t = np.linspace(0.0, 1.0, 11)
    assert cases._crossings(t, t - 0.5, after=0.5).size == 0
    assert cases._crossings(t, t - 0.5, after=0.4) == pytest.approx([0.5], abs=1e-15)


def test_world_omega_needs_rates_for_every_pose():
    with pytest.raises(ValueError):
        cases._world_omega(np.zeros((3, 9)), np.zeros((2, 9)))


def test_routh_integrals_of_a_trajectory_without_a_height():
    s = cases.setup("routh", PAPER, "exact")
    tr = lagrangian.simulate(s.runs[0], 0.05, params=PAPER, n_samples=6, locked=True)
    bare = SimpleNamespace(t=tr.t, q=tr.q, qd=tr.qd)
    none = SimpleNamespace(t=tr.t, q=tr.q, qd=tr.qd, height=None)
    a, b = (cases.routh_integrals(x, s.body, PAPER, PAPER.g) for x in (bare, none))
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_run_case_times_its_own_runs():
    import time

    start = time.perf_counter()
    r = cases.run_case("slope", "lagrangian", PAPER)
    assert 0 < r["wall_time_s"] <= time.perf_counter() - start


class _IdealSlide:
    """A contact plugin whose locked run is the ideal Coulomb slide of the throw it is given
    (slip falling linearly to zero at t*, then rolling at v0 / (1 + k))."""

    name = "ideal_slide"

    def __init__(self):
        from crossval.engines.base import Capabilities

        self.capabilities = Capabilities(contact=True, friction=10.0, locked_runs=True)

    def simulate(self, state, t_end, n_samples, locked, gravity):
        s = cases.setup("sliding", PAPER, "contact", friction=10.0)
        t = np.linspace(0.0, t_end, n_samples)
        v0, k, t_star = state[1][3], s.extra["k"], s.expected["t_roll"]
        qd = np.zeros((n_samples, 9))
        qd[:, 3] = np.where(t < t_star, v0 - (v0 - v0 / (1 + k)) * t / t_star, v0 / (1 + k))
        return SimpleNamespace(t=t, q=np.zeros_like(qd), qd=qd, height=None,
                               constraint_residual=np.clip(v0 * (1 - t / t_star), 0.0, None),
                               settings={"lock": "ideal"})


def test_run_on_models_goes_on_past_the_models_it_does_not_run():
    from crossval.engines.base import Capabilities

    plugin = SimpleNamespace(name="plugin", capabilities=Capabilities(exact_rolling=True))
    out = cases.run_on_models("slope", {"plugin": plugin, "lagrangian": "lagrangian"}, PAPER)
    assert list(out["models"]) == ["lagrangian"] and list(out["not_applicable"]) == ["plugin"]
    out = cases.run_on_models("sliding", {"lagrangian": "lagrangian", "ideal": _IdealSlide()},
                              PAPER)
    assert list(out["models"]) == ["ideal"] and list(out["not_applicable"]) == ["lagrangian"]
    assert out["models"]["ideal"]["kind"] == "contact" and out["models"]["ideal"]["error"] <= 1e-12


def test_run_on_models_loads_a_named_model_for_the_robot():
    from crossval.foundations.params import load_params

    third = load_params("tests/data/third_robot.toml")  # R = 0.2 m, its own masses
    out = cases.run_on_models("slope", {"lagrangian": "lagrangian"}, third)
    assert out["models"]["lagrangian"]["error"] <= 1e-11
    assert out["expected"] == cases.setup("slope", third, "exact").expected
