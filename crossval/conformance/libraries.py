"""The registry of outside libraries that ``crossval conformance`` runs: one :class:`Library`
entry each, in :data:`LIBRARIES`.

An entry names the library, the pip distribution its version and install command come from
(``importlib.metadata``: a distribution not installed is named with its install command, never
an error), the module of its adapter, each adapter class with the velocity representation it
offers (:class:`Offer`) and what the adapter can do (:data:`CAPABILITIES`). The adapter module
imports the library inside its functions only, so this registry imports without any library.

An adapter class is built as ``cls(representation=offer.representation)`` (the robot: the
paper preset) and is an oracle :class:`~crossval.oracle.Implementation`; with
``library_terms(W_H_B, alpha, nu)`` (:class:`crossval.conformance.base.FloatingBaseAdapter`)
its velocity representation is measured, not assumed (:mod:`crossval.conformance.run`).
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
from dataclasses import dataclass, field

#: What an adapter can do, and the oracle's checks each brings: "matrices" (mass_matrix, bias,
#: gravity, energy, constraint), "simulate" (``simulate(scenario, t)``: trajectory:<scenario>),
#: "known" (``simulate_locked``: known:<case>), "closed_loop" (``closed_loop_plant(q0, qd0)``:
#: the closed-loop scenarios run with crossval's controller, checked as a closed-loop log),
#: "derivatives" (``acceleration_derivatives``, ``mass_matrix_derivative``: derivatives:<check>).
CAPABILITIES = ("matrices", "simulate", "known", "closed_loop", "derivatives")


@dataclass(frozen=True)
class Offer:
    """One adapter class of a library in one velocity representation."""

    adapter: str  #: the class's name in :attr:`Library.module`
    representation: str  #: its documented representation (crossval.conformance.maps name)
    label: str  #: the library's own name for that representation
    default: bool = False  #: the library's default representation


@dataclass(frozen=True)
class Library:
    """One outside library (see the module docstring)."""

    name: str  #: as the page shows it
    distribution: str  #: the pip distribution: version and install command
    version: str  #: the version measured (the install command pins it)
    module: str  #: the adapter module, importable without the library
    offers: tuple[Offer, ...]
    can: tuple[str, ...] = ("matrices",)  #: a subset of CAPABILITIES
    notes: tuple[str, ...] = field(default=())  #: facts the finding adds (library quirks)

    @property
    def install(self) -> str:
        return f'pip install "{self.distribution}=={self.version}"'

    def installed_version(self) -> str | None:
        """The installed distribution's version, None when it is not installed."""
        try:
            return md.version(self.distribution)
        except md.PackageNotFoundError:
            return None

    def adapter(self, offer: Offer, **kwargs):
        """The adapter of ``offer`` (imports the library)."""
        cls = getattr(importlib.import_module(self.module), offer.adapter)
        return cls(representation=offer.representation, **kwargs)


_THREE = (("mixed", "MIXED_REPRESENTATION", True), ("body", "BODY_FIXED_REPRESENTATION", False),
          ("inertial", "INERTIAL_FIXED_REPRESENTATION", False))

#: The registered libraries, in the page's order.
LIBRARIES: tuple[Library, ...] = (
    Library("adam-robotics", "adam-robotics", "0.5.0", "crossval.conformance.adam_",
            tuple(Offer("AdamImplementation", r, label, d) for r, label, d in _THREE),
            notes=("its numpy backend's default gravity is 9.80665 stored as float32; the "
                   "adapter passes g = 9.81 as float64",)),
    Library("iDynTree", "idyntree", "15.1.0", "crossval.conformance.idyntree_",
            tuple(Offer("IDynTreeImplementation", r, label, d) for r, label, d in _THREE),
            notes=("its SWIG module is imported with its import-time DeprecationWarnings "
                   "ignored: raised as errors they crash the interpreter",
                   "ModelLoader.model() refers into the loader: the adapter keeps the loader")),
    Library("DART", "dartpy", "6.20.0", "crossval.conformance.dart_",
            (Offer("DartImplementation", "mixed", "FreeJoint [W_omega, W_v]", True),),
            can=("matrices", "simulate")),
    Library("jaxsim", "jaxsim", "0.9.0", "crossval.conformance.jaxsim_",
            (Offer("JaxsimImplementation", "mixed", "VelRepr.Mixed", True),
             Offer("JaxsimImplementation", "body", "VelRepr.Body"),
             Offer("JaxsimImplementation", "inertial", "VelRepr.Inertial")),
            can=("matrices", "simulate", "known", "closed_loop"),
            notes=("its potential_energy has the wrong sign (U = -m g z_CoM while its gravity "
                   "forces are right): the energy check fails by the size of U",
                   "its URDF reader needs the gz sdf program: the adapter writes the URDF as "
                   "SDF 1.10 itself",
                   "its collision sphere is 50 surface points: the shell rolls as a "
                   "polyhedron, an error that does not fall with dt",
                   "estimate_good_contact_parameters clips the stiffness to 1e6 without a "
                   "warning")),
    Library("MuJoCo Warp", "mujoco-warp", "4.2.0", "crossval.conformance.mujoco_warp_",
            (Offer("MujocoWarpImplementation", "free_joint", "free joint [W_v, B_omega]", True),),
            can=("matrices",),
            notes=("its trajectories take minutes per scenario on Warp's CPU device: they are "
                   "run by the conformance_heavy tests, not by this command",
                   "float32 on Warp's CPU device: the matrices agree to float32 rounding "
                   "(about 3e-7), not to the oracle's 1e-10",
                   "the shell's resting penetration (2e-9 R) is below float32 resolution at "
                   "height R: the contact is lost and found again",)),
)


def registered() -> tuple[Library, ...]:
    """:data:`LIBRARIES` (read at the call: a test may replace it)."""
    return LIBRARIES


def by_name(names) -> tuple[Library, ...]:
    """The registered libraries named (by name or distribution, any case), in the registry's
    order; an unknown name is a ParameterError listing the known ones."""
    from crossval.errors import ParameterError

    libs = registered()
    if names is None:
        return libs
    keys = {k.lower(): lib for lib in libs for k in (lib.name, lib.distribution)}
    unknown = [n for n in names if n.lower() not in keys]
    if unknown:
        raise ParameterError(f"--libraries: unknown library {unknown[0]!r}; registered: "
                             f"{', '.join(lib.name for lib in libs)}")
    chosen = {keys[n.lower()].name for n in names}
    return tuple(lib for lib in libs if lib.name in chosen)
