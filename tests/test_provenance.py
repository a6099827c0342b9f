"""What is recorded is what ran: each documented setting asserted where it takes effect (the
compiled model, the physics client, the plant, the integrator's arguments, the step actually
taken), and the recorded provenance (``settings()``, ``Trajectory.settings``, result metadata)
checked against it.

Simulations are 0.02 s (three samples); the engines' own functions are wrapped to look at what
they are given, and always called through.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import math

import numpy as np
import pytest

from crossval import lagrangian, models
from crossval.foundations.params import PAPER
from crossval.foundations.scenarios import get_scenario

T_END, N_SAMPLES = 0.02, 3  # sample spacing 0.01 s
DAMPED = PAPER.replace(b_motor=0.01, b_roll=0.02)
SCENARIO = "double_half"  # constant torques tau3 = tau4 = -0.5 from rest


def _spacing() -> float:
    return T_END / (N_SAMPLES - 1)


# -- MuJoCo ---------------------------------------------------------------------------------------
def _mj_snapshot(mujoco, m, d) -> dict:
    o = m.opt
    snap = {"timestep": float(o.timestep), "integrator": int(o.integrator), "cone": int(o.cone),
            "impratio": float(o.impratio), "tolerance": float(o.tolerance),
            "solver": int(o.solver), "iterations": int(o.iterations),
            "disableflags": int(o.disableflags), "enableflags": int(o.enableflags),
            "gravity": o.gravity.tolist(), "dof_damping": m.dof_damping.copy(),
            "geom_solref": m.geom_solref.copy()}
    return snap


def test_mujoco_records_the_options_it_steps_with(monkeypatch):
    mujoco = pytest.importorskip("mujoco")
    from crossval.engines.mujoco_ import MujocoEngine

    eng = MujocoEngine(PAPER)
    m, opt, MO = eng.model, eng.model.opt, models.MUJOCO_OPTIONS
    # the compiled model has the options the MJCF generator documents
    assert opt.timestep == MO["timestep"] and opt.impratio == MO["impratio"]
    assert opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert opt.iterations == MO["iterations"] and opt.tolerance == MO["tolerance"]
    assert opt.disableflags == 0  # no physics switched off (contact, gravity, damping, ...)
    assert opt.enableflags & mujoco.mjtEnableBit.mjENBL_ENERGY  # data.energy is filled
    assert opt.gravity.tolist() == [0.0, 0.0, -PAPER.g]
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert sorted(m.geom(g).name for g in colliding) == ["floor", "shell"]  # bobs visual only
    for g in colliding:
        assert m.geom_condim[g] == 3
        assert m.geom_friction[g].tolist() == [models.MUJOCO_FRICTION, 0.0, 0.0]
        assert m.geom_solref[g].tolist() == list(models.MUJOCO_SOLREF)
        assert m.geom_solimp[g].tolist() == list(models.MUJOCO_SOLIMP)
    assert not m.dof_damping.any() and not m.dof_armature.any() and not m.dof_frictionloss.any()
    bobs = [m.body(f"bob_{i + 1}").id for i in range(4)]
    assert all(m.body_inertia[b].tolist() == [PAPER.bob_inertia] * 3 for b in bobs)  # the file's
    # settings() reads the compiled model
    names = {int(v): k for k, v in mujoco.mjtIntegrator.__members__.items()}
    s = eng.settings()
    assert s["dt"] == opt.timestep and "mjINT_" + s["integrator"] == names[int(opt.integrator)]
    assert s["cone"] == "elliptic" and s["impratio"] == opt.impratio
    assert s["tolerance"] == opt.tolerance and s["solver"] == "NEWTON"
    assert s["iterations"] == opt.iterations == MO["iterations"]
    assert (s["condim"], s["friction"]) == (3, models.MUJOCO_FRICTION)
    assert s["solref"] == list(models.MUJOCO_SOLREF) and s["solimp"] == list(models.MUJOCO_SOLIMP)

    steps, contact = [], {}
    real_step = mujoco.mj_step

    def step(model, data, nstep=1):  # mj_step(m, d, n): n steps with one setting
        if model is m:
            steps.extend([_mj_snapshot(mujoco, model, data)] * nstep)
        real_step(model, data, nstep)
        if model is m and data.ncon:
            c = data.contact[0]
            contact.update(dim=int(c.dim), friction=c.friction.tolist(), solref=c.solref.tolist(),
                           solimp=c.solimp.tolist())

    monkeypatch.setattr(mujoco, "mj_step", step)
    tr = eng.simulate(SCENARIO, T_END, n_samples=N_SAMPLES)
    ran = steps[0]
    assert all(_same(x, ran) for x in steps)  # one setting for the whole run
    assert len(steps) == tr.meta["steps"] and math.isclose(len(steps) * ran["timestep"], T_END)
    rec = tr.settings
    assert rec["dt"] == ran["timestep"] == MO["timestep"]
    assert "mjINT_" + rec["integrator"] == names[ran["integrator"]]
    assert ran["cone"] == mujoco.mjtCone.mjCONE_ELLIPTIC and rec["cone"] == "elliptic"
    assert rec["impratio"] == ran["impratio"] and rec["tolerance"] == ran["tolerance"]
    assert rec["iterations"] == ran["iterations"]
    assert ran["solver"] == mujoco.mjtSolver.mjSOL_NEWTON and rec["solver"] == "NEWTON"
    assert ran["disableflags"] == 0 and ran["gravity"] == [0.0, 0.0, -PAPER.g]
    assert rec["dof_damping"] == float(ran["dof_damping"].max()) == 0.0
    # the contact MuJoCo solved is the recorded one (mixed from the two geoms)
    assert contact, "the shell never touched the floor"
    assert contact["dim"] == rec["condim"] and contact["friction"][:2] == [rec["friction"]] * 2
    assert contact["solref"] == rec["solref"] and contact["solimp"] == rec["solimp"]

    # per-run overrides run and are recorded, and the model is left as it was
    steps.clear()
    contact.clear()
    damped = eng.with_params(DAMPED)
    tr = damped.simulate(SCENARIO, T_END, n_samples=N_SAMPLES, dt=3e-4, integrator="implicitfast",
                         impratio=10.0, solref=(1e-3, 1.0))
    ran, rec = steps[0], tr.settings
    assert rec["dt"] == ran["timestep"] == _spacing() / 34  # 3e-4 shrunk to fit the grid
    assert len(steps) == tr.meta["steps"] == 68
    assert ran["integrator"] == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert rec["integrator"] == "IMPLICITFAST"
    assert rec["impratio"] == ran["impratio"] == 10.0
    assert rec["solref"] == contact["solref"] == [1e-3, 1.0]
    assert all(ran["geom_solref"][g].tolist() == [1e-3, 1.0] for g in colliding)
    pend = [m.jnt_dofadr[m.joint(j).id] for j in models.PENDULUM_JOINTS]
    free = m.jnt_dofadr[m.joint("root").id]
    assert ran["dof_damping"][pend].tolist() == [DAMPED.b_motor] * 4
    assert ran["dof_damping"][[free, free + 1]].tolist() == [DAMPED.b_roll] * 2
    assert not ran["dof_damping"][free + 2:free + 6].any()
    assert rec["dof_damping"] == float(ran["dof_damping"].max())
    assert eng.settings() == s and opt.timestep == MO["timestep"] and not m.dof_damping.any()
    assert opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and opt.impratio == MO["impratio"]


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


# -- PyBullet -------------------------------------------------------------------------------------
def test_pybullet_records_the_client_parameters_it_steps_with(monkeypatch):
    pybullet = pytest.importorskip("pybullet")
    from crossval.engines import pybullet_

    eng = pybullet_.PybulletEngine(PAPER)
    cid, body = eng.cid, eng.floating_body
    seen = []
    real_step = pybullet.stepSimulation

    def step(*args, **kw):  # a call takes numSubSteps steps of fixedTimeStep / numSubSteps
        if kw.get("physicsClientId") == cid:
            p = pybullet.getPhysicsEngineParameters(physicsClientId=cid)
            n = max(p["numSubSteps"], 1)
            h = p["fixedTimeStep"] / n  # as PhysicsServerCommandProcessor divides it
            assert pybullet_.substeps_exact(h, n)  # exactly n steps of h
            seen.extend([{**p, "fixedTimeStep": h, "numSubSteps": 0}] * n)
        return real_step(*args, **kw)

    monkeypatch.setattr(pybullet, "stepSimulation", step)
    for kw, dt, iterations in (({}, pybullet_.DEFAULT_DT, pybullet_.DEFAULT_SOLVER_ITERATIONS),
                               ({"dt": 3e-4, "solver_iterations": 20}, _spacing() / 34, 20)):
        seen.clear()
        tr = eng.simulate(SCENARIO, T_END, n_samples=N_SAMPLES, **kw)
        rec = tr.settings
        assert seen and all(p == seen[0] for p in seen)
        ran = seen[0]
        assert rec["dt"] == ran["fixedTimeStep"] == pytest.approx(dt, rel=1e-12)
        assert rec["solver_iterations"] == ran["numSolverIterations"] == iterations
        assert ran["numSubSteps"] == 0  # (the sub-steps unfolded above)
        assert len(seen) == tr.meta["steps"]
        assert math.isclose(len(seen) * ran["fixedTimeStep"], T_END)
        assert [ran[f"gravityAcceleration{c}"] for c in "XYZ"] == [0.0, 0.0, -PAPER.g]
    assert eng.settings()["dt"] == pybullet_.DEFAULT_DT
    assert eng.settings()["solver_iterations"] == pybullet_.DEFAULT_SOLVER_ITERATIONS
    # the contact and joint settings, in the client
    s = eng.settings()
    for b in (body, eng._plane):
        info = pybullet.getDynamicsInfo(b, -1, physicsClientId=cid)
        assert info[1] == s["lateral_friction"] == models.CONTACT_FRICTION
        assert (info[5], info[6], info[7]) == (s["restitution"], s["rolling_friction"],
                                               s["spinning_friction"]) == (0.0, 0.0, 0.0)
    for j in eng._pend:
        joint = pybullet.getJointInfo(body, j, physicsClientId=cid)
        assert joint[6] == 0.0 and joint[7] == 0.0  # joint damping, joint friction
        assert joint[11] == s["max_joint_velocity"]
        # URDF_USE_INERTIA_FROM_FILE: the bobs keep the file's inertia
        assert pybullet.getDynamicsInfo(body, j, physicsClientId=cid)[2] == pytest.approx(
            (PAPER.bob_inertia,) * 3, rel=1e-9)


# -- Drake ----------------------------------------------------------------------------------------
def test_drake_records_the_plant_it_steps(monkeypatch):
    pytest.importorskip("pydrake")
    from pydrake.multibody.plant import ContactModel, DiscreteContactApproximation

    from crossval.engines import drake_

    configs = []
    real_add = drake_.AddMultibodyPlant

    def add(config, builder):
        configs.append(config)
        return real_add(config, builder)

    monkeypatch.setattr(drake_, "AddMultibodyPlant", add)
    eng = drake_.DrakeEngine(DAMPED)
    approximations = {"tamsi": DiscreteContactApproximation.kTamsi,
                      "sap": DiscreteContactApproximation.kSap}
    for kw in ({}, {"dt": 3e-4, "approximation": "sap", "point_stiffness": 2e7}):
        tr = eng.simulate(SCENARIO, T_END, n_samples=N_SAMPLES, **kw)
        rec = tr.settings
        rig = eng.contact_rig(drake_.ContactSettings(**{
            f.name: rec[f.name] for f in dataclasses.fields(drake_.ContactSettings)}))
        plant, config = rig.plant, configs[-1]
        assert plant.time_step() == config.time_step == rec["dt"]
        # dt shrunk so that whole steps fill a sample spacing: 1e-4 -> 100, 3e-4 -> 34 steps
        assert rec["dt"] == pytest.approx(_spacing() / (34 if kw else 100), rel=1e-12)
        assert tr.meta["steps"] == round(T_END / rec["dt"])  # discrete updates actually taken
        assert plant.get_discrete_contact_approximation() == approximations[rec["approximation"]]
        assert plant.get_contact_model() == ContactModel.kPoint and rec["contact_model"] == "point"
        assert config.stiction_tolerance == rec["stiction_tolerance"]
        assert config.penetration_allowance == rec["penetration_allowance"]
        assert plant.get_sap_near_rigid_threshold() == rec["sap_near_rigid_threshold"]
        assert plant.has_sampled_output_ports() == rec["use_sampled_output_ports"]
        assert plant.gravity_field().gravity_vector().tolist() == [0.0, 0.0, -DAMPED.g]
        inspector = rig.scene_graph.model_inspector()
        props = [inspector.GetProximityProperties(g) for g in inspector.GetAllGeometryIds()]
        props = [p for p in props if p is not None]
        assert len(props) == 2  # ground and shell
        for p in props:
            assert p.GetProperty("material", "point_contact_stiffness") == rec["point_stiffness"]
            assert p.GetProperty("material", "hunt_crossley_dissipation") == \
                rec["hunt_crossley_dissipation"]
            assert p.GetProperty("material", "relaxation_time") == rec["relaxation_time"]
            mu = p.GetProperty("material", "coulomb_friction")
            assert (mu.static_friction(), mu.dynamic_friction()) == (
                rec["static_friction"], rec["dynamic_friction"])
        assert rec["combined_point_stiffness"] == rec["point_stiffness"] / 2
        # start "static": the centre at R minus the weight's static penetration
        assert rec["start"] == "static"
        assert tr.height[0] == pytest.approx(
            DAMPED.R - DAMPED.total_mass * DAMPED.g / rec["combined_point_stiffness"], abs=1e-15)
        assert [j.default_damping() for j in rig.joints] == [rec["b_motor"]] * 4 == [0.01] * 4
        assert rec["b_roll"] == DAMPED.b_roll
        for i in plant.GetJointActuatorIndices():
            a = plant.get_joint_actuator(i)
            assert (a.effort_limit(), a.default_rotor_inertia(), a.default_gear_ratio()) == (
                rec["actuator_effort_limit"], rec["rotor_inertia"], rec["gear_ratio"])
    assert rec["approximation"] == "sap" and rec["point_stiffness"] == 2e7
    assert eng.settings()["dt"] == drake_.DEFAULT_DT
    assert eng.settings()["approximation"] == drake_.DISCRETE_CONTACT_APPROXIMATION


# -- Pinocchio ------------------------------------------------------------------------------------
def test_pinocchio_records_the_step_it_integrates_with(monkeypatch):
    from crossval.engines.pinocchio_ import DEFAULT_DT, RKMK4, PinocchioEngine

    eng = PinocchioEngine(PAPER)
    hs, projections = [], []
    real_step, real_project = eng._rkmk4_step, eng._project

    def step(f, t, q, v, h):
        hs.append(h)
        return real_step(f, t, q, v, h)

    def project(q, v):
        projections.append(1)
        return real_project(q, v)

    monkeypatch.setattr(eng, "_rkmk4_step", step)
    monkeypatch.setattr(eng, "_project", project)
    for kw, h, n_steps in (({"integrator": "rkmk4"}, DEFAULT_DT, 40),
                           ({"dt": 3e-4}, _spacing() / 34, 68),
                           ({"integrator": "rkmk4", "project": False}, DEFAULT_DT, 40)):
        hs.clear()
        projections.clear()
        tr = eng.simulate(SCENARIO, T_END, n_samples=N_SAMPLES, **kw)
        assert set(hs) == {tr.settings["dt"]} and tr.settings["dt"] == pytest.approx(h, rel=1e-12)
        assert tr.settings["integrator"] == RKMK4 and tr.settings["rtol"] is None
        assert len(hs) == tr.meta["steps"] == n_steps
        assert math.isclose(sum(hs), T_END)
        assert tr.settings["project"] == kw.get("project", True)
        assert len(projections) == 1 + (n_steps if tr.settings["project"] else 0)


def test_pinocchio_records_its_adaptive_integrator(monkeypatch):
    """The default: RKMK-DOP853, one chart (and one projection) per sample interval here, the
    tolerances it ran with in settings, and no fixed step."""
    from crossval.engines import pinocchio_ as pm

    eng = pm.PinocchioEngine(PAPER)
    projections = []
    real_project = eng._project

    def project(q, v):
        projections.append(1)
        return real_project(q, v)

    monkeypatch.setattr(eng, "_project", project)
    for kw in ({}, {"rtol": 1e-9, "atol": 1e-11}, {"project": False}):
        projections.clear()
        tr = eng.simulate(SCENARIO, T_END, n_samples=N_SAMPLES, **kw)
        s = tr.settings
        assert s["integrator"] == pm.RKMK_DOP853 and s["dt"] is None
        assert (s["rtol"], s["atol"]) == (kw.get("rtol", pm.DEFAULT_RTOL),
                                          kw.get("atol", pm.DEFAULT_ATOL))
        assert tr.meta["charts"] == N_SAMPLES - 1  # spacing below CHART_MAX_SPAN, slow spin
        assert tr.meta["nfev"] >= 12 * tr.meta["steps"] and tr.meta["steps"] >= N_SAMPLES - 1
        assert len(projections) == 1 + (N_SAMPLES - 1 if s["project"] else 0)
    assert eng.settings()["integrator"] == pm.RKMK_DOP853
    assert eng.settings()["rtol"] == pm.DEFAULT_RTOL and eng.settings()["project"] is True


def test_pinocchio_charts_stay_short_and_small():
    """A sample interval longer than CHART_MAX_SPAN is split into charts; so is one where the
    shell turns more than about CHART_MAX_ANGLE."""
    from crossval.engines import pinocchio_ as pm

    eng = pm.PinocchioEngine(PAPER)
    tr = eng.simulate("free_slow", 0.2, n_samples=3)  # 0.1-s intervals: 5 charts each
    assert tr.meta["charts"] == 2 * math.ceil(0.1 / pm.CHART_MAX_SPAN)
    sc = get_scenario("free_slow")
    fast = (sc.q0, 40.0 * sc.qd0)  # |omega| = 20 pi rad/s: 0.5 rad in 8 ms
    tr = eng.simulate(fast, 0.02, n_samples=2)
    omega = float(np.linalg.norm(eng.floating_state(*fast)[1][3:6]))
    assert tr.meta["charts"] == math.ceil(0.02 / (pm.CHART_MAX_ANGLE / omega))


# -- the Lagrangian reference ---------------------------------------------------------------------
def test_lagrangian_records_what_it_passes_to_solve_ivp(monkeypatch):
    calls, problems = [], []
    real_ivp, real_problem = lagrangian.solve_ivp, lagrangian._Problem

    def solve_ivp(fun, t_span, y0, **kw):
        calls.append({"t_span": t_span, **kw})
        return real_ivp(fun, t_span, y0, **kw)

    def Problem(*args, **kw):  # the right-hand side as simulate builds it  # noqa: N802
        problems.append(real_problem(*args, **kw))
        return problems[-1]

    monkeypatch.setattr(lagrangian, "solve_ivp", solve_ivp)
    monkeypatch.setattr(lagrangian, "_Problem", Problem)
    for kw in ({}, {"rtol": 1e-9, "atol": 1e-11, "method": "elimination"},
               {"variant": "paper_literal"}):
        calls.clear()
        problems.clear()
        tr = lagrangian.simulate(SCENARIO, T_END, params=DAMPED, n_samples=N_SAMPLES, **kw)
        (call,), (prob,) = calls, problems
        rec = tr.settings
        assert call["method"] == rec["integrator"] == "DOP853"
        assert call["rtol"] == rec["rtol"] == kw.get("rtol", lagrangian.DEFAULT_RTOL)
        assert call["atol"] == rec["atol"] == kw.get("atol", lagrangian.DEFAULT_ATOL)
        assert call["t_span"] == (0.0, T_END) and np.array_equal(call["t_eval"], tr.t)
        assert prob.method == rec["method"] == kw.get("method", "kkt")
        assert prob.gen is lagrangian._GENERATED[rec["variant"]]
        assert rec["variant"] == kw.get("variant", "corrected")
        assert prob.params == DAMPED and rec["params"] == DAMPED.as_dict()
        assert rec["tau"] == get_scenario(SCENARIO).tau.tolist() == prob.tau_const.tolist()
    # the defaults of simulate are the documented ones, and what the run's report records
    sig = inspect.signature(lagrangian.simulate).parameters
    assert (sig["rtol"].default, sig["atol"].default) == (1e-12, 1e-14)
    assert (sig["integrator"].default, sig["method"].default) == ("DOP853", "kkt")
    from crossval.engines import get_engine, reference_engine

    assert get_engine(reference_engine()).settings() == {"integrator": "DOP853", "rtol": lagrangian.DEFAULT_RTOL,
                                    "atol": lagrangian.DEFAULT_ATOL}


def test_lagrangian_rk4_records_the_step_it_takes(monkeypatch):
    seen = []
    real = lagrangian._rk4

    def rk4(fun, y0, t_end, dt):
        ts, ys, nfev = real(fun, y0, t_end, dt)
        seen.append(np.diff(ts))
        return ts, ys, nfev

    monkeypatch.setattr(lagrangian, "_rk4", rk4)
    tr = lagrangian.simulate(SCENARIO, T_END, integrator="rk4", dt=3e-3)
    (steps,) = seen
    assert np.allclose(steps, tr.settings["dt"], rtol=1e-12, atol=0)
    assert tr.settings["dt"] == pytest.approx(T_END / 7) and len(steps) == 7
    assert tr.settings["rtol"] is None and tr.settings["atol"] is None
    assert tr.meta["nfev"] == 4 * len(steps)


# -- Table 1 --------------------------------------------------------------------------------------
class _Reached(Exception):
    """Raised by a spy once the sample count has reached the computation (so that the long
    Table 1 computation does not run)."""


def _stop_at_design_cells(monkeypatch) -> list:
    from crossval.studies.table1 import table

    seen = []

    def design_cells(design, rng, n_samples):
        seen.append(n_samples)
        raise _Reached

    monkeypatch.setattr(table, "_design_cells", design_cells)
    return seen


def test_table1_default_sample_count_reaches_the_computation(monkeypatch):
    from crossval import cli
    from crossval.families.table1.run import table1_job
    from crossval.studies import table1
    from crossval.studies.table1.cli import add_cli

    default = table1.DEFAULT_N_SAMPLES
    assert inspect.signature(table1.compute_table).parameters["n_samples"].default == default
    parser = argparse.ArgumentParser()
    add_cli(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["table"]).n_samples == default
    # `crossval table` with no options, and `crossval run`'s Table 1 phase
    seen = _stop_at_design_cells(monkeypatch)
    with pytest.raises(_Reached):
        cli.main(["table", "--json"])
    with pytest.raises(_Reached):
        table1_job(PAPER, 1, ("pinocchio",))
    assert seen == [default, default]
    # an explicit count reaches it unchanged, and is what the result's metadata records
    with pytest.raises(_Reached):
        cli.main(["table", "--n-samples", "1234"])
    assert seen[-1] == 1234
    from crossval.studies.table1 import table

    assert table._meta(PAPER, PAPER, 1, 1234)["n_samples"] == 1234


def test_table1_prototype_variants_record_the_samples_they_used(monkeypatch):
    """The prototype's variants cap the count (50 000) and record the count they used."""
    from crossval.foundations.params import PROTOTYPE
    from crossval.studies.table1 import optimise, prototype, table

    seen = []
    real = optimise.sampled_eccentricity

    def sampled(design, rng, n_samples, static=0.0):
        seen.append(n_samples)
        return real(design, rng, n_samples, static)

    def extreme(design, ratio2, starts, sign):  # the optimiser is not what is checked here
        return math.nan, np.asarray(design.from_free(starts[0]), dtype=float)

    monkeypatch.setattr(optimise, "sampled_eccentricity", sampled)
    monkeypatch.setattr(optimise, "_extreme", extreme)
    ideal = PROTOTYPE.replace(r_p=PROTOTYPE.R * math.sqrt(2 / 3), r_m=PROTOTYPE.R / math.sqrt(3))
    n = table.DEFAULT_N_SAMPLES
    variants = prototype._variants(PROTOTYPE, ideal, np.random.default_rng(0), n, 0.5,
                                   np.array([1.0, 0.0, 0.0]))
    assert seen == [min(n, prototype.VARIANT_MAX_SAMPLES)] * 4
    assert [v["n_samples"] for v in variants.values()] == seen


# -- the sweep ------------------------------------------------------------------------------------
def test_sweep_records_what_each_case_ran_with(monkeypatch):
    """Seed, horizon, samples, timeout and engines of a sweep's settings, against what reached
    each case's reference, engine and deadline (the seeds: tests/test_sweep_bookkeeping.py)."""
    from crossval.engines.pinocchio_ import PinocchioEngine
    from crossval.families.scenarios import sweep as runner
    from crossval.studies import sweep

    ran = {"lagrangian": [], "pinocchio": [], "deadline": []}
    real_ref, real_pin, real_deadline = lagrangian.simulate, PinocchioEngine.simulate, \
        runner.Deadline

    def ref(initial, t_end=None, *args, **kw):
        ran["lagrangian"].append((t_end, kw["n_samples"], initial[0].copy()))
        return real_ref(initial, t_end, *args, **kw)

    def pin(self, initial, t_end=None, *args, **kw):
        ran["pinocchio"].append((t_end, kw["n_samples"], initial[0].copy()))
        return real_pin(self, initial, t_end, *args, **kw)

    def deadline(seconds, *args, **kw):
        ran["deadline"].append(seconds)
        return real_deadline(seconds, *args, **kw)

    monkeypatch.setattr(lagrangian, "simulate", ref)
    monkeypatch.setattr(PinocchioEngine, "simulate", pin)
    monkeypatch.setattr(runner, "Deadline", deadline)
    t_end = 0.025  # not a multiple of the nominal 0.01-s spacing: 3 samples, 0.0125 s apart
    res = sweep.run_sweep(2, seed=9, t_end=t_end, engines=("pinocchio",), scheduler="serial",
                          timeout=30.0, progress=False)
    s = res["settings"]
    assert (s["n"], s["seed"], s["engines"], s["timeout_s"]) == (2, 9, ["pinocchio"], 30.0)
    assert ran["deadline"] == [s["timeout_s"]] * 2
    starts = [c.initial[0] for c in runner.make_cases(s["n"], s["seed"], s["t_end"])]
    for model in ("lagrangian", "pinocchio"):
        assert [(t, n) for t, n, _ in ran[model]] == [(s["t_end"], s["n_samples"])] * 2
        assert all(np.array_equal(q0, want) for (_, _, q0), want in zip(ran[model], starts))
    assert s["n_samples"] == 3 and s["sample_spacing_s"] == t_end / 2
    ref_rows = [r for r in res["rows"] if r["engine"] == "lagrangian"]
    assert sorted(r["seed"] for r in ref_rows) == sorted(runner.case_seeds(2, 9))
