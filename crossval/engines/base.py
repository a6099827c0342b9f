"""The small interface every engine adapter provides, and what the model files must agree on.

All quantities are in the paper's coordinates q = [phi, theta, psi, x, y, a1..a4] (see
:mod:`crossval.foundations.conventions`); engine specifics (quaternion order, velocity frames, loading flags)
stay inside the adapters.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from crossval import models
from crossval.errors import ModelError, ParameterError
from crossval.foundations.params import PRESETS, RobotParams, bob_positions, motor_axes
from crossval.foundations.validation import vector


@dataclass(frozen=True)
class ModelFacts:
    """Static facts of a loaded model with the shell at the origin (W = B) and given pendulum angles.

    Attributes:
        total_mass: M + 4 m (mass).
        com: (3,) centre of mass, body frame, relative to the shell centre (length).
        inertia: (3, 3) inertia of the whole robot about the shell centre, body frame.
        joint_axes: (4, 3) unit pendulum axes, body frame.
        bob_positions: (4, 3) bob centres, body frame (length).
    """

    total_mass: float
    com: np.ndarray
    inertia: np.ndarray
    joint_axes: np.ndarray
    bob_positions: np.ndarray

    def max_abs_difference(self, other: ModelFacts) -> dict[str, float]:
        """Largest absolute difference per quantity."""
        return {
            "total_mass": abs(self.total_mass - other.total_mass),
            "com": float(np.max(np.abs(self.com - other.com))),
            "inertia": float(np.max(np.abs(self.inertia - other.inertia))),
            "joint_axes": float(np.max(np.abs(self.joint_axes - other.joint_axes))),
            "bob_positions": float(np.max(np.abs(self.bob_positions - other.bob_positions))),
        }


def expected_facts(params: RobotParams, alpha: np.ndarray) -> ModelFacts:
    """The facts as they follow from the parameters alone (no engine involved).

    inertia = I_s 1 + sum_i [ m (|p_i|^2 1 - p_i p_i^T) + I_b 1 ]   (parallel-axis theorem)
    """
    p = bob_positions(params, alpha)
    total = params.total_mass
    inertia = params.I_s * np.eye(3)
    for pi in p:
        inertia += params.m * (pi @ pi * np.eye(3) - np.outer(pi, pi)) + params.bob_inertia * np.eye(3)
    return ModelFacts(
        total_mass=total,
        com=params.m * p.sum(axis=0) / total,
        inertia=inertia,
        joint_axes=motor_axes(),
        bob_positions=p,
    )


#: Field metadata of the capabilities that say what a model is chosen for (not recorded in the
#: results' engine table: :meth:`Capabilities.recorded`).
_ROLE = {"role": True}


@dataclass(frozen=True)
class Capabilities:
    """What an engine adapter can do and how it is checked, so that callers never decide by an
    engine's name.

    Attributes:
        mass_matrix, bias: M(q), V + G and G in paper coordinates are provided.
        exact_rolling: rolling is an exact (bilateral) velocity constraint. Such a model is held
            to every state (``trajectory_state``) up to the reference's lift-off, and its
            lift-off is its first sample with N < 0.
        contact: simulates a unilateral, compliant or impulsive ground contact. Such a model is
            held to the contact path, orientation, slip, penetration and energy drift while the
            reference's normal force exceeds 10 % of the weight and no-slip needs less friction
            than ``friction``; its lift-off is the centre rising 1e-5 R above R.
        friction: the contact's Coulomb coefficient (contact engines; None otherwise).
        energy: the adapter provides ``energy(q, qd)`` (K + U, any zero of U).
        constraint_matrix: the adapter provides ``constraint_matrix(q)`` (2, 9): its rolling
            constraint A(q) qd = 0 in paper rates.
        warning_counters: trajectories carry ``meta["warnings"]`` (counter name -> count), and
            ``rest_warnings(seconds)`` steps the model at rest; any nonzero count fails.
        locked_runs: ``simulate`` takes ``locked=`` (the pendulums held at a(0) relative to the
            shell: one rigid body) and ``gravity=`` (a world gravity vector), so the
            known-answer cases (:mod:`crossval.known.cases`) run on it; an engine without them
            is named as not run there, never counted as a pass.
        closed_loop: the adapter provides ``closed_loop_plant(q0, qd0)`` (:class:`PlantBase`), so the
            closed-loop scenarios (:mod:`crossval.closedloop`) run on it; an engine without it
            is named as not run there.
        reference: the exact reference every check compares against (the hand-derived
            Lagrangian): :func:`crossval.engines.reference_engine` is the first registered model
            declaring it (the built-ins come first), and it is left out of
            :func:`crossval.engines.engine_names`, the engines compared with it. Needs
            ``exact_rolling``.
        gimbal_lock: the model's state is the paper's z-x-z angles, so a run stops at their
            gimbal lock (theta = 0 or pi): a limitation of the coordinates, not of the model.
            The closed loop's exact comparator is a model without it when one ran
            (:func:`crossval.engines.closed_loop_comparator`).
        model_file_mutations: the planted model-file bugs (:mod:`crossval.checks.planted_bugs`)
            are checked on it: Pinocchio (the URDFs) and MuJoCo (the MJCF).
        color, linestyle: how figures draw the engine (matplotlib colour and line style).
        notes: one-line descriptions for the report.
    """

    mass_matrix: bool = True
    bias: bool = True
    exact_rolling: bool = False
    contact: bool = False
    friction: float | None = None
    energy: bool = False
    constraint_matrix: bool = False
    warning_counters: bool = False
    locked_runs: bool = False
    closed_loop: bool = False
    reference: bool = field(default=False, metadata=_ROLE)
    gimbal_lock: bool = field(default=False, metadata=_ROLE)
    model_file_mutations: bool = field(default=False, metadata=_ROLE)
    color: str = "#7f7f7f"
    linestyle: str = "-"
    notes: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.exact_rolling == self.contact:
            raise ValueError("Capabilities: exactly one of exact_rolling and contact must be True")
        if self.contact and not (self.friction and self.friction > 0):
            raise ValueError("Capabilities: a contact engine must state its friction coefficient")
        if self.reference and not self.exact_rolling:
            raise ValueError("Capabilities: the reference must be exact (exact_rolling)")

    def recorded(self) -> dict:
        """The capabilities the results' engine table records: every field but ``notes`` and
        the roles (``reference``, ``gimbal_lock``, ``model_file_mutations``: what a model is
        chosen for; the results show each choice where it is made: the reference's rows, the
        closed loop's ``reference``, the planted bugs' failing checks)."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name != "notes" and not f.metadata.get("role")}

    @property
    def kind(self) -> str:
        """"exact" (bilateral rolling constraint) or "contact"."""
        return "exact" if self.exact_rolling else "contact"

    @property
    def lift_off_by(self) -> str:
        """How lift-off is detected: "normal_force" (exact) or "height" (contact)."""
        return "normal_force" if self.exact_rolling else "height"

    @property
    def trajectory_quantities(self) -> tuple[str, ...]:
        """The tolerance-table quantities a trajectory of this engine is checked on (energy
        drift and lift-off time apply to every engine)."""
        if self.exact_rolling:
            return ("trajectory_state",)
        return ("contact_path", "orientation", "slip", "penetration")


_WRITTEN: dict = {}  # model parameters -> ModelFiles written by this process


@dataclass(frozen=True)
class ModelFiles:
    """The model files an adapter loads; each adapter reads the ones it needs.

    Attributes:
        floating_urdf: shell with a floating base (free-flyer / free joint engines).
        paper_urdf: the robot hung from the world by the paper's nine coordinates.
        mjcf: the MJCF (free joint, ground, motors, contact options).
    """

    floating_urdf: Path
    paper_urdf: Path
    mjcf: Path

    @classmethod
    def committed(cls, params: RobotParams) -> ModelFiles:
        """The committed files of a preset (``models/``)."""
        return cls(floating_urdf=models.model_path("urdf", params, "floating"),
                   paper_urdf=models.model_path("urdf", params, "paper_coords"),
                   mjcf=models.model_path("mjcf", params))

    @classmethod
    def for_params(cls, params: RobotParams) -> ModelFiles:
        """The files an engine loads for ``params``: a preset's committed files when ``params``
        is that preset (damping aside: model files do not hold it), else files the generator
        writes once per process into a folder of the temporary directory (removed at exit).
        So any robot, a preset or a parameter file's, loads into every engine."""
        plain = params.replace(b_motor=0.0, b_roll=0.0) if (params.b_motor or params.b_roll) \
            else params
        if PRESETS.get(plain.name) == plain:
            return cls.committed(plain)
        files = _WRITTEN.get(plain)
        if files is None:
            import atexit
            import shutil
            import tempfile

            folder = Path(tempfile.mkdtemp(prefix=f"crossval-models-{plain.name}-"))
            atexit.register(shutil.rmtree, folder, True)
            files = _WRITTEN[plain] = cls.written(plain, folder)
        return files

    @classmethod
    def written(cls, params: RobotParams, directory: Path) -> ModelFiles:
        """Files for ``params`` written by the generator into ``directory`` (created)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        files = cls(floating_urdf=directory / "floating.urdf",
                    paper_urdf=directory / "paper_coords.urdf", mjcf=directory / "model.xml")
        files.floating_urdf.write_text(models.urdf_text(params, "floating"))
        files.paper_urdf.write_text(models.urdf_text(params, "paper_coords"))
        files.mjcf.write_text(models.mjcf_text(params))
        return files


@runtime_checkable
class Engine(Protocol):
    """An engine adapter. Shapes: q, qd (9,), alpha (4,); M (9, 9); bias, gravity (9,).

    Constructed as ``cls(params, files=None)`` (None = :meth:`ModelFiles.for_params`: a preset's
    committed files, or files generated for any other ``params``). ``simulate(initial, t_end=None, *, tau=None, dt=None, n_samples=501,
    **overrides)`` returns a :class:`~crossval.foundations.trajectory.Trajectory` whose
    ``source`` is the engine's name and whose ``settings`` are the ones that ran. With
    ``capabilities.locked_runs``, ``simulate`` also takes ``locked=False`` (True: the pendulums
    held at a(0); qd0[5:] and tau must be zero: :func:`crossval.foundations.validation.lock_requested`)
    and ``gravity=None`` (a world gravity vector, ground z = 0:
    :func:`crossval.foundations.validation.gravity_vector`), and records ``settings["lock"]``
    (the mechanism, "none" when free) and ``settings["gravity"]``.
    """

    name: str
    params: RobotParams
    capabilities: Capabilities

    def facts(self, alpha: np.ndarray) -> ModelFacts: ...

    def mass_matrix(self, q: np.ndarray) -> np.ndarray: ...

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...

    def gravity(self, q: np.ndarray) -> np.ndarray: ...

    def simulate(self, initial, t_end=None, *, tau=None, dt=None, n_samples: int = 501,
                 **overrides): ...

    def settings(self) -> dict: ...

    def versions(self) -> dict[str, str]: ...

    def with_params(self, params: RobotParams) -> Engine: ...

    def close(self) -> None: ...


class AdapterBase:
    """Shared behaviour of the adapters (inherit it; override what differs).

    ``TOLERANCES``: tolerance-table rows the engine brings (a plugin engine declares its
    trajectory rows here; the built-in engines' rows live in :mod:`crossval.checks.tolerances`).
    """

    name: str = ""
    capabilities: Capabilities
    params: RobotParams
    TOLERANCES: tuple = ()
    #: True on a copy made by :meth:`with_params`: it shares the original's engine resources,
    #: so its ``close()`` must leave them alone.
    _shared: bool = False

    def with_params(self, params: RobotParams):
        """A copy that simulates with ``params`` (same loaded models). Only parameters that the
        model files do not hold may differ (damping b_motor, b_roll); the original is unchanged."""
        import copy
        import dataclasses

        keep = {"b_motor", "b_roll", "name"}
        differ = [f.name for f in dataclasses.fields(params)
                  if f.name not in keep and getattr(params, f.name) != getattr(self.params, f.name)]
        if differ:
            raise ParameterError(f"{self.name}.with_params: {', '.join(differ)} differ from the "
                                 f"loaded model files; load the engine with new files instead")
        clone = copy.copy(self)
        clone.params = params
        clone._shared = True  # the engine resources stay the original's (see close)
        return clone

    def settings(self) -> dict:
        """The settings a simulation uses by default (read from the adapter, never retyped)."""
        return {}

    def rest_warnings(self, seconds: float = 1.0) -> dict[str, int]:
        """Nonzero engine warning counters after ``seconds`` at rest (engines without counters:
        none)."""
        return {}

    def close(self) -> None:
        """Release engine resources (a no-op unless the engine holds any)."""


def validated_model_file(path: Path) -> Path:
    """Check a model file before an engine sees it: present, well-formed, physically valid.

    Raises ModelError with a one-line message naming the file and the first problem found.
    """
    problems = models.lint(path)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ModelError(problems[0] + more)
    return Path(path)


def engine_load_error(path: Path, engine: str, exc: BaseException) -> ModelError:
    """A ModelError for an engine that refused a file, with the engine's first message line."""
    first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    return ModelError(f"{path}: {engine} could not load the model: {first}")


as_vector = vector  # the project's one vector check (crossval.foundations.validation)


def sample_grid(t_end: float, n_samples: int, dt: float) -> tuple[np.ndarray, int, float]:
    """Sample times linspace(0, t_end, n_samples), steps per sample, and the step actually used
    (dt shrunk so that a whole number of steps falls between samples)."""
    from crossval.errors import ParameterError

    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 2:
        raise ParameterError(f"n_samples: {n_samples!r} must be an integer >= 2")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt: {dt!r} must be a finite number > 0")
    spacing = t_end / (n_samples - 1)
    steps = max(1, int(np.ceil(spacing / dt - 1e-9)))
    return np.linspace(0.0, t_end, n_samples), steps, spacing / steps


def tau_function(tau):
    """(callable (t, q, qd) -> (4,) or None, constant (4,) or None)."""
    return (tau, None) if callable(tau) else (None, np.asarray(tau, dtype=float))


class PlantBase:
    """A model held open for a closed loop: torques in, a :class:`FloatingState` out.

    The closed loop (:mod:`crossval.closedloop`) drives every model through this one interface,
    so the same controller code runs on each. An engine adapter with
    ``capabilities.closed_loop`` provides ``closed_loop_plant(q0, qd0) -> PlantBase``: the model at paper
    (q0, qd0) and t = 0 (the contact engines as their ``simulate`` starts), with the params'
    damping. Then:

    * ``advance(tau, duration)``: the motor torques tau (4,) held constant (zero-order hold)
      for ``duration`` s, a whole number of the plant's steps ``dt`` (0 for an adaptive
      integrator: any duration > 0);
    * ``state()``: the :class:`~crossval.foundations.conventions.FloatingState` now;
    * ``settings()``: what runs (integrator, step, contact options), recorded in results;
    * ``close()``: restore the engine's defaults (the adapter stays usable).
    """

    name: str = ""
    dt: float = 0.0

    def advance(self, tau, duration: float) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def state(self):  # pragma: no cover - interface
        raise NotImplementedError

    def settings(self) -> dict:
        return {}

    def close(self) -> None:
        """Restore what the plant changed (a no-op unless it changed anything)."""

    def steps_of(self, duration: float) -> int:
        """Whole steps of ``dt`` in ``duration``; ParameterError names the plant otherwise."""
        if not (np.isfinite(duration) and duration > 0):
            raise ParameterError(f"{self.name} plant: duration {duration!r} must be > 0")
        if not self.dt:
            return 1
        n = int(round(duration / self.dt))
        if n < 1 or abs(n * self.dt - duration) > 1e-9 * duration:
            raise ParameterError(f"{self.name} plant: duration {duration:.9g} s is not a whole "
                                 f"number of its steps dt = {self.dt:g} s")
        return n
