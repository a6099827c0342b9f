"""The one catalogue of known mistakes: what the mutation score plants and the oracle names.

Each :class:`Mistake` is a realistic bug in a model of this robot. ``planted`` says how the
mutation score (:mod:`crossval.checks.planted_bugs`) plants it ("model_files": written into the
model files; "adapter": an adapter subclass in :mod:`crossval.engines.adapter_mutants`; "" = not
planted); ``diagnosis`` names the oracle's hypothesis that recognises it in a user's
implementation (:mod:`crossval.grading.diagnose`; "" = not diagnosed).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mistake:
    name: str
    summary: str
    planted: str = ""
    diagnosis: str = ""


CATALOGUE: tuple[Mistake, ...] = (
    Mistake("tetrahedral_angle",
            "motor axes 2-4 at 110.47 deg from axis 1 instead of acos(-1/3) = 109.47 deg",
            planted="model_files"),
    Mistake("swap_pendulums_3_4", "joints and bobs of pendulums 3 and 4 swapped in every model file",
            planted="model_files"),
    Mistake("flipped_rolling_sign",
            "no-slip constraint written at +R e_z instead of -R e_z (sign of R flipped)",
            planted="adapter", diagnosis="rolling_sign"),
    Mistake("thin_shell_inertia",
            "model files with a thin-shell static inertia 2/3 M R^2; the Lagrangian keeps 2/5",
            planted="model_files"),
    Mistake("missing_coriolis",
            "MuJoCo bias in paper coordinates without the T^T M Tdot qd Coriolis term",
            planted="adapter", diagnosis="velocity_map_derivative"),
    Mistake("quaternion_x_first",
            "MuJoCo free-joint quaternion stored (x, y, z, w) where (w, x, y, z) is expected",
            planted="adapter", diagnosis="quaternion_order"),
    Mistake("world_body_velocity",
            "MuJoCo free-joint angular velocity given in the world frame instead of the body frame",
            planted="adapter", diagnosis="omega_frame"),
    Mistake("degrees", "angles read or written in degrees instead of radians", diagnosis="degrees"),
    Mistake("block_layout", "rows and columns of M in another coordinate order (translation or "
            "pendulums first)", diagnosis="block_layout"),
    Mistake("xy_swap", "x and y exchanged", diagnosis="xy_swap"),
    Mistake("paper_literal", "the paper's Eq. 22-24 as printed: the bobs' rotational kinetic "
            "energy counted twice", diagnosis="paper_literal"),
)

MISTAKES = {m.name: m for m in CATALOGUE}


def planted() -> dict[str, str]:
    """Name -> summary of every mistake the mutation score plants."""
    return {m.name: m.summary for m in CATALOGUE if m.planted}
