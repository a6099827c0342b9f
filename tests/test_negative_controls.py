"""Negative controls: every entry of the one tolerance table makes its check fail just above it.

For each key (quantity, engine, case) of :data:`crossval.checks.tolerances.TOLERANCES`,
:data:`CONTROLS` holds a control that feeds the check the suite really uses for that entry an
input whose measured value is a factor times the bound. The control must make the check fail
at ``bad`` (1.5 x the bound; for ``paper_literal_disagreement``, whose check demands a
disagreement, 0.5 x; for counts, a count of 1) and pass at ``good`` (0.5 x, 1.5 x, 0): the check
sees the perturbation, and the unperturbed part of the input passes it.

* Checks that return :class:`~crossval.checks.results.CheckResult` (trajectories, lift-off,
  matrices, models, mutations, Table 1's engine cross-check) are read through ``.passed``; the
  result must carry this very entry's bound and reason, and every other result of the same call
  must pass (the perturbation hits one check only).
* The oracle's checks are read through :class:`~crossval.oracle.checks.OracleCheck` (a
  diagnosis bound: whether the mistake is still named).
* Entries compared inside tests (tests/test_lagrangian.py, test_scenarios.py,
  test_conventions.py, test_table1.py) are controlled by running that test function itself
  with the implementation under test (or the test's input data) perturbed; the failing
  assertion must be the one that names the entry.
* tests/test_symbolic.py is not run (importing it derives the equations with sympy, ~10 s):
  its comparisons are reproduced here (:func:`_symbolic_control`).

Contact-engine trajectories are synthetic: a short Lagrangian run copied as the engine's
trajectory with one quantity perturbed, checked with the engine's declared capabilities; no
engine simulates here. The one real engine is Pinocchio loaded from model files with a wrong
bob mass (``model_parity``).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import linecache
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval import models
from crossval.checks import metrics
from crossval.checks.matrices import DEFAULT_SEED, check_matrices
from crossval.checks.results import CheckResult
from crossval.checks.tolerances import TOLERANCES
from crossval.checks.trajectories import (
    REFERENCE,
    check_lift_off,
    check_reference_energy,
    check_trajectory,
)
from crossval.engines import BUILTIN, capabilities
from crossval.engines.base import Capabilities, expected_facts
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.params import PAPER
from crossval.foundations.scenarios import get_scenario
from crossval.foundations.trajectory import Trajectory

SEED = DEFAULT_SEED
#: The measured value under a control, in units of the bound: must fail at BAD, pass at GOOD.
BAD, GOOD = 1.5, 0.5


def _bound(key) -> float:
    return TOLERANCES[key].bound


# -- shared inputs -------------------------------------------------------------------------------
class _References:
    """Short Lagrangian runs (0.1 s, 1-ms samples), computed on first use: the free and the
    torque case of the contact engines' tolerance rows."""

    @functools.cached_property
    def free(self) -> Trajectory:
        return L.simulate("free_slow", t_end=0.1, n_samples=101)

    @functools.cached_property
    def torque(self) -> Trajectory:
        return L.simulate("single_reduced", t_end=0.1, n_samples=101)

    def case(self, case: str) -> Trajectory:
        return self.torque if case == "torque" else self.free


@pytest.fixture(scope="module")
def references() -> _References:
    return _References()


@dataclass
class _Context:
    refs: _References
    tmp_path: Path


def _engine_copy(ref: Trajectory, engine: str) -> Trajectory:
    """The reference, copied as if ``engine`` had produced it."""
    tr = copy.deepcopy(ref)
    tr.source, tr.settings, tr.meta = engine, {}, {}
    return tr


def _synthetic(t, *, q=None, energy=None, work=None, residual=None, normal=None,
               source=REFERENCE, settings=None) -> Trajectory:
    """A trajectory with the given columns (the others at rest on the ground)."""
    t = np.asarray(t, dtype=float)
    n = t.size

    def col(x, fill=0.0):
        return np.full(n, fill) if x is None else np.asarray(x, dtype=float)

    return Trajectory(source=source, scenario="custom", t=t,
                      q=np.zeros((n, 9)) if q is None else q, qd=np.zeros((n, 9)),
                      energy=col(energy), work=col(work), constraint_residual=col(residual),
                      normal_force=col(normal, PAPER.total_mass * PAPER.g),
                      height=np.full(n, PAPER.R), settings=dict(settings or {}))


def _result(results: list[CheckResult], key, *, others_pass: bool = True) -> CheckResult:
    """The one result for key's quantity; it must apply exactly this entry, and (by default)
    every other result of the same check must pass."""
    found = [r for r in results if r.quantity == key[0]]
    assert len(found) == 1, [r.quantity for r in results]
    r = found[0]
    entry = TOLERANCES[key]
    assert (r.bound, r.reason) == (entry.bound, entry.reason), \
        f"the check applied another row than {key}: bound {r.bound:g}"
    if others_pass:
        assert all(x.passed for x in results if x is not r), \
            [x.message for x in results if x is not r and not x.passed]
    return r


def _test_passes(test_fn, *args, token: str) -> bool:
    """Run a test function: True when it passes, False when it fails at an assertion whose
    statement mentions ``token`` (the entry's name); a failure anywhere else is an error."""
    try:
        test_fn(*args)
    except AssertionError as exc:
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        text = "".join(linecache.getline(frame.filename, frame.lineno + i) for i in range(3))
        assert token in text, (f"{test_fn.__name__} failed at another assertion "
                               f"({frame.filename}:{frame.lineno}): {exc}")
        return False
    return True


def _cached(fn: Callable) -> Callable:
    """``fn`` memoised on its arguments, returning copies (a control runs a real simulation
    once for both of its factors)."""
    memo: dict[str, object] = {}

    def wrapper(*args, **kwargs):
        key = repr((args, sorted(kwargs.items())))
        if key not in memo:
            memo[key] = fn(*args, **kwargs)
        return copy.deepcopy(memo[key])

    return wrapper


_real_simulate = _cached(L.simulate)


class _LagrangianEngine:
    """An "engine" that is the Lagrangian, with one of M, V + G, G off by ``rel`` (in the units
    of :func:`crossval.checks.metrics.relative_error`) at every configuration."""

    name = "negative_control"

    def __init__(self, kind: str, rel: float, variant: str = "corrected"):
        self.kind, self.rel, self.variant = kind, rel, variant

    def mass_matrix(self, q):
        M = L.mass_matrix(q, PAPER, self.variant)
        if self.kind == "mass_matrix":
            M[0, 0] += self.rel * np.linalg.norm(M)
        return M

    def bias(self, q, qd):
        G = L.gravity(q, PAPER)
        b = L.coriolis(q, qd, PAPER) + G
        if self.kind == "bias":
            b[0] += self.rel * (np.linalg.norm(b) + np.linalg.norm(G))
        return b

    def gravity(self, q):
        G = L.gravity(q, PAPER)
        if self.kind == "gravity":
            G[0] += self.rel * (np.linalg.norm(G) + PAPER.m * PAPER.g * PAPER.r_p)
        return G


class _FactsEngine:
    """An adapter whose model facts are exactly the parameters', except the centre of mass
    shifted by ``com_offset`` along body x; ``rest`` = its warning counters after rest."""

    name = "negative_control"

    def __init__(self, com_offset: float = 0.0, rest: dict | None = None):
        self.params, self.com_offset, self.rest = PAPER, com_offset, dict(rest or {})
        self.capabilities = Capabilities(exact_rolling=True, warning_counters=rest is not None)

    def facts(self, alpha):
        f = expected_facts(self.params, np.asarray(alpha, dtype=float))
        return dataclasses.replace(f, com=f.com + np.array([self.com_offset, 0.0, 0.0]))

    def shell_pose(self, q):
        return np.array([q[3], q[4], self.params.R]), euler_zxz_to_matrix(*q[:3])

    def rest_warnings(self, seconds: float = 1.0) -> dict:
        return dict(self.rest)

    def versions(self) -> dict:
        return {}

    def close(self) -> None:
        pass


def _moving_com_offset(rel: float) -> float:
    """A facts.com shift that moves the four bobs' own CoM by rel * R (Table 1's units)."""
    return rel * PAPER.R * 4 * PAPER.m / PAPER.total_mass


def _models_phase(mp, engines=(), get_engine=None) -> list[CheckResult]:
    """The models area of ``crossval run`` (parity, lint, freshness, warnings at rest)."""
    from crossval.checks import model_parity as modelcheck
    from crossval.families.models.run import models_checks

    if get_engine is not None:
        mp.setattr(modelcheck, "get_engine", get_engine)
    return models_checks(PAPER, tuple(engines), True, SEED)


# -- controls ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Control:
    """``run(key, factor, ctx)`` -> one bool per route into the check (True = passed)."""

    run: Callable[[tuple, float, _Context], list[bool]]
    bad: float = BAD
    good: float = GOOD
    how: str = ""


CONTROLS: dict[tuple[str, str, str], Control] = {}


def _register(keys, run, **kw) -> None:
    for key in keys:
        assert key not in CONTROLS, key
        CONTROLS[key] = Control(run, **kw)


# engine trajectories: a reference copy with one quantity perturbed ------------------------------
def _perturb(tr: Trajectory, quantity: str, d: float) -> None:
    """Make ``quantity`` of tr measure d (it measured ~0 as an exact copy of the reference)."""
    k = len(tr.t) // 2
    if quantity == "trajectory_state":
        tr.q[k, 5] += d  # pendulum angle a1 (rad)
    elif quantity == "contact_path":
        tr.q[k, 3] += d  # x (R)
    elif quantity == "orientation":
        tr.q[k, 0] += d  # phi: W_R_B turned by d about world z, a geodesic angle of d
    elif quantity in ("slip", "constraint_residual"):
        tr.constraint_residual[k] = d
    elif quantity == "penetration":
        tr.height[k] = PAPER.R - d
    elif quantity == "energy_drift":  # in the unit the reasons state, written out here
        tr.energy[k] += d * (PAPER.total_mass * PAPER.g * PAPER.R + np.max(np.abs(tr.work)))
    else:
        raise KeyError(quantity)


def _trajectory_control(key, factor, ctx) -> list[bool]:
    quantity, engine, case = key
    ref = ctx.refs.case(case)
    tr = _engine_copy(ref, engine)
    _perturb(tr, quantity, factor * _bound(key))
    if engine == REFERENCE:
        results = check_reference_energy(tr, PAPER)
    else:
        results = check_trajectory(tr, ref, capabilities(engine), PAPER,
                                   case=None if case == "*" else case)
    return [_result(results, key).passed]


_register([
    ("trajectory_state", "pinocchio", "*"),
    ("contact_path", "mujoco", "*"), ("orientation", "mujoco", "*"),
    ("contact_path", "pybullet", "free"), ("contact_path", "pybullet", "torque"),
    ("orientation", "pybullet", "free"), ("orientation", "pybullet", "torque"),
    ("contact_path", "drake", "free"), ("contact_path", "drake", "torque"),
    ("orientation", "drake", "free"), ("orientation", "drake", "torque"),
    ("slip", "mujoco", "*"), ("slip", "pybullet", "*"), ("slip", "drake", "*"),
    ("penetration", "mujoco", "*"), ("penetration", "pybullet", "*"),
    ("penetration", "drake", "*"),
    ("energy_drift", "drake", "free"), ("energy_drift", "drake", "torque"),
    ("energy_drift", "lagrangian", "*"), ("energy_drift", "pinocchio", "*"),
    ("energy_drift", "mujoco", "*"), ("energy_drift", "pybullet", "*"),
    ("constraint_residual", "lagrangian", "*"),
], _trajectory_control, how="check_trajectory / check_reference_energy on a perturbed copy")


def _lift_off_control(key, factor, ctx) -> list[bool]:
    """The reference lifts off (N < 0) at 0.03 s; the engine's lift-off, detected as its
    capabilities say, comes at the first sample >= factor x bound later."""
    engine = key[1]
    caps = capabilities(engine)
    base = ctx.refs.free
    ref, tr = copy.deepcopy(base), _engine_copy(base, engine)
    t, t_ref = base.t, 0.03
    ref.normal_force[t >= t_ref - 1e-9] = -1.0
    late = t >= t_ref + factor * _bound(key) - 1e-9
    assert late.any()
    if caps.lift_off_by == "height":
        tr.height[late] = PAPER.R * (1.0 + 2.0 * metrics.LIFT_OFF_HEIGHT)
    else:
        tr.normal_force[late] = -1.0
    return [_result([check_lift_off(tr, ref, caps, PAPER)], key).passed]


_register([("lift_off_time", e, "*") for e in ("drake", "pinocchio", "mujoco", "pybullet")],
          _lift_off_control, how="check_lift_off, lift-off moved by factor x bound")


def _engine_warnings_control(key, count, ctx) -> list[bool]:
    """A counter at ``count`` in a MuJoCo trajectory's meta, and in an engine's rest check."""
    count = int(count)
    counters = {"mjWARN_CNSTRFULL": count} if count else {}
    tr = _engine_copy(ctx.refs.free, "mujoco")
    tr.meta["warnings"] = counters
    in_run = check_trajectory(tr, ctx.refs.free, capabilities("mujoco"), PAPER)
    with pytest.MonkeyPatch.context() as mp:
        at_rest = _models_phase(mp, ["negative_control"],
                                lambda name, params: _FactsEngine(rest=counters))
    return [_result(in_run, key).passed, _result(at_rest, key).passed]


_register([("engine_warnings", "*", "*")], _engine_warnings_control, bad=1, good=0,
          how="meta['warnings'] through check_trajectory; rest_warnings through run's models phase")


# matrices -----------------------------------------------------------------------------------------
def _matrix_control(key, factor, ctx) -> list[bool]:
    quantity = key[0]
    rel = factor * _bound(key)
    if quantity == "paper_literal_disagreement":  # an engine that agrees with the erratum
        results = check_matrices(_LagrangianEngine("mass_matrix", rel, "paper_literal"), PAPER,
                                 n=4, variant="paper_literal")
    else:
        results = check_matrices(_LagrangianEngine(quantity, rel), PAPER, n=4)
    return [_result(results, key).passed]


_register([("mass_matrix", "*", "*"), ("bias", "*", "*"), ("gravity", "*", "*")],
          _matrix_control, how="check_matrices on the Lagrangian with one entry off")
_register([("paper_literal_disagreement", "*", "*")], _matrix_control, bad=GOOD, good=BAD,
          how="check_matrices(variant='paper_literal') on an engine close to Eq. 22-24")


# models, mutations ---------------------------------------------------------------------------------
def _model_parity_control(key, factor, ctx) -> list[bool]:
    """Known-bad model files: Pinocchio loads files written with each bob mass off by
    factor x bound / 4 (total mass off by factor x bound)."""
    from crossval.engines import get_engine
    from crossval.engines.base import ModelFiles

    bad = PAPER.replace(m=PAPER.m + factor * _bound(key) / 4)
    files = ModelFiles.written(bad, ctx.tmp_path / f"parity_{factor:g}")
    with pytest.MonkeyPatch.context() as mp:
        checks = _models_phase(mp, ["pinocchio"],
                               lambda name, params: get_engine("pinocchio", params, files))
    return [_result(checks, key).passed]


_register([("model_parity", "*", "*")], _model_parity_control,
          how="known-bad model files (bob mass) through run's models phase")


def _model_files_control(key, count, ctx) -> list[bool]:
    """``count`` model files edited after ``models build`` (in a temporary models folder)."""
    directory = ctx.tmp_path / f"models_{key[0]}_{count:g}"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(models, "MODELS_DIR", directory)
        models.build()
        if count:
            if key[0] == "stale_model_files":  # lint-clean, but not what the generator writes
                path, old, new = models.model_path("mjcf", "paper"), 'mass="0.25"', 'mass="0.250001"'
            else:  # one physically invalid inertial
                path, old, new = (models.model_path("urdf", "paper"), '<mass value="0.25" />',
                                  '<mass value="-0.25" />')
            text = path.read_text()
            assert old in text
            path.write_text(text.replace(old, new, 1))
        checks = _models_phase(mp)
    r = _result(checks, key, others_pass=key[0] != "lint_problems")  # a bad file is stale too
    assert r.value == count
    return [r.passed]


_register([("lint_problems", "*", "*"), ("stale_model_files", "*", "*")], _model_files_control,
          bad=1, good=0, how="an edited model file through run's models phase")


def _mutations_control(key, count, ctx) -> list[bool]:
    from crossval.checks import planted_bugs
    from crossval.families.planted_bugs.run import planted_bugs_job

    ran = [planted_bugs.MutationResult("caught", "a planted bug", caught=True),
           planted_bugs.MutationResult("missed", "a planted bug", caught=not count),
           planted_bugs.MutationResult("skipped", "engine missing", caught=False, skipped="no")]
    checks: list[CheckResult] = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(planted_bugs, "mutation_score", lambda params, n=20: (0.5, ran))
        checks += planted_bugs_job(PAPER)["checks"]
    return [_result(checks, key).passed]


_register([("mutations_missed", "*", "*")], _mutations_control, bad=1, good=0,
          how="run's mutations phase with one planted bug not caught")


# Table 1 --------------------------------------------------------------------------------------------
def _table1_crosscheck_control(key, factor, ctx) -> list[bool]:
    """run's Table 1 step, its engine cross-check through an engine whose bobs' CoM is off by
    factor x bound x R (the table itself replaced: computing it takes ~20 s)."""
    import crossval.engines
    from crossval.families.table1.run import table1_checks, table1_job
    from crossval.studies import table1

    def compute_table(params, seed, engines):
        alphas = np.random.default_rng(seed).uniform(0, 2 * np.pi, (5, 4))
        return {"designs": {"four_pendulums": {
            "engines": table1.engine_crosscheck(params, alphas, engines)}}}

    checks: list[CheckResult] = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(table1, "compute_table", compute_table)
        mp.setattr(crossval.engines, "get_engine", lambda name, params, files=None: _FactsEngine(
            com_offset=_moving_com_offset(factor * _bound(key))))
        checks += table1_checks(table1_job(PAPER, SEED, ("negative_control",)))
    return [_result(checks, key).passed]


_register([("table1_engine_crosscheck", "*", "*")], _table1_crosscheck_control,
          how="run's Table 1 step with an engine whose CoM is off")


def _table1_test_control(key, factor, ctx) -> list[bool]:
    """Test functions of tests/test_table1.py with an input off by factor x bound."""
    from crossval.studies import table1
    from tests import test_table1 as tt

    rel = factor * _bound(key)
    rng = np.random.default_rng(SEED)
    with pytest.MonkeyPatch.context() as mp:
        if key[0] == "table1_support_closed_form":  # the closed-form reference moved
            ref = tt.REF_SUPPORT["four_sliders"]
            mp.setitem(tt.REF_SUPPORT, "four_sliders", lambda d: ref(d) + rel)
            return [_test_passes(tt.test_optimiser_matches_closed_form_support, "four_sliders",
                                 rng, token='TOL["table1_support_closed_form"]')]
        if key[0] == "table1_engine_geometry":  # an engine whose bobs' CoM is off
            mp.setattr(tt, "engine_for", lambda name, preset="paper": _FactsEngine(
                com_offset=_moving_com_offset(rel)))
            return [_test_passes(tt.test_engine_facts_match_table1_geometry, "pinocchio", rng,
                                 token="bound * p.R")]
        # table1_sampling_bound, table1_isotropic: the dense-sampling test against a table whose
        # optimised minimum lies above the samples' (or away from its own configuration);
        # 3000 samples instead of 100 000 (speed; the comparison is unchanged)
        designs = table1.make_designs(PAPER)
        mp.setattr(table1, "make_designs", lambda params: {
            n: _CappedSampling(d, 3000) for n, d in designs.items()})
        design = table1.make_designs(PAPER)["four_pendulums"]
        qs = design.sample(np.random.default_rng(SEED), 100_000)
        e = tt.ref_ecc(design.points(qs))
        lo, hi = int(np.argmin(e)), int(np.argmax(e))
        ec = {"min": e[lo], "max": e[hi], "min_config": qs[lo].tolist(),
              "max_config": qs[hi].tolist()}
        if key[0] == "table1_sampling_bound":
            ec["min"], token = e[lo] + rel, 'TOL["table1_sampling_bound"]'
        else:
            ec["min"], token = e[lo] - rel, 'TOL["table1_isotropic"]'
        table = {"designs": {"four_pendulums": {"eccentricity": ec}}}
        return [_test_passes(tt.test_eccentricity_extremes_bound_dense_sampling,
                             "four_pendulums", table, np.random.default_rng(SEED), token=token)]


class _CappedSampling:
    """A Table 1 design that draws at most ``cap`` samples."""

    def __init__(self, design, cap: int):
        self._design, self._cap = design, cap

    def __getattr__(self, name):
        return getattr(self._design, name)

    def sample(self, rng, n):
        return self._design.sample(rng, min(n, self._cap))


_register([("table1_support_closed_form", "*", "*"), ("table1_engine_geometry", "*", "*"),
           ("table1_sampling_bound", "*", "*"), ("table1_isotropic", "*", "*")],
          _table1_test_control, how="tests/test_table1.py functions with an input off")


# the oracle -----------------------------------------------------------------------------------------
class _OracleImplementation:
    """An implementation for crossval.oracle: the reference, with ``kind`` off by ``rel`` in
    the oracle's error units (energy: at one configuration, with its own zero of U)."""

    def __init__(self, kind: str, rel: float):
        from crossval.grading import reference as ref

        self.kind, self.rel = kind, rel
        configs = ref.configurations(quick=True)
        self.target = configs[0]
        self.energy_unit = (PAPER.total_mass * PAPER.g * PAPER.R
                            + max(abs(L.energy(c.q, c.qd)) for c in configs))

    def mass_matrix(self, q):
        M = L.mass_matrix(q)
        if self.kind == "mass_matrix":
            M[0, 0] += self.rel * np.linalg.norm(M)
        return M

    def bias(self, q, qd):
        from crossval.grading import reference as ref

        b, G = ref.bias(q, qd), L.gravity(q)
        if self.kind == "bias":
            b[0] += self.rel * (np.linalg.norm(b) + np.linalg.norm(G))
        return b

    def gravity(self, q):
        G = L.gravity(q)
        if self.kind == "gravity":
            G[0] += self.rel * (np.linalg.norm(G) + PAPER.m * PAPER.g * PAPER.r_p)
        return G

    def energy(self, q, qd):
        E = L.energy(q, qd) + 3.0  # another zero of potential energy: not an error
        if (self.kind == "energy" and np.array_equal(q, self.target.q)
                and np.array_equal(qd, self.target.qd)):
            E += self.rel * self.energy_unit
        return E

    def constraint_matrix(self, q):
        A = L.constraint_matrix(q)
        if self.kind == "constraint":  # the first row turned out of the reference's row space
            normal = np.linalg.svd(A)[2][2]
            A[0] += self.rel * np.linalg.norm(A[0]) * normal
        return A


def _oracle_matrix_control(key, factor, ctx) -> list[bool]:
    from crossval.families.matrices import oracle

    kind = key[0][len("oracle_"):]
    chk = oracle.run_matrix_check(_OracleImplementation(kind, factor * _bound(key)), kind,
                                  quick=True)
    assert (chk.tolerance_name, chk.tolerance) == (key[0], _bound(key))
    return [chk.passed]


_register([("oracle_mass_matrix", "*", "*"), ("oracle_bias", "*", "*"),
           ("oracle_gravity", "*", "*"), ("oracle_energy", "*", "*"),
           ("oracle_constraint", "*", "*")], _oracle_matrix_control,
          how="crossval.oracle's run_matrix_check on the reference with one entry off")


def _oracle_trajectory_control(key, factor, ctx) -> list[bool]:
    """trajectory_check (what run_trajectory_check compares with) at the entry's tier on the
    reference's samples with a pendulum angle off, over 0.1 s; the check's grade and that
    tier's horizon must say the same."""
    from crossval.families.scenarios import oracle
    from crossval.grading import reference as ref

    tier = key[0][len("oracle_tier_"):]
    traj = ref.reference_trajectory("free_slow", 0.1)
    Q = traj.q.copy()
    Q[len(Q) // 2, 5] += factor * _bound(key)
    chk = oracle.trajectory_check("free_slow", traj.t, Q, None, traj, len(traj.t), tier=tier)
    assert (chk.tolerance_name, chk.tolerance) == (key[0], _bound(key))
    held = chk.details["profile"]["tiers"][tier]["whole_horizon"]
    assert held == chk.passed
    return [chk.passed]


_register([(f"oracle_tier_{t}", "*", "*") for t in ("exact", "tight_contact", "contact",
                                                      "qualitative")],
          _oracle_trajectory_control,
          how="crossval.oracle's trajectory_check at that tier with a pendulum angle off")


class _ExactVerifier:
    """The export's verifier with the Lagrangian's own M and V + G (an exact-rolling engine)."""

    name = "pinocchio"
    capabilities = type("Caps", (), {"exact_rolling": True})()

    def mass_matrix(self, q):
        from crossval import lagrangian as L

        return L.mass_matrix(q)

    def bias(self, q, qd):
        from crossval import lagrangian as L

        return L.coriolis(q, qd) + L.gravity(q)


def _oracle_export_control(key, factor, ctx) -> list[bool]:
    """The export's per-sample verification (export._scenario_data) of a reference whose
    accelerations are off by factor x bound (phi_dd, at every sample) from the verifier's."""
    import importlib

    from crossval import lagrangian as L
    from crossval.errors import CrossvalError

    export_mod = importlib.import_module("crossval.oracle.export")
    rel = factor * _bound(key)
    real = L.accelerations

    def off(q, qd, tau=(0.0,) * 4, params=PAPER, *a, **k):
        qdd = np.array(real(q, qd, tau, params, *a, **k))
        w = np.ones(9)
        w[3:5] = 1.0 / params.R
        # |W (qdd_true - qdd_off)| / (|W qdd_off| + g/R) = rel: d = rel (|W qdd_off| + g/R)
        s = params.g / params.R
        d = rel * (np.linalg.norm(w * qdd) + s) / (1.0 - rel)
        qdd[0] += d
        return qdd

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(L, "accelerations", off)
        try:
            export_mod._scenario_data("free_slow", 0.1, _ExactVerifier(), PAPER, "samples")
        except CrossvalError as exc:
            assert "equations of motion" in str(exc)
            return [False]
    return [True]


_register([("oracle_export_accelerations", "*", "*")], _oracle_export_control,
          how="the export's per-sample check of a reference with phi_dd off")


def _oracle_diagnosis_control(key, factor, ctx) -> list[bool]:
    """A wrong implementation (x and y exchanged) further than factor x bound from the
    exchanged reference: past the bound the oracle must no longer name the mistake."""
    from crossval.families.matrices.oracle import matrix_check
    from crossval.families.scenarios.oracle import trajectory_check
    from crossval.grading import diagnose
    from crossval.grading import reference as ref

    rel = factor * _bound(key)
    if key[0] == "oracle_diagnosis":
        swap = next(h for h in diagnose.matrix_hypotheses() if h.name == "xy_swap")
        configs = ref.configurations(quick=True)
        values = []
        for c in configs:
            H = swap.mass_matrix(np.array(c.q)).copy()
            H[0, 0] += rel * np.linalg.norm(H)
            values.append(H)
        chk = matrix_check("mass_matrix", values, configs)
    else:
        traj = ref.reference_trajectory("paper_free", 0.1)
        Q = traj.q[:, [0, 1, 2, 4, 3, 5, 6, 7, 8]].copy()
        Q[len(Q) // 2, 5] += rel
        chk = trajectory_check("paper_free", traj.t, Q, None, traj, len(traj.t))
    assert chk.status == "fail"  # x and y exchanged: wrong either way
    return [diagnose.TEXT["xy_swap"] in chk.diagnosis]


_register([("oracle_diagnosis", "*", "*"), ("oracle_diagnosis_trajectory", "*", "*")],
          _oracle_diagnosis_control, how="the x/y-swap diagnosis, matrices and trajectories")


# tests/test_lagrangian.py ---------------------------------------------------------------------------
def _bumped(orig: Callable, change: Callable) -> Callable:
    """orig with its result passed through change(result, *args, **kwargs)."""
    return lambda *a, **k: change(orig(*a, **k), *a, **k)


def _add_at(x, index, amount):
    x = np.array(x, dtype=float)
    x[index] += amount
    return x


def _lagrangian_control(key, factor, ctx) -> list[bool]:
    """The test of tests/test_lagrangian.py that compares against this entry, with
    crossval.lagrangian (or the test's trajectories) off by factor x bound in the test's own
    units."""
    from tests import test_lagrangian as tl

    name = key[0][len("lagrangian_"):]
    d = factor * _bound(key)
    token = f'TOL["{name}"]'
    with pytest.MonkeyPatch.context() as mp:
        def patch(attr, change):
            mp.setattr(L, attr, _bumped(getattr(L, attr), change))

        if name == "M_independent":
            patch("mass_matrix", lambda M, *a, **k: _add_at(M, (0, 0), d * np.max(np.abs(M))))
            return [_test_passes(tl.test_mass_matrix_against_bob_jacobians, PAPER, "corrected",
                                 token=token)]
        if name == "V_independent":
            patch("coriolis", lambda V, *a, **k: _add_at(V, 0, d * (np.max(np.abs(V)) + 1.0)))
            return [_test_passes(tl.test_coriolis_against_christoffel_of_independent_M, PAPER,
                                 "corrected", token=token)]
        if name == "G_independent":
            patch("gravity", lambda G, *a, **k: _add_at(G, 0, d * np.max(np.abs(G))))
            return [_test_passes(tl.test_gravity_and_potential_against_bob_heights, token=token)]
        if name == "power_identity":  # qd . V off by d x the test's scale
            mass = L.mass_matrix

            def change(V, q, qd, *a, **k):
                h = 1e-6
                Mdot = (mass(q + h * qd) - mass(q - h * qd)) / (2 * h)
                scale = np.linalg.norm(qd) * np.linalg.norm(V) + qd @ qd * np.abs(Mdot).max()
                return V + d * scale * qd / (qd @ qd)

            patch("coriolis", change)
            return [_test_passes(tl.test_power_identity, "corrected", token=token)]
        if name == "kinetic_identity":
            patch("kinetic_energy", lambda K, *a, **k: K * (1.0 + d))
            return [_test_passes(tl.test_kinetic_energy_is_quadratic_form_of_M, "corrected",
                                 token=token)]
        if name == "kkt_vs_elimination":
            def change(qdd, *a, **k):
                if k.get("method") != "elimination":
                    return qdd
                return _add_at(qdd, 0, d * max(1.0, np.max(np.abs(qdd))))

            patch("accelerations", change)
            return [_test_passes(tl.test_kkt_and_elimination_agree, "corrected", token=token)]
        if name == "eom_residual":  # multipliers off: residual d x the test's scale
            def change(out, q, qd, tau, params, *a, **k):
                qdd, lam = out
                M, V, G = L.mass_matrix(q, params), L.coriolis(q, qd, params), L.gravity(q, params)
                A = L.constraint_matrix(q, params)
                scale = (np.abs(M @ qdd).max() + np.abs(V).max() + np.abs(G).max() + 1.0)
                return qdd, lam + np.array([d * scale / np.abs(A[0]).max(), 0.0])

            patch("accelerations", change)
            return [_test_passes(tl.test_accelerations_satisfy_the_equations_of_motion,
                                 token=token)]
        if name == "normal_force":
            weight = PAPER.total_mass * PAPER.g
            patch("contact_normal_force",
                  lambda N, q, qd, qdd, *a, **k: N + d * weight if np.any(qdd) else N)
            return [_test_passes(tl.test_contact_normal_force_against_bob_accelerations,
                                 token=token)]
        if name in ("energy_free", "energy_torque", "constraint_residual"):
            return [_test_passes(tl.test_energy_and_constraint_along_scenarios,
                                 *_scenario_run(name, d), token=token)]
        if name == "rk4_order_deviation":  # errors ~ dt^(4 - d): fitted order off by d
            def simulate(initial, t_end=None, *a, integrator="DOP853", dt=None, n_samples=501,
                         **k):
                n = round(t_end / dt) + 1 if integrator == "rk4" else n_samples
                q = np.zeros((n, 9))
                if integrator == "rk4":
                    q[-1, 0] = dt ** (4.0 - d)
                return _synthetic(np.linspace(0.0, t_end, n), q=q,
                                  settings={"integrator": integrator})

            mp.setattr(L, "simulate", simulate)
            return [_test_passes(tl.test_rk4_converges_at_fourth_order, token=token)]
        if name == "kkt_vs_elim_trajectory":
            def change(tr, *a, **k):
                if k.get("method") == "elimination":
                    tr.q[len(tr.t) // 2, 5] += d
                return tr

            mp.setattr(L, "simulate", _bumped(_real_simulate, change))
            return [_test_passes(tl.test_elimination_trajectory_matches_kkt, None, token=token)]
        if name == "symmetry_x":
            def change(tr, *a, **k):
                tr.q[len(tr.t) // 2, 3] = d * np.max(np.abs(tr.q[:, 4]))
                return tr

            mp.setattr(L, "simulate", _bumped(_real_simulate, change))
            return [_test_passes(tl.test_mirror_symmetric_torques_roll_straight, token=token)]
    raise KeyError(key)


def _scenario_run(name: str, d: float) -> tuple[dict, str]:
    """(runs, scenario) for test_energy_and_constraint_along_scenarios: a synthetic 11-sample
    run over the scenario's horizon whose energy balance or constraint residual is off by d."""
    scenario = "single_reduced" if name == "energy_torque" else "free_slow"
    sc = get_scenario(scenario)
    t = np.linspace(0.0, sc.t_end, 11)
    E0 = L.energy(sc.q0, sc.qd0)
    work = np.zeros_like(t) if name != "energy_torque" else 2.0 * t / sc.t_end
    energy, residual = E0 + work, np.zeros_like(t)
    if name == "energy_free":
        energy[5] += d * abs(E0)
    elif name == "energy_torque":
        energy[5] += d * np.max(np.abs(energy))
    else:
        residual[5] = d
    return {scenario: _synthetic(t, energy=energy, work=work, residual=residual)}, scenario


_register([(f"lagrangian_{n}", "lagrangian", "*") for n in (
    "M_independent", "V_independent", "G_independent", "power_identity", "kinetic_identity",
    "kkt_vs_elimination", "eom_residual", "normal_force", "energy_free", "energy_torque",
    "constraint_residual", "rk4_order_deviation", "symmetry_x", "kkt_vs_elim_trajectory")],
    _lagrangian_control, how="tests/test_lagrangian.py functions with crossval.lagrangian off")


# tests/test_scenarios.py, tests/test_conventions.py ---------------------------------------------------
def _scenarios_control(key, factor, ctx) -> list[bool]:
    from tests import test_scenarios as ts

    d = factor * _bound(key)
    with pytest.MonkeyPatch.context() as mp:
        if key[0] == "scenarios_constraint_qd0":  # paper_single starts at rest: A qd0 = (d, 0)
            sc = get_scenario("paper_single")
            qd0 = _add_at(sc.qd0, 3, d)
            mp.setattr(ts, "get_scenario", lambda name: dataclasses.replace(sc, qd0=qd0))
            return [_test_passes(ts.test_initial_velocity_satisfies_rolling_constraint,
                                 "paper_single", token='TOL["constraint_qd0"]')]
        # scenarios_lift_off_s: the simulation lifts off d after the measured time
        t_lift = ts.MEASURED_LIFT_OFF["paper_free"] + d

        def simulate(sc, *a, n_samples=501, **k):
            t = np.linspace(0.0, sc.t_end, n_samples)
            weight = PAPER.total_mass * PAPER.g
            return _synthetic(t, normal=np.where(t < t_lift - 1e-9, weight, -weight))

        mp.setattr(L, "simulate", simulate)
        return [_test_passes(ts.test_contact_safety_as_measured, "paper_free",
                             token='TOL["lift_off_s"]')]


_register([("scenarios_constraint_qd0", "*", "*"), ("scenarios_lift_off_s", "*", "*")],
          _scenarios_control, how="tests/test_scenarios.py functions with the scenario off")


def _conventions_control(key, factor, ctx) -> list[bool]:
    from crossval.foundations import conventions as C
    from tests import test_conventions as tc

    d = factor * _bound(key)
    rng = np.random.default_rng(SEED)
    with pytest.MonkeyPatch.context() as mp:
        if key[0] == "conventions_roundtrip":
            mp.setattr(C, "matrix_to_quat_wxyz",
                       _bumped(C.matrix_to_quat_wxyz, lambda q, *a, **k: _add_at(q, 1, d)))
            return [_test_passes(tc.test_quaternion_roundtrip, rng, token="EXACT")]
        mp.setattr(C, "paper_velocity_jacobian_dot", _bumped(
            C.paper_velocity_jacobian_dot, lambda T, *a, **k: _add_at(T, (0, 0), d)))
        return [_test_passes(tc.test_velocity_jacobian_and_its_derivative, rng, token="< FD")]


_register([("conventions_roundtrip", "*", "*"), ("conventions_finite_difference", "*", "*")],
          _conventions_control, how="tests/test_conventions.py functions with a map off")


# tests/test_symbolic.py (reproduced) ------------------------------------------------------------------
def _symbolic_control(key, factor, ctx) -> list[bool]:
    """The comparisons of tests/test_symbolic.py, reproduced on the generated numeric M and V
    (the test itself derives the equations with sympy: ~10 s)."""
    b = _bound(key)
    if key[0] == "symbolic_regeneration_s":  # test_generated_code_is_fresh
        elapsed = factor * b
        return [elapsed < b]
    rng = np.random.default_rng(SEED)
    q, qd = rng.normal(size=9), rng.normal(size=9)
    q[1] = 1.2  # away from gimbal lock
    if key[0] == "symbolic_literal_vs_terms_M":
        Ml = L.mass_matrix(q)
        Mt = _add_at(Ml, (0, 0), factor * b * np.max(np.abs(Ml)))
        return [np.max(np.abs(Ml - Mt)) <= b * np.max(np.abs(Ml))]
    Vb = L.coriolis(q, qd)  # symbolic_structured_vs_brute_force
    Vs = _add_at(Vb, 0, factor * b * (np.max(np.abs(Vb)) + 1.0))
    return [np.max(np.abs(Vb - Vs)) <= b * (np.max(np.abs(Vb)) + 1.0)]


_register([("symbolic_structured_vs_brute_force", "lagrangian", "*"),
           ("symbolic_literal_vs_terms_M", "lagrangian", "*"),
           ("symbolic_regeneration_s", "*", "*")], _symbolic_control,
          how="tests/test_symbolic.py's comparisons, reproduced")


# known answers: the case's own measurement of a synthetic motion whose error is known -------------
@functools.cache
def _routh_run() -> Trajectory:
    from crossval.known import cases

    s = cases.setup("routh", PAPER, "exact")
    return L.simulate(s.runs[0], 0.3, params=PAPER, n_samples=31, locked=True)


def _known_trajs(s, eps: float) -> list:
    """Synthetic trajectories of set-up ``s`` whose measured error is ``eps`` (exactly, or for
    the Routh case by bisection on a rate scaling of the last sample)."""
    t = np.linspace(0.0, s.t_end, s.n_samples)
    n = len(t)

    def traj(q, qd, slip=None):
        return SimpleNamespace(t=t, q=q, qd=qd, height=None,
                               constraint_residual=np.zeros(n) if slip is None else slip)

    if s.case == "straight_line":
        q0, qd0 = s.runs[0]
        q, qd = np.tile(q0, (n, 1)), np.tile(qd0, (n, 1))
        q[:, 3] = s.extra["v0"] * t
        q[-1, 4] = eps * s.extra["v0"] * t[-1]  # a lateral miss of eps (v0 t_end) at the end
        return [traj(q, qd)]
    if s.case.startswith("rocking"):
        out = []
        for _ in s.runs:
            q = np.zeros((n, 9))
            q[:, 4] = np.sin(s.expected["omega"] * (1 + eps) * t)
            out.append(traj(q, np.zeros_like(q)))
        return out
    if s.case == "slope":
        q = np.zeros((n, 9))
        q[:, 3] = 0.5 * s.expected["acceleration"] * (1 + eps) * t**2
        return [traj(q, np.zeros_like(q))]
    if s.case == "sliding":
        v0, t_star = s.extra["v0"], s.expected["t_roll"] * (1 + eps)
        qd = np.zeros((n, 9))
        qd[:, 3] = s.expected["v_roll"]
        return [traj(np.zeros_like(qd), qd, np.clip(v0 * (1 - t / t_star), 0.0, None))]
    from crossval.known import cases  # routh: scale the last sample's rates until the drift is eps

    base = _routh_run()

    def scaled(d):
        qd = base.qd.copy()
        qd[-1] *= 1 + d
        return SimpleNamespace(t=base.t, q=base.q, qd=qd, height=None,
                               constraint_residual=base.constraint_residual)

    lo, hi = 0.0, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cases.measure(s, [scaled(mid)], PAPER)[1] < eps else (lo, mid)
    return [scaled(hi)]


def _known_control(key, factor, ctx) -> list[bool]:
    from crossval.families.known.run import known_checks
    from crossval.known import cases

    _, engine, case = key
    kind = capabilities(engine).kind if engine != REFERENCE else "exact"
    names = [case] if case != "*" else [c for c in cases.CASES if cases.applies(c, kind)]
    out = []
    for c in names:
        s = cases.setup(c, PAPER, kind, friction=10.0)
        eps = factor * TOLERANCES[key].bound
        measured, err = cases.measure(s, _known_trajs(s, eps), PAPER)
        assert err == pytest.approx(eps, rel=1e-2), (c, err, eps)  # 1 %: far from 1.5 vs 1
        res = known_checks({c: {"models": {engine: {"formula": s.formula, "error": err,
                                                      "expected": s.expected,
                                                      "measured": measured}}}})
        out.append(_result(res, key).passed)
    return out


_register([k for k in TOLERANCES if k[0] == "known_answer" and (k[1] in BUILTIN or k[1] == REFERENCE)],
          _known_control, how="each case's own measurement of a synthetic motion whose error "
                              "is the factor times the bound, through crossval run's checks")


# closed loop: hand-made runs through crossval.closedloop.study.assemble ------------------------
def _closed_loop_control(key, factor, ctx) -> list[bool]:
    """The row's quantity at factor x its bound in a hand-made run (tests/test_closed_loop_unit.py's
    runs), through the checks crossval run makes (assemble); the tracking and completion rows on
    the model alone (no reference: its own tracking checks would be two more results)."""
    from crossval.closedloop.scenarios import GOAL, SPEED
    from crossval.closedloop.study import assemble
    from tests.test_closed_loop_unit import CHANNEL_COLUMNS, _run

    quantity, engine, case = key
    v = factor * TOLERANCES[key].bound
    model = "mujoco" if engine == "*" else engine
    scenario = case if case != "*" else "line"
    run = _run(scenario, model=model)
    done = {model: (run, 1.0)}
    if quantity == "closed_loop_completed":
        run.meta["stopped"] = "planted stop" if factor >= 1 else None
    elif quantity == "closed_loop_tracking":
        if scenario == "line":
            run.W_p[400, 1] = v
        elif scenario == "disturbance":
            run.W_p[-1, 1] = v
        elif scenario == "turn":
            run.W_v[-1, :2] = SPEED * np.cos(1.0 + v), SPEED * np.sin(1.0 + v)
        else:
            run.W_p[-1, :2] = GOAL[0] + v, GOAL[1]
    else:
        ref = _run(scenario)
        done["pinocchio"] = (ref, 1.0)
        channel = quantity[len("closed_loop_"):]
        if channel == "path":
            run.W_p[300, 1] += v
            run.obs[300, 15] += v  # the tracker reads the same shift
        else:
            run.obs[300, CHANNEL_COLUMNS[channel]] += v
    checks = [CheckResult.from_dict(d) for d in assemble(scenario, done)["results"]]
    others_pass = quantity != "closed_loop_path"  # a path shift also moves the tracker
    return [_result(checks, key, others_pass=others_pass).passed]


_register([k for k in TOLERANCES if k[0].startswith("closed_loop_")], _closed_loop_control,
          how="a hand-made closed-loop run with the quantity at the factor times the bound, "
              "through crossval run's closed-loop checks (assemble)")


# tests/test_derivatives.py: the test functions with one derivative block off ----------------------
def _derivatives_control(key, factor, ctx) -> list[bool]:
    """dqdd/dq[0, 0] of the checked derivatives moved by factor x the bound (relative to the
    block's largest entry): the exact model's against the complex step, or an engine's."""
    from crossval.engines import derivatives_ as ED
    from crossval.lagrangian import derivatives as D
    from tests import test_derivatives as td

    d = factor * _bound(key)

    def bumped(fn):
        def wrapper(*a, **k):
            out = fn(*a, **k)
            J = out.dqdd_dq.copy()
            J[0, 0] += d * np.max(np.abs(J))
            return dataclasses.replace(out, dqdd_dq=J)
        return wrapper

    with pytest.MonkeyPatch.context() as mp:
        if key[0] == "derivatives_complex_step":
            mp.setattr(D, "acceleration_derivatives", bumped(D.acceleration_derivatives))
            return [_test_passes(td.test_exact_derivatives_match_the_complex_step, "corrected",
                                 False, token='TOL["complex_step"]')]
        engine = key[1]
        fn, terms = ED.DERIVATIVES[engine]
        mp.setitem(ED.DERIVATIVES, engine, (bumped(fn), terms))
        test = {"pinocchio": td.test_pinocchio_derivatives_match_the_exact_ones,
                "drake": td.test_drake_derivatives_match_the_exact_ones}[engine]
        return [_test_passes(test, token=f'TOL["{engine}"]')]


_register([("derivatives_complex_step", "lagrangian", "*"), ("derivatives", "pinocchio", "*"),
           ("derivatives", "drake", "*")], _derivatives_control,
          how="tests/test_derivatives.py functions with dqdd/dq off")


# crossval/closedloop/lqr.py: a real small study with one design's gains or one entry's measure
# off ----------------------------------------------------------------------------------------------
@functools.cache
def _lqr_study() -> dict:
    from crossval.closedloop import lqr

    return lqr.lqr_study(PAPER, {"lagrangian": "lagrangian", "pinocchio": "pinocchio"},
                         plants={"pinocchio": ["lagrangian/exact"]})


def _lqr_control(key, factor, ctx) -> list[bool]:
    """The study's checks (crossval.closedloop.lqr.lqr_checks) with the quantity at factor x
    the bound: a design's K_x moved in one entry by that fraction of |K_ref|_F (the exact
    design copied as the engine's), the exact design's radius, or the entry's measure."""
    from crossval.closedloop import lqr

    quantity, engine, _ = key
    study = copy.deepcopy(_lqr_study())
    ref = study["reference"]
    v = factor * _bound(key)
    if quantity.startswith("lqr_gains"):
        entry = copy.deepcopy(study["designs"][ref])
        K = np.array(entry["K_x"])
        K[0, 5] += v * np.linalg.norm(K)
        how = "derivatives" if quantity == "lqr_gains" else quantity[len("lqr_gains_"):]
        entry.update(model=engine, how=how, K_x=K.tolist())
        study["designs"] = {ref: study["designs"][ref], f"{engine}/{how}": entry}
        study["matrix"] = {}
    elif quantity == "lqr_closed_loop_radius":
        study["designs"] = {ref: study["designs"][ref]}
        study["designs"][ref]["exact_radius"] = v
        study["matrix"] = {}
    else:
        study["designs"] = {ref: study["designs"][ref]}
        m = study["matrix"][ref]["pinocchio"]
        field = {"lqr_closed_loop_decay": "decay_error",
                 "lqr_closed_loop_linear": "linear_deviation"}.get(quantity)
        if field:
            m[field] = v
        else:
            m["time_to_stop"] = v * study["horizon"]
    return [_result(lqr.lqr_checks(study), key).passed]


def _lqr_linear_decay_control(key, factor, ctx) -> list[bool]:
    """tests/test_lqr.py's small-push decay test with the fitted rate off by factor x the
    bound (relative)."""
    from crossval.closedloop import lqr
    from tests import test_lqr as tl

    real = lqr.modal_decay

    def off(Z, A_cl, period):
        _, predicted = real(Z, A_cl, period)
        return predicted * (1 + factor * _bound(key)), predicted

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(lqr, "modal_decay", off)
        red = lqr.reduction(PAPER)
        design = tl.exact_design.__wrapped__(red)
        return [_test_passes(tl.test_simulated_decay_is_the_slowest_eigenvalues, red, design,
                             token='TOL["decay_linear"]')]


_register([k for k in TOLERANCES if k[0].startswith("lqr_") and k[0] != "lqr_closed_loop_"
           "decay_linear"], _lqr_control,
          how="crossval.closedloop.lqr.lqr_checks on a real study with the quantity off")
_register([("lqr_closed_loop_decay_linear", "*", "*")], _lqr_linear_decay_control,
          how="tests/test_lqr.py's small-push decay test with the fitted rate off")


# tests/test_transition.py: the transition comparisons fed a synthetic engine map ---------------------
def _transition_control(key, factor, ctx) -> list[bool]:
    from tests import test_transition as tt

    return tt.transition_control(key, factor)


_register([(q, e, "*") for q in ("transition_one_step", "transition_horizon",
                                 "transition_eigenvalues") for e in ("mujoco", "pybullet", "drake")],
          _transition_control,
          how="the exact flow as the engine's map with one admissible column or one B entry "
              "moved, or the exact locked map with its rocking frequency scaled (crossval.known."
              "transitions.judge, judge_eigenvalue)")


# crossval/families/derivatives/oracle.py: a derivative mistake named within the bound -----------
def _derivatives_diagnosis_control(key, factor, ctx) -> list[bool]:
    """dqdd/dq returned transposed and then moved by factor x the bound (in the check's
    measure) at one entry of every configuration: past the bound it is no longer named."""
    from crossval.families.derivatives import oracle as dor
    from crossval.grading import diagnose_derivatives as dd
    from crossval.grading import reference as ref

    configs = ref.configurations(quick=True)
    taus = dor.torques(configs)
    values = []
    for c, tau in zip(configs, taus):
        ex = dd.reference_blocks(np.array(c.q), np.array(c.qd), tau)
        J = ex["dqdd_dq"].T.copy()
        J[0, 0] += factor * _bound(key) * (np.abs(J).max() + PAPER.g / PAPER.R)
        values.append({"dqdd_dq": J, "dqdd_dqd": ex["dqdd_dqd"], "dqdd_dtau": ex["dqdd_dtau"]})
    chk = dor.acceleration_check(values, configs, taus)
    assert chk.status == "fail"  # transposed: wrong either way
    return ["transposed" in [d["name"] for d in chk.details["diagnoses"]]]


_register([("derivatives_diagnosis", "*", "*")], _derivatives_diagnosis_control,
          how="the transposed-derivative diagnosis of crossval.families.derivatives.oracle")


# -- the tests ---------------------------------------------------------------------------------------
def _builtin(key) -> bool:
    """A row of the table as committed (plugin engines register rows of their own at run time,
    tests/test_plugins.py and test_sweep.py)."""
    return key[1] in BUILTIN or key[1] in ("*", REFERENCE)


# crossval conformance: a float32 library's representation named to its rounding ---------------
def _float32_representation_control(key, factor, ctx) -> list[bool]:
    """A library whose free-joint M_lib (the exact one, crossval.grading.reference) is off by
    factor x the bound (relative, in one pendulum entry): named "free_joint" at float32
    precision within the bound, "none" beyond it."""
    from crossval import lagrangian
    from crossval.conformance.run import measure_representation
    from crossval.foundations.conventions import matrix_to_euler_zxz
    from crossval.grading.reference import free_mass_matrix

    d = factor * _bound(key)

    class Float32Library:
        def library_terms(self, H, alpha, nu):
            q = np.concatenate([matrix_to_euler_zxz(H[:3, :3]), H[:2, 3], alpha])
            M = free_mass_matrix(q)
            M[9, 9] += d * np.max(np.abs(lagrangian.mass_matrix(q)))
            return M, None, None

    got = measure_representation(Float32Library())
    return [got["measured"] == "free_joint" and got["precision"] == "float32"]


_register([("conformance_float32_representation", "*", "*")], _float32_representation_control,
          how="crossval.conformance.run.measure_representation on a planted free-joint M")


def test_every_entry_has_a_negative_control():
    table = {k for k in TOLERANCES if _builtin(k)}
    missing = sorted(table - set(CONTROLS))
    unknown = sorted(set(CONTROLS) - table)
    assert not missing, f"tolerance entries without a negative control: {missing}"
    assert not unknown, f"negative controls for entries that do not exist: {unknown}"


def test_the_controls_helper_sees_a_failure_elsewhere():
    """_test_passes does not count a failure at another assertion as the entry's."""
    def fake_test():
        assert [] == [1]

    with pytest.raises(AssertionError, match="another assertion"):
        _test_passes(fake_test, token='TOL["x"]')


@pytest.mark.parametrize("key", sorted(CONTROLS), ids=lambda k: "-".join(k))
def test_negative_control(key, references, tmp_path):
    control = CONTROLS[key]
    ctx = _Context(references, tmp_path)
    bad = control.run(key, control.bad, ctx)
    assert bad and not any(bad), (f"{key}: the check PASSED with the value at {control.bad:g} x "
                                  f"its bound ({control.how}): {bad}")
    good = control.run(key, control.good, ctx)
    assert good and all(good), (f"{key}: the check failed at {control.good:g} x its bound "
                                f"({control.how}): the control perturbs more than it says")

