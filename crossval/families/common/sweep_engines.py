"""Which engines a sweep runs, and each worker process's engine cache.

Default engines: every registered engine whose adapter loads
(:func:`crossval.engines.available_engines`), built-ins and entry-point plugins alike. A named
engine that is registered but does not load stays in the sweep: each case gets an ``error`` row
with the reason. A name nobody registered is a :class:`~crossval.errors.ParameterError`.

The cache. A worker loads each (engine, model parameters, mutation) once: with the committed
model files for a preset, with files written by the generator into this process's temporary
folder (:meth:`~crossval.engines.base.ModelFiles.for_params`) otherwise, through the same
:func:`crossval.engines.get_engine` for every engine. Model files do not hold the damping, so
the key drops it; a case's damping reaches the adapter through ``with_params`` (a copy: the
cached object is never changed). The copies share the loaded engine's world, so they are
chained and kept alive with it (:class:`_Loaded`).
"""

from __future__ import annotations

import contextlib
from collections import OrderedDict
from dataclasses import dataclass, field

from crossval.errors import ParameterError
from crossval.families.common.sweep_planted_failures import (
    file_params,
    is_adapter_mutant,
    mutated_engine,
)
from crossval.foundations.params import RobotParams

_ENGINE_CACHE: OrderedDict[tuple, object] = OrderedDict()
_ENGINE_CACHE_SIZE = 24


def default_engines() -> tuple[str, ...]:
    """Every registered engine that loads, in registry order."""
    from crossval.engines import available_engines

    return tuple(name for name, why in available_engines().items() if why is None)


def resolve_engines(engines=None) -> tuple[str, ...]:
    """The engine names a sweep runs: ``engines`` (registered names, duplicates dropped) or, for
    None, :func:`default_engines`. ParameterError for an unregistered name or an empty list."""
    from crossval.engines import available_engines, engine_names

    if engines is None:
        names = default_engines()
        if not names:
            why = "; ".join(f"{n}: {r}" for n, r in available_engines().items())
            raise ParameterError(f"engines: no registered engine loads ({why})")
        return names
    names = tuple(dict.fromkeys(engines))
    known = engine_names()
    bad = [e for e in names if e not in known]
    if bad or not names:
        raise ParameterError(f"engines: unknown engine(s) {bad}; known: {', '.join(known)}")
    return names


def model_files(params: RobotParams):
    """The model files of ``params``: a preset's committed files, else files written once per
    process into a fresh folder of this process's temporary directory."""
    from crossval.engines.base import ModelFiles

    return ModelFiles.for_params(params)


def model_params(params: RobotParams) -> RobotParams:
    """``params`` without damping: what the model files hold."""
    if params.b_motor or params.b_roll:
        return params.replace(b_motor=0.0, b_roll=0.0)
    return params


def _build_engine(name: str, loaded_params: RobotParams, mutation: str | None):
    """A fresh adapter of ``name`` for ``loaded_params``, with ``mutation`` planted (a mutation
    that targets this engine; None otherwise)."""
    from crossval.engines import get_engine

    files = model_files(file_params(loaded_params, mutation))
    if is_adapter_mutant(mutation):
        from crossval.engines.adapter_mutants import mutant

        return mutant(mutation, loaded_params, files=files)
    return get_engine(name, loaded_params, files=files)


@dataclass
class _Loaded:
    """A cached adapter and the ``with_params`` copies made from it, released together.

    Each copy is made from the latest one, so that what an adapter sets on itself lazily
    (PyBullet adds its ground plane at the first ``simulate``) carries over to the next copy, as
    on one object: a copy of the original would add a second plane to the shared world. Every
    copy stays alive until the entry is closed, since a copy's finalizer may release what it
    shares (PyBullet's ``__del__`` disconnects the physics server).
    """

    engine: object
    copies: list = field(default_factory=list)

    def simulating_with(self, params: RobotParams):
        """The adapter to simulate ``params`` with (a new copy only when they change)."""
        current = self.copies[-1] if self.copies else self.engine
        if current.params != params:
            current = current.with_params(params)
            self.copies.append(current)
        return current


def get_cached_engine(name: str, params: RobotParams, mutation: str | None = None):
    """This process's adapter of ``name`` simulating with ``params`` (damping included), with
    ``mutation`` planted when it targets this engine; loaded once per model parameters."""
    mutation = mutation if mutated_engine(mutation) == name else None
    loaded_params = model_params(params)
    key = (name, loaded_params, mutation)
    entry = _ENGINE_CACHE.get(key)
    if entry is None:
        entry = _ENGINE_CACHE[key] = _Loaded(_build_engine(name, loaded_params, mutation))
        while len(_ENGINE_CACHE) > _ENGINE_CACHE_SIZE:
            _, old = _ENGINE_CACHE.popitem(last=False)
            _close(old)
    else:
        _ENGINE_CACHE.move_to_end(key)
    return entry.simulating_with(params)


def _close(entry: _Loaded) -> None:
    with contextlib.suppress(Exception):  # closing is best effort
        entry.engine.close()
    entry.copies.clear()


def drop_cached(params: RobotParams | None = None) -> None:
    """Forget (and close) the engines of params' model (after a timeout interrupted one of them
    mid-run); None: every cached engine."""
    loaded_params = None if params is None else model_params(params)
    for key in [k for k in _ENGINE_CACHE if loaded_params in (None, k[1])]:
        _close(_ENGINE_CACHE.pop(key))
