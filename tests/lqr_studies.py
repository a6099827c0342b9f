"""A hand-made LQR study record shared by the derivatives family's tests."""

from __future__ import annotations

import numpy as np


def fake_lqr_study(ref: str = "lagrangian") -> dict:
    """An LQR study as :func:`crossval.closedloop.lqr.lqr_study` returns it, two designs and one
    plant, the second design's gains 1e-13 off the reference's (``ref``/exact)."""
    K = np.arange(72, dtype=float).reshape(4, 18) / 72 + 0.5
    designs = {f"{ref}/exact": {"model": ref, "how": "exact", "K_x": K.tolist(),
                                "spectral_radius": 0.97, "slowest_rate": -1.3,
                                "exact_radius": 0.97, "gain_difference": None},
               "pinocchio/derivatives": {"model": "pinocchio", "how": "derivatives",
                                         "K_x": (K * (1 + 1e-13)).tolist(),
                                         "spectral_radius": 0.97, "slowest_rate": -1.3,
                                         "exact_radius": 0.97,
                                         "gain_difference": {"total": 1e-13}}}
    entry = {"time_to_stop": 1.9, "peak_torque": 0.75, "final_speed": 2e-3,
             "final_position": [0.0, 0.0], "decay_error": 5e-3, "linear_deviation": 0.04}
    return {"period": 0.02, "horizon": 2.5, "push": 0.2, "states": 12, "pbh_margin": 0.01,
            "reference": f"{ref}/exact", "designs": designs,
            "matrix": {d: {"pinocchio": dict(entry)} for d in designs},
            "not_designed": {}, "not_run": {}}
