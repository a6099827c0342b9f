"""M, V + G and G of an engine against the hand-derived Lagrangian at seeded configurations."""

from __future__ import annotations

import math

import numpy as np

from crossval import lagrangian
from crossval.checks import metrics
from crossval.checks.results import CheckResult, make_result
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.sampling import random_configurations

DEFAULT_SEED = 20161
KINDS = ("mass_matrix", "bias", "gravity")


def _replaces(err: float, old: float, smallest: bool) -> bool:
    """Whether err becomes the reported value: a larger error (a smaller disagreement when
    ``smallest``), or a NaN, which then sticks (a later finite error must not hide it)."""
    if math.isnan(old):
        return False
    return not (err >= old if smallest else err <= old)


def check_matrices(engine, params: RobotParams = PAPER, *, n: int = 200, seed: int = DEFAULT_SEED,
                   variant: str = "corrected") -> list[CheckResult]:
    """M, V + G and G of an engine against the Lagrangian at n seeded configurations.

    Errors as :func:`crossval.checks.metrics.relative_error` defines them; reports the worst
    configuration. With ``variant="paper_literal"`` the M check expects a disagreement larger
    than the ``paper_literal_disagreement`` bound (the erratum in Eq. 22-24), and the smallest
    disagreement over the configurations counts.
    """
    literal = variant == "paper_literal"
    worst: dict[str, tuple[float, int]] = {}
    entrywise = np.zeros((9, 9))  # worst |M_e - M_L| per entry, for the report's heat map
    for k, (q, qd) in enumerate(random_configurations(n, seed)):
        M_L = lagrangian.mass_matrix(q, params, variant)
        M_e = engine.mass_matrix(q)
        entrywise = np.maximum(entrywise, np.abs(M_e - M_L))
        G_L = lagrangian.gravity(q, params)
        ref = {"mass_matrix": M_L, "bias": lagrangian.coriolis(q, qd, params, variant) + G_L,
               "gravity": G_L}
        got = {"mass_matrix": M_e, "bias": engine.bias(q, qd), "gravity": engine.gravity(q)}
        for key in (("mass_matrix",) if literal else KINDS):
            err = metrics.relative_error(key, got[key], ref[key], G_L, params)
            if key not in worst or _replaces(err, worst[key][0], literal):
                worst[key] = (err, k)
    where = f"{params.name}, {n} configs, seed {seed}"
    heat = {"entrywise_max_abs": entrywise.tolist()}
    if literal:
        err, k = worst["mass_matrix"]
        return [make_result("matrices", "paper_literal_disagreement", engine.name,
                            where + f", min at config {k}", err, expect_above=True, details=heat)]
    return [make_result("matrices", key, engine.name, where + f", worst config {k}", err,
                        details=heat if key == "mass_matrix" else {})
            for key, (err, k) in worst.items()]
