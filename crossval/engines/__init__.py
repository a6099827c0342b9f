"""Engine adapters behind a registry that tolerates a missing engine and takes plugins.

``get_engine(name, params)`` returns an adapter implementing
:class:`crossval.engines.base.Engine`. Built-in adapters: ``pinocchio``, ``mujoco``,
``pybullet``, ``drake`` (module names carry a trailing underscore so they never shadow the
wrapped packages). An installed package adds its own adapter through the entry-point group
``crossval.engines``::

    [project.entry-points."crossval.engines"]
    myengine = "mypackage.adapter:MyEngine"

An engine whose package cannot be imported raises :class:`crossval.errors.EngineNotAvailable`
saying why (and what to ``pip install``); the others still work. Nothing outside this package
imports an engine package or decides anything by a model's name: callers read the adapter's
``capabilities``, ``settings()`` and ``versions()``.

The exact reference, the hand-derived Lagrangian (:mod:`crossval.engines.lagrangian_`), is a
registered model too (:data:`BUILTIN_MODELS`), chosen by what it is for: every model is found
by a capability query here, never by name elsewhere:

* :func:`reference_engine`: the model every check compares against (``reference``);
* :func:`engine_names`: the engines compared with it (every other registered model);
* :func:`closed_loop_comparator`: the closed loop's exact comparator among the models that ran
  (an exact one without gimbal lock, else the reference);
* :func:`engines_declaring`: the engines with a capability (the planted model-file bugs'
  engines: ``model_file_mutations``);
* :func:`as_model`: a model given by its registered name, loaded.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from functools import lru_cache

from crossval.errors import EngineNotAvailable, ParameterError
from crossval.foundations.interrupt import deferred
from crossval.foundations.params import PAPER, RobotParams

#: The entry-point group through which installed packages register adapters.
ENTRY_POINT_GROUP = "crossval.engines"

#: Built-in engine name -> "module:Class".
BUILTIN = {
    "pinocchio": "crossval.engines.pinocchio_:PinocchioEngine",
    "mujoco": "crossval.engines.mujoco_:MujocoEngine",
    "pybullet": "crossval.engines.pybullet_:PybulletEngine",
    "drake": "crossval.engines.drake_:DrakeEngine",
}
#: Built-in models registered before the engines: the exact reference (its capabilities say
#: so; registered first, it is found without importing any engine package).
BUILTIN_MODELS = {
    "lagrangian": "crossval.engines.lagrangian_:LagrangianEngine",
}


@lru_cache(maxsize=1)
def registry() -> dict[str, str]:
    """Model name -> "module:Class": the built-in models, the built-in engine adapters, then
    installed plugins (a plugin may not take a built-in name)."""
    out = {**BUILTIN_MODELS, **BUILTIN}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in out:
            continue
        out[ep.name] = ep.value
    return out


def model_names() -> tuple[str, ...]:
    """Every registered model name (importable or not): the reference among them."""
    return tuple(registry())


def engine_names() -> tuple[str, ...]:
    """Every registered engine name (importable or not): the models compared with the
    reference (:func:`reference_engine`), in registration order."""
    ref = reference_engine()
    return tuple(n for n in registry() if n != ref)


def reference_engine() -> str:
    """The exact reference's name: the first registered model whose adapter loads and whose
    capabilities declare ``reference``."""
    for name in registry():
        try:
            if engine_class(name).capabilities.reference:
                return name
        except EngineNotAvailable:
            continue
    raise EngineNotAvailable("no registered model declares capabilities.reference")


_CLASSES: dict[str, type] = {}
#: Called as ``callback(name, cls)`` for each adapter class loaded (:func:`on_load`).
_ON_LOAD: list = []


def on_load(callback) -> None:
    """Have ``callback(name, cls)`` called for every adapter class loaded: at once for those
    loaded already, and for each other one when :func:`engine_class` first loads it, before
    returning it (an exception from the callback is the load's). The checks layer registers the
    tolerance rows an adapter declares this way (:mod:`crossval.checks.tolerances`)."""
    _ON_LOAD.append(callback)
    for name, cls in list(_CLASSES.items()):
        callback(name, cls)


def engine_class(name: str):
    """The adapter class for an engine name (imports the engine package once); the
    :func:`on_load` callbacks see it first (the tolerance rows a plugin adapter declares are
    registered there)."""
    reg = registry()
    if name not in reg:
        raise ParameterError(f"engine: unknown engine {name!r}; known: "
                             f"{', '.join(engine_names())}")
    if name in _CLASSES:
        return _CLASSES[name]
    module_name, _, cls_name = reg[name].partition(":")
    try:
        with deferred():  # a Ctrl-C during an engine package's own initialisation: after it
            module = importlib.import_module(module_name)
        cls = getattr(module, cls_name)
    except EngineNotAvailable:
        raise
    except (ImportError, AttributeError) as exc:
        raise EngineNotAvailable(f"{name}: cannot load {reg[name]} ({exc})") from None
    if getattr(cls, "name", None) != name:
        raise EngineNotAvailable(f"{name}: adapter {reg[name]} names itself "
                                 f"{getattr(cls, 'name', None)!r}")
    for callback in _ON_LOAD:
        callback(name, cls)
    _CLASSES[name] = cls
    return cls


def get_engine(name: str, params: RobotParams = PAPER, files=None):
    """An adapter instance for ``name`` loaded with ``files``
    (:class:`~crossval.engines.base.ModelFiles`; None = :meth:`~crossval.engines.base.ModelFiles.for_params`: a preset's committed
    files, or files generated for any other ``params``)."""
    return engine_class(name)(params, files=files)


def available_engines(names=None) -> dict[str, str | None]:
    """Engine name -> None when its adapter loads, else the reason it does not."""
    out: dict[str, str | None] = {}
    for name in engine_names() if names is None else names:
        try:
            engine_class(name)
            out[name] = None
        except EngineNotAvailable as exc:
            out[name] = str(exc)
    return out


def capabilities(name: str):
    """The declared capabilities of an engine (imports its package)."""
    return engine_class(name).capabilities


def declares(name: str, capability: str) -> bool:
    """Whether ``name`` is a registered model that loads and declares ``capability`` (False for
    an unknown name or a model that does not load)."""
    try:
        return bool(getattr(engine_class(name).capabilities, capability))
    except (EngineNotAvailable, ParameterError):
        return False


def engines_declaring(capability: str, names=None) -> tuple[str, ...]:
    """The engines of ``names`` (None: :func:`engine_names`) that load and declare
    ``capability``, in the order given."""
    return tuple(n for n in (engine_names() if names is None else names)
                 if declares(n, capability))


def closed_loop_comparator(names=None) -> str:
    """The closed loop's exact comparator among ``names`` (the models that ran; None: every
    registered model): the first registered one that is exact (``exact_rolling``), has a
    closed-loop plant and no gimbal lock of the paper's angles (Pinocchio), else the reference
    (the Lagrangian: both exact, 2e-13 apart, but the Lagrangian's angles lock)."""
    given = set(registry() if names is None else names)
    for name in registry():
        if name in given and all(declares(name, c) for c in ("exact_rolling", "closed_loop")) \
                and not declares(name, "gimbal_lock"):
            return name
    return reference_engine()


def as_model(model, params: RobotParams = PAPER):
    """``model`` itself (an adapter), or, given a registered model's name, its adapter loaded
    for ``params``."""
    return get_engine(model, params) if isinstance(model, str) else model
