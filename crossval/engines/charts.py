"""The charts of the Pinocchio adapter's RKMK-DOP853 integrator, shared by its Python code
(:mod:`crossval.engines.pinocchio_`) and its compiled copy (:mod:`crossval.engines.native`).

A chart (the free-flyer configuration as integrate(q0, u), u in the Lie algebra) covers at most
CHART_MAX_SPAN seconds and about CHART_MAX_ANGLE radians of shell rotation (estimated from
|omega| at its start); dexp^-1 is regular for rotations below 2 pi.
"""

CHART_MAX_SPAN = 0.02
CHART_MAX_ANGLE = 0.5
