"""The closed-loop part of ``crossval run``: each scenario on every model, compared with the
exact reference, as checks and as the results' ``closed_loop`` section.

One scenario's output (:func:`assemble` of the :func:`model_run` pool jobs, or
:func:`closed_loop_job` in one process)::

    {"scenario", "description", "t_end", "reference": the exact comparator's name
     (:func:`crossval.engines.closed_loop_comparator`: Pinocchio, or the Lagrangian when
     Pinocchio did not run), "control_rate_hz", "kind",
     "models": {model: {"stopped": None | reason, "wall_time_s", "settings",
                        "tracking": {measure: value},
                        "sensor_diff": {channel: max |diff|} | None (the reference),
                        "path_diff": float | None,
                        "series": {"t", "x", "y", "speed", "tau_max",
                                   "gyro" (3 lists), "accel" (3 lists), "encoder" (4 lists)}}},
     "not_run": {model: why},
     "results": [CheckResult dicts]}

``series`` holds every SERIES_STRIDE-th tick (for the report's figures). The checks:

* ``closed_loop_<channel>`` (encoder, encoder_rate, gyro, accel, tracker) and
  ``closed_loop_path`` per model against the reference (case = the scenario);
* ``closed_loop_tracking`` of each model on its scenario's main measure (case = scenario);
* a model whose run stopped early fails ``closed_loop_completed`` (count 1 against bound 0).
"""

from __future__ import annotations

import time

import numpy as np

from crossval.checks.results import make_result
from crossval.closedloop.compare import path_difference, sensor_differences, tracking_error
from crossval.closedloop.scenarios import SCENARIOS, get_closed_loop_scenario, run_scenario
from crossval.closedloop.sensors import CHANNELS
from crossval.engines import as_model, closed_loop_comparator
from crossval.foundations.params import RobotParams

SERIES_STRIDE = 5
#: The tracking measure each scenario kind is checked on.
MAIN_MEASURE = {"line": "cross_track_max", "disturbance": "cross_track_end",
                "turn": "heading_error_end", "stop": "goal_distance_end"}


def _series(run) -> dict:
    idx = np.arange(0, len(run.t), SERIES_STRIDE)
    obs = run.obs[idx]
    cols, out = 0, {}
    for name, width, _ in CHANNELS:
        out[name] = [obs[:, cols + i].tolist() for i in range(width)]
        cols += width
    return {"t": run.t[idx].tolist(), "x": run.W_p[idx, 0].tolist(),
            "y": run.W_p[idx, 1].tolist(),
            "speed": np.hypot(run.W_v[idx, 0], run.W_v[idx, 1]).tolist(),
            "tau_max": np.max(np.abs(run.tau[idx]), axis=1).tolist(),
            "gyro": out["gyro"], "accel": out["accel"], "encoder": out["encoder"]}


def model_run(scenario: str, name: str, model, params: RobotParams, controller_factory=None):
    """(ClosedLoopRun, wall s), or (None, why not run) for a model without
    ``capabilities.closed_loop`` (``model``: an adapter, or a registered model's name). One
    pool job of ``crossval run``."""
    model = as_model(model, params)
    caps = getattr(model, "capabilities", None)
    if not getattr(caps, "closed_loop", False):
        return None, "no closed_loop_plant (capabilities.closed_loop is False)"
    sc = get_closed_loop_scenario(scenario)
    t0 = time.perf_counter()
    ctrl = None if controller_factory is None else controller_factory(sc)
    run = run_scenario(sc, model, params, controller=ctrl)
    return run, time.perf_counter() - t0


def closed_loop_job(scenario: str, models: dict, params: RobotParams,
                    controller_factory=None) -> dict:
    """``scenario`` on every model of ``models`` ({name: an adapter or a registered name}),
    one after another: :func:`model_run` then :func:`assemble`."""
    done = {name: model_run(scenario, name, model, params, controller_factory)
            for name, model in models.items()}
    return assemble(scenario, done)


def assemble(scenario: str, done: dict) -> dict:
    """The scenario's output (module docstring) from {model: model_run's result}, compared
    with the exact comparator among the models that ran
    (:func:`crossval.engines.closed_loop_comparator`: Pinocchio, or the Lagrangian when
    Pinocchio did not run, ``--engines`` without it); with neither, only the tracking and
    completion checks."""
    sc = get_closed_loop_scenario(scenario)
    runs = {n: r for n, (r, _) in done.items() if r is not None}
    not_run = {n: why for n, (r, why) in done.items() if r is None}
    ref_name = closed_loop_comparator(runs)
    ref = runs.get(ref_name)
    out_models, results = {}, []
    for name, run in runs.items():
        track = tracking_error(run)
        entry = {"stopped": run.stopped, "wall_time_s": done[name][1], "settings": run.settings,
                 "tracking": track, "sensor_diff": None, "path_diff": None,
                 "series": _series(run)}
        where = f"{sc.name}: {sc.description}"
        results.append(make_result("closed_loop", "closed_loop_completed", name, where,
                                   0.0 if run.stopped is None else 1.0, case=sc.name,
                                   details={"stopped": run.stopped}))
        measure = MAIN_MEASURE[sc.kind]
        results.append(make_result("closed_loop", "closed_loop_tracking", name,
                                   f"{sc.name}: {measure}", track[measure], case=sc.name,
                                   details=track))
        if ref is not None and name != ref_name:
            diffs = sensor_differences(run, ref)
            entry["sensor_diff"] = diffs
            entry["path_diff"] = path_difference(run, ref)
            for channel, value in diffs.items():
                results.append(make_result("closed_loop", f"closed_loop_{channel}", name,
                                           f"{sc.name}: {channel} against {ref_name}", value,
                                           case=sc.name))
            results.append(make_result("closed_loop", "closed_loop_path", name,
                                       f"{sc.name}: path against {ref_name}",
                                       entry["path_diff"], case=sc.name))
        out_models[name] = entry
    return {"scenario": sc.name, "description": sc.description, "t_end": sc.t_end,
            "reference": ref_name, "control_rate_hz": 100.0, "kind": sc.kind,
            "models": out_models, "not_run": not_run,
            "results": [r.as_dict() for r in results]}


def closed_not_run(ran, quick: bool = False) -> dict[str, str]:
    """{scenario: why} for the closed-loop scenarios a run left out (by --quick, or by
    --closed-loop naming others)."""
    why = ("not run with --quick (crossval run without --quick runs it, or --closed-loop NAME)"
           if quick else "not run: --closed-loop named others")
    return {c: why for c in SCENARIOS if c not in ran}
