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
imports an engine package or decides anything by an engine's name: callers read the adapter's
``capabilities``, ``settings()`` and ``versions()``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from functools import lru_cache

from crossval.errors import EngineNotAvailable, ParameterError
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


@lru_cache(maxsize=1)
def registry() -> dict[str, str]:
    """Engine name -> "module:Class": the built-in adapters, then installed plugins (a plugin
    may not take a built-in name)."""
    out = dict(BUILTIN)
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in BUILTIN:
            continue
        out[ep.name] = ep.value
    return out


def engine_names() -> tuple[str, ...]:
    """Every registered engine name (importable or not)."""
    return tuple(registry())


_CLASSES: dict[str, type] = {}


def engine_class(name: str):
    """The adapter class for an engine name (imports the engine package once); registers the
    tolerance rows a plugin adapter declares."""
    reg = registry()
    if name not in reg:
        raise ParameterError(f"engine: unknown engine {name!r}; known: {', '.join(reg)}")
    if name in _CLASSES:
        return _CLASSES[name]
    module_name, _, cls_name = reg[name].partition(":")
    try:
        module = importlib.import_module(module_name)
        cls = getattr(module, cls_name)
    except EngineNotAvailable:
        raise
    except (ImportError, AttributeError) as exc:
        raise EngineNotAvailable(f"{name}: cannot load {reg[name]} ({exc})") from None
    if getattr(cls, "name", None) != name:
        raise EngineNotAvailable(f"{name}: adapter {reg[name]} names itself "
                                 f"{getattr(cls, 'name', None)!r}")
    if getattr(cls, "TOLERANCES", ()):
        from crossval.checks.tolerances import register

        register(cls.TOLERANCES, engine=name)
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
