"""Plants (:class:`~crossval.engines.base.PlantBase`) for the closed loop: every model with
``capabilities.closed_loop`` makes its own with ``closed_loop_plant(q0, qd0)`` (the hand-derived
Lagrangian's, :class:`LagrangianPlant`, is its adapter's: :mod:`crossval.engines.lagrangian_`).
:func:`open_plant` gives a model's plant."""

from __future__ import annotations

import numpy as np

from crossval.engines import as_model
from crossval.engines.base import PlantBase
from crossval.engines.lagrangian_ import LagrangianPlant  # noqa: F401 (re-exported)
from crossval.foundations.params import RobotParams


def open_plant(model, params: RobotParams, q0: np.ndarray, qd0: np.ndarray,
               **options) -> PlantBase:
    """The plant of ``model``: an adapter with ``closed_loop_plant``, or a registered model's
    name (loaded for ``params``); ``options`` go to its ``closed_loop_plant`` (the built-in
    contact engines take ``dt``; MuJoCo also ``integrator``, Drake its contact settings; the
    Lagrangian none)."""
    return as_model(model, params).closed_loop_plant(q0, qd0, **options)
