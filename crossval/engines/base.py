"""The small interface every engine adapter provides, and what the model files must agree on.

All quantities are in the paper's coordinates q = [phi, theta, psi, x, y, a1..a4] (see
:mod:`crossval.foundations.conventions`); engine specifics (quaternion order, velocity frames, loading flags)
stay inside the adapters.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from crossval import models
from crossval.errors import ModelError
from crossval.foundations.params import RobotParams, bob_positions, motor_axes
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

    def max_abs_difference(self, other: "ModelFacts") -> dict[str, float]:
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


@dataclass(frozen=True)
class Capabilities:
    """What an engine adapter can do, so callers never have to guess."""

    mass_matrix: bool = True
    bias: bool = True
    exact_rolling: bool = False  #: the rolling constraint is exact (not soft contact)
    contact: bool = False  #: simulates a unilateral ground contact
    notes: tuple[str, ...] = field(default_factory=tuple)


@runtime_checkable
class Engine(Protocol):
    """An engine adapter. Shapes: q, qd (9,), alpha (4,); M (9, 9); bias, gravity (9,)."""

    name: str
    params: RobotParams
    capabilities: Capabilities

    def facts(self, alpha: np.ndarray) -> ModelFacts: ...

    def mass_matrix(self, q: np.ndarray) -> np.ndarray: ...

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...

    def gravity(self, q: np.ndarray) -> np.ndarray: ...

    def versions(self) -> dict[str, str]: ...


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
