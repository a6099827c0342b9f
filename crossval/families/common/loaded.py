"""Models loaded once per process for ``crossval run``'s jobs, and the run's table of engines.

A pool worker runs many jobs; each model is loaded for a robot the first time a job asks for it
and reused by the next ones (the reference included).
"""

from __future__ import annotations

from crossval.engines import engine_class, engine_names, get_engine, reference_engine
from crossval.foundations.params import RobotParams

_LOADED: dict = {}


def worker_engine(name: str, params: RobotParams):
    """The model ``name`` loaded for ``params``, once per process."""
    key = (name, params)
    if key not in _LOADED:
        _LOADED[key] = get_engine(name, params)
    return _LOADED[key]


def engine_table(ran: tuple[str, ...], missing: dict[str, str]) -> dict:
    """Per registered model: whether it ran (or why not) and its declared capabilities (the
    reference first, always run), as ``results.json``'s ``engines``."""
    reference = reference_engine()
    ref = engine_class(reference).capabilities
    out = {reference: {"ran": True, "reason": "", "kind": "reference", "color": ref.color,
                       "linestyle": ref.linestyle, "lift_off_by": ref.lift_off_by,
                       "notes": list(ref.notes)}}
    for name in engine_names():
        entry = {"ran": name in ran, "reason": missing.get(name, "" if name in ran else "not selected")}
        if name in ran:
            caps = engine_class(name).capabilities
            entry.update(caps.recorded(), kind=caps.kind, lift_off_by=caps.lift_off_by,
                         notes=list(caps.notes))
        out[name] = entry
    return out
