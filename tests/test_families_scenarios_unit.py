"""Unit tests of the scenario trajectories family outside its checking core: the findings
(each verdict on planted results, the texts against the numbers they state), the run part
(downsampling, plot data, animation frames, which scenarios can be checked, one scenario's
job, the plan and what it collects), the figures (read back from each SVG's figure data) and
the report part (convergence record, windows, set-up texts, a scenario's part, summary, links,
frames). Every object is built inside its test; the expectations are hand computations."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crossval.errors import DataFileError, ParameterError
from crossval.families.base import Collected, RunContext
from crossval.families.scenarios import figures as sfig
from crossval.families.scenarios import findings as sfind
from crossval.families.scenarios import report as srep
from crossval.families.scenarios import run as srun
from crossval.foundations.params import PAPER
from crossval.foundations.trajectory import Trajectory
from crossval.studies.run import RunOptions

REF = "lagrangian"


def _traj(t, q, *, normal=None, height=None, energy=None, work=None, slip=None, source="x",
          tangential=None):
    t = np.asarray(t, dtype=float)
    n = len(t)
    return Trajectory(source=source, scenario="s", t=t, q=np.asarray(q, dtype=float),
                      qd=np.zeros((n, 9)),
                      energy=np.zeros(n) if energy is None else np.asarray(energy, float),
                      work=np.zeros(n) if work is None else np.asarray(work, float),
                      constraint_residual=np.zeros(n) if slip is None else np.asarray(slip, float),
                      normal_force=np.full(n, 10.0) if normal is None else np.asarray(normal, float),
                      height=np.full(n, PAPER.R) if height is None else np.asarray(height, float),
                      settings={"dt": 0.5}, meta={"wall_time_s": 0.25},
                      tangential_force=tangential)


def _check(quantity, where, engine, value=0.0, **details):
    return {"area": "scenarios", "quantity": quantity, "where": where, "engine": engine,
            "value": value, "bound": 1.0, "expect_above": False, "severity": "pass",
            "passed": True, "reason": "r", "details": details}


def _figdata(svg: str) -> dict:
    head = '<metadata class="cv-figure-data">'
    i = svg.index(head) + len(head)
    j = svg.index("</metadata>", i)
    return json.loads(svg[i:j].replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"))


# -- findings ----------------------------------------------------------------------------------------
def test_eq35_residual_is_zero_only_at_theta_pi_over_2():
    """Eq. 35's qd0 (psi rate -2 pi, x rate 2 pi, R = 1, phi = 0): the spin axis is
    (0, -sin theta, cos theta), so the rolling centre moves at 2 pi sin theta along x and the
    residual is 2 pi (1 - sin theta)."""
    f = sfind.eq35_initial_state({})
    res = f["figures"]["constraint_residual"]
    assert list(res) == ["theta0 = pi/2", "theta0 = pi/4", "theta0 = 1 rad"]
    assert res["theta0 = pi/2"] < 1e-12
    assert res["theta0 = pi/4"] == pytest.approx(2 * math.pi * (1 - math.sqrt(0.5)), abs=1e-12)
    assert res["theta0 = 1 rad"] == pytest.approx(2 * math.pi * (1 - math.sin(1.0)), abs=1e-12)
    assert f["id"] == "eq35_initial_state" and f["verdict"] == "paper ambiguous"
    assert f["title"] == "Eq. 35 prints the initial velocity, and the pose must be inferred"
    z = f"{res['theta0 = pi/2']:.3g}"
    assert f["evidence"] == (
        "Eq. 35's vector [0, 0, -2pi, 2pi, 0, 0, 0, 0, 0] read as q would put theta = 0, "
        "gimbal lock of the z-x-z angles; read as qd it is a roll toward +x. It satisfies the "
        f"rolling constraint |A(q0) qd0| = 0 only with theta0 = pi/2: residual theta0 = pi/2: {z}, "
        "theta0 = pi/4: 1.84, theta0 = 1 rad: 0.996. All paper scenarios start at "
        "q0 = [0, pi/2, 0, 0, 0, 0, 0, 0, 0].")


def test_contact_loss_without_a_lift_off():
    results = {"scenarios": {"a": {"t_end": 2.0, "friction_ratio_max": 0.5},
                             "b": {"t_end": 3.0}},
               "checks": [_check("energy_drift", "a", REF, t_reference=0.3)]}
    f = sfind.contact_loss(results)
    assert f["id"] == "contact_loss"
    assert f["title"] == "No scenario run leaves the ground"
    assert f["verdict"] == "rolling motion kept in every scenario run"
    assert f["evidence"] == ("The reference's normal force N = weight + mass x vertical CoM "
                             "acceleration stays positive over the whole horizon of a, b "
                             "(g = 9.81).")
    assert f["figures"] == {
        "a": {"horizon_s": 2.0, "reference_lift_off_s": None, "engines": {},
              "friction_ratio_max": 0.5},
        "b": {"horizon_s": 3.0, "reference_lift_off_s": None, "engines": {},
              "friction_ratio_max": None}}


def test_contact_loss_with_a_lift_off_names_each_model():
    checks = [_check("lift_off_time", "paper_free", REF, t=0.431, t_reference=0.43125),
              _check("lift_off_time", "paper_free", "mujoco", t=0.4444, t_reference=0.43125),
              _check("lift_off_time", "paper_free", "pybullet", t=None, t_reference=0.43125),
              _check("lift_off_time", "paper_single", REF, t=1.405, t_reference=1.405),
              _check("lift_off_time", "paper_single", "drake", t=2.5e-05, t_reference=1.405),
              _check("lift_off_time", "other", "mujoco", t=9.0, t_reference=None),
              _check("energy_drift", "paper_free", "drake", t=7.0, t_reference=5.0)]
    results = {"scenarios": {"paper_free": {"t_end": 1.0, "friction_ratio_max": 2.25},
                             "other": {"t_end": 3.0}, "paper_single": {"t_end": 2.0}},
               "checks": checks}
    f = sfind.contact_loss(results)
    assert f["id"] == "contact_loss"
    assert f["title"] == "The paper's free and single-torque examples leave the ground"
    assert f["verdict"] == "paper not reproduced as a rolling motion"
    assert f["evidence"] == (
        "The model keeps the sphere on the ground by construction (bilateral constraint). "
        "Its normal force N = weight + mass x vertical CoM acceleration becomes negative at "
        "paper_free: t = 0.431 s, paper_single: t = 1.41 s (g = 9.81): a real robot hops "
        "there. Lift-off seen by each model: paper_free: lagrangian 0.431 s, mujoco 0.444 s, "
        "pybullet - s; paper_single: lagrangian 1.41 s, drake 2.5e-05 s (contact engines: "
        "the centre rising 1e-5 R above R). Scenarios without a lift-off stay valid over their "
        "whole horizon; the others are compared up to it.")
    assert f["figures"]["paper_free"] == {
        "horizon_s": 1.0, "reference_lift_off_s": 0.43125,
        "engines": {REF: 0.431, "mujoco": 0.4444, "pybullet": None},
        "friction_ratio_max": 2.25}
    assert f["figures"]["other"] == {"horizon_s": 3.0, "reference_lift_off_s": None,
                                     "engines": {"mujoco": 9.0}, "friction_ratio_max": None}


def test_friction_required_names_the_scenarios_over_one():
    from crossval.models import CONTACT_FRICTION

    results = {"scenarios": {"a": {"friction_ratio_max": 2.5}, "b": {"friction_ratio_max": 1.0},
                             "c": {}, "d": {"friction_ratio_max": 1.25}}}
    f = sfind.friction_required(results)
    assert f["id"] == "friction_required" and f["verdict"] == "assumption made explicit"
    assert f["title"] == ("Rolling without slipping needs a friction coefficient the paper "
                          "does not state")
    assert f["figures"] == {"a": 2.5, "b": 1.0, "c": None, "d": 1.25}
    assert f["evidence"] == (
        "The largest friction ratio |F_t| / N the exact rolling solution needs while N exceeds "
        "10 % of the weight, per scenario: a: 2.50, b: 1.00, d: 1.25. With a friction "
        "coefficient of 1 a real robot (and the contact engines) would slip in a, d; the suite "
        f"runs the contact engines with mu = {CONTACT_FRICTION:g} to stay on the paper's no-slip "
        "assumption, and compares them only while the reference needs less.")
    g = sfind.friction_required({"scenarios": {"b": {"friction_ratio_max": 1.0}}})
    assert "would slip in none of them; the suite" in g["evidence"]


def test_energy_error_takes_the_worst_reference_drift():
    checks = [_check("energy_drift", "a", REF, 1e-9), _check("energy_drift", "b", REF, 3e-9),
              _check("energy_drift", "a", "mujoco", 0.5), _check("slip", "c", REF, 0.9)]
    f = sfind.energy_error({"checks": checks})
    assert f["id"] == "energy_error" and f["figures"] == {"a": 1e-9, "b": 3e-9}
    assert f["title"] == "Energy is conserved to 3e-09, not 3.2%"
    assert f["verdict"] == "paper's numerical error not reproduced (ours is far smaller)"
    assert f["evidence"] == (
        "The paper reports 3.2% error in total energy minus applied work. The derived "
        "Lagrangian at rtol 1e-12 keeps |E - E0 - W| below 3.0e-09 of (M + 4m) g R + max|W| in "
        "every scenario: the 3.2 % is the paper's integration error, not a property of the model.")
    big = sfind.energy_error({"checks": [_check("energy_drift", "a", REF, 0.05)]})
    assert big["verdict"] == "paper's numerical error not undercut: ours is 5.0%"
    same = sfind.energy_error({"checks": [_check("energy_drift", "a", REF, 0.032)]})
    assert same["verdict"] == "paper's numerical error not undercut: ours is 3.2%"
    none = sfind.energy_error({"checks": []})
    assert none["title"] == "Energy is conserved to nan, not 3.2%" and none["figures"] == {}


def _q_path(rows):
    q = np.zeros((len(rows), 9))
    for k, (theta, x, y) in enumerate(rows):
        q[k, 1], q[k, 3], q[k, 4] = theta, x, y
    return q.tolist()


def test_qualitative_claims_read_the_reference_paths():
    ser = {
        "paper_single": {"q": _q_path([(1.5, 0.0, 0.0), (1.6, -0.0125, 0.025), (1.4, -2.0, 1.0)])},
        "paper_double": {"q": _q_path([(1.5, 0.0, 0.0), (1.5, 0.5, 0.25), (1.5, -0.75, 3.5)])},
        "paper_free": {"q": _q_path([(1.5, 0.0, 0.0), (0.75, 1.0, 0.125), (3.0, 14.5, 0.875)])},
    }
    results = {"scenarios": {k: {"series": {REF: v, "mujoco": {"q": _q_path([(9, 9, 9)] * 3)}}}
                             for k, v in ser.items()}}
    f = sfind.qualitative_claims(results)
    assert f["id"] == "qualitative_claims" and f["title"] == "The paper's qualitative claims, tested"
    assert f["figures"]["paper_double"] == {"x_end": -0.75, "y_end": 3.5, "theta_min": 1.5,
                                            "theta_max": 1.5, "max_abs_x": 0.75,
                                            "x_first_sample": 0.5, "y_first_sample": 0.25}
    assert f["figures"]["paper_single"] == {"x_end": -2.0, "y_end": 1.0, "theta_min": 1.4,
                                            "theta_max": 1.6, "max_abs_x": 2.0,
                                            "x_first_sample": -0.0125, "y_first_sample": 0.025}
    assert f["figures"]["paper_free"]["theta_min"] == 0.75
    assert f["figures"]["paper_free"]["theta_max"] == 3.0
    assert list(f["figures"]) == ["paper_single", "paper_double", "paper_free"]
    assert f["verdict"] == "mostly reproduced; the double-pendulum straight line is not"
    assert f["evidence"] == (
        "paper_double (tau3 = tau4 = -1) heads toward +y (y = 3.50 R at the end) but x wanders "
        "up to 0.75 R: not the straight line the paper claims by symmetry (equal torques on a3, "
        "a4 are not mirror symmetric). paper_single (tau1 = -1) starts toward -x and +y as "
        "stated (first sample x = -1.25e-02, y = 2.50e-02). paper_free rolls toward +x "
        "(x = 14.50 R, y = 0.88 R at the end) and wobbles: theta swings between 0.75 and 3.00 "
        "rad (pi/2 at the start).")
    only = sfind.qualitative_claims({"scenarios": {"paper_free": results["scenarios"]["paper_free"],
                                                   "paper_double": {"series": {}}}})
    assert list(only["figures"]) == ["paper_free"]
    assert only["verdict"] == "reproduced where run (paper_double, the straight-line claim, not run)"
    assert only["evidence"].startswith("paper_free rolls toward +x")
    empty = sfind.qualitative_claims({"scenarios": {}})
    assert empty["verdict"] == "not tested (no paper scenario run)" and empty["evidence"] == ""
    assert empty["figures"] == {}


def test_findings_part_collects_the_five_in_order():
    results = {"scenarios": {}, "checks": []}
    ids = [f["id"] for f in sfind.PART.collect(results)]
    assert ids == ["eq35_initial_state", "contact_loss", "friction_required", "energy_error",
                   "qualitative_claims"]
    assert sfind.PAPER_ENERGY_ERROR == 0.032


# -- the run part ------------------------------------------------------------------------------------
def test_downsample_keeps_at_most_plot_samples_with_both_ends():
    assert srun.PLOT_SAMPLES == 201
    assert srun._downsample(5).tolist() == [0, 1, 2, 3, 4]
    assert srun._downsample(1).tolist() == [0]
    idx = srun._downsample(401)  # every other sample exactly
    assert idx.tolist() == list(range(0, 401, 2))
    big = srun._downsample(1001)
    assert big.tolist() == list(range(0, 1001, 5))
    assert (srun.QUICK_T_END, srun.QUICK_SAMPLES, srun.SAMPLES) == (1.0, 101, 501)


def test_series_of_a_planted_trajectory():
    t = [0.0, 0.5, 1.0]
    q = np.zeros((3, 9))
    q[:, 3] = [0.0, 3.0, 6.0]
    q[:, 4] = [0.0, 4.0, 8.0]
    ref = _traj(t, np.zeros((3, 9)), source=REF)
    tr = _traj(t, q, normal=[5.0, np.nan, -1.0], height=[1.0, 1.5, 2.0], energy=[2.0, 2.5, 4.0],
               work=[0.0, 0.25, 1.0], slip=[0.0, 0.125, 0.5])
    s = srun.series(tr, ref, PAPER)
    assert s["t"] == t and s["q"] == q.tolist()
    assert s["energy_minus_e0"] == [0.0, 0.5, 2.0] and s["work"] == [0.0, 0.25, 1.0]
    assert s["path_error"] == [0.0, 5.0, 10.0]  # 3-4-5 triangles
    assert s["normal_force"] == [5.0, None, -1.0]
    assert s["slip"] == [0.0, 0.125, 0.5] and s["height_minus_r"] == [0.0, 0.5, 1.0]
    assert s["lift_off_time"] == 1.0  # the first sample with N < 0
    assert s["settings"] == {"dt": 0.5} and s["wall_time_s"] == 0.25
    # lift-off by height: the centre risen above R (1 + 1e-5) first at t = 0.5
    assert srun.series(tr, ref, PAPER, "height")["lift_off_time"] == 0.5
    assert set(s) == {"t", "q", "energy_minus_e0", "work", "path_error", "normal_force", "slip",
                      "height_minus_r", "lift_off_time", "settings", "wall_time_s"}


def test_animation_frames_place_the_centre_and_the_bobs():
    """At theta = pi/2 (phi = psi = 0) the shell's rotation is Rx(pi/2): body (a, b, c) goes to
    world (a, -c, b); the centre is (x, y, R)."""
    from crossval.foundations.params import bob_positions

    n = 7
    q = np.zeros((n, 9))
    q[:, 1] = math.pi / 2
    q[:, 3] = np.arange(n) * 0.123456789
    q[:, 4] = -1.0
    q[:, 5:] = 0.3
    ref = _traj(np.linspace(0.0, 0.6, n), q, source=REF)
    ref.scenario = "paper_free"
    other = _traj(np.linspace(0.0, 0.6, n), q)
    short = _traj(np.linspace(0.0, 0.6, n - 1), q[:-1])
    a = srun.animation_frames(ref, PAPER, {"mujoco": other, "pybullet": short}, n=4)
    assert a["scenario"] == "paper_free" and a["source"] == REF and a["R"] == PAPER.R
    idx = [0, 2, 4, 6]  # linspace(0, 6, 4) = 0, 2, 4, 6
    assert a["t"] == pytest.approx([0.0, 0.2, 0.4, 0.6], abs=1e-12)
    assert list(a["models"]) == [REF, "mujoco"]
    body = bob_positions(PAPER, q[0, 5:])
    for j, k in enumerate(idx):
        c = [q[k, 3], -1.0, PAPER.R]
        assert a["models"][REF]["centre"][j] == pytest.approx(c, abs=6e-6)
        assert a["models"][REF]["centre"][j][0] == round(q[k, 3], 5)
        want = [[c[0] + b[0], c[1] - b[2], c[2] + b[1]] for b in body]
        assert np.allclose(a["models"][REF]["bobs"][j], want, rtol=0, atol=6e-6)
    assert all(round(v, 5) == v for frame in a["models"][REF]["bobs"] for b in frame for v in b)
    assert a["models"]["mujoco"] == a["models"][REF]
    few = srun.animation_frames(ref, PAPER, None)
    assert len(few["t"]) == n and list(few["models"]) == [REF]


def _tiny():
    return PAPER.replace(name="tiny", R=0.05, M=0.1, m=0.05, r_m=0.05 / math.sqrt(3.0),
                         r_p=0.05 * math.sqrt(2.0 / 3.0))


def test_checkable_scenarios_leave_out_a_start_off_the_ground():
    """A 5-cm, 0.3-kg robot under the paper's 1 N m torque: N(0) = -25.6 N against a weight of
    2.9 N in paper_single; double_half starts in contact."""
    kept, not_run = srun.checkable_scenarios(("paper_single", "double_half"), _tiny())
    assert kept == ("double_half",)
    assert not_run == {"paper_single": "the exact reference's normal force at t = 0 is -25.6 < "
                                       "0.1 weight for robot 'tiny': no sample in contact to "
                                       "compare"}
    assert srun.checkable_scenarios(("paper_single",), PAPER) == (("paper_single",), {})
    # a 1-m, 0.3-kg robot: N(0) = 0.232 N is above 0 but below 10 % of its 2.943 N weight
    light = PAPER.replace(name="light", R=1.0, M=0.1, m=0.05, r_m=1 / math.sqrt(3.0),
                          r_p=math.sqrt(2.0 / 3.0))
    kept, not_run = srun.checkable_scenarios(("paper_single",), light)
    assert kept == () and not_run["paper_single"].startswith(
        "the exact reference's normal force at t = 0 is 0.232 < 0.1 weight")
    with pytest.raises(ParameterError) as err:
        srun.scenarios_to_check(RunOptions(quick=True, scenarios=("paper_single",
                                                                  "single_reduced")), _tiny())
    why = "< 0.1 weight for robot 'tiny': no sample in contact to compare"
    assert str(err.value) == (
        "--scenarios: no scenario can be checked for robot 'tiny': paper_single: the exact "
        f"reference's normal force at t = 0 is -25.6 {why}; single_reduced: the exact "
        f"reference's normal force at t = 0 is -9.28 {why}")


def test_scenarios_to_check_names_what_quick_leaves_out():
    from crossval.foundations.scenarios import SCENARIOS

    kept, not_run = srun.scenarios_to_check(RunOptions(quick=True), PAPER)
    assert kept == ("paper_free", "paper_single", "paper_double")
    assert list(not_run) == [s for s in SCENARIOS if s not in kept] and not_run
    assert set(not_run.values()) == {"not run with --quick (the paper's three scenarios only; "
                                     "crossval run without --quick runs it)"}
    assert srun.scenarios_to_check(RunOptions(quick=True, scenarios=("free_slow",)), PAPER) == (
        ("free_slow",), {})
    assert srun.scenarios_to_check(RunOptions(quick=False, scenarios=("free_slow",)), PAPER) == (
        ("free_slow",), {})


def test_scenario_job_on_the_reference_alone():
    """paper_free quick: capped at 1 s, 101 samples; the friction ratio's maximum over the
    samples with N above 10 % of the weight, recomputed from the reference's own simulation."""
    from crossval import lagrangian
    from crossval.foundations.scenarios import get_scenario

    heavy = PAPER.replace(name="heavy", M=2.0)
    out = srun.scenario_job("paper_free", (), heavy, True)
    assert out["scenario"] == "paper_free" and out["t_end"] == 1.0
    assert 0 < out["wall_time_s"] < 600
    assert list(out["series"]) == [REF]
    s = out["series"][REF]
    assert len(s["t"]) == 101 and s["t"][-1] == pytest.approx(1.0, abs=1e-12)
    assert s["path_error"] == [0.0] * 101
    sc = get_scenario("paper_free")
    assert out["setup"] == {"description": sc.description, "paper_ref": sc.paper_ref,
                            "q0": sc.q0.tolist(), "qd0": sc.qd0.tolist(), "tau": sc.tau.tolist(),
                            "b_motor": heavy.b_motor, "b_roll": heavy.b_roll,
                            "weight": pytest.approx((2.0 + 4 * heavy.m) * heavy.g, rel=1e-12)}
    ref = lagrangian.simulate("paper_free", t_end=1.0, n_samples=101, params=heavy)
    weight = (2.0 + 4 * heavy.m) * heavy.g
    ok = ref.normal_force > 0.1 * weight
    ft = np.hypot(ref.tangential_force[ok, 0], ref.tangential_force[ok, 1])
    assert out["friction_ratio_max"] == pytest.approx(float(np.max(ft / ref.normal_force[ok])),
                                                      rel=1e-9)
    paper = lagrangian.simulate("paper_free", t_end=1.0, n_samples=101, params=PAPER)
    assert not np.allclose(paper.normal_force, ref.normal_force)  # the robot matters
    assert len(out["animation"]["t"]) == 101 and out["wall_time_s"] > 0
    assert {r["quantity"] for r in out["results"]} >= {"energy_drift"}
    assert "svgs" not in out


def test_scenario_job_full_horizon():
    from crossval.foundations.scenarios import get_scenario

    out = srun.scenario_job("free_slow", (), PAPER, False)
    assert out["t_end"] == get_scenario("free_slow").t_end > 1.0
    t = out["series"][REF]["t"]
    assert len(t) == 201 and t[-1] == pytest.approx(out["t_end"], abs=1e-12)
    # 501 samples 0.01 s apart (t_end 5 s) kept at rounded multiples of 2.5: 0, 2, 5, 8, 10
    dt = out["t_end"] / 500
    assert t[1:5] == pytest.approx([2 * dt, 5 * dt, 8 * dt, 10 * dt], abs=1e-12)
    assert len(out["animation"]["t"]) == 120


def test_scenario_job_with_engines_draws_its_figures():
    """paper_free quick with Pinocchio (exact, lift-off where N < 0: the reference's 0.431 s,
    first sampled at 0.44 s) and MuJoCo (contact, lift-off where the centre rises 1e-5 R above
    R); the figures drawn with their checks' windows (Pinocchio compared to 0.43 s: shaded)."""
    out = srun.scenario_job("paper_free", ("pinocchio", "mujoco"), PAPER, True, draw=True)
    assert list(out["series"]) == [REF, "pinocchio", "mujoco"]
    assert out["series"]["pinocchio"]["lift_off_time"] == pytest.approx(0.44, abs=1e-12)
    mj = out["series"]["mujoco"]
    first = next(t for t, h in zip(mj["t"], mj["height_minus_r"]) if h > 1e-5 * PAPER.R)
    assert mj["lift_off_time"] == pytest.approx(first, abs=1e-12)
    assert max(mj["path_error"]) > 0 and out["series"][REF]["path_error"] == [0.0] * 101
    assert list(out["animation"]["models"]) == [REF, "pinocchio", "mujoco"]
    assert out["animation"]["models"]["mujoco"] != out["animation"]["models"][REF]
    assert {r["engine"] for r in out["results"]} == {REF, "pinocchio", "mujoco"}
    assert len(out["svgs"]) == 5
    (ax,) = _figdata(out["svgs"][0])["axes"]
    assert ax["ylabel"] == "|xy - xy_ref| (m)" and len(ax["spans"]) == 1
    assert [ln["model"] for ln in ax["lines"] if ln["model"]] == ["pinocchio", "mujoco"]
    assert 'aria-label="States against time' in out["svgs"][1]


def test_the_run_part_plans_one_job_per_scenario_and_collects_them():
    from crossval.checks.results import CheckResult
    from crossval.foundations.scenarios import get_scenario

    ctx = RunContext(RunOptions(quick=True, scenarios=("paper_free", "free_slow")), PAPER,
                     ("mujoco",), REF, draw=True)
    plan = srun.PART.plan(ctx)
    assert [j.key for j in plan.jobs] == [("scenario", "paper_free"), ("scenario", "free_slow")]
    assert [j.label for j in plan.jobs] == ["scenario paper_free", "scenario free_slow"]
    assert [j.cost_s for j in plan.jobs] == [get_scenario("paper_free").t_end,
                                             get_scenario("free_slow").t_end]
    assert all(j.fn is srun.scenario_job for j in plan.jobs)
    assert plan.jobs[0].args == ("paper_free", ("mujoco",), PAPER, True, True)
    assert plan.options == {"scenarios": ("paper_free", "free_slow")}
    assert plan.found == {"not_run": {}}
    c = CheckResult(area="scenarios", quantity="slip", engine="mujoco", where="a", value=0.5,
                    bound=1.0, reason="why").as_dict()
    outputs = {("scenario", "a"): {"results": [c], "svgs": ["<svg/>"], "t_end": 1.0},
               ("scenario", "b"): {"results": [], "t_end": 2.0}}
    got = srun.PART.collect(ctx, plan, outputs, [])
    assert isinstance(got, Collected)
    assert got.summary == {"scenarios_not_run": {}}
    assert got.svgs == {"a": ["<svg/>"]}
    assert [x.as_dict() for x in got.checks] == [c]
    assert got.data == {"scenarios": {"a": {"t_end": 1.0}, "b": {"t_end": 2.0}}}


# -- the figures -------------------------------------------------------------------------------------
ENGINES = {REF: {"kind": "reference", "color": "#000000", "linestyle": "-"},
           "pinocchio": {"kind": "exact", "color": "#1f77b4", "linestyle": "--"},
           "mujoco": {"kind": "contact", "color": "#d62728", "linestyle": ":"}}


def _series():
    t = [0.0, 0.5, 1.0, 1.5, 2.0]
    out = {}
    for i, (name, lift) in enumerate(((REF, 1.5), ("pinocchio", None), ("mujoco", 1.0))):
        q = np.zeros((5, 9))
        q[:, 0] = i + 1
        q[:, 3] = np.arange(5) * (i + 1)
        out[name] = {"t": t, "q": q.tolist(), "energy_minus_e0": [0.0, 0.1, 0.2, 0.3, 0.4],
                     "work": [0.0, 0.25, 0.5, 1.0, 0.5 - i],
                     "path_error": [0.0, 1e-3 * i, 2e-3 * i, 3e-3 * i, 4e-3 * i],
                     "normal_force": [10.0, 8.0, None, -2.0, 5.0],
                     "slip": [0.0, 1e-4, 0.0, 2e-4, 1e-3], "lift_off_time": lift}
    return out


WINDOW = {"t_end": 2.0, "horizon": {REF: None, "pinocchio": 1.2, "mujoco": None}}


def _texts(svg: str) -> list[str]:
    import html
    import re

    return [html.unescape(t) for t in re.findall(r"<text[^>]*>([^<]*)</text>", svg)]


def _runs_in(seq: list, run: list) -> bool:
    return any(seq[k:k + len(run)] == run for k in range(len(seq)))


def _fresh():
    """No figure kept from an earlier test: this test's figures are made anew."""
    from crossval.families.common import figures as draw

    draw._SHELLS.clear()


def _axes():
    from matplotlib.figure import Figure

    return Figure().subplots()


def test_window_shades_after_the_earliest_end_and_marks_each_lift_off():
    from crossval.families.common import figures as draw

    ax = _axes()
    series = _series()
    sfig._window(ax, {"t_end": 2.0, "horizon": {"a": 1.5, "b": 0.8, "c": None}}, series,
                 ENGINES, label=True)
    (span,) = [p for p in ax.patches if getattr(p, "_cv_span", False)]
    assert span.get_x() == pytest.approx(0.8, abs=1e-12)
    assert span.get_x() + span.get_width() == pytest.approx(2.0, abs=1e-12)
    assert span.get_label() == "not compared"
    marks = [ln for ln in ax.lines if getattr(ln, "_cv_of", None)]
    assert [m._cv_of for m in marks] == [REF, "mujoco"]
    assert [m.get_xdata()[0] for m in marks] == [1.5, 1.0]
    assert [m.get_color() for m in marks] == ["#000000", "#d62728"]
    assert all(m.get_linewidth() == 0.9 for m in marks)
    assert all(m._unscaled_dash_pattern == (0, [2, 2]) or m._unscaled_dash_pattern == (0, (2, 2))
               for m in marks)
    (key,) = [ln for ln in ax.lines if ln.get_label() == "lift-off (model's colour)"]
    assert key.get_color() == draw.NEUTRAL and len(key.get_xdata()) == 0
    assert key.get_linewidth() == 0.9
    assert key._unscaled_dash_pattern[1] in ([2, 2], (2, 2))
    assert sfig.LIFT_OFF_DASH == (0, (2, 2))

    quiet = _axes()
    sfig._window(quiet, WINDOW, series, ENGINES, label=False)
    (span,) = [p for p in quiet.patches if getattr(p, "_cv_span", False)]
    assert not span.get_label() or span.get_label().startswith("_")
    assert not [ln for ln in quiet.lines if ln.get_label() == "lift-off (model's colour)"]
    assert len([ln for ln in quiet.lines if getattr(ln, "_cv_of", None)]) == 2

    for w in (None, {"t_end": 2.0, "horizon": {"a": 2.0, "b": None}}, {"t_end": 2.0}):
        none = _axes()
        sfig._window(none, w, {"a": {"lift_off_time": None}}, ENGINES, label=True)
        assert not [p for p in none.patches if getattr(p, "_cv_span", False)]
        assert not none.lines  # no lift-off: neither a mark nor its legend entry


def test_lines_plot_each_model_and_blank_what_a_log_axis_cannot_show():
    ax = _axes()
    series = {REF: {"t": [0.0, 1.0, 2.0], "y": [2.0, 0.0, -1.0]},
              "mujoco": {"t": [0.0, 1.0, 2.0], "y": [1.0, 2.0, 3.0]}}
    sfig._lines(ax, series, ENGINES, "y", transform=lambda a: a * 2, log=True)
    assert ax.get_yscale() == "log"
    (a, b) = ax.lines
    assert a._cv_model == REF and a.get_label() == REF
    assert np.array_equal(np.asarray(a.get_ydata(), float), [4.0, np.nan, np.nan],
                          equal_nan=True)
    assert list(b.get_ydata()) == [2.0, 4.0, 6.0] and list(b.get_xdata()) == [0.0, 1.0, 2.0]
    lin = _axes()
    sfig._lines(lin, series, ENGINES, lambda s: np.array(s["y"]) - 1.0, label=False)
    assert lin.get_yscale() == "linear"
    assert list(lin.lines[0].get_ydata()) == [1.0, -1.0, -2.0]
    assert lin.lines[0].get_label().startswith("_")


def test_error_figure_draws_the_engines_against_the_reference():
    _fresh()
    svg = sfig.error_figure(_series(), ENGINES, WINDOW)
    assert ('aria-label="Distance between each engine&#x27;s contact point and the '
            "Lagrangian&#x27;s, in metres on a log scale, against time; the part not compared "
            'shaded."') in svg
    (ax,) = _figdata(svg)["axes"]
    assert [ln["model"] for ln in ax["lines"] if ln["model"]] == ["pinocchio", "mujoco"]
    assert ax["yscale"] == "log" and ax["ylabel"] == "|xy - xy_ref| (m)"
    assert len(ax["spans"]) == 1
    # the time axis: last instant of interest max(1.2, 1.5, 1.0) = 1.5 over 1 - 0.2
    assert ax["xlim"] == pytest.approx([0.0, 1.875], abs=1e-12)
    assert _figdata(svg)["facts"]["time_axis"] == {"shown_to": 1.875, "t_end": 2.0, "cut": True}
    assert ">not compared<" in svg and "lift-off (model" in svg
    whole = _figdata(sfig.error_figure(_series(), ENGINES))
    assert whole["facts"]["time_axis"]["t_end"] == 2.0
    assert whole["axes"][0]["xlim"] == pytest.approx([0.0, 2.0], abs=1e-12)


def test_energy_figure_draws_the_balance_and_its_error():
    _fresh()
    svg = sfig.energy_figure(_series(), ENGINES, WINDOW)
    top, bottom = _figdata(svg)["axes"]
    # shown to 1.875 s (samples 0-1.5 s): E - E0 up to 0.3, W up to 1.0; 5 % margins
    assert top["ylim"] == pytest.approx([-0.05, 1.05], abs=1e-12)
    # |E - E0 - W| = 0.15, 0.3, 0.7 (the zero blanked on the log axis); margins in decades
    d = math.log10(0.7 / 0.15)
    assert bottom["ylim"] == pytest.approx([0.15 * 10 ** (-0.05 * d), 0.7 * 10 ** (0.05 * d)],
                                           rel=1e-9)
    assert _runs_in(_texts(svg), ["E - E0 (J)", "not compared", "lift-off (model's colour)", REF,
                                  "pinocchio", "mujoco", "W, motors' work (each model)"])
    assert 'id="cv-legend-0"' in svg and 'id="cv-legend-1"' not in svg
    assert [ln["model"] for ln in top["lines"] if ln["model"]] == [REF, "pinocchio", "mujoco"]
    grey = [ln for ln in top["lines"] if ln["color"] == "#999999"]
    assert len(grey) == 3 and all(ln["n"] == 5 and ln["model"] is None for ln in grey)
    assert top["ylabel"] == "E - E0 (J)" and top["yscale"] == "linear"
    assert "W, motors&#x27; work (each model)" in svg or "W, motors' work (each model)" in svg
    assert bottom["ylabel"] == "|E - E0 - W| (J)" and bottom["yscale"] == "log"
    assert [ln["model"] for ln in bottom["lines"] if ln["model"]] == [REF, "pinocchio", "mujoco"]
    assert len(bottom["spans"]) == 1 and len(top["spans"]) == 1
    # |E - E0 - W| of mujoco (work ends at 0.5 - 2): 0, 0, 0, 0, 2.5: its positive part only
    # sets the log axis' upper limit above 2.5 (the figure is cut at 1.875 s: below it)
    assert 'aria-label="Energy change and motor work against time in joules' in svg
    assert top["xlabel"] == "" and bottom["xlabel"] == "t (s), drawn to 1.88 s of 0-2 s"


def test_contact_figure_spans_the_reference_force_and_its_threshold():
    from crossval.families.common import figures as draw

    _fresh()
    svg = sfig.contact_figure(_series(), ENGINES, WINDOW, weight=20.0)
    force, slip = _figdata(svg)["axes"]
    # the reference's N with 0: from -2 to 10, padded by a quarter of the 12 N range
    assert force["ylim"] == pytest.approx([-5.0, 13.0], abs=1e-12)
    assert force["ylabel"] == "normal force (N)" and slip["ylabel"] == "slip speed (m/s)"
    assert slip["yscale"] == "log"
    assert [ln["model"] for ln in slip["lines"] if ln["model"]] == ["mujoco"]
    assert [ln["of"] for ln in slip["lines"] if ln["of"]] == ["mujoco"]
    (thr,) = [ln for ln in force["lines"] if ln["label"] == "10 % of the weight"]
    assert thr["color"] == draw.NEUTRAL
    assert ">no contact engine ran<" not in svg
    plain = sfig.contact_figure({k: v for k, v in _series().items() if k != "mujoco"}, ENGINES)
    f2, s2 = _figdata(plain)["axes"]
    assert not [ln for ln in f2["lines"] if ln["label"] == "10 % of the weight"]
    assert ">no contact engine ran<" in plain and not s2["lines"]
    assert len([ln for ln in f2["lines"] if ln["model"] is None and ln["n"] == 2]) == 2  # 0 N, mark
    # without a reference the force axis is matplotlib's own (not the padded [-5, 13])
    noref = _figdata(sfig.contact_figure({"mujoco": _series()["mujoco"]}, ENGINES))["axes"][0]
    assert noref["ylim"] != pytest.approx([-5.0, 13.0], abs=1e-3)


def test_states_figure_has_one_titled_panel_per_coordinate():
    _fresh()
    svg = sfig.states_figure(_series(), ENGINES, WINDOW)
    axes = _figdata(svg)["axes"]
    assert [a["title"] for a in axes] == ["phi (rad)", "theta (rad)", "psi (rad)", "x (m)",
                                          "y (m)", "a1 (rad)", "a2 (rad)", "a3 (rad)", "a4 (rad)"]
    for a in axes:
        assert [ln["model"] for ln in a["lines"] if ln["model"]] == [REF, "pinocchio", "mujoco"]
        assert len(a["spans"]) == 1
    labelled = [a for a in axes if any(ln["label"] == REF for ln in a["lines"])]
    assert [a["id"] for a in labelled] == ["cv-axes-2"]  # the top right panel carries the legend
    assert any(ln["label"] == "lift-off (model's colour)" for ln in axes[2]["lines"])
    assert not any(ln["label"] == "lift-off (model's colour)" for ln in axes[0]["lines"])
    # phi is i + 1 for the i-th model: the first panel's y range holds 1..3
    assert axes[0]["ylim"][0] < 1.0 and axes[0]["ylim"][1] > 3.0
    # x = k (i + 1): at 1.5 s (k = 3) the third model is at 9 m
    assert axes[3]["ylim"][1] > 9.0 - 1e-9
    assert [a["xlabel"] for a in axes[6:]] == ["t (s)"] * 3
    assert 'aria-label="States against time, one panel per coordinate' in svg
    assert sfig.STATES[3] == (3, "x", "m") and len(sfig.STATES) == 9
    assert [s[0] for s in sfig.STATES] == list(range(9))
    assert _figdata(svg)["width_pt"] > 0


def test_convergence_figure_one_panel_per_scenario_a_marker_per_setting():
    _fresh()
    assert sfig.run_label({"engine": "mujoco", "setting": "RK4"}) == "mujoco RK4"
    assert sfig.run_label({"engine": "pybullet", "setting": "-"}) == "pybullet"
    assert sfig.run_label({"engine": "drake", "setting": ""}) == "drake"
    runs = [{"engine": "mujoco", "setting": "RK4", "dt_s": [1e-3, 5e-4], "error_m": [1e-6, 2e-7]},
            {"engine": "mujoco", "setting": "Euler", "dt_s": [1e-3, 5e-4], "error_m": [1e-5, 5e-6]},
            {"engine": "pybullet", "setting": "-", "dt_s": [1e-3, 5e-4], "error_m": [1e-4, 5e-5]}]
    study = {"scenarios": {"free_slow": {"runs": runs}, "double_half": {"runs": runs[:1]}}}
    svg = sfig.convergence_figure(study, ENGINES)
    a, b = _figdata(svg)["axes"]
    assert (a["title"], b["title"]) == ("free_slow", "double_half")
    assert a["xscale"] == a["yscale"] == b["xscale"] == b["yscale"] == "log"
    assert a["xlabel"] == b["xlabel"] == "dt (s)"
    assert a["ylabel"] == "largest path error (m)" and b["ylabel"] == ""
    assert [ln["label"] for ln in a["lines"]] == ["mujoco RK4", "mujoco Euler", "pybullet"]
    assert [ln["marker"] for ln in a["lines"]] == ["o", "s", "o"]
    assert [ln["model"] for ln in a["lines"]] == ["mujoco", "mujoco", "pybullet"]
    assert [ln["n"] for ln in b["lines"]] == [2]
    assert ('aria-label="Convergence of the contact engines: the largest contact-path error in '
            "metres against the time step in seconds, log-log, one panel per scenario, one line "
            'per engine and setting."') in svg
    many = [{"engine": "e", "setting": str(k), "dt_s": [1e-3, 5e-4], "error_m": [1e-6, 2e-7]}
            for k in range(5)]
    (c,) = _figdata(sfig.convergence_figure({"scenarios": {"s": {"runs": many}}}))["axes"]
    assert [ln["marker"] for ln in c["lines"]] == ["o", "s", "^", "D", "o"]
    (e,) = _figdata(sfig.convergence_figure({}))["axes"]
    assert e["lines"] == [] and e["ylabel"] == "largest path error (m)"


# -- the report part ---------------------------------------------------------------------------------
def _study(**over):
    study = {"date": "d", "command": "  python benchmarks/convergence.py \n",
             "machine": {"cpu": "Xeon", "cpu_count": 2, "platform": "Linux"},
             "versions": {"mujoco": "3.1", "pybullet": "3.2"},
             "scenarios": {"free_slow": {"runs": [
                 {"engine": "mujoco", "setting": "RK4", "dt_s": [1e-3, 5e-4],
                  "error_m": [1e-6, 2.5e-7], "order": 2.0},
                 {"engine": "pybullet", "setting": "-", "dt_s": [1e-3, 5e-4],
                  "error_m": [0.125, 0.0625], "order": 1.0}]},
                 "double_half": {"runs": [
                     {"engine": "mujoco", "setting": "RK4", "dt_s": [0.01, 0.005, 0.0025],
                      "error_m": [0.5, 0.25, 0.0123456], "order": 1.234}]}}}
    study.update(over)
    return study


def test_convergence_study_reads_a_record_and_names_what_is_wrong(tmp_path):
    assert srep.CONVERGENCE_RECORD.name == "convergence.json"
    assert srep.CONVERGENCE_RECORD.parent.name == "benchmarks"
    assert (srep.CONVERGENCE_RECORD.parents[1] / "crossval" / "families").is_dir()
    assert srep.convergence_study(tmp_path / "absent.json") is None
    good = tmp_path / "c.json"
    good.write_text(json.dumps(_study()))
    assert srep.convergence_study(good) == _study()
    assert srep.convergence_study(str(good)) == _study()

    def error(doc, text=None):
        p = tmp_path / "bad.json"
        p.write_text(text if text is not None else json.dumps(doc))
        with pytest.raises(DataFileError) as err:
            srep.convergence_study(p)
        return str(err.value).removeprefix(f"{p}: ")

    one = _study()
    one["scenarios"]["free_slow"]["runs"][1]["dt_s"] = [1e-3]
    one["scenarios"]["free_slow"]["runs"][1]["error_m"] = [0.1]
    assert error(one) == ("not a convergence study (ValueError: run pybullet -: dt_s and "
                          "error_m differ in length or have fewer than two points)")
    uneven = _study()
    uneven["scenarios"]["double_half"]["runs"][0]["dt_s"] = [0.01, 0.005]
    assert error(uneven) == ("not a convergence study (ValueError: run mujoco RK4: dt_s and "
                             "error_m differ in length or have fewer than two points)")
    lacking = {k: v for k, v in _study().items() if k not in ("date", "machine")}
    assert error(lacking) == "not a convergence study (KeyError: 'date, machine')"
    assert error({k: v for k, v in _study().items() if k != "versions"}) == (
        "not a convergence study (KeyError: 'versions')")
    assert error(None, "{") .startswith("not a convergence study (JSONDecodeError: ")
    assert error({"date": 1}) == "not a convergence study (KeyError: 'scenarios')"
    assert error({"scenarios": {"s": {"runs": [1]}}}) .startswith(
        "not a convergence study (TypeError: ")
    d = tmp_path / "dir.json"
    d.mkdir()
    assert srep.convergence_study(d) is None  # not a file


def test_convergence_part_tables_every_run_in_every_scenario():
    assert srep.convergence_part(None, "<svg/>") is None
    part = srep.convergence_part(_study(), "<svg>x</svg>")
    assert str(part["svg"]) == "<svg>x</svg>" and hasattr(part["svg"], "__html__")
    assert part["date"] == "d" and part["command"] == "python benchmarks/convergence.py"
    assert part["machine"] == "Xeon, 2 cores, Linux"
    assert part["versions"] == "mujoco 3.1, pybullet 3.2"
    assert part["scenarios"] == ["free_slow", "double_half"]
    assert part["rows"] == [
        {"run": "mujoco RK4", "cells": [("2.00", "2.50e-07", "5.00e-04"),
                                        ("1.23", "0.01235", "0.0025")]},
        {"run": "pybullet", "cells": [("1.00", "0.0625", "5.00e-04"), ("-", "-", "-")]}]
    bare = srep.convergence_part(_study(machine={}, command=None) if False else
                                 {k: v for k, v in _study(machine={}).items() if k != "command"},
                                 "")
    assert bare["machine"] == "?, ? cores, ?" and bare["command"] == ""
    nomachine = srep.convergence_part({k: v for k, v in _study().items() if k != "machine"}, "")
    assert nomachine["machine"] == "?, ? cores, ?"


def test_scenario_of_and_windows():
    assert srep.scenario_of("free_slow, 0-1 s", ["free_slow"]) == "free_slow"
    assert srep.scenario_of("free_slow,x", ["free_slow"]) == "free_slow"
    assert srep.scenario_of("free_slow", ["a", "free_slow"]) == "free_slow"
    assert srep.scenario_of("free, slow", ["free_slow"]) is None
    series = {REF: {}, "mujoco": {}, "pinocchio": {}}
    results = {"scenarios": {"s": {"t_end": 3.0}}, "checks": [
        {"where": "s, 0-3 s", "engine": "mujoco", "details": {"horizon": 2.0}},
        {"where": "s", "engine": "mujoco", "details": {"horizon": 1.5}},
        {"where": "s", "engine": "mujoco", "details": {"horizon": 2.5}},
        {"where": "s", "engine": "pinocchio", "details": {}},
        {"where": "s", "engine": "pinocchio"},
        {"where": "s", "engine": "drake", "details": {"horizon": 0.1}},
        {"where": "other", "engine": REF, "details": {"horizon": 0.2}},
        {"where": "s", "engine": REF, "details": {"horizon": 2.75}}]}
    assert srep.windows(results, "s", series) == {
        "t_end": 3.0, "horizon": {REF: 2.75, "mujoco": 1.5, "pinocchio": None}}


def test_window_text_and_cut_text():
    assert srep.window_text({"t_end": 2.0, "horizon": {"a": None, "b": 2.0, "c": 3.0}}) == (
        "every model is compared over the whole horizon, 0-2 s")
    assert srep.window_text({"t_end": 2.0, "horizon": {"a": 0.5, "b": None, "c": 1.25}}) == (
        "compared over 0-2 s except a to 0.5 s, c to 1.25 s (after lift-off or once the contact "
        "is unsafe; shaded)")
    series = {"a": {"lift_off_time": 0.5}, "b": {"lift_off_time": None}}
    assert srep.cut_text({"t_end": 2.0, "horizon": {"a": None}}, series) == ""
    # last instant of interest 0.8 (a's window), over 1 - 0.2: 1 s of 2
    assert srep.cut_text({"t_end": 2.0, "horizon": {"a": 0.8}}, series) == (
        " Time axes drawn to 1 s of 0-2 s: the last compared instant or lift-off, then 20% of "
        "the axis (the rest of the horizon, after lift-off, is in results.json and the "
        "animation).")
    # 1.9 / 0.8 is past the end: the whole horizon, no cut
    assert srep.cut_text({"t_end": 2.0, "horizon": {"a": 1.9}}, series) == ""
    assert srep.cut_text({"t_end": 2.0, "horizon": {"a": 1.6}}, series) == ""  # exactly 2.0


def _setup(**over):
    s = {"q0": [0.0, 1.5707963267948966, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
         "qd0": [0.0, 0.0, -6.283185307179586, 6.283185307179586, 0.0, 0.0, 0.0, 0.0, 0.0],
         "tau": [-1.0, 0.0, 0.5, 0.0], "b_motor": 0.0, "b_roll": 0.0, "weight": 49.05,
         "description": "desc", "paper_ref": "Fig. 4"}
    s.update(over)
    return s


def test_setup_text_and_table_state_the_start():
    assert srep.setup_text(_setup()) == (
        "Start: phi = 0, theta = 1.571, psi = 0, x = 0, y = 0, a1 = 0, a2 = 0, a3 = 0, a4 = 0 "
        "(rad, m); initial rates: dpsi/dt = -6.283, dx/dt = 6.283 (rad/s, m/s); constant "
        "torques tau1 = -1 N m, tau3 = 0.5 N m; no damping.")
    still = _setup(qd0=[0.0] * 9, tau=[0.0] * 4, b_motor=0.0, b_roll=0.25)
    assert srep.setup_text(still).endswith(
        "initial rates: at rest (rad/s, m/s); no motor torque; damping b_motor = 0, "
        "b_roll = 0.25.")
    assert srep.setup_text(_setup(b_motor=0.125)).endswith("damping b_motor = 0.125, b_roll = 0.")
    assert srep.setup_text(None) == "" and srep.setup_text({}) == ""
    t = srep.setup_table(_setup(b_motor=0.125, b_roll=0.25))
    assert t["coords"] == ["phi (rad)", "theta (rad)", "psi (rad)", "x (m)", "y (m)", "a1 (rad)",
                           "a2 (rad)", "a3 (rad)", "a4 (rad)"]
    assert t["rates"][3] == "dx/dt (m/s)" and t["rates"][0] == "dphi/dt (rad/s)"
    assert len(t["rates"]) == 9
    assert t["q0"] == ["0", "1.571", "0", "0", "0", "0", "0", "0", "0"]
    assert t["qd0"][2:4] == ["-6.283", "6.283"]
    assert t["tau"] == ["-1", "0", "0.5", "0"]
    assert t["damping"] == [("b_motor", "0.125", "N m s/rad"), ("b_roll", "0.25", "N s/m")]
    assert srep.setup_table(None) is None and srep.setup_table({}) is None
    assert srep.COORDS[3:5] == ("x", "y") and srep.UNITS[3:5] == ("m", "m")


def _results():
    series = {REF: {"lift_off_time": 0.4375}, "mujoco": {"lift_off_time": None}}
    checks = [dict(_check("slip", "s, 0-2 s", "mujoco", 0.5, horizon=1.0), severity="fail",
                   passed=False),
              _check("energy_drift", "s", REF, 1e-9, horizon=1.5),
              _check("slip", "s_long", "mujoco", 0.25),
              _check("slip", "t", "mujoco", 0.25)]
    return {"engines": {REF: ENGINES[REF], "mujoco": ENGINES["mujoco"],
                        "pybullet": {"kind": "contact"}},
            "checks": checks, "summary": {"scenarios_not_run": {"u": "why"}},
            "scenarios": {"s": {"series": series, "t_end": 2.0, "wall_time_s": 0.123456,
                                "setup": _setup(), "friction_ratio_max": 2.25,
                                "animation": {"t": [0.0], "R": 1.0, "source": REF,
                                              "models": {REF: {"centre": [[0, 0, 1]],
                                                               "bobs": []}}}},
                          "t": {"series": {"mujoco": {"lift_off_time": 1.0}}, "t_end": 1.0,
                                "wall_time_s": 0.5}}}


def test_scenario_figures_jobs_in_order():
    from crossval.families.common import figures as draw

    r = _results()
    out = r["scenarios"]["s"]
    jobs = srep.scenario_figures(r, "s", out, r["engines"])
    assert [fn for fn, _ in jobs] == [sfig.error_figure, sfig.states_figure, sfig.energy_figure,
                                      sfig.contact_figure, draw.path_figure]
    window = {"t_end": 2.0, "horizon": {REF: 1.5, "mujoco": 1.0}}
    assert jobs[0][1] == (out["series"], r["engines"], window)
    assert all(args == jobs[0][1] for _, args in jobs[:3]) and jobs[4][1] == jobs[0][1]
    assert jobs[3][1] == (out["series"], r["engines"], window, 49.05)
    assert srep.scenario_figures(r, "t", r["scenarios"]["t"], {})[3][1][3] is None
    assert srep.SCENARIO_FIGURES == ("error_svg", "states_svg", "energy_svg", "contact_svg",
                                     "path_svg")


def test_lift_off_rows_name_every_model_in_every_scenario():
    r = _results()
    assert srep.lift_off_rows(r) == {
        "engines": [REF, "mujoco"],
        "rows": [{"scenario": "s", "t_end": "2", "times": ["0.4375", "-"]},
                 {"scenario": "t", "t_end": "1", "times": ["not run", "1"]}]}


def test_a_scenarios_part_states_its_window_and_checks():
    r = _results()
    svgs = [f"<svg>{k}</svg>" for k in range(5)]
    s = srep.scenario(r, "s", r["scenarios"]["s"], svgs)
    w = ("compared over 0-2 s except lagrangian to 1.5 s, mujoco to 1 s (after lift-off or "
         "once the contact is unsafe; shaded)")
    cut = (" Time axes drawn to 1.875 s of 0-2 s: the last compared instant or lift-off, then "
           "20% of the axis (the rest of the horizon, after lift-off, is in results.json and "
           "the animation).")
    assert s["name"] == "s" and s["t_end"] == "2" and s["wall_time"] == "0.1235"
    assert s["description"] == "desc" and s["paper_ref"] == "Fig. 4"
    assert s["setup"] == srep.setup_text(_setup()) and s["setup_table"]["tau"][0] == "-1"
    assert s["window"] == w and s["cut"] == cut
    assert [str(s[k]) for k in srep.SCENARIO_FIGURES] == svgs
    assert all(hasattr(s[k], "__html__") for k in srep.SCENARIO_FIGURES)
    assert s["captions"] == {
        "path": "Path of the contact point (lagrangian, mujoco); each engine's against the "
                "Lagrangian's, faded after the first compared window ends, the axes zoomed to "
                "the part the time axes show.",
        "states": f"The nine coordinates against time, one panel each, every model overlaid; "
                  f"{w}.{cut}",
        "energy": "Energy change E - E0 and the motors' work W; below, the balance error "
                  f"|E - E0 - W| that the energy_drift check bounds; {w}.{cut}",
        "error": "Distance of each engine's contact point from the Lagrangian's (the "
                 f"contact_path check); {w}.{cut}",
        "contact": "Ground normal force, on the Lagrangian's scale (a contact engine's bounce "
                   "beyond it is marked at the edge with its value; the reference lifts off "
                   "where it reaches 0) and the contact engines' slip speed (the slip check); "
                   f"{w}.{cut}"}
    assert s["lift_off"] == {REF: "0.4375", "mujoco": "-"}
    assert s["friction_ratio_max"] == "2.25"
    assert [(c["where"], c["severity"]) for c in s["checks"]] == [("s, 0-2 s", "fail"),
                                                                  ("s", "pass")]
    bare = srep.scenario(r, "t", r["scenarios"]["t"], svgs)
    assert bare["description"] == bare["paper_ref"] == bare["setup"] == "" and bare["cut"] == ""
    assert bare["setup_table"] is None and bare["friction_ratio_max"] == "-"
    assert bare["captions"]["path"].endswith("the Lagrangian's, the whole horizon drawn.")
    assert bare["window"] == "every model is compared over the whole horizon, 0-1 s"
    assert [c["where"] for c in bare["checks"]] == ["t"]


def test_report_part_draws_only_the_missing_figures():
    r = _results()
    part = srep.PART
    assert (part.anchor, part.title, part.template, part.summary_template) == (
        "scenarios", "Scenarios", "scenarios.html.j2", "scenarios_summary.html.j2")
    assert "lift_off_time" in part.agreement and "trajectory_state" in part.agreement
    assert len(part.agreement) == 8
    given = {"s": ["a"] * 5, "t": ["b"] * 5, srep.CONVERGENCE_SVG: ["c"]}
    assert part.figures(r, given) == {}
    jobs = part.figures(r, {"s": ["a"] * 5})
    assert list(jobs) == ["t", srep.CONVERGENCE_SVG]
    assert [fn for fn, _ in jobs["t"]][0] is sfig.error_figure and len(jobs["t"]) == 5
    ((fn, args),) = jobs[srep.CONVERGENCE_SVG]
    assert fn is sfig.convergence_figure and args[1] is r["engines"]
    assert args[0] == srep.convergence_study()
    assert part.figures({"engines": {}}, {}) == {}
    assert part.section({"engines": {}}) is None
    sec = part.section(r, given)
    assert [s["name"] for s in sec["scenarios"]] == ["s", "t"]
    assert str(sec["scenarios"][1]["error_svg"]) == "b"
    assert str(sec["convergence"]["svg"]) == "c"
    assert sec["convergence"]["scenarios"] == list(srep.convergence_study()["scenarios"])
    nofig = part.section(r, {"s": ["a"] * 5, "t": ["b"] * 5, srep.CONVERGENCE_SVG: []})
    assert nofig["convergence"] is None
    assert srep.CONVERGENCE_SVG == "(convergence figure)"


def test_report_part_draws_what_it_is_not_given(monkeypatch):
    from crossval.families.common import figures as draw

    monkeypatch.setattr(draw, "WORKERS", 1)  # drawn here, one after the other
    r = _results()
    r["scenarios"]["t"]["series"] = {"mujoco": _series()["mujoco"]}
    r["scenarios"]["t"]["t_end"] = 2.0
    drawn = srep.PART._draw(r, {"s": ["a"] * 5})
    assert list(drawn) == ["t", srep.CONVERGENCE_SVG] and len(drawn["t"]) == 5
    (conv,) = drawn[srep.CONVERGENCE_SVG]
    assert 'aria-label="Convergence of the contact engines' in conv
    assert [_figdata(svg)["axes"][0]["ylabel"] for svg in drawn["t"][:1]] == ["|xy - xy_ref| (m)"]
    assert 'aria-label="States against time' in drawn["t"][1]
    assert 'aria-label="Energy change' in drawn["t"][2]
    assert 'aria-label="Ground normal force' in drawn["t"][3]


def test_report_summary_links_and_frames():
    r = _results()
    summ = srep.PART.summary(r)
    assert summ.not_run == {"u": "why"}
    assert str(summ.quick) == ("1-s horizons, the paper's three scenarios unless "
                               "<code>--scenarios</code> names others")
    assert hasattr(summ.quick, "__html__")
    assert summ.data == {"lift_off_table": srep.lift_off_rows(r)}
    empty = srep.PART.summary({"engines": {}})
    assert empty.not_run == {} and not empty.data and not empty.quick
    assert srep.PART.summary({"scenarios": {}, "summary": {}, "engines": {}}).not_run == {}
    f = {"evidence": "s lifts off; s_long is fine", "figures": {"t": 1}}
    results = {"scenarios": {"s": {}, "t": {}, "s_lo": {}, "u": {}}}
    assert srep.PART.links(f, results) == [("scenario s", "#scenario-s"),
                                           ("scenario t", "#scenario-t")]
    assert srep.PART.links({"evidence": "xs, s_", "figures": {}}, results) == []
    assert srep.PART.links({"evidence": "(u)"}, results) == [("scenario u", "#scenario-u")]
    assert srep.PART.links({}, {}) == []
    # a finding without figures or evidence names nothing, whatever the scenarios are called
    assert srep.PART.links({"evidence": "x"}, {"scenarios": {"null": {}, "None": {}}}) == []
    assert srep.PART.links({"figures": {}}, {"scenarios": {"XXXX": {}}}) == []
    frames = srep.PART.frames({"scenarios": {
        "new": {"animation": {"t": [0.0], "R": 1.0, "source": REF, "models": {"m": 1}}},
        "old": {"animation": {"t": [0.5], "R": 2.0, "centre": [[1]], "bobs": [[2]]}},
        "none": {}}})
    assert frames == {"new": {"t": [0.0], "R": 1.0, "source": REF, "models": {"m": 1}},
                      "old": {"t": [0.5], "R": 2.0, "source": "",
                              "models": {"reference": {"centre": [[1]], "bobs": [[2]]}}}}
    named = srep.PART.frames({"scenarios": {"o": {"animation": {
        "t": [], "R": 1.0, "source": "pin", "centre": [], "bobs": []}}}})
    assert named["o"]["models"] == {"pin": {"centre": [], "bobs": []}}
    assert srep.PART.frames({}) == {}


def test_scenario_svgs_draw_from_the_jobs_own_output():
    out = {"series": {"mujoco": _series()["mujoco"]}, "t_end": 2.0,
           "results": [_check("slip", "s", "mujoco", horizon=1.2)]}
    svgs = srep.scenario_svgs("s", out, ENGINES)
    assert len(svgs) == 5
    assert _figdata(svgs[0])["facts"]["time_axis"] == {"shown_to": pytest.approx(1.5, abs=1e-12),
                                                       "t_end": 2.0, "cut": True}  # 1.2 / 0.8


def _unnamed(label) -> bool:
    """A matplotlib label the legend leaves out."""
    return label is None or label == "" or label.startswith("_")


def _snapshots(monkeypatch) -> list:
    """What each figure of this test holds when it is rendered (the figure is emptied for reuse
    right after): per axes its horizontal lines (y, label), its texts (text, position, ha, va,
    in axes coordinates?), its shaded spans' labels, its model lines' labels, its legend and its
    y limits; and the figure's alt text."""
    from crossval.families.common import figures as draw

    shots = []
    real = draw.time_figure_svg

    def snapshot(fig, alt, *args, **kw):
        axes = []
        for ax in fig.axes:
            flat = [ln for ln in ax.lines if list(ln.get_xdata()) == [0, 1]
                    and len(set(np.asarray(ln.get_ydata(), float))) == 1]
            axes.append({
                "hlines": sorted((float(ln.get_ydata()[0]), ln.get_label()) for ln in flat),
                "texts": [(t.get_text(), tuple(t.get_position()), t.get_ha(), t.get_va(),
                           t.get_transform() is ax.transAxes) for t in ax.texts],
                "spans": [p.get_label() for p in ax.patches],
                "model_labels": [ln.get_label() for ln in ax.lines if ln not in flat],
                "legend": ax.get_legend() is not None,
                "data_lws": [ln.get_linewidth() for ln in ax.lines if len(ln.get_xdata()) > 2],
                "ylim": tuple(ax.get_ylim())})
        shots.append({"alt": alt, "axes": axes, "args": args})
        return real(fig, alt, *args, **kw)

    monkeypatch.setattr(draw, "time_figure_svg", snapshot)
    return shots


def test_contact_figure_draws_zero_the_threshold_the_window_and_its_alt_text(monkeypatch):
    _fresh()
    shots = _snapshots(monkeypatch)
    base = _series()
    # first, a model the engine table does not list: looked past for the reference
    series = {"other": {**base["pinocchio"], "lift_off_time": None}, **base}
    sfig.contact_figure(series, ENGINES, WINDOW, weight=20.0)
    force, slip = shots[-1]["axes"]
    assert [y for y, _ in force["hlines"]] == [0.0, 2.0]  # 0 N and 10 % of the 20 N weight
    assert _unnamed(force["hlines"][0][1]) and force["hlines"][1][1] == "10 % of the weight"
    assert force["legend"] and not slip["legend"]
    # the window after the earliest end (pinocchio's 1.2 s) is shaded in both panels, named once
    assert force["spans"] == ["not compared"] and len(slip["spans"]) == 1
    assert _unnamed(slip["spans"][0])
    assert "lift-off (model's colour)" in force["model_labels"]
    assert all(_unnamed(lab) for lab in slip["model_labels"])
    assert shots[-1]["alt"] == (
        "Ground normal force in newtons and, below, the contact engines' slip speed in metres "
        "per second on a log scale, against time; a force beyond the axis is marked at its "
        "edge with its value.")
    assert slip["texts"] == []


@pytest.mark.parametrize("normal, ylim", [
    ([2.0, 8.0, 5.0, 4.0, 3.0], (-2.0, 10.0)),     # all above 0: the axis still holds 0
    ([-8.0, -2.0, -5.0, -4.0, -3.0], (-10.0, 2.0)),  # all below 0: the axis still holds 0
    ([0.0, 0.0, 0.0, 0.0, 0.0], (-2.5e-10, 2.5e-10)),  # a flat 0: padded by a quarter of 1e-9
])
def test_contact_figure_force_axis_is_the_references_range_with_zero(monkeypatch, normal, ylim):
    _fresh()
    shots = _snapshots(monkeypatch)
    series = _series()
    series[REF]["normal_force"] = normal
    sfig.contact_figure(series, ENGINES, WINDOW)
    assert shots[-1]["axes"][0]["ylim"] == pytest.approx(ylim, rel=1e-12, abs=1e-22)


def test_contact_figure_without_a_contact_engine_says_so_in_the_middle_of_its_panel(monkeypatch):
    _fresh()
    shots = _snapshots(monkeypatch)
    sfig.contact_figure({k: v for k, v in _series().items() if k != "mujoco"}, ENGINES, WINDOW)
    assert shots[-1]["axes"][1]["texts"] == [
        ("no contact engine ran", (0.5, 0.5), "center", "center", True)]


def test_states_figure_legend_line_widths_and_alt_text(monkeypatch):
    _fresh()
    shots = _snapshots(monkeypatch)
    sfig.states_figure(_series(), ENGINES, WINDOW)
    axes = shots[-1]["axes"]
    assert [a["legend"] for a in axes] == [False, False, True] + [False] * 6  # top row, last
    assert all(a["data_lws"] == [1.0, 1.0, 1.0] for a in axes)  # three models, 1 pt each
    assert shots[-1]["alt"] == ("States against time, one panel per coordinate: Euler angles and "
                                "pendulum angles in radians, position in metres; one line per "
                                "model.")
    assert shots[-1]["args"][1] == WINDOW["t_end"]
    sfig.states_figure(_series(), ENGINES, {**WINDOW, "t_end": 2.5})
    assert shots[-1]["args"][1] == 2.5  # the window's end, not the last sample's 2.0


def test_energy_figure_names_its_lines_in_the_top_panel_only(monkeypatch):
    _fresh()
    shots = _snapshots(monkeypatch)
    sfig.energy_figure(_series(), ENGINES, WINDOW)
    top, bottom = shots[-1]["axes"]
    assert top["spans"] == ["not compared"] and [_unnamed(x) for x in bottom["spans"]] == [True]
    assert all(_unnamed(lab) for lab in bottom["model_labels"])
    assert shots[-1]["alt"] == ("Energy change and motor work against time in joules, and below "
                                "the energy balance error |E - E0 - W| on a log scale, one line "
                                "per model.")


def test_a_figures_time_axis_ends_at_the_windows_end_not_the_last_sample(monkeypatch):
    _fresh()
    shots = _snapshots(monkeypatch)
    sfig.contact_figure(_series(), ENGINES, {**WINDOW, "t_end": 2.5})
    assert shots[-1]["args"][1] == 2.5
    sfig.contact_figure(_series(), ENGINES)  # no window: the longest series' last time
    assert shots[-1]["args"][1] == 2.0
