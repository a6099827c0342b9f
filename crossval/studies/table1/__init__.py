"""The paper's comparison table (Table 1, Sect. 5) and the prototype figures (Sect. 5.4),
computed from small parametric models, each cell with a verdict against the printed value.

Four centre-of-mass designs (single pendulum, four sliders, cable mass, four pendulums), all
point masses with no static mass (paper Eq. 38-39), each scored on three cells:

* directionality: ``omni`` / ``steered`` / ``restricted`` from the worst-direction reach
  ``min_d max_rate d . P_v J(q) rate`` over rest configurations and resting orientations v;
* torque arm: ``h(d) / R`` with ``h(d) = max_q CoM(q) . d`` the support function of the CoM set,
  over horizontal directions d (readings A, A2, B, C);
* eccentricity: ``e = sqrt(1 - (I_min/I_max)^2)`` of the point-mass inertia about the centre:
  optimised extremes and the mean under uniform actuator sampling.

Modules, by job:

* :mod:`.paper`: the printed numbers and texts and the rule for reading them (the one place);
* :mod:`.designs`: the designs' geometry (points, Jacobian, closed-form support, sampler);
* :mod:`.directionality`: rest configurations, reach, the verdict's definition;
* :mod:`.sampling`: inertia tensors, eccentricity, uniform-sampling statistics;
* :mod:`.optimise`: support-function ranges and readings, eccentricity extremes;
* :mod:`.prototype`: Sect. 5.4 (power factor, effective torque arm, static inertia, variants);
* :mod:`.engines`: the four-pendulum column through every engine that loads;
* :mod:`.table`: :func:`compute_table`, verdicts, :func:`cells`, :func:`format_table`;
* :mod:`.cli`: ``crossval table`` (not imported here: it reads :func:`compute_table` from this
  package when the command runs, so that a replacement here is the one called).
"""

from crossval.studies.table1.designs import (
    DESIGNS,
    CableMass,
    FourPendulums,
    FourSliders,
    GimbalPendulum,
    SinglePendulum,
    make_designs,
)
from crossval.studies.table1.directionality import (
    directionality,
    four_pendulum_singular_rest,
    planar_reach,
)
from crossval.studies.table1.engines import engine_checks, engine_crosscheck
from crossval.studies.table1.optimise import (
    eccentricity,
    radial_extent,
    support_range,
    support_range_on_circle,
    torque_arm,
)
from crossval.studies.table1.paper import PRINTED
from crossval.studies.table1.prototype import prototype_figures
from crossval.studies.table1.sampling import eccentricity_of, inertia_tensors
from crossval.studies.table1.table import (
    DEFAULT_N_SAMPLES,
    DEFAULT_SEED,
    TABLE1_TOLERANCES,
    _check,
    cells,
    compute_table,
    format_table,
)

__all__ = [
    "DEFAULT_N_SAMPLES",
    "DEFAULT_SEED",
    "DESIGNS",
    "PRINTED",
    "TABLE1_TOLERANCES",
    "CableMass",
    "FourPendulums",
    "FourSliders",
    "GimbalPendulum",
    "SinglePendulum",
    "_check",
    "cells",
    "compute_table",
    "directionality",
    "eccentricity",
    "eccentricity_of",
    "engine_checks",
    "engine_crosscheck",
    "format_table",
    "four_pendulum_singular_rest",
    "inertia_tensors",
    "make_designs",
    "planar_reach",
    "prototype_figures",
    "radial_extent",
    "support_range",
    "support_range_on_circle",
    "torque_arm",
]
