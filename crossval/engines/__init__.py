"""Engine adapters behind a registry that tolerates a missing engine.

``get_engine("pinocchio" | "mujoco" | "pybullet", params)`` returns an adapter implementing
:class:`crossval.engines.base.Engine`. An engine whose package cannot be imported raises
:class:`crossval.errors.EngineNotAvailable` saying what to ``pip install``; the others still work.
Module names carry a trailing underscore so they never shadow the wrapped packages.
"""

from __future__ import annotations

import importlib

from crossval.errors import EngineNotAvailable, ParameterError
from crossval.foundations.params import PAPER, RobotParams

#: engine name -> (module, class)
REGISTRY = {
    "pinocchio": ("crossval.engines.pinocchio_", "PinocchioEngine"),
    "mujoco": ("crossval.engines.mujoco_", "MujocoEngine"),
    "pybullet": ("crossval.engines.pybullet_", "PybulletEngine"),
}
ENGINE_NAMES = tuple(REGISTRY)


def engine_class(name: str):
    """The adapter class for an engine name (imports the engine package)."""
    if name not in REGISTRY:
        raise ParameterError(f"engine: unknown engine {name!r}; known: {', '.join(REGISTRY)}")
    module_name, cls = REGISTRY[name]
    try:
        module = importlib.import_module(module_name)
    except EngineNotAvailable:
        raise
    except ImportError as exc:  # pragma: no cover
        raise EngineNotAvailable(f"{name}: cannot import ({exc})") from None
    return getattr(module, cls)


def get_engine(name: str, params: RobotParams = PAPER, **kwargs):
    """An adapter instance for ``name`` loaded with the committed model files of ``params``."""
    return engine_class(name)(params, **kwargs)


def available_engines() -> dict[str, str | None]:
    """Engine name -> None when importable, else the reason it is not."""
    out: dict[str, str | None] = {}
    for name in REGISTRY:
        try:
            engine_class(name)
            out[name] = None
        except EngineNotAvailable as exc:
            out[name] = str(exc)
    return out
