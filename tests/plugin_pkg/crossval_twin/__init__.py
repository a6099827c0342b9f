"""A crossval engine plugin: the hand-derived Lagrangian wrapped as an engine named "twin".

It shows everything a third-party adapter provides (see crossval's README, "Add your engine"):
the :class:`crossval.engines.base.Engine` methods, its capabilities, its settings and versions,
and the tolerance rows of the quantities its capabilities bring. It is exact (the same
arithmetic as the reference), so its rows are the tightest.
"""

from __future__ import annotations

import numpy as np

from crossval import lagrangian
from crossval.checks.tolerances import Tolerance
from crossval.engines.base import AdapterBase, Capabilities, ModelFacts, expected_facts
from crossval.foundations.conventions import euler_zxz_to_matrix

NAME = "twin"


class TwinEngine(AdapterBase):
    name = NAME
    capabilities = Capabilities(exact_rolling=True, energy=True, constraint_matrix=True,
                                color="#9467bd", linestyle="--",
                                notes=("the Lagrangian again, through the plugin interface",))
    #: Each row records what it was set from (crossval.checks.tolerances' rule: measured, where,
    #: and the 1-2-5 headroom of bound over measurement), measured with this plugin on every
    #: scenario of the paper preset (crossval.checks.pipeline.run_scenario, 501 samples).
    TOLERANCES = (
        Tolerance("trajectory_state", NAME, 1e-12,
                  "the same DOP853 integration as the reference (identical arithmetic): "
                  "measured 0, so the ratio is taken to one rounding unit of an O(1) "
                  "coordinate, 2.2e-16",
                  measured=0.0, resolution=2.0 ** -52, headroom=5000,
                  measured_at="run_scenario on all six scenarios, paper preset"),
        Tolerance("energy_drift", NAME, 1e-9,
                  "DOP853 at rtol 1e-12, as the reference's own row: measured <= 3.9e-12",
                  measured=3.868e-12, headroom=500,
                  measured_at="run_scenario, paper_double, 0-5 s"),
        Tolerance("lift_off_time", NAME, 0,
                  "the same normal force on the same grid: the same sample, so exactly 0 "
                  "(measured 0)",
                  measured=0.0, measured_at="run_scenario, paper_free and paper_single"),
    )

    def __init__(self, params=lagrangian.PAPER, files=None):
        self.params = params  # the Lagrangian needs no model files

    def facts(self, alpha) -> ModelFacts:
        return expected_facts(self.params, np.asarray(alpha, dtype=float))

    def shell_pose(self, q):
        q = np.asarray(q, dtype=float)
        return np.array([q[3], q[4], self.params.R]), euler_zxz_to_matrix(*q[:3])

    def mass_matrix(self, q):
        return lagrangian.mass_matrix(q, self.params)

    def bias(self, q, qd):
        return lagrangian.coriolis(q, qd, self.params) + lagrangian.gravity(q, self.params)

    def gravity(self, q):
        return lagrangian.gravity(q, self.params)

    def energy(self, q, qd):
        return lagrangian.energy(q, qd, self.params)

    def constraint_matrix(self, q):
        return lagrangian.constraint_matrix(q, self.params)

    def simulate(self, initial, t_end=None, *, tau=None, dt=None, n_samples=501, **overrides):
        tr = lagrangian.simulate(initial, t_end, tau=tau, params=self.params, n_samples=n_samples)
        tr.source = NAME
        return tr

    def settings(self) -> dict:
        return {"integrator": "DOP853", "rtol": lagrangian.DEFAULT_RTOL}

    def versions(self) -> dict[str, str]:
        return {"crossval-twin": "0.1.0"}
