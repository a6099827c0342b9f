"""The known answers' settings study: for each soft-contact model, the known-answer case it
misses most in this run, run again at the settings a user of that model would turn, with each
setting's relative error to the closed form, measured.

A model takes part when it is a contact model with locked runs whose ``simulate`` takes the
keywords :data:`SETTINGS` (``impratio``, ``solref``, ``cone``: MuJoCo's, the only built-in
with them). Its grid, every combination of

* ``cone``: :data:`CONES` (elliptic, pyramidal);
* ``impratio``: :data:`IMPRATIOS` (1, 10, 100: the ratio of frictional to normal constraint
  impedance);
* ``solref`` time constant: :data:`TIMECONSTANTS_DT` times the model's own time step dt (1 and
  2 dt: MuJoCo's stiffest, which it raises to 2 dt when smaller; 5 dt: the committed model's; 20
  and 50 dt: softer), its damping ratio the model's own;

each a run of the case's set-up (:func:`crossval.known.cases.setup`) measured as the case is
(:func:`crossval.known.cases.measure`), with the deepest sinking into the ground over the run
(R - min height, length: the price of a softer contact) beside it. The study does not change
any check or bound: the run's ``known_answer`` checks are the model's own settings'.
"""

from __future__ import annotations

import inspect
import itertools
import time

from crossval.checks import metrics
from crossval.families.common.loaded import worker_engine
from crossval.foundations.params import RobotParams
from crossval.known import cases as known_cases

#: The keywords of ``simulate`` a model must take to be studied.
SETTINGS = ("impratio", "solref", "cone")
CONES = ("elliptic", "pyramidal")
IMPRATIOS = (1.0, 10.0, 100.0)
#: solref time constants in multiples of the model's time step dt.
TIMECONSTANTS_DT = (1, 2, 5, 20, 50)


def studied(model) -> bool:
    """Whether ``model`` (an adapter) is studied: a contact model with locked runs whose
    ``simulate`` takes every keyword of :data:`SETTINGS`."""
    caps = model.capabilities
    if not (caps.contact and caps.locked_runs):
        return False
    params = inspect.signature(model.simulate).parameters
    return all(k in params for k in SETTINGS)


def worst_case(errors: dict[str, float]) -> str | None:
    """The case of ``errors`` ({case: relative error}) with the largest error (None if empty)."""
    return max(errors, key=lambda c: errors[c]) if errors else None


def run_setting(model, s: known_cases.Setup, params: RobotParams, **settings) -> dict:
    """One grid point: the set-up's runs on ``model`` with ``settings`` (keywords of its
    simulate); {"measured", "error", "penetration", "settings"} (the trajectory's own settings,
    as the model reports them)."""
    trajs = [model.simulate((q0.copy(), qd0.copy()), s.t_end, n_samples=s.n_samples, locked=True,
                            gravity=s.gravity, **settings) for q0, qd0 in s.runs]
    measured, err = known_cases.measure(s, trajs, params)
    return {"measured": measured, "error": float(err),
            "penetration": max(metrics.penetration(tr, params) for tr in trajs),
            "settings": trajs[0].settings}


def study_model(model, case: str, params: RobotParams) -> dict:
    """The grid (module docstring) of ``case`` on ``model``: {"model", "case", "formula",
    "expected", "dt", "own": the model's own cone, impratio and solref, "rows": one per
    setting, in grid order, "wall_time_s"}."""
    start = time.perf_counter()
    caps = model.capabilities
    s = known_cases.setup(case, params, caps.kind, caps.friction)
    own = run_setting(model, s, params)
    dt, (own_tc, damping) = own["settings"]["dt"], own["settings"]["solref"]
    rows = []
    for cone, k, imp in itertools.product(CONES, TIMECONSTANTS_DT, IMPRATIOS):
        r = run_setting(model, s, params, cone=cone, impratio=imp, solref=(k * dt, damping))
        rows.append({"cone": cone, "impratio": imp, "timeconst": k * dt, "timeconst_dt": k,
                     "error": r["error"], "measured": r["measured"],
                     "penetration": r["penetration"],
                     "own": (cone == own["settings"]["cone"] and imp == own["settings"]["impratio"]
                             and abs(k * dt - own_tc) <= 1e-12 * own_tc)})
    return {"model": model.name, "case": case, "formula": s.formula, "expected": s.expected,
            "dt": dt, "own": {"cone": own["settings"]["cone"],
                              "impratio": own["settings"]["impratio"],
                              "solref": [own_tc, damping], "error": own["error"],
                              "penetration": own["penetration"]},
            "rows": rows, "wall_time_s": time.perf_counter() - start}


def settings_study_job(worst: dict[str, str], params: RobotParams) -> dict:
    """The study (a pool job): {model: :func:`study_model`} for each studied model, on the case
    ``worst[model]`` it missed most in this run."""
    out = {}
    for name, case in worst.items():
        model = worker_engine(name, params)
        if studied(model):
            out[name] = study_model(model, case, params)
    return out
