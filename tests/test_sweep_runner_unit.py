"""The sweep's case runner, deadline and case generation, pinned row by row (serial, short).

Every row ``run_case`` returns is compared with the one built by hand from the same pieces
(``make_row`` and ``fill_row`` of check results computed here, directly); each failure path
(an engine that raises, hangs, does not load; a reference that raises; a task that raises) is
pinned by its status, message, seed and wall time. Cases are re-drawn here from the order of
draws the sweep's docstring documents, and their distributions checked over many seeds.

Horizons of 0.02 s (3 samples) and the two cheap engines (Pinocchio, MuJoCo): all real.
"""

from __future__ import annotations

import math
import os
import sys
import time
import types

import numpy as np
import pytest

from crossval import lagrangian
from crossval.checks import pipeline
from crossval.checks.trajectories import check_reference_energy
from crossval.engines.pinocchio_ import PinocchioEngine
from crossval.errors import EngineNotAvailable, ParameterError
from crossval.families.common import deadline as D
from crossval.families.common import sweep_cases as C
from crossval.families.common import sweep_engines as E
from crossval.families.common import sweep_task
from crossval.families.common.rows import fill_row, make_row
from crossval.families.scenarios import sweep as runner
from crossval.foundations.conventions import (
    euler_rates_to_world_omega_matrix,
    matrix_to_euler_zxz,
    quat_wxyz_to_matrix,
)
from crossval.foundations.params import PAPER
from crossval.studies import sweep

pytestmark = pytest.mark.xdist_group("sweep")

REF = sweep.REFERENCE
T_END = 0.02  # 3 samples
WALL_KEYS = ("wall_s",)


def _plain_case(index: int = 0, *, torque: bool = True):
    """The first case of seed 5's sweep on the paper's robot, undamped (of the kind asked)."""
    for s in runner.case_seeds(60, 5):
        c = runner.make_case(s, T_END, index=index)
        if not c.varied and not c.damped and (c.kind == "torque") == torque:
            return c
    raise AssertionError("no such case among 60")


CASE = _plain_case()


def _same_row(row: dict, want: dict) -> None:
    """Equal in every column but the wall time (NaN equal to NaN)."""
    assert set(row) == set(want)
    for k, v in want.items():
        if k in WALL_KEYS:
            continue
        got = row[k]
        if isinstance(v, float) and math.isnan(v):
            assert isinstance(got, float) and math.isnan(got), (k, got)
        else:
            assert got == v, (k, got, v)


def _wall_ok(row: dict, elapsed: float, at_least: float = 0.0) -> None:
    w = row["wall_s"]
    assert isinstance(w, float) and math.isfinite(w) and at_least <= w <= elapsed, (w, elapsed)


# -- the flag and the Dask notice -------------------------------------------------------------
def test_flag_says_why_the_window_was_cut():
    contact, exact = types.SimpleNamespace(contact=True), types.SimpleNamespace(contact=False)
    assert runner._flag(contact, None, "x") == "" and runner._flag(exact, None, "x") == ""
    assert runner._flag(contact, 0.12345, "N < 0.1 weight") == \
        "contact_unsafe: N < 0.1 weight at t = 0.123 s"
    assert runner._flag(exact, 0.5, "lift-off") == "lift_off at t = 0.5 s"


class _ImportTripwire:
    """A meta-path finder that records (and refuses) every attempt to import ``distributed``."""

    def __init__(self):
        self.attempts = []

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "distributed":
            self.attempts.append(name)
            raise ImportError("tripwire: distributed")
        return None


def test_deadline_notice_is_none_serially_and_does_not_import_dask(monkeypatch):
    wire = _ImportTripwire()
    for name in [m for m in sys.modules if m.split(".")[0] == "distributed"]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(sys, "meta_path", [wire, *sys.meta_path])
    assert sweep_task.deadline_notice() is None
    assert wire.attempts == []


def test_deadline_notice_outside_a_worker_is_none():
    pytest.importorskip("distributed")
    assert sweep_task.deadline_notice() is None  # get_worker() raises outside a task


def test_deadline_notice_in_a_worker_logs_the_task_key_and_worker(monkeypatch):
    distributed = pytest.importorskip("distributed")
    logged = []
    worker = types.SimpleNamespace(address="tcp://127.0.0.1:4242",
                                   get_current_task=lambda: "run_case_task-abc",
                                   log_event=lambda topic, msg: logged.append((topic, msg)))
    monkeypatch.setattr(distributed, "get_worker", lambda: worker)
    notice = sweep_task.deadline_notice()
    assert logged == []  # nothing is sent until the deadline passes
    notice()
    assert logged == [(sweep_task.DEADLINE_TOPIC, {"key": "run_case_task-abc",
                                               "worker": "tcp://127.0.0.1:4242"})]
    assert sweep_task.DEADLINE_TOPIC == "crossval-sweep-deadline"  # what cluster.py subscribes to


# -- the deadline -----------------------------------------------------------------------------
def _spin(seconds: float) -> None:
    """Python bytecode for ``seconds`` (an asynchronous exception arrives here)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


@pytest.mark.parametrize("seconds", [None, 0, 0.0, -1.0])
def test_no_limit_starts_no_watchdog_and_never_fires(seconds):
    d = D.Deadline(seconds)
    assert d.fired is False and d.on_fire is None
    with d:
        assert d._thread is None
        _spin(0.1)
    assert d.fired is False


def test_deadline_fires_once_past_its_limit_with_a_daemon_watchdog():
    fired = []
    d = D.Deadline(0.1, on_fire=lambda: fired.append(time.monotonic()))
    assert d.fired is False and d.seconds == 0.1
    t0 = time.monotonic()
    with pytest.raises(D.CaseTimeout), d:
        assert d._thread.daemon is True  # a watchdog never keeps the interpreter alive
        assert d._thread.name == "crossval-sweep-deadline"
        _spin(5.0)
    waited = time.monotonic() - t0
    assert 0.1 <= waited < 2.0
    assert d.fired is True and len(fired) == 1 and fired[0] - t0 >= 0.1
    d._thread.join(1.0)
    assert not d._thread.is_alive()
    _spin(0.2)  # nothing pending after the block


def test_deadline_within_its_limit_does_not_fire():
    d = D.Deadline(5.0, on_fire=lambda: pytest.fail("on_fire called"))
    with d:
        _spin(0.05)
    assert d.fired is False
    d._thread.join(1.0)
    assert not d._thread.is_alive()


def test_a_failing_notice_does_not_stop_the_timeout():
    def broken():
        raise RuntimeError("the notice broke")

    with pytest.raises(D.CaseTimeout), D.Deadline(0.05, on_fire=broken):
        _spin(5.0)


def test_a_swallowed_timeout_is_raised_again():
    """The first CaseTimeout is caught (as a careless callback would); the watchdog re-arms every
    REARM_S, so a second one arrives."""
    caught = 0
    with pytest.raises(D.CaseTimeout), D.Deadline(0.05):
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            try:
                _spin(end - time.monotonic())
            except D.CaseTimeout:
                caught += 1
                if caught > 1:
                    raise
    assert caught == 2
    assert D.Deadline.REARM_S == 0.05


# -- run_case: the rows, value by value -------------------------------------------------------
@pytest.fixture(scope="module")
def engines_and_reference():
    """The reference of CASE and the rows each engine's checks give, computed here directly."""
    params = CASE.params
    q0, qd0 = CASE.initial
    ref = lagrangian.simulate((q0, qd0), CASE.t_end, tau=np.asarray(CASE.tau), params=params,
                              n_samples=CASE.n_samples)
    want = {REF: fill_row(make_row(CASE, REF, "pass", horizon=CASE.t_end),
                          check_reference_energy(ref, params))}
    for name in ("pinocchio", "mujoco"):
        eng = E.get_cached_engine(name, params)
        tr = eng.simulate(CASE.initial, CASE.t_end, tau=np.asarray(CASE.tau),
                          n_samples=CASE.n_samples)
        want[name] = fill_row(make_row(CASE, name, "pass"),
                              pipeline.engine_checks(eng, tr, ref, params, case=CASE.kind))
    return ref, want


def test_run_case_rows_are_the_checks_of_each_model(engines_and_reference):
    _, want = engines_and_reference
    t0 = time.perf_counter()
    rows = runner.run_case(CASE, ("pinocchio", "mujoco"))
    elapsed = time.perf_counter() - t0
    assert [r["engine"] for r in rows] == [REF, "pinocchio", "mujoco"]
    for r in rows:
        _same_row(r, want[r["engine"]])
        _wall_ok(r, elapsed)
        assert r["status"] == "pass" and r["seed"] == CASE.seed
    assert rows[0]["horizon"] == T_END and rows[0]["flag"] == ""
    # the reference's own energy balance is in its row
    assert math.isfinite(rows[0]["energy_drift"]) and math.isfinite(rows[0]["constraint_residual"])


def test_the_reference_of_a_case(engines_and_reference):
    ref, _ = engines_and_reference
    got = runner._reference(CASE, CASE.params)
    assert got.scenario == f"sweep_{CASE.seed}"
    np.testing.assert_array_equal(got.q, ref.q)
    np.testing.assert_array_equal(got.t, np.linspace(0, T_END, 3))


def test_an_engine_without_a_wall_time_still_has_its_row(monkeypatch, engines_and_reference):
    _, want = engines_and_reference
    real = PinocchioEngine.simulate

    def no_wall_time(self, *a, **kw):
        tr = real(self, *a, **kw)
        tr.meta.pop("wall_time_s")
        return tr

    monkeypatch.setattr(PinocchioEngine, "simulate", no_wall_time)
    row = runner.run_case(CASE, ("pinocchio",))[1]
    _same_row(row, want["pinocchio"])
    assert math.isnan(row["wall_s"])


def _lift_off_at(monkeypatch, k: int):
    """The reference's normal force made negative from sample k on (it 'lifts off' there)."""
    real = runner._reference

    def reference(case, params):
        ref = real(case, params)
        ref.normal_force = ref.normal_force.copy()
        ref.normal_force[k:] = -1.0
        return ref

    monkeypatch.setattr(runner, "_reference", reference)


def test_lift_off_at_the_first_sample_skips_each_engine_with_its_flag(monkeypatch):
    _lift_off_at(monkeypatch, 0)
    simulated = []
    real = PinocchioEngine.simulate
    monkeypatch.setattr(PinocchioEngine, "simulate",
                        lambda self, *a, **kw: simulated.append(1) or real(self, *a, **kw))
    rows = {r["engine"]: r for r in runner.run_case(CASE, ("pinocchio", "mujoco"))}
    assert simulated == []  # nothing to compare: not even simulated
    pin = rows["pinocchio"]
    _same_row(pin, make_row(CASE, "pinocchio", "skipped", flag="lift_off at t = 0 s",
                            horizon=0.0, message="nothing to compare before lift-off"))
    muj = rows["mujoco"]
    _same_row(muj, make_row(CASE, "mujoco", "skipped",
                            flag="contact_unsafe: N < 0.1 weight at t = 0 s", horizon=0.0,
                            message="nothing to compare before N < 0.1 weight"))
    assert rows[REF]["status"] == "pass"


def test_lift_off_after_two_samples_compares_those_two(monkeypatch):
    _lift_off_at(monkeypatch, 2)
    rows = {r["engine"]: r for r in runner.run_case(CASE, ("pinocchio", "mujoco"))}
    for name, why in (("pinocchio", "lift_off at t = 0.02 s"),
                      ("mujoco", "contact_unsafe: N < 0.1 weight at t = 0.02 s")):
        r = rows[name]
        assert r["status"] in ("pass", "fail") and r["flag"] == why, r
        assert r["horizon"] == pytest.approx(0.01) and math.isfinite(r["wall_s"]), r


def test_an_engine_that_raises_is_an_error_row(monkeypatch):
    def boom(self, *a, **kw):
        _spin(0.01)
        raise ValueError("boom\nsecond line")

    monkeypatch.setattr(PinocchioEngine, "simulate", boom)
    t0 = time.perf_counter()
    rows = runner.run_case(CASE, ("pinocchio",))
    elapsed = time.perf_counter() - t0
    assert rows[0]["status"] == "pass"
    _same_row(rows[1], make_row(CASE, "pinocchio", "error", message="ValueError: boom"))
    _wall_ok(rows[1], elapsed, at_least=0.01)


def test_an_engine_that_hangs_times_out_and_only_its_model_is_dropped(monkeypatch):
    other = PAPER.replace(name="other", m=0.25)
    E.get_cached_engine("pinocchio", other)
    E.get_cached_engine("pinocchio", CASE.params)

    def hang(self, *a, **kw):
        _spin(60.0)

    monkeypatch.setattr(PinocchioEngine, "simulate", hang)
    t0 = time.perf_counter()
    rows = runner.run_case(CASE, ("pinocchio", "mujoco"), timeout=0.5)
    elapsed = time.perf_counter() - t0
    assert elapsed < 10.0
    assert rows[0]["status"] == "pass"
    msg = "CaseTimeout: case over 0.5 s (in pinocchio)"
    for r in rows[1:]:
        _same_row(r, make_row(CASE, r["engine"], "timeout", message=msg))
        _wall_ok(r, elapsed, at_least=0.5)
    cached = {(k[0], k[1]) for k in E._ENGINE_CACHE}
    assert ("pinocchio", other) in cached  # another model's engines are kept
    assert not any(p == CASE.params for _, p in cached)  # the interrupted model's are closed


def test_a_failing_reference_skips_every_engine_and_keeps_load_errors(monkeypatch):
    def reference(case, params):
        _spin(0.01)
        raise ValueError("singular\nmore")

    real_get = sweep_task.get_cached_engine

    def get(name, params, mutation=None):
        if name == "mujoco":
            raise EngineNotAvailable("mujoco: not here\nat all")
        return real_get(name, params, mutation)

    monkeypatch.setattr(runner, "_reference", reference)
    monkeypatch.setattr(sweep_task, "get_cached_engine", get)
    t0 = time.perf_counter()
    rows = runner.run_case(CASE, ("pinocchio", "mujoco"))
    elapsed = time.perf_counter() - t0
    assert [r["engine"] for r in rows] == [REF, "pinocchio", "mujoco"]
    _same_row(rows[0], make_row(CASE, REF, "error", message="ValueError: singular"))
    _wall_ok(rows[0], elapsed, at_least=0.01)
    _same_row(rows[1], make_row(CASE, "pinocchio", "skipped",
                                message="reference failed: ValueError: singular"))
    _same_row(rows[2], make_row(CASE, "mujoco", "error",
                                message="EngineNotAvailable: mujoco: not here"))


def test_the_mutation_reaches_the_engine_cache(monkeypatch):
    calls = []
    real_get = sweep_task.get_cached_engine
    monkeypatch.setattr(sweep_task, "get_cached_engine",
                        lambda n, p, m=None: calls.append((n, p, m)) or real_get(n, p, m))
    rows = runner.run_case(CASE, ("pinocchio",), mutation="bob_mass:pinocchio")
    assert calls == [("pinocchio", CASE.params, "bob_mass:pinocchio")]
    assert [r["engine"] for r in rows] == [REF, "pinocchio"]
    with pytest.raises(ParameterError):
        runner.run_case(CASE, ("pinocchio",), mutation="no_such_mutation")


# -- the task ---------------------------------------------------------------------------------
def test_run_case_task_returns_its_rows_seed_wall_time_and_pid(engines_and_reference):
    _, want = engines_and_reference
    t0 = time.perf_counter()
    out = runner.run_case_task(CASE, ("pinocchio",))
    elapsed = time.perf_counter() - t0
    assert set(out) == {"case", "seed", "rows", "case_wall_s", "pid"}
    assert (out["case"], out["seed"], out["pid"]) == (CASE.index, CASE.seed, os.getpid())
    assert 0 < out["case_wall_s"] <= elapsed
    for r in out["rows"]:
        _same_row(r, want[r["engine"]])


@pytest.mark.parametrize("engines", [("pinocchio",), None])
def test_a_task_that_raises_returns_error_rows_for_every_model(engines):
    t0 = time.perf_counter()
    out = runner.run_case_task(CASE, engines, mutation="no_such_mutation")
    elapsed = time.perf_counter() - t0
    names = [REF, *(engines or ())]
    assert [r["engine"] for r in out["rows"]] == names
    for r in out["rows"]:
        assert r["status"] == "error" and r["seed"] == CASE.seed
        assert r["message"].startswith("ParameterError: mutation")
    assert 0 < out["case_wall_s"] <= elapsed and out["pid"] == os.getpid()


def test_task_output_and_lost_task_output():
    rows = [make_row(CASE, REF, "pass")]
    out = sweep_task.task_output(CASE, rows, 1.5, 77)
    assert out == {"case": CASE.index, "seed": CASE.seed, "rows": rows, "case_wall_s": 1.5,
                   "pid": 77}
    bare = sweep_task.task_output(CASE, rows)
    assert math.isnan(bare["case_wall_s"]) and bare["pid"] is None
    for status in ("error", "timeout"):
        lost = sweep_task.lost_task_output(CASE, ("pinocchio", "mujoco"),
                                       RuntimeError("worker died\nlong story"), status)
        assert (lost["case"], lost["seed"], lost["pid"]) == (CASE.index, CASE.seed, None)
        assert [(r["engine"], r["status"], r["message"], r["seed"]) for r in lost["rows"]] == [
            (m, status, "RuntimeError: worker died", CASE.seed) for m in (REF, "pinocchio",
                                                                          "mujoco")]
    assert sweep_task.lost_task_output(CASE, (), KeyError("k"))["rows"][0]["status"] == "error"


# -- the cases: re-drawn from the documented order of draws -----------------------------------
def _draw(seed: int, t_end: float, index: int) -> runner.Case:
    """The case of a seed, following the family's docstring step by step (independently
    of its code): pose, rates, torques, damping, variations, in this order of draws."""
    rng = np.random.default_rng(seed)
    while True:  # uniform rotation: a normalised 4-vector of normals as a w-x-y-z quaternion
        g = rng.normal(size=4)
        eul = matrix_to_euler_zxz(quat_wxyz_to_matrix(g / np.linalg.norm(g)))
        if abs(math.sin(eul[1])) >= 0.3:
            break
    xy = rng.uniform(-2.0, 2.0, 2)
    alpha = rng.uniform(-math.pi, math.pi, 4)
    speed, heading = rng.uniform(0.0, math.pi / 2), rng.uniform(-math.pi, math.pi)
    spin = rng.uniform(-1.0, 1.0)
    omega = (-speed * math.sin(heading) / PAPER.R, speed * math.cos(heading) / PAPER.R, spin)
    alpha_d = rng.uniform(-0.5, 0.5, 4)
    free = rng.uniform() < 0.2
    tau = rng.uniform(-0.3, 0.3, 4) * (rng.uniform(size=4) >= 0.3)
    if free:
        tau = np.zeros(4)
    damp = rng.uniform(0.0, 0.05, 2) * (rng.uniform(size=2) < 0.5)
    m, r_p, j = PAPER.m, PAPER.r_p, PAPER.bob_inertia
    if rng.uniform() < 0.5:
        m = float(rng.choice([0.125, 0.25, 0.5]))
        r_p = float([0.5, 0.65, math.sqrt(2 / 3)][rng.integers(3)])
        j = float(rng.choice([PAPER.bob_inertia, 1e-4]))
    return runner.Case(seed=seed, q0=(*map(float, eul), *map(float, xy), *map(float, alpha)),
                      omega=tuple(map(float, omega)), alpha_d=tuple(map(float, alpha_d)),
                      tau=tuple(float(v) + 0.0 for v in tau), t_end=float(t_end), m=m, r_p=r_p,
                      bob_inertia=j, b_motor=float(damp[0]), b_roll=float(damp[1]), index=index)


def test_every_case_is_the_documented_draw_of_its_seed():
    seeds = runner.case_seeds(300, 11)
    cases = runner.make_cases(300, 11, 0.5)
    assert len(cases) == 300
    for k, (s, c) in enumerate(zip(seeds, cases)):
        assert c == _draw(s, 0.5, k), k
        assert all(type(v) is float for v in (*c.q0, *c.omega, *c.alpha_d, *c.tau)), k
    assert runner.make_case(seeds[3]) == _draw(seeds[3], 1.0, -1)  # the defaults
    assert runner.make_cases(2) == [_draw(s, 1.0, k)
                                   for k, s in enumerate(runner.case_seeds(2, 20161))]
    assert (C.DEFAULT_SEED, C.DEFAULT_T_END, runner.SAMPLE_SPACING) == (20161, 1.0, 0.01)


def test_case_seeds_are_63_bit_children_of_the_seed_sequence():
    for n, seed in ((1, 0), (5, 3), (40, 2 ** 40)):
        got = runner.case_seeds(n, seed)
        want = [int(c.generate_state(1, np.uint64)[0]) // 2
                for c in np.random.SeedSequence(seed).spawn(n)]
        assert got == want and all(type(s) is int for s in got)
    assert runner.case_seeds(0, 1) == [] and runner.make_cases(0, 1) == []
    assert max(runner.case_seeds(2000, 9)) > 2 ** 62  # the 63rd bit is used


def test_the_case_distributions_over_many_seeds():
    """What the docstring promises, as frequencies and ranges over 4000 cases."""
    cases = runner.make_cases(4000, 123, 1.0)
    q0 = np.array([c.q0 for c in cases])
    om = np.array([c.omega for c in cases])
    tau = np.array([c.tau for c in cases])
    damp = np.array([(c.b_motor, c.b_roll) for c in cases])
    assert np.all(np.abs(np.sin(q0[:, 1])) >= 0.3)
    assert np.all(np.abs(q0[:, 3:5]) <= 2.0) and np.abs(q0[:, 3:5]).max() > 1.99
    assert np.all(np.abs(q0[:, 5:]) <= math.pi) and np.abs(q0[:, 5:]).max() > 3.13
    speed = PAPER.R * np.hypot(om[:, 0], om[:, 1])
    assert speed.max() <= math.pi / 2 + 1e-12 and speed.max() > 1.56
    assert np.all(np.abs(om[:, 2]) <= 1.0) and np.abs(om[:, 2]).max() > 0.999
    ad = np.array([c.alpha_d for c in cases])
    assert np.all(np.abs(ad) <= 0.5) and np.abs(ad).max() > 0.499
    free = np.all(tau == 0, axis=1)
    assert 0.17 < free.mean() < 0.23 + 0.8 * 0.3 ** 4
    assert np.all(np.abs(tau) <= 0.3) and np.abs(tau).max() > 0.299
    zero_in_torque_cases = (tau[~free] == 0).mean()
    assert 0.26 < zero_in_torque_cases < 0.34
    assert np.all((damp >= 0) & (damp <= 0.05)) and damp.max() > 0.0499
    assert 0.46 < (damp == 0).mean() < 0.54
    varied = np.array([c.varied for c in cases])
    assert 0.46 < varied.mean() < 0.54
    assert {c.m for c in cases} == {PAPER.m, 0.125, 0.25, 0.5}
    assert {c.r_p for c in cases if c.varied} <= {0.5, 0.65, math.sqrt(2 / 3)}
    assert {c.bob_inertia for c in cases} == {PAPER.bob_inertia, 1e-4}
    assert {c.kind for c in cases} == {"free", "torque"}


def test_case_properties():
    c = runner.Case(seed=9, q0=(0.3, 1.1, -0.4, 0.5, -0.25, 0.1, 0.2, 0.3, 0.4),
                   omega=(0.2, -0.6, 0.7), alpha_d=(0.1, -0.2, 0.3, -0.4),
                   tau=(0.0, 0.0, 0.0, 0.0), t_end=0.37, index=4)
    assert c.params is PAPER and not c.varied and not c.damped and c.kind == "free"
    assert c.n_samples == 38  # round(0.37 / 0.01) + 1
    assert runner.Case(**{**c.as_dict(), "t_end": 0.001}).n_samples == 3  # at least 3
    assert runner.Case(**{**c.as_dict(), "t_end": 1.0}).n_samples == 101
    q0, qd0 = c.initial
    np.testing.assert_array_equal(q0, c.q0)
    E_W = euler_rates_to_world_omega_matrix(0.3, 1.1)
    np.testing.assert_allclose(E_W @ qd0[:3], c.omega, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qd0[3:5], [PAPER.R * -0.6, -PAPER.R * 0.2], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(qd0[5:], c.alpha_d)
    t = runner.Case(**{**c.as_dict(), "tau": (0.0, 0.1, 0.0, 0.0)})
    assert t.kind == "torque"
    d = runner.Case(**{**c.as_dict(), "b_roll": 0.01})
    assert d.damped and d.params == PAPER.replace(b_roll=0.01) and not d.varied
    assert runner.Case(**{**c.as_dict(), "b_motor": 0.02}).params == PAPER.replace(b_motor=0.02)
    v = runner.Case(**{**c.as_dict(), "m": 0.5, "b_motor": 0.02})
    assert v.params == PAPER.replace(name="sweep", m=0.5, b_motor=0.02) and v.varied
    for field, value in (("r_p", 0.5), ("bob_inertia", 1e-4)):
        p = runner.Case(**{**c.as_dict(), field: value}).params
        assert p.name == "sweep" and getattr(p, field) == value
    cols = c.columns()
    want = {
        "case": 4, "seed": 9, "t_end": 0.37, "kind": "free",
        "q0_phi": 0.3, "q0_theta": 1.1, "q0_psi": -0.4, "q0_x": 0.5, "q0_y": -0.25,
        "q0_a1": 0.1, "q0_a2": 0.2, "q0_a3": 0.3, "q0_a4": 0.4,
        "omega_x": 0.2, "omega_y": -0.6, "omega_z": 0.7,
        "alpha_d1": 0.1, "alpha_d2": -0.2, "alpha_d3": 0.3, "alpha_d4": -0.4,
        "tau1": 0.0, "tau2": 0.0, "tau3": 0.0, "tau4": 0.0,
        "roll_speed": PAPER.R * math.hypot(0.2, -0.6), "m": PAPER.m, "r_p": PAPER.r_p,
        "bob_inertia": PAPER.bob_inertia, "b_motor": 0.0, "b_roll": 0.0, "varied": False}
    assert cols == want and list(cols) == list(want)  # the values, in this column order


def test_zero_torques_are_positive_zeros():
    """A masked torque is 0.0, never -0.0 (which would print as "-0" in the results table)."""
    zeros = [v for c in runner.make_cases(400, 3, 0.5) for v in c.tau if v == 0.0]
    assert len(zeros) > 300 and all(math.copysign(1.0, v) == 1.0 for v in zeros)


def test_the_deadline_notice_reaches_the_deadline(monkeypatch):
    """run_case hands the Dask notice to its Deadline: when a case hangs, the notice fires."""
    fired = []
    monkeypatch.setattr(runner, "deadline_notice", lambda: lambda: fired.append("notice"))

    def hang(case, params):
        _spin(60.0)

    monkeypatch.setattr(runner, "_reference", hang)
    rows = runner.run_case(CASE, ("pinocchio",), timeout=0.2)
    assert [r["status"] for r in rows] == ["timeout", "timeout"] and fired == ["notice"]


def test_status_rank_and_one_line():
    from crossval.families.common import rows as R

    assert [R._status_rank(s) for s in R.STATUSES] == [0, 1, 2, 3, 4]
    assert R._status_rank("from a plugin") == 0  # an unknown status sorts with the errors
    case = runner.make_case(1, T_END, index=0)
    rows = [make_row(case, "a", "pass", worst_ratio=0.5), make_row(case, "b", "odd"),
            make_row(case, "c", "fail", worst_ratio=2.0)]
    assert [r["engine"] for r in R.sort_rows(rows)] == ["b", "c", "a"]
    assert R.one_line(ValueError()) == "ValueError: "
    assert R.one_line(ValueError("  \n  ")) == "ValueError: "
    long = R.one_line(RuntimeError("x" * 500))
    assert long == ("RuntimeError: " + "x" * 500)[:300] and len(long) == 300


def test_a_timeout_raised_while_the_deadline_ends_is_absorbed_and_the_watch_stops():
    """The watchdog re-arms its CaseTimeout every REARM_S until the block ends; one that lands
    inside the exit itself, before it holds the lock (simulated: the lock's first acquire
    raises it), must not leave the watchdog armed (it would raise later, anywhere: inside the
    caller's error handling, or pytest's)."""
    d = D.Deadline(30.0)

    class InterruptedOnce:
        calls = 0

        def __enter__(self):
            InterruptedOnce.calls += 1
            if InterruptedOnce.calls == 1:
                raise D.CaseTimeout
            return self

        def __exit__(self, *exc):
            return False

    with d:
        d._lock = InterruptedOnce()
    assert d._done.is_set() and InterruptedOnce.calls == 2
    d._thread.join(timeout=5)
    assert not d._thread.is_alive()  # the watch ended with the block


def test_the_clock_starts_once_the_block_is_entered(monkeypatch):
    """A deadline shorter than starting its watchdog thread takes (slowed here to 50 ms) still
    raises inside the block, never inside __enter__ (which would skip __exit__ and leave the
    watchdog raising after the block)."""
    real_start = D.threading.Thread.start

    def slow_start(self):
        real_start(self)
        time.sleep(0.05)  # the watchdog's 1 ms pass here, while __enter__ has not returned

    monkeypatch.setattr(D.threading.Thread, "start", slow_start)
    d = D.Deadline(0.001)
    entered = False
    with pytest.raises(D.CaseTimeout):
        with d:
            entered = True
            _spin(3.0)
    assert entered and d._done.is_set()
    d._thread.join(timeout=5)
    assert not d._thread.is_alive()
