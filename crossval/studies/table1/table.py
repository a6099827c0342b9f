"""Table 1 assembled: every cell computed, each with its verdict against the printed value.

:func:`compute_table` runs, with one seeded generator in a fixed order, for each design the
directionality (:mod:`~crossval.studies.table1.directionality`), the torque arm and the
eccentricity (:mod:`~crossval.studies.table1.optimise`), then the torque-arm readings, the
engine cross-check of the four-pendulum column (:mod:`~crossval.studies.table1.engines`), the
four pendulums' singular rest configuration, the gimbal note, and the Sect. 5.4 prototype figures
(:mod:`~crossval.studies.table1.prototype`).

Verdicts (:func:`_check`, :func:`_verdict`): a computed fraction v is compared as ``100 v`` with
the printed number p of :mod:`~crossval.studies.table1.paper` and reproduces it when
``p - w <= 100 v < p + w``, w the half width the way p is printed allows (0.5 for an integer
percentage, 5 for "about 20 %", 0.0005 for the power factor compared unscaled). A cell is
``reproduced`` when all its checks pass, else ``not reproduced`` with a reason listing the
failing checks. The cable mass at the centre has I = 0 and no axis; the paper's 0 % there is
recorded as a convention. :func:`cells` and :func:`format_table` give the table as rows and as
text beside the printed values.
"""

from __future__ import annotations

import math
import platform
from typing import Any

import numpy as np
import scipy

from crossval.checks.tolerances import TOLERANCES
from crossval.errors import ParameterError
from crossval.foundations.jsonio import jsonable
from crossval.foundations.params import PAPER, PROTOTYPE, RobotParams
from crossval.foundations.workers import single_thread_blas
from crossval.studies.table1 import paper
from crossval.studies.table1.designs import DESIGNS, _Design, make_designs
from crossval.studies.table1.directionality import (
    directionality,
    four_pendulum_singular_rest,
    gimbal_hanging_note,
)
from crossval.studies.table1.engines import engine_column
from crossval.studies.table1.optimise import (
    eccentricity,
    four_pendulum_readings,
    slider_readings,
    torque_arm,
)
from crossval.studies.table1.prototype import prototype_figures

#: This package's entries of the project's one tolerance table (crossval/checks/tolerances.py).
TABLE1_TOLERANCES = [t for t in TOLERANCES.values() if t.quantity.startswith("table1_")]

DEFAULT_SEED = 20161
DEFAULT_N_SAMPLES = 200_000

_HALF = paper.INTEGER_HALF_WIDTH


# ---------------------------------------------------------------------------------------------
# verdicts
# ---------------------------------------------------------------------------------------------
def _check(label: str, value: float, printed: float, half: float = _HALF, scale: float = 100.0):
    """One printed number against a computed fraction: ok iff printed - half <= scale value <
    printed + half."""
    v = value * scale
    ok = bool(printed - half <= v < printed + half)
    return {"label": label, "computed": v, "printed": printed,
            "interval": [printed - half, printed + half], "ok": ok}


def _printed_text(printed) -> str:
    """A printed value as a reason quotes it: a number by ``g``, a text as it is (the cable
    mass's torque arm is checked against "< 100")."""
    return printed if isinstance(printed, str) else f"{printed:g}"


def _verdict(checks: list[dict], extra_reason: str = "") -> dict[str, Any]:
    bad = [c for c in checks if not c["ok"]]
    if not bad:
        return {"verdict": "reproduced", "checks": checks}
    reason = "; ".join(f"{c['label']}: computed {c['computed']:.4g} vs printed "
                       f"{_printed_text(c['printed'])} "
                       f"(needs [{c['interval'][0]:g}, {c['interval'][1]:g}))" for c in bad)
    if extra_reason:
        reason += "; " + extra_reason
    return {"verdict": "not reproduced", "checks": checks, "reason": reason}


def _checks(computed: dict, printed: dict, keys: tuple[str, ...], labels=None) -> list[dict]:
    """_check of computed[k] against printed[k] for each k (labelled by labels, default k)."""
    return [_check(label, computed[k], printed[k]) for k, label in zip(keys, labels or keys)]


def _directionality_verdicts(D: dict) -> None:
    for name in DESIGNS:
        want = paper.TABLE1[name]["directionality"]["class"]
        got = D[name]["directionality"]["verdict"]
        D[name]["directionality"].update(
            {"printed": paper.PRINTED[name]["directionality"],
             "result": {"verdict": "reproduced"} if got == want else
             {"verdict": "not reproduced", "reason": f"computed {got}, printed {want}"}})


def _torque_arm_verdicts(D: dict, params: RobotParams) -> None:
    ta = {name: D[name]["torque_arm"] for name in DESIGNS}
    pr = {name: paper.TABLE1[name]["torque_arm"] for name in DESIGNS}
    ta["single_pendulum"]["result"] = _verdict(_checks(
        ta["single_pendulum"], pr["single_pendulum"], ("max", "min"), ("max", "min (any angle)")))
    ta["four_sliders"]["result"] = _verdict(_checks(ta["four_sliders"], pr["four_sliders"],
                                                    ("min", "max")))
    cm, top = ta["cable_mass"], pr["cable_mass"]["max"]
    cm["result"] = _verdict(
        [_check("max", cm["max"], top),
         {"label": "direction-dependent (min < max)", "computed": cm["min"] * 100,
          "printed": f"< {top:g}", "interval": [0, top - _HALF],
          "ok": bool(cm["min"] * 100 < top - _HALF)}])
    fp = pr["four_pendulums"]
    h_axis = 100 * 3 * params.r_p * math.sqrt(8 / 9) / (4 * params.R)
    ta["four_pendulums"]["result"] = _verdict(
        _checks(ta["four_pendulums"], fp, ("min", "max")),
        f"the closed-form support function's minimum is at a motor-axis direction, "
        f"h(u_i) = 3 r_p sqrt(8/9) / (4 R) = {h_axis:.2f} %; "
        f"no tested reading (A, B, C) gives {fp['min']:g} %")


def _eccentricity_verdicts(D: dict) -> None:
    ec = {name: D[name]["eccentricity"] for name in DESIGNS}
    pr = {name: paper.TABLE1[name]["eccentricity"] for name in DESIGNS}
    ec["single_pendulum"]["result"] = _verdict(_checks(
        ec["single_pendulum"], pr["single_pendulum"], ("min", "max")))
    ec["four_sliders"]["result"] = _verdict(
        _checks(ec["four_sliders"], pr["four_sliders"], ("min", "max")),
        "one slider at the shell with the other three at the centre is a single point mass "
        "(e = 100 %)")
    c, pc = ec["cable_mass"], pr["cable_mass"]
    c["at_centre"] = {"inertia": 0.0, "eccentricity": None,
                      "note": "I = 0 at the centre: no axis, e undefined; the paper prints "
                              f"{pc['at_centre']:g} % there"}
    c["result"] = _verdict(
        _checks(c, pc, ("min", "max"), ("off-centre min", "off-centre max"))
        + [{"label": "at centre (convention)", "computed": 0.0, "printed": pc["at_centre"],
            "interval": [pc["at_centre"] - _HALF, pc["at_centre"] + _HALF], "ok": True}])
    e4, p4 = ec["four_pendulums"], pr["four_pendulums"]
    e4["result"] = _verdict(
        _checks(e4, p4, ("min", "max", "mean")),
        f"an isotropic configuration exists (e = {e4['min']:.2g}); sampled minimum over "
        f"{e4['n_samples']} uniform samples {100 * e4['sampled_min']:.1f} %, so a sampled "
        f"minimum explains {p4['min']:g} %; the uniform mean {100 * e4['mean']:.2f} ± "
        f"{100 * e4['std_error']:.2f} % is not {p4['mean']:g} %")


def _prototype_verdicts(pr: dict) -> None:
    printed = paper.PROTOTYPE
    pr["power_factor_result"] = _verdict(
        [_check("4m/M", pr["power_factor"], printed["power_factor"]["value"],
                paper.POWER_FACTOR_HALF_WIDTH, 1.0)])
    pr["torque_arm_result"] = _verdict(
        [_check("max effective", pr["effective_torque_arm"]["max"], printed["torque_arm"]["max"],
                paper.ABOUT_HALF_WIDTH)])
    pr["eccentricity_result"] = _verdict(
        _checks(pr["eccentricity"], printed["eccentricity"], ("min", "max", "mean")),
        "with the preset (r_p = 0.10 m, solid sphere); see variants and what_it_takes")


# ---------------------------------------------------------------------------------------------
# the table
# ---------------------------------------------------------------------------------------------
def _non_negative_int(x) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, np.integer)) and x >= 0


def _validate(params, seed, n_samples, prototype, n_engine) -> None:
    if not isinstance(params, RobotParams):
        raise ParameterError(f"params: {params!r} is not a RobotParams")
    if not _non_negative_int(seed):
        raise ParameterError(f"seed: {seed!r} must be a non-negative integer")
    if not _non_negative_int(n_samples) or n_samples == 0:
        raise ParameterError(f"n_samples: {n_samples!r} must be a positive integer")
    if n_samples < 100:
        raise ParameterError(f"n_samples: {n_samples!r} is too few for a mean (need >= 100)")
    if not isinstance(prototype, RobotParams):
        raise ParameterError(f"prototype: {prototype!r} is not a RobotParams")
    if not _non_negative_int(n_engine):
        raise ParameterError(f"n_engine: {n_engine!r} must be a non-negative integer")


def _meta(params: RobotParams, prototype: RobotParams, seed: int, n_samples: int) -> dict:
    return {"seed": int(seed), "n_samples": int(n_samples), "numpy": np.__version__,
            "scipy": scipy.__version__, "python": platform.python_version(),
            "params": params.as_dict(), "prototype": prototype.as_dict(),
            "verdict_rule": paper.VERDICT_RULE}


def _design_cells(design: _Design, rng: np.random.Generator, n_samples: int) -> dict:
    return {"directionality": directionality(design, rng), "torque_arm": torque_arm(design, rng),
            "eccentricity": eccentricity(design, rng, n_samples)}


def compute_table(params: RobotParams = PAPER, seed: int = DEFAULT_SEED,
                  n_samples: int = DEFAULT_N_SAMPLES, prototype: RobotParams = PROTOTYPE,
                  engines: tuple[str, ...] | None = None, n_engine: int = 20,
                  progress=None) -> dict:
    """Every Table 1 cell and the Sect. 5.4 prototype figures, with verdicts (JSON-serialisable).

    ``engines``: the engines of the four-pendulum cross-check; None = every registered engine
    (those whose adapter does not load are recorded as skipped). ``n_engine``: uniform angle sets
    in that cross-check (on top of the optimised configurations). ``progress(label, done,
    total)``: called before each design, the engine cross-check and the prototype, and at the
    end (it does not touch the random stream: the numbers are the same with or without it)."""
    _validate(params, seed, n_samples, prototype, n_engine)
    with single_thread_blas():  # speed only: see crossval.foundations.workers
        return _compute_table(params, seed, n_samples, prototype, engines, n_engine, progress)


def _compute_table(params, seed, n_samples, prototype, engines, n_engine, progress) -> dict:
    rng = np.random.default_rng(seed)
    designs = make_designs(params)
    total = len(designs) + 2
    step = progress or (lambda label, done, total: None)
    D = {}
    for k, (name, design) in enumerate(designs.items()):
        step(f"Table 1: {name.replace('_', ' ')}", k, total)
        D[name] = _design_cells(design, rng, n_samples)
    result: dict[str, Any] = {"meta": _meta(params, prototype, seed, n_samples), "designs": D}
    _directionality_verdicts(D)
    _torque_arm_verdicts(D, params)
    fp = D["four_pendulums"]
    fp["torque_arm"]["readings"] = four_pendulum_readings(designs["four_pendulums"],
                                                          fp["torque_arm"], rng)
    D["four_sliders"]["torque_arm"]["readings"] = slider_readings(designs["four_sliders"])
    _eccentricity_verdicts(D)
    step("Table 1: engine cross-check", len(designs), total)
    fp["engines"] = engine_column(params, fp["torque_arm"], fp["eccentricity"], rng, n_engine,
                                  engines)
    fp["singular_rest_configuration"] = four_pendulum_singular_rest(params, rng)
    D["single_pendulum"]["directionality"]["gimbal_variant_at_hanging_rest"] = \
        gimbal_hanging_note(params.R)
    step("Table 1: prototype", len(designs) + 1, total)
    pr = prototype_figures(prototype, rng, n_samples)
    _prototype_verdicts(pr)
    result["prototype"] = pr
    step("Table 1: done", total, total)
    return jsonable(result)


# ---------------------------------------------------------------------------------------------
# rows and text
# ---------------------------------------------------------------------------------------------
def _pct(x, nd=1):
    return "n/a" if x is None else f"{100 * x:.{nd}f}"


def _cell_verdict(r: dict) -> dict:
    return {"verdict": r["verdict"], "reason": r.get("reason", "")}


def _range_and_mean(e: dict) -> str:
    return (f"{_pct(e['min'], 2)}-{_pct(e['max'], 2)} %, mean {_pct(e['mean'], 2)}"
            f"±{_pct(e['std_error'], 2)} %")


def _design_rows(name: str, d: dict) -> list[dict]:
    dr, t, e = d["directionality"], d["torque_arm"], d["eccentricity"]
    printed = paper.PRINTED[name]
    return [
        {"design": name, "cell": "directionality",
         "computed": f"{dr['verdict']} (worst reach {dr['worst_orientation_best_reach']:.3g}, "
                     f"generic full {100 * dr['generic_rest_fraction_full_rank']:.0f} %)",
         "paper": printed["directionality"], **_cell_verdict(dr["result"])},
        {"design": name, "cell": "torque arm",
         "computed": f"{_pct(t['min'], 2)}-{_pct(t['max'], 2)} % over directions",
         "paper": printed["torque_arm"], **_cell_verdict(t["result"])},
        {"design": name, "cell": "eccentricity", "computed": _range_and_mean(e),
         "paper": printed["eccentricity"], **_cell_verdict(e["result"])},
    ]


def _prototype_rows(p: dict) -> list[dict]:
    t = p["effective_torque_arm"]
    printed = paper.PRINTED["prototype"]
    return [
        {"design": "prototype", "cell": "power factor", "computed": f"{p['power_factor']:.4f}",
         "paper": printed["power_factor"], **_cell_verdict(p["power_factor_result"])},
        {"design": "prototype", "cell": "torque arm",
         "computed": f"{_pct(t['min'], 2)}-{_pct(t['max'], 2)} % (effective)",
         "paper": printed["torque_arm"], **_cell_verdict(p["torque_arm_result"])},
        {"design": "prototype", "cell": "eccentricity",
         "computed": _range_and_mean(p["eccentricity"]), "paper": printed["eccentricity"],
         **_cell_verdict(p["eccentricity_result"])},
    ]


def cells(result: dict) -> list[dict]:
    """The table's cells as rows: design, cell, computed (text), paper (printed), verdict,
    reason."""
    rows = []
    for name in DESIGNS:
        rows += _design_rows(name, result["designs"][name])
    return rows + _prototype_rows(result["prototype"])


def _not_reproduced_lines(result: dict) -> list[str]:
    D, p = result["designs"], result["prototype"]
    lines = ["not reproduced:"]
    for name in DESIGNS:
        for cell in ("directionality", "torque_arm", "eccentricity"):
            r = D[name][cell]["result"]
            if r["verdict"] != "reproduced":
                lines.append(f"  {name} {cell}: {r['reason']}")
    for cell in ("power_factor_result", "torque_arm_result", "eccentricity_result"):
        r = p[cell]
        if r["verdict"] != "reproduced":
            lines.append(f"  prototype {cell[:-7]}: {r['reason']}")
    return lines


def _readings_line(rd: dict) -> str:
    a, b, c = (rd["A_all_orientations"], rd["B_motor_axis_1_vertical"],
               rd["C_radial_on_symmetry_axes"])
    return ("four-pendulum torque arm readings: "
            f"A all orientations {_pct(a['min'], 2)}-{_pct(a['max'], 2)} %, "
            f"B motor 1 vertical {_pct(b['min'], 2)}-{_pct(b['max'], 2)} %, "
            f"C radial on symmetry axes {_pct(min(c.values()), 2)}-{_pct(max(c.values()), 2)} %")


def _engine_line(name: str, r: dict) -> str:
    if "skipped" in r:
        return f"engine {name}: skipped ({r['skipped']})"
    col = r["column"]
    return (f"engine {name}: {r['n_configs']} configs, CoM {r['com_max_abs_over_R']:.2g}, "
            f"inertia {r['inertia_max_abs_over_4mR2']:.2g}, "
            f"e^2 {r['eccentricity_squared_max_abs']:.2g}; column "
            f"{_pct(col['torque_arm_min'], 2)}-{_pct(col['torque_arm_max'], 2)} %, "
            f"e {_pct(col['eccentricity_min'], 2)}-{_pct(col['eccentricity_max'], 2)} %")


def _prototype_lines(p: dict) -> list[str]:
    w = p["what_it_takes"]
    k, rp = w["k_for_mean_73_at_ideal_rp"], w["r_p_for_mean_73_solid_sphere"]
    arm = paper.PROTOTYPE["torque_arm"]["max"]
    mean = paper.PROTOTYPE["eccentricity"]["mean"]
    return [
        "prototype variants (min / max / mean eccentricity %): " + "; ".join(
            f"{name} {_pct(v['min'])}/{_pct(v['max'])}/{_pct(v['mean'])}"
            for name, v in p["variants"].items()),
        (f"prototype: {arm:g} % torque arm needs r_p = {w['r_p_for_torque_arm_20']:.4f} m; "
        f"mean {mean:g} % needs r_p = {'n/a' if rp is None else format(rp, '.4f')} m (solid sphere) "
        f"or k = {'n/a' if k is None else format(k, '.4f')} at the ideal r_p"),
    ]


def format_table(result: dict) -> str:
    """The table side by side with the paper's printed values and the verdicts."""
    meta = result["meta"]
    lines = [(f"Table 1 (DeJong et al. 2016), computed: seed {meta['seed']}, "
             f"n_samples {meta['n_samples']}, numpy {meta['numpy']}, scipy {meta['scipy']}"), ""]
    row = "{:<16} {:<15} {:<44} {:<26} {}"
    lines.append(row.format("design", "cell", "computed", "paper", "verdict"))
    lines.append("-" * 118)
    previous = None
    for c in cells(result):
        lines.append(row.format(c["design"] if c["design"] != previous else "", c["cell"],
                                c["computed"], c["paper"], c["verdict"]))
        previous = c["design"]
    fp = result["designs"]["four_pendulums"]
    lines += ["", *_not_reproduced_lines(result), "", _readings_line(fp["torque_arm"]["readings"])]
    lines += [_engine_line(name, r) for name, r in fp["engines"].items()]
    return "\n".join(lines + _prototype_lines(result["prototype"]))
