"""`crossval models check`: do the three engines load the same robot as the parameters say?

For each preset and engine: total mass, centre of mass, inertia about the shell centre, joint
axes and the four bob positions at seeded random pendulum angles, against the values that follow
from :mod:`crossval.foundations.params` alone (:func:`crossval.engines.base.expected_facts`); the shell pose
at seeded random paper coordinates against W_R_B = Rz(phi) Rx(theta) Rz(psi); the model lint; and
a 1-s MuJoCo step with zero warning counters. Exact arithmetic: the bound is 1e-12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from crossval import models
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.engines import ENGINE_NAMES, get_engine
from crossval.engines.base import expected_facts
from crossval.foundations.params import PRESETS, RobotParams

#: Largest allowed disagreement of a model fact with the parameters (exact arithmetic).
PARITY_BOUND = 1e-12
DEFAULT_SEED = 20161


@dataclass
class EngineParity:
    engine: str
    preset: str
    worst: dict[str, float] = field(default_factory=dict)  # quantity -> max abs error
    example: dict[str, object] = field(default_factory=dict)  # facts at alpha = 0

    @property
    def max_error(self) -> float:
        return max(self.worst.values()) if self.worst else math.inf


@dataclass
class ModelCheckReport:
    parity: list[EngineParity]
    lint: dict[str, list[str]]
    stale: list[str]
    mujoco_warnings: dict[str, dict[str, int]]
    n_samples: int
    seed: int
    bound: float = PARITY_BOUND

    @property
    def ok(self) -> bool:
        return (
            all(p.max_error <= self.bound for p in self.parity)
            and not any(self.lint.values())
            and not self.stale
            and not any(self.mujoco_warnings.values())
        )


def random_paper_q(rng: np.random.Generator) -> np.ndarray:
    """A paper configuration away from gimbal lock: theta in [0.2, pi - 0.2]."""
    return np.concatenate([
        rng.uniform(-math.pi, math.pi, 1), rng.uniform(0.2, math.pi - 0.2, 1),
        rng.uniform(-math.pi, math.pi, 1), rng.uniform(-2.0, 2.0, 2), rng.uniform(-math.pi, math.pi, 4),
    ])


def engine_parity(engine, params: RobotParams, n_samples: int, seed: int) -> EngineParity:
    """Worst disagreement of one engine's model facts with the parameters."""
    rng = np.random.default_rng(seed)
    result = EngineParity(engine=engine.name, preset=params.name)
    worst: dict[str, float] = {}
    for k in range(n_samples):
        alpha = np.zeros(4) if k == 0 else rng.uniform(-math.pi, math.pi, 4)
        facts = engine.facts(alpha)
        if k == 0:
            result.example = {
                "total_mass": facts.total_mass, "com": facts.com.tolist(),
                "inertia_diag": np.diag(facts.inertia).tolist(),
                "joint_axes": facts.joint_axes.tolist(), "bob_positions": facts.bob_positions.tolist(),
            }
        for name, err in facts.max_abs_difference(expected_facts(params, alpha)).items():
            worst[name] = max(worst.get(name, 0.0), err)
        q = random_paper_q(rng)
        W_p, W_R_B = engine.shell_pose(q)
        pose_err = max(float(np.max(np.abs(W_R_B - euler_zxz_to_matrix(*q[:3])))),
                       float(np.max(np.abs(W_p - np.array([q[3], q[4], params.R])))))
        worst["shell_pose"] = max(worst.get("shell_pose", 0.0), pose_err)
    result.worst = worst
    return result


def mujoco_step_warnings(params: RobotParams, seconds: float = 1.0) -> dict[str, int]:
    """Step the MJCF at rest for ``seconds`` and return nonzero warning counters."""
    import mujoco

    from crossval.engines.mujoco_ import load_model, warning_counts

    model = load_model(models.model_path("mjcf", params))
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
    return warning_counts(data)


def run(presets=None, n_samples: int = 50, seed: int = DEFAULT_SEED, engines=ENGINE_NAMES) -> ModelCheckReport:
    """Run every check; no printing."""
    presets = list(PRESETS.values()) if presets is None else presets
    stale = [str(p) for p in models.build(check=True)]
    lint = {str(p): models.lint(p) for p in models.generate_all()}
    parity = []
    warnings: dict[str, dict[str, int]] = {}
    for params in presets:
        for name in engines:
            engine = get_engine(name, params)
            try:
                parity.append(engine_parity(engine, params, n_samples, seed))
            finally:
                if hasattr(engine, "close"):
                    engine.close()
        if "mujoco" in engines:
            warnings[params.name] = mujoco_step_warnings(params)
    return ModelCheckReport(parity=parity, lint=lint, stale=stale, mujoco_warnings=warnings,
                            n_samples=n_samples, seed=seed)


def format_report(report: ModelCheckReport) -> str:
    """Human-readable text of a model check."""
    lines = [f"crossval models check: {report.n_samples} pendulum-angle sets and paper poses per "
             f"engine, seed {report.seed}, bound {report.bound:g}"]
    for p in report.parity:
        ex = p.example
        lines.append(f"\n[{p.preset} / {p.engine}]  largest disagreement with params: {p.max_error:.2e}"
                     f"  {'ok' if p.max_error <= report.bound else 'FAIL'}")
        lines.append(f"  total mass {ex['total_mass']:.15g}; CoM at alpha=0 "
                     + "(" + ", ".join(f"{v:.6g}" for v in ex["com"]) + ")")
        lines.append("  inertia about centre (diag, alpha=0) "
                     + "(" + ", ".join(f"{v:.6g}" for v in ex["inertia_diag"]) + ")")
        for i, (ax, bob) in enumerate(zip(ex["joint_axes"], ex["bob_positions"])):
            lines.append(f"  pendulum {i + 1}: axis ({', '.join(f'{v:+.6f}' for v in ax)})  "
                         f"bob at alpha=0 ({', '.join(f'{v:+.6f}' for v in bob)})")
        lines.append("  worst: " + ", ".join(f"{k} {v:.1e}" for k, v in p.worst.items()))
    bad_lint = {k: v for k, v in report.lint.items() if v}
    lines.append(f"\nlint: {len(report.lint) - len(bad_lint)}/{len(report.lint)} model files clean")
    for probs in bad_lint.values():
        lines.extend(f"  {x}" for x in probs)
    lines.append("fresh: " + ("all committed model files match the generator" if not report.stale
                              else "STALE: " + ", ".join(report.stale)))
    for preset, w in report.mujoco_warnings.items():
        lines.append(f"mujoco 1-s step ({preset}): " + ("no warnings" if not w else f"WARNINGS {w}"))
    lines.append("\nresult: " + ("PASS" if report.ok else "FAIL"))
    return "\n".join(lines)
