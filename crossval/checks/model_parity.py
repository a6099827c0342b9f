"""`crossval models check`: do the engines load the same robot as the parameters say?

For each preset and engine: total mass, centre of mass, inertia about the shell centre, joint
axes and the four bob positions at seeded random pendulum angles, against the values that follow
from :mod:`crossval.foundations.params` alone (:func:`crossval.engines.base.expected_facts`); the shell pose
at seeded random paper coordinates against W_R_B = Rz(phi) Rx(theta) Rz(psi); the model lint; and
1 s at rest with zero warning counters in every engine that has them. Exact arithmetic: the
bound is 1e-12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from crossval import models
from crossval.checks.tolerances import bound
from crossval.engines import available_engines, get_engine
from crossval.engines.base import expected_facts
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.params import PRESETS, RobotParams
from crossval.foundations.sampling import random_paper_q

#: Largest allowed disagreement of a model fact with the parameters (exact arithmetic): the
#: tolerance table's ``model_parity`` entry, so the command and the suite share one bound.
PARITY_BOUND = bound("model_parity")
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
    rest_warnings: dict[tuple[str, str], dict[str, int]]  #: (preset, engine) -> counters
    n_samples: int
    seed: int
    bound: float = PARITY_BOUND

    @property
    def ok(self) -> bool:
        return (
            all(p.max_error <= self.bound for p in self.parity)
            and not any(self.lint.values())
            and not self.stale
            and not any(self.rest_warnings.values())
            and bool(self.parity)
        )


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


def run(presets=None, n_samples: int = 50, seed: int = DEFAULT_SEED, engines=None) -> ModelCheckReport:
    """Run every check on ``engines`` (None: every engine that loads); no printing."""
    from crossval.errors import ParameterError

    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
        raise ParameterError(f"-n: {n_samples!r} must be an integer >= 1")
    presets = list(PRESETS.values()) if presets is None else presets
    if engines is None:
        engines = [n for n, why in available_engines().items() if why is None]
    stale = [str(p) for p in models.build(check=True)]
    lint = {str(p): models.lint(p) for p in models.generate_all()}
    parity = []
    warnings: dict[tuple[str, str], dict[str, int]] = {}
    for params in presets:
        for name in engines:
            engine = get_engine(name, params)
            try:
                parity.append(engine_parity(engine, params, n_samples, seed))
                if engine.capabilities.warning_counters:
                    warnings[(params.name, name)] = engine.rest_warnings(1.0)
            finally:
                engine.close()
    return ModelCheckReport(parity=parity, lint=lint, stale=stale, rest_warnings=warnings,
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
    for (preset, name), w in report.rest_warnings.items():
        lines.append(f"{name} 1 s at rest ({preset}): " + ("no warnings" if not w else f"WARNINGS {w}"))
    lines.append("\nresult: " + ("PASS" if report.ok else "FAIL"))
    return "\n".join(lines)
