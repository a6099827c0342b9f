"""Cross-validation checks: engines against the hand-derived Lagrangian, no I/O.

Each check returns :class:`CheckResult` objects naming the quantity, the engine and where, with
the measured value and the bound from :mod:`crossval.checks.tolerances`. Tests assert them; the report
and the mutation score read the same results.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from crossval import lagrangian, models
from crossval.checks import metrics
from crossval.engines import get_engine
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import get_scenario
from crossval.checks.tolerances import tolerance
from crossval.foundations.trajectory import Trajectory

DEFAULT_SEED = 20161
#: Fraction of the bound above which a passing check is reported as "near".
NEAR_FRACTION = 0.5


@dataclass
class CheckResult:
    """One named check: value against bound (``value <= bound`` passes, unless ``expect_above``)."""

    area: str
    quantity: str
    engine: str
    where: str
    value: float
    bound: float
    reason: str = ""
    expect_above: bool = False  #: the check demands a disagreement (e.g. the paper's erratum)
    details: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        if not math.isfinite(self.value):
            return False
        return self.value > self.bound if self.expect_above else self.value <= self.bound

    @property
    def severity(self) -> str:
        """"pass", "near" (within a factor 2 of the bound) or "fail"."""
        if not self.passed:
            return "fail"
        if self.expect_above:
            return "near" if self.value < 2.0 * self.bound else "pass"
        return "near" if self.value > NEAR_FRACTION * self.bound else "pass"

    @property
    def message(self) -> str:
        rel = ">" if (self.value > self.bound) else "<="
        return (f"{self.quantity} {'ok' if self.passed else 'mismatch'} ({self.engine}, {self.where}): "
                f"{self.value:.2e} {rel} {self.bound:.0e}")

    def as_dict(self) -> dict:
        d = asdict(self)
        d.update(passed=self.passed, severity=self.severity, message=self.message)
        return d


def make_result(area, quantity, engine, where, value, *, expect_above=False, details=None,
                tol_name=None, case="*") -> CheckResult:
    """A CheckResult whose bound and reason come from the tolerance table entry for
    (quantity, engine, case)."""
    tol = tolerance(tol_name or quantity, engine, case)
    return CheckResult(area=area, quantity=quantity, engine=engine, where=where, value=float(value),
                       bound=tol.bound, reason=tol.reason, expect_above=expect_above,
                       details=details or {})


def random_configurations(n: int, seed: int, theta_margin: float = 0.2) -> list[tuple[np.ndarray, np.ndarray]]:
    """n seeded (q, qd) pairs with theta in [margin, pi - margin]."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = np.concatenate([
            rng.uniform(-math.pi, math.pi, 1), rng.uniform(theta_margin, math.pi - theta_margin, 1),
            rng.uniform(-math.pi, math.pi, 1), rng.uniform(-2.0, 2.0, 2),
            rng.uniform(-math.pi, math.pi, 4)])
        out.append((q, rng.normal(size=9)))
    return out


# -- M, V, G ---------------------------------------------------------------------------------------
def check_matrices(engine, params: RobotParams = PAPER, *, n: int = 200, seed: int = DEFAULT_SEED,
                   variant: str = "corrected") -> list[CheckResult]:
    """M, V + G and G of an engine against the Lagrangian at n seeded configurations.

    Relative errors: |M_e - M_L|_F / |M_L|_F; |b_e - b_L| / (|b_L| + |G_L|); |G_e - G_L| / |G_L|.
    Reports the worst configuration. With ``variant="paper_literal"`` the M check expects a
    disagreement larger than the ``paper_literal_disagreement`` bound (the erratum in Eq. 22-24).
    """
    name = engine.name
    worst = {"mass_matrix": (0.0, -1), "bias": (0.0, -1), "gravity": (0.0, -1)}
    entrywise = np.zeros((9, 9))  # worst |M_e - M_L| per entry, for the report's heat map
    for k, (q, qd) in enumerate(random_configurations(n, seed)):
        M_L = lagrangian.mass_matrix(q, params, variant)
        M_e = engine.mass_matrix(q)
        entrywise = np.maximum(entrywise, np.abs(M_e - M_L))
        G_L = lagrangian.gravity(q, params)
        b_L = lagrangian.coriolis(q, qd, params, variant) + G_L
        errs = {
            "mass_matrix": metrics.matrix_distance(M_e, M_L)["rel_fro"],
            "bias": float(np.linalg.norm(engine.bias(q, qd) - b_L) / (np.linalg.norm(b_L) + np.linalg.norm(G_L))),
            "gravity": float(np.linalg.norm(engine.gravity(q) - G_L) / max(np.linalg.norm(G_L), 1e-300)),
        }
        for key, err in errs.items():
            if variant == "paper_literal":
                if worst[key][1] < 0 or err < worst[key][0]:  # the *smallest* disagreement counts
                    worst[key] = (err, k)
            elif err > worst[key][0] or worst[key][1] < 0:
                worst[key] = (err, k)
    where = f"{params.name}, {n} configs, seed {seed}"
    if variant == "paper_literal":
        err, k = worst["mass_matrix"]
        return [make_result("matrices", "paper_literal_disagreement", name, where + f", min at config {k}",
                        err, expect_above=True, details={"entrywise_max_abs": entrywise.tolist()})]
    return [make_result("matrices", key, name, where + f", worst config {k}", err,
                    details={"entrywise_max_abs": entrywise.tolist()} if key == "mass_matrix" else {})
            for key, (err, k) in worst.items()]


# -- trajectories ----------------------------------------------------------------------------------
def reference_trajectory(scenario, params: RobotParams = PAPER, n_samples: int = 501) -> Trajectory:
    """The Lagrangian at its default tolerances, DOP853 rtol 1e-12 (the exact reference in
    paper coordinates)."""
    return lagrangian.simulate(scenario, params=params, n_samples=n_samples)


def simulate_engine(engine, scenario, n_samples: int = 501, **settings) -> Trajectory:
    return engine.simulate(scenario, n_samples=n_samples, **settings)


#: Contact engines are compared with the ideal reference while its normal force exceeds this
#: fraction of the weight: near lift-off every compliant contact separates a little early
#: (PyBullet leaves the ground ~0.01 s before the reference, with N_ref still 5 % of the weight).
MIN_NORMAL_FRACTION = 0.1


def comparison_horizon(ref: Trajectory, params: RobotParams, friction: float | None = None
                       ) -> tuple[float | None, str]:
    """(time, why) up to which a contact engine can follow the ideal rolling reference.

    The first sample where the reference's normal force falls below MIN_NORMAL_FRACTION of the
    weight (it reaches 0 at lift-off), or, for a contact engine with friction coefficient
    ``friction``, where the friction ratio |F_t| / N that no-slip rolling needs exceeds it.
    None = the whole horizon.
    """
    candidates = []
    low = np.flatnonzero(ref.normal_force < MIN_NORMAL_FRACTION * params.total_mass * params.g)
    if low.size:
        candidates.append((float(ref.t[low[0]]), f"N < {MIN_NORMAL_FRACTION:g} weight"))
    if friction is not None and np.any(np.isfinite(ref.tangential_force)):
        idx = np.flatnonzero(ref.friction_ratio > friction)
        if idx.size:
            candidates.append((float(ref.t[idx[0]]), f"needs friction > {friction:g}"))
    return min(candidates) if candidates else (None, "")


def check_trajectory(traj: Trajectory, ref: Trajectory, params: RobotParams = PAPER, *,
                     until_time: float | None = None, why: str = "",
                     case: str | None = None) -> list[CheckResult]:
    """One engine trajectory against the Lagrangian reference, up to ``until_time`` (default
    the reference's lift-off).

    Exact models (Pinocchio) are held to every state; contact engines to the contact path,
    the orientation, the slip and penetration, and their own energy drift (undamped runs only:
    the applied work W(t) counts the motors, not the damping losses). ``case`` ("free" or
    "torque") defaults to the named scenario's.
    """
    name = traj.source
    if until_time is None:
        t_stop, why = ref.lift_off_time, "lift-off"
    else:
        t_stop = until_time
    until = metrics.samples_before(ref, t_stop)
    horizon = ref.t[-1] if until is None else ref.t[max(until - 1, 0)]
    where = f"{ref.scenario}, 0-{horizon:.3g} s" + ("" if t_stop is None else f" (until {why})")
    if case is None:  # "free" or "torque" picks the tolerance entries of the contact engines
        case = "free" if not np.any(get_scenario(ref.scenario).tau) else "torque"
    d = metrics.trajectory_distance(traj, ref, until)
    details = {"distances": d, "settings": traj.settings, "horizon": horizon, "case": case}

    def res(area, quantity, value):
        return make_result(area, quantity, name, where, value, details=details, case=case)

    out = []
    if name == "pinocchio":
        out.append(res("trajectory", "trajectory_state", d["state"]))
    else:
        out.append(res("trajectory", "contact_path", d["path"]))
        out.append(res("trajectory", "orientation", d["orientation"]))
        out.append(res("contact", "slip", metrics.slip_speed(traj, until)))
        out.append(res("contact", "penetration", metrics.penetration(traj, params, until)))
    if "warnings" in traj.meta:  # engine warnings are failures (MuJoCo's warning counters)
        out.append(make_result("contact", "mujoco_warnings", name, where, sum(traj.meta["warnings"].values()),
                           details={"warnings": traj.meta["warnings"]}))
    if not (params.b_motor or params.b_roll):  # W(t) is motor work only: no damping losses
        out.append(res("energy", "energy_drift", metrics.energy_drift(traj, params, until)))
    return out


def check_reference_energy(ref: Trajectory, params: RobotParams = PAPER) -> list[CheckResult]:
    """The Lagrangian's own energy balance and constraint residual over the whole horizon."""
    where = f"{ref.scenario}, 0-{ref.t[-1]:.3g} s"
    out = [make_result("energy", "constraint_residual", "lagrangian", where, metrics.slip_speed(ref))]
    if not (params.b_motor or params.b_roll):  # W(t) does not count damping losses
        out.insert(0, make_result("energy", "energy_drift", "lagrangian", where, metrics.energy_drift(ref, params)))
    return out


def check_lift_off(trajs: dict[str, Trajectory], ref: Trajectory, params: RobotParams = PAPER) -> list[CheckResult]:
    """Lift-off time of every model against the Lagrangian's first N < 0."""
    t_ref = ref.lift_off_time
    out = []
    for name, tr in trajs.items():
        t = metrics.lift_off_time(tr, params)
        if t_ref is None and t is None:
            value = 0.0
        elif t_ref is None or t is None:
            value = math.inf
        else:
            value = abs(t - t_ref)
        out.append(make_result("contact", "lift_off_time", name, f"{ref.scenario}", value,
                           details={"t": t, "t_reference": t_ref}))
    return out


def scenario_checks(scenario, engines: dict, params: RobotParams = PAPER, n_samples: int = 501,
                    settings: dict | None = None) -> tuple[list[CheckResult], dict[str, Trajectory]]:
    """Every trajectory check of one scenario on the given engines (name -> adapter)."""
    sc = get_scenario(scenario)
    ref = reference_trajectory(sc, params, n_samples)
    trajs = {"lagrangian": ref}
    results = check_reference_energy(ref, params)
    for name, eng in engines.items():
        trajs[name] = simulate_engine(eng, sc, n_samples=n_samples, **(settings or {}).get(name, {}))
    # the required friction ratio: from whichever exact model reports its tangential force
    with_ft = next((t for t in (ref, trajs.get("pinocchio")) if t is not None
                    and np.any(np.isfinite(t.tangential_force))), ref)
    for name, tr in trajs.items():
        if name == "lagrangian":
            continue
        if name in ("mujoco", "pybullet"):
            t_stop, why = comparison_horizon(with_ft, params, models.CONTACT_FRICTION)
            results += check_trajectory(tr, ref, params, until_time=t_stop, why=why)
        else:
            results += check_trajectory(tr, ref, params)
    results += check_lift_off({k: v for k, v in trajs.items() if k != "lagrangian"}, ref, params)
    return results, trajs


def load_engines(names, params: RobotParams = PAPER) -> dict:
    return {n: get_engine(n, params) for n in names}
