"""Table 1's functions one at a time, on small inputs with expectations worked out by hand.

Fast (seconds): no test here computes the whole table. The verdicts, rows and text are checked on
a result dict written out below with chosen numbers (the expected verdicts, reasons and lines
follow from the reading rule by hand); the geometry on known point sets (support functions at
the frame's symmetry directions, Jacobians by finite differences, rest configurations by their
defining condition); the reach on zonotopes whose support function is known; the eccentricity on
tensors with known eigenvalues; the command on its parser and a result of its own.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import json
import math

import numpy as np
import pytest

from crossval.errors import CrossvalError, ParameterError
from crossval.foundations.params import PAPER, PROTOTYPE, motor_axes, motor_rotations
from crossval.studies import table1
from crossval.studies.table1 import cli, paper, sampling
from crossval.studies.table1 import designs as dz
from crossval.studies.table1 import engines as eng
from crossval.studies.table1 import prototype as proto
from crossval.studies.table1 import table as tb

# the package exports functions of these modules' names: the modules themselves
optimise = importlib.import_module("crossval.studies.table1.optimise")
directionality = importlib.import_module("crossval.studies.table1.directionality")

U = motor_axes()
BR = motor_rotations()
SQ3 = math.sqrt(3.0)


def _fd(fun, x, h=1e-6):
    """Central differences of fun at x, stacked on the last axis."""
    x = np.asarray(x, dtype=float)
    return np.stack([(np.asarray(fun(x + h * e)) - np.asarray(fun(x - h * e))) / (2 * h)
                     for e in np.eye(x.size)], -1)


def _ecc_ref(points, masses, static=0.0):
    """sqrt(1 - (I_min/I_max)^2) of point masses about the origin, term by term."""
    inertia = static * np.eye(3)
    for m, p in zip(masses, points):
        inertia = inertia + m * ((p @ p) * np.eye(3) - np.outer(p, p))
    w = np.linalg.eigvalsh(inertia)
    return math.sqrt(max(0.0, 1.0 - (w[0] / w[2]) ** 2))


# =============================================================================================
# verdicts, rows and text, on a result written out by hand
# =============================================================================================
def _engine_record(com=1e-16, inertia=2e-16, e2=3e-16):
    return {"n_configs": 24, "com_max_abs_over_R": com, "inertia_max_abs_over_4mR2": inertia,
            "eccentricity_squared_max_abs": e2,
            "column": {"torque_arm_min": 0.5, "torque_arm_max": 0.625,
                       "eccentricity_min": 0.0, "eccentricity_max": 1.0}}


def _result():
    """A Table 1 result with round numbers: every cell of the paper reproduced except the ones
    named in each test."""
    def cell(verdict, reach, full, t_min, t_max, e_min, e_max, mean, se):
        return {"directionality": {"verdict": verdict, "worst_orientation_best_reach": reach,
                                   "generic_rest_fraction_full_rank": full},
                "torque_arm": {"min": t_min, "max": t_max},
                "eccentricity": {"min": e_min, "max": e_max, "mean": mean, "std_error": se,
                                 "sampled_min": e_min, "n_samples": 1000}}

    D = {"single_pendulum": cell("steered", 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0),
         "four_sliders": cell("omni", 0.5, 1.0, 0.2, 0.29, 0.0, 0.2, 0.1, 0.001),
         "cable_mass": cell("omni", 1.0, 1.0, 0.25, 1.0, 1.0, 1.0, 1.0, 0.0),
         "four_pendulums": cell("omni", 0.25, 0.75, 0.56, 0.67, 0.36, 1.0, 0.84, 0.0025)}
    D["four_pendulums"]["torque_arm"]["readings"] = {
        "A_all_orientations": {"min": 0.5, "max": 0.75},
        "B_motor_axis_1_vertical": {"min": 0.625, "max": 0.6875},
        "C_radial_on_symmetry_axes": {"motor_axis_u1": 0.25, "minus_motor_axis": 0.5,
                                      "edge_u1_plus_u2": 0.75, "face_u1_cross_u2": 0.375}}
    D["four_pendulums"]["engines"] = {"pinocchio": _engine_record(),
                                      "drake": {"skipped": "not installed"}}
    pr = {"power_factor": 0.615, "effective_torque_arm": {"min": 0.125, "max": 0.1875},
          "eccentricity": {"min": 0.30, "max": 0.92, "mean": 0.73, "std_error": 0.0005},
          "variants": {"a": {"min": 0.0, "max": 0.5, "mean": 0.25},
                       "b": {"min": 0.125, "max": 0.75, "mean": 0.5}},
          "what_it_takes": {"r_p_for_torque_arm_20": 0.12345, "r_p_for_mean_73_solid_sphere": 0.5,
                            "k_for_mean_73_at_ideal_rp": 0.25}}
    return {"meta": {"seed": 7, "n_samples": 1000, "numpy": "N", "scipy": "S"}, "designs": D,
            "prototype": pr}


def _judged(result=None):
    """The result with every verdict filled in, as compute_table fills them."""
    r = copy.deepcopy(result or _result())
    D = r["designs"]
    tb._directionality_verdicts(D)
    tb._torque_arm_verdicts(D, PAPER)
    tb._eccentricity_verdicts(D)
    tb._prototype_verdicts(r["prototype"])
    return r


def test_check_interval_is_closed_below_open_above():
    # 0.625 * 100 = 62.5 exactly: the upper end of [61.5, 62.5) and the lower end of [62.5, 63.5)
    assert not tb._check("x", 0.625, 62)["ok"]
    c = tb._check("x", 0.625, 63)
    assert c == {"label": "x", "computed": 62.5, "printed": 63, "interval": [62.5, 63.5],
                 "ok": True}
    assert tb._check("y", 0.5, 0.5, half=0.25, scale=1.0)["interval"] == [0.25, 0.75]
    assert tb._check("y", 0.25, 0.5, half=0.25, scale=1.0)["ok"]
    assert not tb._check("y", 0.75, 0.5, half=0.25, scale=1.0)["ok"]
    assert tb._check("y", 0.5, 50)["computed"] == 50.0  # the default scale is percent
    assert tb._check("z", 0.504, 50)["ok"] and tb._check("z", 0.495, 50)["ok"]
    assert not tb._check("z", 0.4949, 50)["ok"] and not tb._check("z", 0.5051, 50)["ok"]


def test_verdict_reason_lists_every_failing_check():
    ok = tb._check("a", 0.5, 50)
    bad1 = tb._check("b", 0.25, 50)
    bad2 = tb._check("c", 0.123456, 20, half=5.0)
    assert tb._verdict([ok]) == {"verdict": "reproduced", "checks": [ok]}
    assert tb._verdict([ok], "why") == {"verdict": "reproduced", "checks": [ok]}
    v = tb._verdict([ok, bad1, bad2])
    assert v["verdict"] == "not reproduced" and v["checks"] == [ok, bad1, bad2]
    assert v["reason"] == ("b: computed 25 vs printed 50 (needs [49.5, 50.5)); "
                           "c: computed 12.35 vs printed 20 (needs [15, 25))")
    assert tb._verdict([bad1], "because")["reason"] == (
        "b: computed 25 vs printed 50 (needs [49.5, 50.5)); because")


def test_checks_pairs_keys_with_labels():
    out = tb._checks({"lo": 0.2, "hi": 0.3}, {"lo": 20, "hi": 29}, ("lo", "hi"), ("L", "H"))
    assert [(c["label"], c["ok"], c["printed"]) for c in out] == [("L", True, 20), ("H", False, 29)]
    assert [c["label"] for c in tb._checks({"lo": 0.2}, {"lo": 20}, ("lo",))] == ["lo"]


def test_directionality_verdicts():
    r = _result()
    r["designs"]["cable_mass"]["directionality"]["verdict"] = "restricted"
    D = r["designs"]
    tb._directionality_verdicts(D)
    assert D["single_pendulum"]["directionality"]["result"] == {"verdict": "reproduced"}
    assert D["single_pendulum"]["directionality"]["printed"] == "Steered"
    assert D["four_sliders"]["directionality"]["printed"] == "Omni"
    assert D["cable_mass"]["directionality"]["result"] == {
        "verdict": "not reproduced", "reason": "computed restricted, printed omni"}


def test_torque_arm_verdicts():
    D = _judged()["designs"]
    sp = D["single_pendulum"]["torque_arm"]["result"]
    assert sp["verdict"] == "reproduced"
    assert [c["label"] for c in sp["checks"]] == ["max", "min (any angle)"]
    fs = D["four_sliders"]["torque_arm"]["result"]
    assert fs["verdict"] == "reproduced" and [c["label"] for c in fs["checks"]] == ["min", "max"]
    cm = D["cable_mass"]["torque_arm"]["result"]
    assert cm["verdict"] == "reproduced" and cm["checks"][0]["label"] == "max"
    assert cm["checks"][1] == {"label": "direction-dependent (min < max)", "computed": 25.0,
                               "printed": "< 100", "interval": [0, 99.5], "ok": True}
    assert D["four_pendulums"]["torque_arm"]["result"]["verdict"] == "reproduced"
    # the cable mass equally far in every direction is not "not at any angle"
    r = _result()
    r["designs"]["cable_mass"]["torque_arm"]["min"] = 0.996
    r["designs"]["four_pendulums"]["torque_arm"]["min"] = 0.5
    D = _judged(r)["designs"]
    cm = D["cable_mass"]["torque_arm"]["result"]
    assert cm["verdict"] == "not reproduced" and not cm["checks"][1]["ok"]
    assert cm["reason"].startswith("direction-dependent (min < max): computed 99.6 vs printed < 100")
    r["designs"]["cable_mass"]["torque_arm"]["min"] = 0.99  # 99 % is below 99.5 %
    assert _judged(r)["designs"]["cable_mass"]["torque_arm"]["result"]["verdict"] == "reproduced"
    r["designs"]["cable_mass"]["torque_arm"]["min"] = 0.995  # 99.5 is not below 99.5
    assert _judged(r)["designs"]["cable_mass"]["torque_arm"]["result"]["verdict"] == "not reproduced"
    fp = D["four_pendulums"]["torque_arm"]["result"]
    # h(u_i) = 3 r_p sqrt(8/9) / 4 with r_p = R sqrt(2/3) (PAPER): 1/sqrt 3 = 57.74 %
    assert PAPER.r_p == pytest.approx(PAPER.R * math.sqrt(2.0 / 3.0), rel=1e-12)
    assert fp["reason"] == (
        "min: computed 50 vs printed 56 (needs [55.5, 56.5)); the closed-form support "
        "function's minimum is at a motor-axis direction, h(u_i) = 3 r_p sqrt(8/9) / (4 R) = "
        "57.74 %; no tested reading (A, B, C) gives 56 %")


def test_eccentricity_verdicts():
    D = _judged()["designs"]
    for name in table1.DESIGNS:
        assert D[name]["eccentricity"]["result"]["verdict"] == "reproduced", name
    c = D["cable_mass"]["eccentricity"]
    assert c["at_centre"] == {"inertia": 0.0, "eccentricity": None,
                              "note": "I = 0 at the centre: no axis, e undefined; the paper "
                                      "prints 0 % there"}
    assert [x["label"] for x in c["result"]["checks"]] == [
        "off-centre min", "off-centre max", "at centre (convention)"]
    assert c["result"]["checks"][2] == {"label": "at centre (convention)", "computed": 0.0,
                                        "printed": 0, "interval": [-0.5, 0.5], "ok": True}
    assert [x["label"] for x in D["four_pendulums"]["eccentricity"]["result"]["checks"]] == [
        "min", "max", "mean"]
    r = _result()
    r["designs"]["four_sliders"]["eccentricity"]["max"] = 1.0
    r["designs"]["four_pendulums"]["eccentricity"].update(min=0.0, mean=0.875, sampled_min=0.4375,
                                                          std_error=0.01)
    r["designs"]["single_pendulum"]["eccentricity"]["min"] = 0.5
    r["designs"]["cable_mass"]["eccentricity"]["max"] = 0.5
    D = _judged(r)["designs"]
    assert D["single_pendulum"]["eccentricity"]["result"]["reason"] == (
        "min: computed 50 vs printed 100 (needs [99.5, 100.5))")
    assert D["cable_mass"]["eccentricity"]["result"]["reason"] == (
        "off-centre max: computed 50 vs printed 100 (needs [99.5, 100.5))")
    assert D["four_sliders"]["eccentricity"]["result"]["reason"] == (
        "max: computed 100 vs printed 20 (needs [19.5, 20.5)); one slider at the shell with the "
        "other three at the centre is a single point mass (e = 100 %)")
    assert D["four_pendulums"]["eccentricity"]["result"]["reason"] == (
        "min: computed 0 vs printed 36 (needs [35.5, 36.5)); mean: computed 87.5 vs printed 84 "
        "(needs [83.5, 84.5)); an isotropic configuration exists (e = 0); sampled minimum over "
        "1000 uniform samples 43.8 %, so a sampled minimum explains 36 %; the uniform mean "
        "87.50 ± 1.00 % is not 84 %")


def test_prototype_verdicts():
    pr = _judged()["prototype"]
    assert pr["power_factor_result"]["verdict"] == "reproduced"
    assert pr["power_factor_result"]["checks"][0]["interval"] == pytest.approx([0.6145, 0.6155],
                                                                               abs=1e-15)
    assert pr["power_factor_result"]["checks"][0]["computed"] == 0.615  # compared unscaled
    assert pr["torque_arm_result"]["checks"][0]["interval"] == [15.0, 25.0]
    assert pr["torque_arm_result"]["checks"][0]["label"] == "max effective"
    assert pr["eccentricity_result"]["verdict"] == "reproduced"
    r = _result()
    r["prototype"].update(power_factor=0.6156, effective_torque_arm={"min": 0.1, "max": 0.25})
    r["prototype"]["eccentricity"]["mean"] = 0.5
    pr = _judged(r)["prototype"]
    assert pr["power_factor_result"]["reason"] == (
        "4m/M: computed 0.6156 vs printed 0.615 (needs [0.6145, 0.6155))")
    assert pr["torque_arm_result"]["reason"] == (
        "max effective: computed 25 vs printed 20 (needs [15, 25))")
    assert pr["eccentricity_result"]["reason"] == (
        "mean: computed 50 vs printed 73 (needs [72.5, 73.5)); with the preset (r_p = 0.10 m, "
        "solid sphere); see variants and what_it_takes")
    r["prototype"]["effective_torque_arm"]["max"] = 0.15  # 15 % is inside [15, 25)
    assert _judged(r)["prototype"]["torque_arm_result"]["verdict"] == "reproduced"


def test_cells_rows_in_order_with_texts():
    rows = tb.cells(_judged())
    assert len(rows) == 15
    assert [(r["design"], r["cell"]) for r in rows[:3]] == [
        ("single_pendulum", "directionality"), ("single_pendulum", "torque arm"),
        ("single_pendulum", "eccentricity")]
    assert [r["design"] for r in rows[3::3]] == ["four_sliders", "cable_mass", "four_pendulums",
                                                 "prototype"]
    fp = {r["cell"]: r for r in rows if r["design"] == "four_pendulums"}
    assert fp["directionality"] == {
        "design": "four_pendulums", "cell": "directionality",
        "computed": "omni (worst reach 0.25, generic full 75 %)", "paper": "Omni",
        "verdict": "reproduced", "reason": ""}
    assert fp["torque arm"]["computed"] == "56.00-67.00 % over directions"
    assert fp["torque arm"]["paper"] == "<67 % (56-67 % by angle)"
    assert fp["eccentricity"]["computed"] == "36.00-100.00 %, mean 84.00±0.25 %"
    p = {r["cell"]: r for r in rows if r["design"] == "prototype"}
    assert p["power factor"] == {"design": "prototype", "cell": "power factor",
                                 "computed": "0.6150", "paper": "0.615",
                                 "verdict": "reproduced", "reason": ""}
    assert p["torque arm"]["computed"] == "12.50-18.75 % (effective)"
    assert p["torque arm"]["paper"] == "closer to 20 %"
    assert p["eccentricity"]["computed"] == "30.00-92.00 %, mean 73.00±0.05 %"
    assert p["eccentricity"]["paper"] == "30-92 %, average 73 %"
    r = _result()
    r["prototype"]["power_factor"] = 0.5
    r["designs"]["four_sliders"]["torque_arm"]["min"] = 0.1
    rows = tb.cells(_judged(r))
    assert rows[12]["verdict"] == "not reproduced" and rows[12]["reason"].startswith("4m/M:")
    assert rows[4]["reason"].startswith("min: computed 10 vs printed 20")


def test_pct_and_range_texts():
    assert tb._pct(None) == "n/a" and tb._pct(0.12345) == "12.3" and tb._pct(0.12345, 3) == "12.345"
    assert tb._range_and_mean({"min": 0.1, "max": 0.2, "mean": 0.15, "std_error": 0.001}) == (
        "10.00-20.00 %, mean 15.00±0.10 %")
    assert tb._cell_verdict({"verdict": "v"}) == {"verdict": "v", "reason": ""}


def test_format_table_text():
    r = _result()
    r["designs"]["four_sliders"]["torque_arm"]["min"] = 0.1
    r["prototype"]["power_factor"] = 0.5
    r["prototype"]["what_it_takes"]["k_for_mean_73_at_ideal_rp"] = None
    text = tb.format_table(_judged(r))
    lines = text.splitlines()
    assert lines[0] == ("Table 1 (DeJong et al. 2016), computed: seed 7, n_samples 1000, "
                        "numpy N, scipy S")
    assert lines[1] == ""
    assert lines[2] == "{:<16} {:<15} {:<44} {:<26} {}".format(
        "design", "cell", "computed", "paper", "verdict")
    assert lines[3] == "-" * 118
    assert lines[4] == "{:<16} {:<15} {:<44} {:<26} {}".format(
        "single_pendulum", "directionality", "steered (worst reach 0, generic full 100 %)",
        "Steered", "reproduced")
    # the design's name on its first row only
    assert lines[5].startswith(" " * 17 + "torque arm")
    assert lines[7].startswith("four_sliders     directionality")
    assert lines[19] == ""
    assert lines[20] == "not reproduced:"
    assert lines[21].startswith("  four_sliders torque_arm: min: computed 10 vs printed 20")
    assert lines[22].startswith("  prototype power_factor: 4m/M: computed 0.5 vs printed 0.615")
    assert lines[23] == ""
    assert lines[24] == ("four-pendulum torque arm readings: A all orientations 50.00-75.00 %, "
                         "B motor 1 vertical 62.50-68.75 %, C radial on symmetry axes "
                         "25.00-75.00 %")
    assert lines[25] == ("engine pinocchio: 24 configs, CoM 1e-16, inertia 2e-16, e^2 3e-16; "
                         "column 50.00-62.50 %, e 0.00-100.00 %")
    assert lines[26] == "engine drake: skipped (not installed)"
    assert lines[27] == ("prototype variants (min / max / mean eccentricity %): "
                         "a 0.0/50.0/25.0; b 12.5/75.0/50.0")
    assert lines[28] == ("prototype: 20 % torque arm needs r_p = 0.1235 m; mean 73 % needs "
                         "r_p = 0.5000 m (solid sphere) or k = n/a at the ideal r_p")
    assert len(lines) == 29
    r["prototype"]["what_it_takes"]["k_for_mean_73_at_ideal_rp"] = 0.25
    assert tb.format_table(_judged(r)).endswith("or k = 0.2500 at the ideal r_p")


def test_not_reproduced_lines_name_every_failing_cell():
    r = _result()
    r["designs"]["cable_mass"]["directionality"]["verdict"] = "steered"
    r["designs"]["four_pendulums"]["eccentricity"]["mean"] = 0.5
    r["prototype"]["eccentricity"]["max"] = 0.5
    r["prototype"]["effective_torque_arm"]["max"] = 0.5
    lines = tb._not_reproduced_lines(_judged(r))
    assert lines[0] == "not reproduced:"
    assert lines[1] == "  cable_mass directionality: computed steered, printed omni"
    assert lines[2].startswith("  four_pendulums eccentricity: mean: computed 50 vs printed 84")
    assert lines[3].startswith("  prototype torque_arm: max effective: computed 50")
    assert lines[4].startswith("  prototype eccentricity: max: computed 50 vs printed 92")
    assert len(lines) == 5
    assert tb._not_reproduced_lines(_judged()) == ["not reproduced:"]


def test_meta_records_the_settings():
    m = tb._meta(PAPER, PROTOTYPE, 3, 500)
    assert m["seed"] == 3 and m["n_samples"] == 500 and type(m["seed"]) is int
    assert m["numpy"] == np.__version__ and m["scipy"] == __import__("scipy").__version__
    assert m["python"].count(".") == 2
    assert m["params"] == PAPER.as_dict() and m["prototype"] == PROTOTYPE.as_dict()
    assert m["verdict_rule"] == paper.VERDICT_RULE


@pytest.mark.parametrize("kwargs, message", [
    (dict(params="paper"), "params: 'paper' is not a RobotParams"),
    (dict(seed=-1), "seed: -1 must be a non-negative integer"),
    (dict(seed=True), "seed: True must be a non-negative integer"),
    (dict(seed=1.0), "seed: 1.0 must be a non-negative integer"),
    (dict(n_samples=0), "n_samples: 0 must be a positive integer"),
    (dict(n_samples=-3), "n_samples: -3 must be a positive integer"),
    (dict(n_samples=99), "n_samples: 99 is too few for a mean (need >= 100)"),
    (dict(prototype=None), "prototype: None is not a RobotParams"),
    (dict(n_engine=-1), "n_engine: -1 must be a non-negative integer"),
    (dict(n_engine=False), "n_engine: False must be a non-negative integer"),
])
def test_validate_messages(kwargs, message):
    args = dict(params=PAPER, seed=1, n_samples=100, prototype=PROTOTYPE, n_engine=0) | kwargs
    with pytest.raises(ParameterError) as exc:
        tb._validate(**args)
    assert str(exc.value) == message
    with pytest.raises(ParameterError) as exc:
        table1.compute_table(**kwargs)
    assert str(exc.value) == message


def test_validate_accepts_the_smallest_settings():
    tb._validate(PAPER, 0, 100, PROTOTYPE, 0)
    tb._validate(PAPER, np.int64(5), np.int32(100), PROTOTYPE, np.uint8(0))
    assert tb._non_negative_int(0) and not tb._non_negative_int(-1)
    assert not tb._non_negative_int(False) and not tb._non_negative_int(2.0)


def test_printed_values_and_rule():
    assert paper.PRINTED["four_pendulums"] == {"directionality": "Omni",
                                               "torque_arm": "<67 % (56-67 % by angle)",
                                               "eccentricity": "36-100 %, average 84 %"}
    assert paper.PRINTED["prototype"]["power_factor"] == "0.615"
    assert paper._interval(20, 5.0) == "[15, 25)"
    assert paper.VERDICT_RULE == (
        "printed integer p % reproduced by [p-0.5, p+0.5) %; 'about 20 %' by [15, 25) %; "
        "power factor 0.615 by [0.6145, 0.6155)")


# =============================================================================================
# engines
# =============================================================================================
def test_engine_checks_take_the_largest_difference():
    r = _result()
    r["designs"]["four_pendulums"]["engines"] = {
        "a": _engine_record(com=1e-15, inertia=2e-16, e2=3e-16),
        "b": _engine_record(com=1e-16, inertia=4e-15, e2=3e-16),
        "c": _engine_record(com=1e-16, inertia=2e-16, e2=5e-15),
        "d": {"skipped": "no adapter"}}
    out = table1.engine_checks(r)
    assert out == [
        {"engine": "a", "where": "four pendulums, 24 angle sets", "value": 1e-15},
        {"engine": "b", "where": "four pendulums, 24 angle sets", "value": 4e-15},
        {"engine": "c", "where": "four pendulums, 24 angle sets", "value": 5e-15},
        {"engine": "d", "where": "skipped: no adapter", "value": math.inf}]


def test_select_engines():
    assert eng.select_engines(["x", "y"]) == (("x", "y"), {})
    assert eng.select_engines(()) == ((), {})
    from crossval.engines import available_engines

    names, left_out = eng.select_engines()
    status = available_engines()
    assert set(names) == {n for n, why in status.items() if why is None}
    assert left_out == {n: why for n, why in status.items() if why is not None}
    assert "pinocchio" in names


def _moving_reference(params, alpha):
    """CoM and inertia of the four bobs alone, from the documented geometry."""
    P = np.array([BR[k] @ np.array([params.r_p * math.cos(a), params.r_p * math.sin(a), params.r_m])
                  for k, a in enumerate(alpha)])
    inertia = sum(params.m * ((p @ p) * np.eye(3) - np.outer(p, p)) for p in P)
    return P.mean(0), inertia, P


def test_engine_crosscheck_and_column_through_pinocchio():
    rng = np.random.default_rng(3)
    alphas = rng.uniform(0, 2 * np.pi, (3, 4))
    out = table1.engine_crosscheck(PROTOTYPE, alphas, ["pinocchio"])
    assert set(out) == {"pinocchio"}
    r = out["pinocchio"]
    assert r["n_configs"] == 3
    for key in ("com_max_abs_over_R", "inertia_max_abs_over_4mR2", "eccentricity_max_abs",
                "eccentricity_squared_max_abs", "eccentricity_squared_with_static_max_abs",
                "eccentricity_with_static_max_abs"):
        assert 0.0 <= r[key] <= 1e-12, key
    for a, e, es, c in zip(alphas, r["eccentricity"], r["eccentricity_with_static"],
                           r["com_moving"]):
        com, inertia, P = _moving_reference(PROTOTYPE, a)
        assert np.max(np.abs(np.array(c) - com)) <= 1e-14
        assert abs(e - _ecc_ref(P, [PROTOTYPE.m] * 4)) <= 1e-12
        assert abs(es - _ecc_ref(P, [PROTOTYPE.m] * 4, PROTOTYPE.I_s)) <= 1e-12
        assert abs(es - e) > 1e-3  # the static inertia changes it
    assert r["versions"]
    # the column: n_engine uniform sets, the two eccentricity extremes, the maximisers
    arm = {"checks": [{"direction": [0.0, 0.0, 1.0], "config": [0.1, 0.2, 0.3, 0.4]},
                      {"direction": [1.0, 0.0, 0.0], "config": None},
                      {"direction": [0.0, 1.0, 0.0], "config": [1.0, 2.0, 3.0, 4.0]}]}
    ecc = {"min_config": [0.5, 0.5, 0.5, 0.5], "max_config": [0.0, 1.0, 2.0, 3.0]}
    col = eng.engine_column(PROTOTYPE, arm, ecc, np.random.default_rng(4), 2, ["pinocchio"])
    assert set(col) == {"pinocchio"}
    p = col["pinocchio"]
    assert p["n_configs"] == 2 + 2 + 2
    assert "eccentricity" not in p and "com_moving" not in p and "eccentricity_with_static" not in p
    _, _, P = _moving_reference(PROTOTYPE, ecc["min_config"])
    assert abs(p["eccentricity_at_geometry_min_config"] - _ecc_ref(P, [1] * 4)) <= 1e-12
    _, _, P = _moving_reference(PROTOTYPE, ecc["max_config"])
    assert abs(p["eccentricity_at_geometry_max_config"] - _ecc_ref(P, [1] * 4)) <= 1e-12
    # the support c . d per R at the maximisers (the moving CoM from the engine)
    s = [_moving_reference(PROTOTYPE, [0.1, 0.2, 0.3, 0.4])[0][2] / PROTOTYPE.R,
         _moving_reference(PROTOTYPE, [1.0, 2.0, 3.0, 4.0])[0][1] / PROTOTYPE.R]
    assert np.max(np.abs(np.array(p["support_at_geometry_maximisers"]) - s)) <= 1e-14
    assert p["column"] == {"torque_arm_min": p["support_at_geometry_maximisers"][0],
                           "torque_arm_max": p["support_at_geometry_maximisers"][1],
                           "eccentricity_min": p["eccentricity_at_geometry_min_config"],
                           "eccentricity_max": p["eccentricity_at_geometry_max_config"]}


# =============================================================================================
# the command
# =============================================================================================
def _parser():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    assert cli.add_cli(sub).prog.endswith("table")
    return parser


def test_cli_arguments_and_defaults():
    parser = _parser()
    a = parser.parse_args(["table"])
    assert (a.json, a.seed, a.n_samples, a.func) == (False, 20161, 200_000, cli._cli_table)
    a = parser.parse_args(["table", "--json", "--seed", "5", "--n-samples", "300"])
    assert (a.json, a.seed, a.n_samples) == (True, 5, 300)
    with pytest.raises(SystemExit):
        parser.parse_args(["table", "--seed", "x"])
    sub = parser._subparsers._group_actions[0]
    assert sub.choices["table"].description is None
    helps = {a.dest: a.help for a in sub.choices["table"]._actions}
    assert helps["json"] == "print the full result as JSON"
    assert helps["seed"] == "seed of the Monte-Carlo samples (default %(default)s)"
    assert helps["n_samples"] == "Monte-Carlo samples per design (default %(default)s)"
    assert sub._choices_actions[0].help == "the paper's Table 1, computed and checked"
    text = sub.choices["table"].format_help()
    assert "(default 20161)" in text and "(default 200000)" in text


def test_cli_handler_prints_and_exits_on_engine_failure(monkeypatch, capsys):
    result = _judged()
    seen = []

    def compute(seed, n_samples, progress):
        seen.append((seed, n_samples))
        progress("step", 1, 2)
        return result

    monkeypatch.setattr(table1, "compute_table", compute)
    parser = _parser()
    args = parser.parse_args(["table", "--json", "--seed", "9", "--n-samples", "123"])
    # drake skipped: the cross-check fails (value inf against its bound)
    assert args.func(args) == 1
    out = capsys.readouterr()
    assert seen == [(9, 123)]
    assert json.loads(out.out)["meta"]["seed"] == 7
    assert out.out.splitlines()[1].startswith('  "')  # indented by 2
    assert not out.out.splitlines()[1].startswith('   ')
    err = out.err.splitlines()
    assert err[0] == "[##############..............] 1/2 step"
    assert err[1] == ("crossval table: engine cross-check failed for drake: inf against the bound "
                      "1e-12 (skipped: not installed)")
    assert len(err) == 2
    del result["designs"]["four_pendulums"]["engines"]["drake"]
    args = parser.parse_args(["table"])
    assert args.func(args) == 0
    out = capsys.readouterr()
    assert out.out == tb.format_table(result) + "\n"
    result["designs"]["four_pendulums"]["engines"]["pinocchio"]["com_max_abs_over_R"] = 2.5e-12
    assert args.func(args) == 1
    assert capsys.readouterr().err.splitlines()[-1] == (
        "crossval table: engine cross-check failed for pinocchio: 2.5e-12 against the bound "
        "1e-12 (four pendulums, 24 angle sets)")


def test_cli_engine_crosscheck_results():
    r = _result()
    checks = cli.engine_crosscheck(r)
    assert [(c.engine, c.passed, c.area, c.quantity) for c in checks] == [
        ("pinocchio", True, "table1", "table1_engine_crosscheck"),
        ("drake", False, "table1", "table1_engine_crosscheck")]
    assert checks[0].value == 3e-16 and checks[0].where == "four pendulums, 24 angle sets"


def test_what_it_takes_none_when_the_printed_mean_is_out_of_reach():
    # the common sample one nearly isotropic configuration of the ideal rod: its eccentricity is
    # below the printed mean 73 % at every r_p and k of the searches, so neither has a root
    frac = 4 * PROTOTYPE.m / PROTOTYPE.total_mass
    ideal = PROTOTYPE.R * math.sqrt(2 / 3)
    p_ideal = PROTOTYPE.replace(r_p=ideal)
    q = np.array(optimise.eccentricity(table1.FourPendulums(p_ideal), np.random.default_rng(0),
                                       100, n_starts=2)["min_config"])[None]
    P = _moving_reference(p_ideal, q[0])[2]
    assert _ecc_ref(P, [PROTOTYPE.m] * 4, 0.3 * PROTOTYPE.M * PROTOTYPE.R**2) < 0.1
    d = np.array([U[0] + U[1]]) / np.linalg.norm(U[0] + U[1])
    need = proto._what_it_takes(PROTOTYPE, ideal, frac, d, q)
    # the torque arm's r_p: frac r_p sqrt(2/3) / R = 20 % at the edge direction
    assert abs(need["r_p_for_torque_arm_20"] - 0.2 * PROTOTYPE.R / frac / math.sqrt(2 / 3)) <= 1e-9
    assert need["k_for_mean_73_at_ideal_rp"] is None
    assert need["r_p_for_mean_73_solid_sphere"] is None
    r = _result()
    r["prototype"]["what_it_takes"].update(need)
    assert tb.format_table(_judged(r)).endswith(
        "mean 73 % needs r_p = n/a m (solid sphere) or k = n/a at the ideal r_p")


# =============================================================================================
# designs: points, Jacobians, support functions, rest configurations
# =============================================================================================
ALL = [table1.SinglePendulum(2.0), table1.GimbalPendulum(2.0, 1.5), table1.FourSliders(2.0),
       table1.CableMass(2.0), table1.FourPendulums(PAPER), table1.FourPendulums(PROTOTYPE)]
IDS = ["single", "gimbal", "sliders", "cable", "pendulums", "prototype"]


def test_points_at_hand_configurations():
    sp = table1.SinglePendulum(2.0)
    assert sp.L == 2.0 and table1.SinglePendulum(2.0, 0.5).L == 0.5
    for q, p in (((0.0, math.pi / 2), (2, 0, 0)), ((math.pi / 2, math.pi / 2), (0, 2, 0)),
                 ((0.3, 0.0), (0, 0, -2)), ((math.pi, math.pi / 2), (-2, 0, 0))):
        assert np.max(np.abs(sp.com(np.array(q)) - p)) <= 1e-15
    g = table1.GimbalPendulum(1.0, 1.5)
    for q, p in (((math.pi / 2, 0.0), (-1.5, 0, 0)), ((0.0, math.pi / 2), (0, 1.5, 0)),
                 ((0.0, 0.0), (0, 0, -1.5))):
        assert np.max(np.abs(g.com(np.array(q)) - p)) <= 1e-15
    s = table1.FourSliders(2.0)
    assert np.max(np.abs(s.com(np.array([2.0, 0, 0, 0])) - U[0] / 2)) <= 1e-15
    assert np.max(np.abs(s.points(np.array([[1.0, 2.0, 0.0, 0.5]]))[0]
                         - np.array([1.0, 2.0, 0.0, 0.5])[:, None] * U)) <= 1e-15
    c = table1.CableMass(2.0)
    assert np.array_equal(c.com(np.array([0.1, 0.2, 0.3])), np.array([0.1, 0.2, 0.3]))
    assert c.com(np.array([[0.1, 0.2, 0.3], [1, 1, 1]])).shape == (2, 3)
    f = table1.FourPendulums(PROTOTYPE)
    assert np.array_equal(f.masses, np.full(4, PROTOTYPE.m))
    assert (f.R, f.r_m, f.r_p) == (PROTOTYPE.R, PROTOTYPE.r_m, PROTOTYPE.r_p)
    A = np.random.default_rng(1).uniform(0, 2 * np.pi, (300, 4))  # the large-sample path too
    for rows in (A[:5], A):
        pts = f.points(rows)
        for n in (0, len(rows) - 1):
            assert np.max(np.abs(pts[n] - _moving_reference(PROTOTYPE, rows[n])[2])) <= 1e-15
    com = f.com(A[0])
    assert com.shape == (3,)
    assert np.max(np.abs(com - _moving_reference(PROTOTYPE, A[0])[0])) <= 1e-15


@pytest.mark.parametrize("design", ALL, ids=IDS)
def test_jacobian_and_point_derivatives_by_finite_differences(design):
    rng = np.random.default_rng(2)
    for q in design.sample(rng, 3):
        J = design.jacobian(q)
        assert J.shape == (3, design.n_act)
        assert np.max(np.abs(J - _fd(design.com, q))) <= 1e-8
        x = np.asarray(design.to_free(q), dtype=float)
        assert np.max(np.abs(design.from_free(x) - q)) <= 1e-12  # the free coordinates round trip
        p, dp = design.free_point_derivatives(x)
        assert np.max(np.abs(p - design.points(np.atleast_2d(design.from_free(x)))[0])) <= 1e-15
        fd = _fd(lambda y: design.points(np.atleast_2d(design.from_free(y)))[0], x)
        assert np.max(np.abs(np.moveaxis(fd, -1, 0) - dp)) <= 1e-8


def test_four_pendulum_jacobian_derivative_is_the_second_derivative():
    f = table1.FourPendulums(PROTOTYPE)
    q = np.array([0.3, 1.1, 2.5, 4.0])
    fd = np.stack([_fd(f.jacobian, q)[:, k, k] for k in range(4)], 1)
    assert np.max(np.abs(f.jacobian_derivative(q) - fd)) <= 1e-8


def test_free_coordinates_hand_values():
    s = table1.FourSliders(2.0)
    assert np.array_equal(s.from_free(np.array([0.0, math.pi / 2, -math.pi / 2, 0.0])),
                          np.array([1.0, 2.0, 0.0, 1.0]))
    # outside [0, R] clipped onto the bounds
    assert np.max(np.abs(s.to_free(np.array([-1.0, 3.0, 1.0, 2.0]))
                         - [-math.pi / 2, math.pi / 2, 0.0, math.pi / 2])) <= 1e-15
    c = table1.CableMass(2.0)
    # equal weights: the centre; one weight dominant: its mount R u_i
    assert np.max(np.abs(c.from_free(np.zeros(4)))) <= 1e-15
    assert np.max(np.abs(c.from_free(np.array([0.0, 0.0, 800.0, 0.0])) - 2.0 * U[2])) <= 1e-12
    two = c.from_free(np.array([np.zeros(4), [0.0, 0.0, 800.0, 0.0]]))
    assert two.shape == (2, 3) and np.max(np.abs(two[1] - 2.0 * U[2])) <= 1e-12
    assert c.from_free(np.zeros((1, 4))).shape == (3,)
    # barycentric weights of the centre 1/4 each; of a mount 1 and (clipped) 1e-12
    assert np.max(np.abs(c.to_free(np.zeros(3)) - math.log(0.25))) <= 1e-15
    assert np.max(np.abs(c.to_free(2.0 * U[1]) - [math.log(1e-12), 0.0, math.log(1e-12),
                                                  math.log(1e-12)])) <= 1e-9
    assert np.array_equal(table1.FourPendulums(PAPER).to_free(np.ones(4)), np.ones(4))
    assert np.array_equal(table1.SinglePendulum().from_free(np.ones(2)), np.ones(2))


def test_samples_lie_in_the_actuator_ranges():
    assert table1.FourSliders().R == table1.CableMass().R == table1.SinglePendulum().R == 1.0
    assert table1.SinglePendulum().L == 1.0 and len(table1.SinglePendulum().masses) == 1
    rng = np.random.default_rng(4)
    s = table1.FourSliders(2.0).sample(rng, 4000)
    assert s.shape == (4000, 4) and s.min() >= 0 and s.max() <= 2.0 and s.max() > 1.99
    assert abs(s.mean() - 1.0) < 0.03
    a = table1.FourPendulums(PAPER).sample(rng, 4000)
    assert a.shape == (4000, 4) and a.min() >= 0 and a.max() < 2 * np.pi and a.max() > 6.2
    assert a.min() < 0.01 and abs(a.mean() - np.pi) < 0.05  # uniform on [0, 2 pi)
    c = table1.CableMass(2.0).sample(rng, 4000)
    # inside the tetrahedron of the mounts: u_i . p >= -R/3 on every face; uniform: mean 0
    assert c.shape == (4000, 3) and np.all(c @ U.T >= -2.0 / 3 - 1e-12)
    assert np.max(np.abs(c.mean(0))) < 0.03 and np.max(c @ U.T) > 1.5


@pytest.mark.parametrize("R", [1.0, 2.0])
def test_support_functions_at_the_symmetry_directions(R):
    edge = (U[0] + U[1]) / np.linalg.norm(U[0] + U[1])
    face = np.cross(U[0], U[1]) / np.linalg.norm(np.cross(U[0], U[1]))
    s, c = table1.FourSliders(R), table1.CableMass(R)
    # sliders: h = R/4 sum max(0, u_i . d): R/4 along u_1 or -u_1, R/(2 sqrt 3) at an edge,
    # R sqrt(2/3)/4 at a face normal
    assert np.max(np.abs(s.support(np.array([U[0], -U[0], 3 * edge, face]))
                         - R * np.array([0.25, 0.25, 0.5 / SQ3, math.sqrt(2 / 3) / 4]))) <= 1e-15
    # cable: R max_i u_i . d: R at a mount, R/3 opposite it
    assert np.max(np.abs(c.support(np.array([U[2], -2 * U[2], edge]))
                         - R * np.array([1.0, 1 / 3, 1 / SQ3]))) <= 1e-15
    assert np.array_equal(table1.SinglePendulum(R, 0.5).support(np.ones((5, 3))), np.full(5, 0.5))
    p = PAPER.replace(R=R, r_p=0.3 * R, r_m=0.6 * R)
    f = table1.FourPendulums(p)
    # four pendulums: 1/4 sum (r_m u_i.d + r_p |d x u_i|); sum u_i = 0 leaves the r_p terms
    assert abs(f.support(U[0])[0] - 0.3 * R * 3 * math.sqrt(8 / 9) / 4) <= 1e-15
    assert abs(f.support(-2 * U[0])[0] - 0.3 * R * 3 * math.sqrt(8 / 9) / 4) <= 1e-15
    assert abs(f.support(edge)[0] - 0.3 * R * math.sqrt(2 / 3)) <= 1e-15
    # against the definition max_q CoM . d over a dense grid of one bob's angle (the bobs move
    # independently, so the maximum is the sum of each bob's maximum)
    t = np.linspace(0, 2 * np.pi, 20_001)  # the grid's maximum is within r_p (pi/2e4)^2 / 2
    for d in np.random.default_rng(5).normal(size=(3, 3)):
        d = d / np.linalg.norm(d)
        best = sum((BR[k] @ np.stack([p.r_p * np.cos(t), p.r_p * np.sin(t), np.full_like(t, p.r_m)])
                    ).T.__matmul__(d).max() for k in range(4)) / 4
        assert 0 <= f.support(d)[0] - best <= 1e-8 * R


def test_rate_kinds_at_the_bounds():
    s = table1.FourSliders(2.0)
    assert s.rate_kinds(np.array([0.0, 2.0, 1.0, 1e-13])) == ["up", "down", "free", "up"]
    assert s.rate_kinds(np.array([2.0 - 1e-13, 3e-12, 2.0 - 3e-12, 2.0])) == [
        "down", "free", "free", "down"]
    assert table1.FourPendulums(PAPER).rate_kinds(np.zeros(4)) == ["free"] * 4
    assert table1.CableMass(2.0).rate_kinds(np.zeros(3)) == ["free"] * 3


def test_rest_configurations_put_the_com_below_the_centre():
    rng = np.random.default_rng(6)
    vs = [np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]), *dz._unit(rng.normal(size=(4, 3)))]
    for design in ALL[:1] + ALL[2:]:  # (the gimbal variant is for the hanging note only)
        for v in vs:
            configs = design.rest_configs(v, rng)
            assert 1 <= len(configs) <= 8
            for q in configs:
                c = design.com(q)
                # the CoM along v: no horizontal part, below the centre
                assert np.linalg.norm(c - (c @ v) * v) <= 1e-12 * design.R, (design.name, v)
                assert c @ v > 1e-3 * design.R
    s, c = table1.FourSliders(2.0), table1.CableMass(2.0)
    v = vs[3]
    assert np.max(np.abs(s.com(s.rest_configs(v, rng)[0]) - 2.0 * v / 12)) <= 1e-15
    assert np.max(np.abs(c.rest_configs(v, rng)[0] - 2.0 * v / 6)) <= 1e-15
    sp = table1.SinglePendulum(2.0)
    # hanging at a pole: psi is free, 8 configurations of one theta; elsewhere one
    hang = sp.rest_configs(np.array([0.0, 0.0, -1.0]), rng)
    assert len(hang) == 8 and all(q[1] == 0.0 for q in hang)
    assert len({float(q[0]) for q in hang}) == 8
    assert len(sp.rest_configs(np.array([0.0, 0.0, 1.0]), rng)) == 8
    assert len(sp.rest_configs(np.array([0.6, 0.0, -0.8]), rng)) == 1
    q = sp.rest_configs(np.array([0.0, -0.6, -0.8]), rng)[0]
    assert abs(q[0] + math.pi / 2) <= 1e-15 and abs(q[1] - math.acos(0.8)) <= 1e-15
    f = table1.FourPendulums(PAPER)
    assert 1 <= len(f.rest_configs(vs[2], rng)) <= 3
    assert table1.FourSliders().steer_family(v) is None


def test_steer_family_turns_a_full_circle_in_degrees():
    sp = table1.SinglePendulum(2.0)
    v = np.array([0.6, 0.0, -0.8])
    fam = sp.steer_family(v)
    assert len(fam) == 360
    assert all(abs(q[1] - math.acos(0.8)) <= 1e-15 for q in fam)
    psi = np.array([q[0] for q in fam])
    assert psi[0] == 0.0 and np.max(np.abs(np.diff(psi) - math.pi / 180)) <= 1e-12
    assert abs(psi[-1] - 359 * math.pi / 180) <= 1e-12
    assert all(q[1] == math.pi for q in sp.steer_family(np.array([0.0, 0.0, 1.5])))


def test_four_pendulum_rest_newton_limit():
    f = table1.FourPendulums(PAPER)
    v = np.array([0.0, 0.0, -1.0])
    W = np.stack(dz._horizontal_basis(v))
    q = f.rest_newton(W, np.array([0.1, 0.2, 0.3, 0.4]))
    assert q is not None and np.max(np.abs(W @ _moving_reference(PAPER, q)[0])) <= 1e-12
    again = f.rest_newton(W, q)
    assert np.max(np.abs(again - q)) <= 1e-13  # a fixed point
    # one step is not enough from a generic start: the limit needs several
    assert f.rest_newton(W, np.array([0.1, 0.2, 0.3, 0.4]), max_iter=1) is None
    # a rank-deficient horizontal Jacobian: no step (W J J^T W^T singular)
    assert f.rest_newton(np.zeros((2, 3)), np.zeros(4)) is None


def test_maximisers_reach_the_closed_form_support():
    rng = np.random.default_rng(7)
    for design in (table1.SinglePendulum(2.0), table1.FourSliders(2.0), table1.CableMass(2.0),
                   table1.FourPendulums(PAPER)):
        for d in dz._unit(rng.normal(size=(2, 3))):
            best, q = design.maximize_along(d, rng, 3)
            assert abs(best - design.support(d)[0]) <= 1e-9, design.name
            assert abs(design.com(np.asarray(q)) @ d - best) <= 1e-12
            if design.name == "four_sliders":
                assert np.all((q >= 0) & (q <= 2.0))
            if design.name == "cable_mass":
                assert np.all(U @ q >= -2.0 / 3 - 1e-12)


def test_orientations_and_bases():
    rng = np.random.default_rng(8)
    o = dz._test_orientations(rng, 10)
    assert o.shape == (10 + 6 + 8 + 24, 3)
    assert np.max(np.abs(np.linalg.norm(o, axis=1) - 1)) <= 1e-15
    # the Fibonacci heights 1 - (2 i + 1) / n, then +-e, +-u_i, edges and faces
    assert np.max(np.abs(o[:10, 2] - (1 - (2 * np.arange(10) + 1) / 10))) <= 1e-15
    phi = np.arctan2(o[:10, 1], o[:10, 0])
    golden = math.pi * (3 - math.sqrt(5))
    assert np.max(np.abs(np.angle(np.exp(1j * (np.diff(phi) - golden))))) <= 1e-12
    assert np.array_equal(o[10:13], np.eye(3)) and np.array_equal(o[13:16], -np.eye(3))
    assert np.array_equal(o[16:20], U) and np.array_equal(o[20:24], -U)
    e01 = (U[0] + U[1]) / np.linalg.norm(U[0] + U[1])
    f01 = np.cross(U[0], U[1]) / np.linalg.norm(np.cross(U[0], U[1]))
    assert np.max(np.abs(o[24:28] - [e01, -e01, f01, -f01])) <= 1e-15
    e23 = (U[2] + U[3]) / np.linalg.norm(U[2] + U[3])
    assert np.max(np.abs(o[-4] - e23)) <= 1e-15
    assert not np.allclose(dz._test_orientations(np.random.default_rng(9), 10)[:10], o[:10])
    for v in (np.array([1.0, 0, 0]), np.array([0.95, 0.1, math.sqrt(1 - 0.9125)]),
              np.array([0.5, 0.5, math.sqrt(0.5)]), np.array([-0.95, 0.0, math.sqrt(0.0975)]),
              np.array([0.0, 0.0, -1.0])):
        w1, w2 = dz._horizontal_basis(v)
        B = np.stack([w1, w2, v])
        assert np.max(np.abs(B @ B.T - np.eye(3))) <= 1e-15
        assert np.max(np.abs(np.cross(w1, w2) - v)) <= 1e-15  # right-handed
        # w1 = v x b / |v x b| with b = e_x unless v is near e_x (then e_y): w1 is normal to b
        b = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
        assert abs(w1 @ b) <= 1e-15
        assert np.max(np.abs(w1 - np.cross(v, b) / np.linalg.norm(np.cross(v, b)))) <= 1e-15
    V = dz._unit(np.random.default_rng(10).normal(size=(6, 3)))
    V[0] = [0.95, 0.1, math.sqrt(1 - 0.9125)]
    Bs = dz._horizontal_bases(V)
    for v, B in zip(V, Bs):
        assert np.max(np.abs(B - np.stack(dz._horizontal_basis(v)))) <= 1e-15
    x = np.array([[3.0, 4.0, 0.0], [1.0, 2.0, 2.0]])
    assert np.array_equal(dz._row_norms(x), [5.0, 3.0])
    assert np.array_equal(dz._unit(x), x / np.array([[5.0], [3.0]]))
    assert dz._unit(np.array([0.0, 2.0, 0.0])).shape == (1, 3)
    assert np.array_equal(dz._stack3(np.ones(2), np.zeros(2), 5.0),
                          [[1.0, 0.0, 5.0], [1.0, 0.0, 5.0]])


def test_make_designs():
    p = PAPER.replace(R=2.0)
    d = table1.make_designs(p)
    assert list(d) == list(table1.DESIGNS)
    assert [type(x) for x in d.values()] == [table1.SinglePendulum, table1.FourSliders,
                                            table1.CableMass, table1.FourPendulums]
    assert all(x.R == 2.0 for x in d.values()) and d["single_pendulum"].L == 2.0
    assert d["four_pendulums"].params is p
    assert [x.name for x in d.values()] == list(table1.DESIGNS)
    assert [x.n_act for x in d.values()] == [2, 4, 3, 4]


# =============================================================================================
# directionality
# =============================================================================================
def test_planar_reach_of_known_zonotopes():
    h = math.sqrt(3) / 2
    G = np.array([[1.0, 0.5], [0.0, h]])
    # a parallelogram of unit generators at 60 degrees: min support sqrt(3)/2 (edge normals)
    assert abs(table1.planar_reach(G, ["free", "free"]) - h) <= 1e-15
    assert abs(table1.planar_reach(3 * G, ["free", "free"]) - 3 * h) <= 1e-14
    # one generator one-sided: the half-zonotope misses a direction
    assert abs(table1.planar_reach(G, ["free", "down"])) <= 1e-15
    assert abs(table1.planar_reach(G, ["up", "free"])) <= 1e-15
    # +-e_x one-sided each way, e_y free: h(d) = |d_x| + |d_y| ... the segments [0, e_x] and
    # [-e_x, 0] together span [-e_x, e_x]: min support 1 on the axes
    G3 = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert abs(table1.planar_reach(G3, ["up", "down", "free"]) - 1.0) <= 1e-15
    assert table1.planar_reach(G3, ["up", "up", "free"]) == 0.0
    assert table1.planar_reach(G3, ["down", "down", "free"]) == 0.0
    # a dead column is ignored; none live: 0
    assert abs(table1.planar_reach(np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 2.0]]), ["free"] * 3)
               - 2.0) <= 1e-15
    assert table1.planar_reach(np.zeros((2, 2)), ["free"] * 2) == 0.0
    # alive above 1e-14 max(1, largest column): 1e-13 counts, 1e-15 does not
    assert abs(table1.planar_reach(np.diag([1e-13, 1e-13]), ["free"] * 2) - 1e-13) <= 1e-28
    assert table1.planar_reach(np.diag([1e-15, 1e-15]), ["free"] * 2) == 0.0
    assert table1.planar_reach(np.diag([1e3, 1e-10]), ["free"] * 2) == pytest.approx(1e-10)


def test_rest_analysis_of_the_single_pendulum():
    sp = table1.SinglePendulum(2.0)
    psi = 0.7
    v = np.array([math.cos(psi), math.sin(psi), 0.0])
    r = directionality._rest_analysis(sp, np.array([psi, math.pi / 2]), v)
    # both columns of J horizontal, orthogonal, of length L = R: a square of reach 1 (per R)
    assert r["rank"] == 2 and r["line"] is None
    assert abs(r["reach"] - 1.0) <= 1e-15 and abs(r["sigma_min"] - 1.0) <= 1e-15
    assert np.max(np.abs(np.stack(r["basis"]) - np.stack(dz._horizontal_basis(v)))) == 0.0
    hang = directionality._rest_analysis(sp, np.array([psi, 0.0]), np.array([0.0, 0.0, -1.0]))
    assert hang["rank"] == 1 and abs(hang["reach"]) <= 1e-15 and hang["sigma_min"] <= 1e-15
    # the one axis: d p / d theta = L (cos psi, sin psi, 0), as a heading in the basis, mod pi
    w1, w2 = hang["basis"]
    axis = np.array([math.cos(psi), math.sin(psi), 0.0])
    t = hang["line"]
    assert 0 <= t < math.pi
    assert abs(abs(math.cos(t) * (w1 @ axis) + math.sin(t) * (w2 @ axis)) - 1.0) <= 1e-12
    zero = directionality._rest_analysis(table1.FourSliders(), np.zeros(4), np.array([0, 0, 1.0]))
    assert zero["rank"] == 2  # sliders: J constant, rank 2 in every horizontal plane
    dead = directionality._rest_analysis(_Frozen(), np.zeros(2), np.array([0.0, 0.0, -1.0]))
    assert dead["rank"] == 0 and dead["reach"] == 0.0 and dead["line"] is None


class _Frozen(table1.SinglePendulum):
    """A pendulum whose actuators do not move its mass (J = 0)."""

    name = "frozen"

    def jacobian(self, q):
        return np.zeros((3, 2))


class _NoRest(table1.FourSliders):
    name = "no_rest"

    def rest_configs(self, v, rng):
        return []


class _Centred(table1.FourSliders):
    """Sliders sampled all at one position: the CoM at the centre."""

    def sample(self, rng, n):
        return np.full((n, 4), 0.5 * self.R)


class _FewHeadings(table1.SinglePendulum):
    """A steering actuator that turns through 3 degrees only."""

    def steer_family(self, v):
        th = math.acos(float(np.clip(-v[2], -1.0, 1.0)))
        return [np.array([math.radians(a), th]) for a in (0.0, 1.0, 2.0)]


def test_directionality_verdicts_and_records():
    rng = np.random.default_rng(11)
    sp = directionality.directionality(table1.SinglePendulum(2.0), rng, n_orient=6, n_generic=40)
    assert sp["verdict"] == "steered"
    assert sp["steering"] == {"headings_tested": 360,
                              "max_heading_gap_deg": pytest.approx(1.0, abs=1e-9)}
    assert sp["worst_orientation_best_reach"] <= 1e-9 and sp["orientations_tested"] == 6 + 38
    assert min(sp["worst_orientation_ranks"]) == 1
    assert sp["generic_rest_samples"] == 40 and sp["generic_rest_fraction_full_rank"] == 1.0
    assert sp["definition"] == ("omni iff for every resting orientation some rest configuration "
                                "has full horizontal reach (rank 2 image of the feasible actuator "
                                "rates)")
    v = np.array(sp["worst_orientation_down"])
    assert abs(abs(v[2]) - 1.0) <= 1e-12  # at a pole of the steering axis
    for design in (table1.FourSliders(2.0), table1.CableMass(2.0), table1.FourPendulums(PAPER)):
        r = directionality.directionality(design, rng, n_orient=6, n_generic=40)
        assert r["verdict"] == "omni" and r["steering"] is None, design.name
        assert r["worst_orientation_best_reach"] > 1e-3
        assert r["generic_rest_samples"] == 40 and 0 < r["generic_rest_min_sigma"]
    # the sliders' worst orientation among the tested ones: a mount down (face up) or up
    r = directionality.directionality(table1.FourSliders(2.0), rng, n_orient=0, n_generic=10)
    assert r["orientations_tested"] == 38
    with pytest.raises(CrossvalError, match="no_rest: no rest configuration found for down"):
        directionality.directionality(_NoRest(), rng, n_orient=2)


def test_classify_thresholds():
    sp = table1.SinglePendulum()
    down = np.array([0.0, 0.0, -1.0])

    def worst(reach, ranks, v=down):
        return {"v": v, "best": {"reach": reach}, "all": [{"rank": k} for k in ranks]}

    assert directionality._classify(sp, worst(2e-9, [1])) == ("omni", None)
    verdict, steer = directionality._classify(sp, worst(1e-9, [1]))
    assert verdict == "steered" and steer["headings_tested"] == 360
    assert directionality._classify(sp, worst(0.0, [0, 1])) == ("restricted", None)
    assert directionality._classify(table1.FourSliders(), worst(0.0, [1])) == ("restricted", None)
    verdict, steer = directionality._classify(_FewHeadings(), worst(0.0, [1]))
    assert verdict == "restricted" and steer["max_heading_gap_deg"] == pytest.approx(178.0)
    # a family with rank-2 members: the lines one by one
    assert directionality._family_lines(sp, sp.steer_family(np.array([0.6, 0, -0.8])),
                                        np.array([0.6, 0, -0.8])) is None
    lines = directionality._family_lines(sp, sp.steer_family(down), down)
    assert len(lines) == 360 and all(0 <= t < math.pi for t in lines)


def test_generic_rest_with_the_com_at_the_centre():
    r = directionality._generic_rest(_Centred(), np.random.default_rng(0), 5)
    assert r == {"generic_rest_fraction_full_rank": 0.0, "generic_rest_min_sigma": math.inf,
                 "generic_rest_samples": 0}
    r = directionality._generic_rest(table1.FourSliders(2.0), np.random.default_rng(0), 30)
    # interior sliders, J = U^T / 4 constant: U^T U = 4/3 1 (a tight frame), so every singular
    # value of (w1; w2) U^T / 4 is sqrt(4/3) / 4 = sqrt(1/12); per R = 2
    assert r["generic_rest_samples"] == 30 and r["generic_rest_fraction_full_rank"] == 1.0
    assert abs(r["generic_rest_min_sigma"] - math.sqrt(1 / 12) / 2.0) <= 1e-15


def _singular_rest_against_finite_differences(params, seed):
    """four_pendulum_singular_rest on ``params``: its centre-of-mass offset recomputed from its
    angles, its second singular value from a finite-difference Jacobian of the centre of mass
    projected on the plane normal to it; (the result, the singular values per R)."""
    s = table1.four_pendulum_singular_rest(params, np.random.default_rng(seed), n_starts=2)
    a = np.array(s["alpha"])
    com = _moving_reference(params, a)[0]
    assert abs(s["com_offset"] - np.linalg.norm(com) / params.R) <= 1e-15
    v = com / np.linalg.norm(com)
    P = np.eye(3) - np.outer(v, v)
    sv = np.linalg.svd(P @ _fd(lambda q: _moving_reference(params, q)[0], a), compute_uv=False)
    assert abs(sv[1] / params.R - s["min_sigma2"]) <= 1e-8
    return s, sv / params.R


def test_singular_rest_configuration_and_gimbal_note():
    s, _ = _singular_rest_against_finite_differences(PAPER, 12)
    assert s["min_sigma2"] <= 1e-6
    note = directionality.gimbal_hanging_note(2.0)
    # hanging: J = L (-e_x, e_y) columns, both horizontal, unit per L = R: reach 1
    assert note["rank"] == 2 and abs(note["reach"] - 1.0) <= 1e-15
    assert note["note"] == ("drive about the axle plus a sideways tilt is rank 2 when hanging: "
                            "omni by this definition")


def test_batched_reaches_with_one_sided_actuators():
    G = np.array([[[1.0, 0.5], [0.0, math.sqrt(3) / 2]]] * 3)
    got = directionality._planar_reaches(G, [["free", "free"], ["free", "down"], ["up", "free"]])
    assert abs(got[0] - math.sqrt(3) / 2) <= 1e-15 and max(abs(got[1]), abs(got[2])) <= 1e-15
    G3 = np.array([[[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]] * 2)
    got = directionality._planar_reaches(G3, [["up", "down", "free"], ["up", "up", "free"]])
    assert abs(got[0] - 1.0) <= 1e-15 and got[1] == 0.0
    dead = np.array([[[2.0, 0.0, 0.0], [0.0, 0.0, 2.0]]])
    assert abs(directionality._planar_reaches(dead, [["free"] * 3])[0] - 2.0) <= 1e-15


# =============================================================================================
# torque arm: ranges, circles, radial extent
# =============================================================================================
EXTREMES = {"single_pendulum": (1.0, 1.0), "four_sliders": (1 / (2 * math.sqrt(6)), 0.5 / SQ3),
            "cable_mass": (1 / 3, 1.0), "four_pendulums": (1 / SQ3, 2 / 3)}


@pytest.mark.parametrize("symmetric", [True, False])
@pytest.mark.parametrize("name", table1.DESIGNS)
def test_support_range_is_the_closed_form_range(name, symmetric):
    d = table1.make_designs(PAPER.replace(R=2.0, r_p=2.0 * PAPER.r_p, r_m=2.0 * PAPER.r_m))[name]
    d.support_extremes_at_symmetry = symmetric  # False: the Nelder-Mead search
    r = optimise.support_range(d, np.random.default_rng(13), n_starts=3)
    lo, hi = EXTREMES[name]
    assert abs(r["min"] - lo) <= 1e-9 and abs(r["max"] - hi) <= 1e-9
    for key in ("min", "max"):
        u = np.array(r[key + "_direction"])
        assert abs(np.linalg.norm(u) - 1) <= 1e-12
        assert abs(d.support(u)[0] / d.R - r[key]) <= 1e-9  # the direction gives the value


def test_support_range_symmetric_takes_the_first_of_equal_values():
    d = table1.FourSliders(2.0)
    cand = np.eye(4)[:, :3]
    out = optimise._support_range_symmetric(d, cand, np.array([2.0, 1.0, 1.0, 3.0]))
    assert out == {"min": 0.5, "min_direction": [0.0, 1.0, 0.0], "max": 1.5,
                   "max_direction": [0.0, 0.0, 0.0]}
    out = optimise._support_range_symmetric(d, cand, np.array([4.0, 1.0, 4.0, 1.0]))
    assert out["min_direction"] == [0.0, 1.0, 0.0] and out["max_direction"] == [1.0, 0.0, 0.0]


def test_sphere_direction():
    assert np.max(np.abs(optimise._sphere_dir((0.0, 1.0)) - [0, 0, 1])) <= 1e-15
    assert np.max(np.abs(optimise._sphere_dir((math.pi / 2, math.pi / 2)) - [0, 1, 0])) <= 1e-15
    assert np.max(np.abs(optimise._sphere_dir((math.pi / 2, 0.0)) - [1, 0, 0])) <= 1e-15
    assert np.max(np.abs(optimise._sphere_dir((math.pi, 0.0)) - [0, 0, -1])) <= 1e-15


def _circle_scan(design, v, n=400_001):
    w1, w2 = np.linalg.svd(np.eye(3) - np.outer(v, v) / (v @ v))[0][:, :2].T
    t = np.linspace(0, 2 * np.pi, n)
    h = design.support(np.outer(np.cos(t), w1) + np.outer(np.sin(t), w2)) / design.R
    return h.min(), h.max()


def test_support_range_on_circles():
    s, f = table1.FourSliders(2.0), table1.FourPendulums(PAPER)
    face = np.cross(U[0], U[1])
    # the circle normal to a face normal passes through u_1 - u_2 (the minimum 1/(2 sqrt 6))
    # and u_1 + u_2 (the maximum 1/(2 sqrt 3))
    r = optimise.support_range_on_circle(s, 3 * face)
    # (the bounded scalar search stops within sqrt(eps) of the kink's angle: ~1e-9 of h)
    assert abs(r["min"] - 1 / (2 * math.sqrt(6))) <= 1e-8 and abs(r["max"] - 0.5 / SQ3) <= 1e-8
    for design, v in ((s, U[0]), (f, U[0]), (f, U[1] - U[2])):
        lo, hi = _circle_scan(design, v)
        r = optimise.support_range_on_circle(design, v)
        assert lo - 1e-9 <= r["min"] <= lo and hi <= r["max"] <= hi + 1e-9
        assert set(r) == {"min", "max"}
    sr = optimise.slider_readings(s)
    assert sr["A2_two_axes_horizontal"] == optimise.support_range_on_circle(s, face)
    assert sr["B_spoke_1_vertical"] == optimise.support_range_on_circle(s, U[0])


def test_radial_extent_on_the_symmetry_axes():
    f = table1.FourPendulums(PAPER)
    rng = np.random.default_rng(14)
    # along an edge the support point is on the axis: the radial extent is the support 2/3
    assert abs(optimise.radial_extent(f, U[0] + U[1], rng, n_starts=4) - 2 / 3) <= 1e-9
    r = optimise.radial_extent(f, 5 * U[0], rng, n_starts=4)
    assert 0.3 < r < 1 / SQ3 - 0.05  # a dimple: below the support function there
    # along u_1: against a tight SLSQP written here on the documented geometry
    P = PAPER
    W = np.stack(dz._horizontal_basis(U[0]))
    best = -np.inf
    from scipy.optimize import minimize

    for q0 in np.random.default_rng(15).uniform(0, 2 * np.pi, (8, 4)):
        res = minimize(lambda q: -(_moving_reference(P, q)[0] @ U[0]), q0, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda q: W @ _moving_reference(P, q)[0]}],
                       options={"ftol": 1e-14, "maxiter": 1000})
        if np.max(np.abs(W @ _moving_reference(P, res.x)[0])) < 1e-10:
            best = max(best, -res.fun)
    assert abs(r - best / P.R) <= 1e-7


def test_radial_kkt_polish():
    f = table1.FourPendulums(PAPER)
    d = (U[0] + U[1]) / np.linalg.norm(U[0] + U[1])
    W = np.stack(dz._horizontal_basis(d))
    # from a point near the edge maximiser: converges to it (the CoM on the axis at 2/3)
    best, q = f.maximize_along(d, np.random.default_rng(16), 4)
    q = f.rest_newton(W, q) if np.max(np.abs(W @ f.com(q))) > 1e-13 else q
    polished = optimise._radial_kkt(f, d, W, q + 1e-5)
    assert polished is not None and np.max(np.abs(polished - q)) <= 1e-3
    c = _moving_reference(PAPER, polished)[0]
    assert np.max(np.abs(W @ c)) <= 1e-13 and abs(c @ d - 2 / 3) <= 1e-12
    # from far away (beyond 1e-3 of the start) or without convergence: None
    assert optimise._radial_kkt(f, d, W, q + 0.5) is None
    assert optimise._radial_kkt(f, d, W, q + 1e-5, max_iter=0) is None


def test_torque_arm_record():
    d = table1.FourSliders(2.0)
    t = optimise.torque_arm(d, np.random.default_rng(17), n_check=2, n_starts=3)
    assert len(t["checks"]) == 4
    assert abs(t["min"] - EXTREMES["four_sliders"][0]) <= 1e-12
    assert abs(t["max"] - EXTREMES["four_sliders"][1]) <= 1e-12
    assert t["checks"][0]["direction"] == pytest.approx(t["min_direction"], abs=1e-15)
    assert t["checks"][1]["direction"] == pytest.approx(t["max_direction"], abs=1e-15)
    worst = 0.0
    for ch in t["checks"]:
        u = np.array(ch["direction"])
        assert abs(np.linalg.norm(u) - 1) <= 1e-12
        assert abs(ch["closed_form"] - d.support(u)[0] / d.R) <= 1e-15
        assert abs(ch["optimised"] - d.com(np.array(ch["config"])) @ u / d.R) <= 1e-12
        worst = max(worst, abs(ch["closed_form"] - ch["optimised"]))
    assert abs(t["closed_form_vs_optimiser_max_abs"] - worst) <= 1e-15 and worst <= 1e-9


def test_four_pendulum_readings_record():
    f = table1.FourPendulums(PAPER)
    arm = {"min": 0.1, "max": 0.2}
    r = optimise.four_pendulum_readings(f, arm, np.random.default_rng(18))
    assert r["A_all_orientations"] == {"min": 0.1, "max": 0.2}
    face = np.cross(U[0], U[1])
    for key, v in (("A2_two_axes_horizontal", face), ("B_motor_axis_1_vertical", U[0])):
        lo, hi = _circle_scan(f, v)
        assert abs(r[key]["min"] - lo) <= 1e-9 and abs(r[key]["max"] - hi) <= 1e-9
    c = r["C_radial_on_symmetry_axes"]
    assert list(c) == ["motor_axis_u1", "minus_motor_axis", "edge_u1_plus_u2", "face_u1_cross_u2"]
    assert abs(c["edge_u1_plus_u2"] - 2 / 3) <= 1e-9
    assert c["motor_axis_u1"] < 1 / SQ3 - 0.05
    for key, v in (("minus_motor_axis", -U[0]), ("face_u1_cross_u2", face)):
        assert c[key] <= f.support(v)[0] / f.R + 1e-12 and c[key] > 0.3


# =============================================================================================
# eccentricity: the ratio, its derivatives, the extremes
# =============================================================================================
@pytest.mark.parametrize("design", ALL, ids=IDS)
def test_ratio_value_gradient_and_isotropy_residual(design):
    rng = np.random.default_rng(19)
    static = 0.2 * design.R**2
    r2 = optimise._ratio2(design, static)
    assert r2.analytic and r2.static == static and r2.design is design
    for q in design.sample(rng, 2):
        x = np.asarray(design.to_free(q), dtype=float)
        P = design.points(np.atleast_2d(design.from_free(x)))[0]
        e = _ecc_ref(P, design.masses, static)
        assert abs(r2(x) - (1 - e * e)) <= 1e-12
        v, g = r2.value_and_grad(x)
        r, dr = r2.ratio_and_grad(x)
        assert abs(v - (1 - e * e)) <= 1e-12 and abs(r * r - v) <= 1e-15
        assert np.max(np.abs(g - 2 * r * dr)) <= 1e-15
        assert np.max(np.abs(g - _fd(r2, x))) <= 1e-7 * max(1.0, np.max(np.abs(g)))
        assert np.max(np.abs(dr - _fd(lambda y: math.sqrt(r2(y)), x))) <= 1e-7
        res, jac = r2.deviator(x)
        # the residual: I's deviator over tr(I)/3, its off-diagonal entries weighted sqrt 2
        inertia = static * np.eye(3) + sum(m * ((p @ p) * np.eye(3) - np.outer(p, p))
                                           for m, p in zip(design.masses, P))
        t = np.trace(inertia) / 3
        dev = (inertia - t * np.eye(3)) / t
        assert abs(np.linalg.norm(res) - np.linalg.norm(dev)) <= 1e-12
        iu = np.triu_indices(3)
        w = np.where(iu[0] == iu[1], 1.0, math.sqrt(2))
        assert np.max(np.abs(res - w * dev[iu])) <= 1e-12
        assert jac.shape == (6, x.size)
        assert np.max(np.abs(jac - _fd(lambda y: r2.deviator(y)[0], x))) <= 1e-7


def test_ratio_where_the_inertia_vanishes():
    c = table1.FourSliders(2.0)
    r2 = optimise._ratio2(c, 0.0)
    x = np.full(4, -math.pi / 2)  # every slider at 0: all four masses at the centre, I = 0
    assert np.array_equal(c.from_free(x), np.zeros(4))
    assert math.isnan(r2(x))
    r, dr = r2.ratio_and_grad(x)
    assert math.isnan(r) and np.array_equal(dr, np.zeros(4))
    assert math.isnan(r2.value_and_grad(x)[0])
    # the sliders all at R/2: sum u_i u_i^T = 4/3 1, isotropic: ratio 1, residual 0
    s = optimise._ratio2(table1.FourSliders(2.0), 0.0)
    assert abs(s(np.zeros(4)) - 1.0) <= 1e-15
    assert np.max(np.abs(s.deviator(np.zeros(4))[0])) <= 1e-15


class _NoDerivatives(table1.FourSliders):
    def free_point_derivatives(self, x):
        return None


@pytest.mark.parametrize("design", [table1.FourSliders(2.0), _NoDerivatives(2.0)],
                         ids=["gradient", "nelder-mead"])
def test_extremes_of_the_sliders(design):
    r2 = optimise._ratio2(design, 0.0)
    assert r2.analytic == (type(design) is table1.FourSliders)
    starts = [design.to_free(q) for q in design.sample(np.random.default_rng(20), 2)]
    lo, q_lo = optimise._extreme(design, r2, starts, 1.0)
    hi, q_hi = optimise._extreme(design, r2, starts, -1.0)
    # equal sliders: isotropic (e = 0); one slider out alone: a single point mass (e = 1)
    assert lo <= 1e-6 and hi >= 1 - 1e-6
    assert abs(_ecc_ref(design.points(q_lo[None])[0], design.masses) - lo) <= 1e-7
    assert abs(_ecc_ref(design.points(q_hi[None])[0], design.masses) - hi) <= 1e-7
    assert q_lo.shape == (4,) and np.all((q_lo >= 0) & (q_lo <= 2.0))


def test_extreme_of_the_prototype_is_interior_and_matches_nelder_mead():
    d = table1.FourPendulums(PROTOTYPE)
    r2 = optimise._ratio2(d, PROTOTYPE.I_s)
    starts = [d.to_free(q) for q in d.sample(np.random.default_rng(21), 2)]
    hi, q = optimise._extreme(d, r2, starts, -1.0)
    ref, _ = optimise._extreme_nelder_mead(d, r2, starts, -1.0)
    assert 0.5 < hi < 0.99 and abs(hi - ref) <= 1e-7 and hi >= ref - 1e-12
    P = _moving_reference(PROTOTYPE, q)[2]
    assert abs(_ecc_ref(P, [PROTOTYPE.m] * 4, PROTOTYPE.I_s) - hi) <= 1e-12
    lo, q = optimise._extreme(d, r2, starts, 1.0)
    ref, _ = optimise._extreme_nelder_mead(d, r2, starts, 1.0)
    assert lo <= ref + 1e-9 and lo <= 1e-6


def test_eccentricity_record():
    d = table1.FourSliders(2.0)
    e = optimise.eccentricity(d, np.random.default_rng(22), 400, n_starts=4)
    assert e["n_samples"] == 400 and e["undefined_samples"] == 0
    assert e["min"] <= e["sampled_min"] and e["max"] >= e["sampled_max"]
    assert e["min"] <= 1e-6 and e["max"] >= 1 - 1e-6 and 0.5 < e["mean"] < 1.0
    for key in ("min", "max"):
        q = np.array(e[key + "_config"])
        assert abs(_ecc_ref(d.points(q[None])[0], d.masses) - e[key]) <= 1e-6
    # the samples' statistics, recomputed from the same seeded draw
    q = d.sample(np.random.default_rng(22), 400)
    ref = np.array([_ecc_ref(d.points(x[None])[0], d.masses) for x in q])
    assert abs(e["mean"] - ref.mean()) <= 1e-12
    assert abs(e["std_error"] - ref.std(ddof=1) / 20) <= 1e-12
    assert abs(e["sampled_min"] - ref.min()) <= 1e-12 and abs(e["sampled_max"] - ref.max()) <= 1e-12


def test_argsort_head_and_last_call():
    x = np.array([3.0, 1.0, 2.0, 5.0, 4.0])
    assert list(optimise._argsort_head(x, 2)) == [1, 2]
    assert list(optimise._argsort_head(x, 4)) == [1, 2, 0, 4]
    assert list(optimise._argsort_head(x, 5)) == [1, 2, 0, 4, 3]
    assert list(optimise._argsort_head(np.array([2.0, 1.0, 1.0, 0.0]), 2)) == [3, 1]
    assert list(optimise._argsort_head(np.array([2.0, 1.0, 0.0, 1.0]), 2)) == [2, 1]
    calls = []

    def fn(x):
        calls.append(x.copy())
        return x * 2, x + 1

    lc = optimise._LastCall(fn)
    a = lc(np.array([1.0, 2.0]))
    b = lc([1.0, 2.0])
    assert len(calls) == 1 and np.array_equal(a[0], b[0]) and np.array_equal(b[1], [2.0, 3.0])
    a[0][0] = 99.0  # a copy: the cached value is untouched
    assert lc(np.array([1.0, 2.0]))[0][0] == 2.0
    lc(np.array([1.0, 3.0]))
    assert len(calls) == 2
    single = optimise._LastCall(lambda x: x * 3)
    v = single(np.array([1.0]))
    v[0] = 0.0
    assert single(np.array([1.0]))[0] == 3.0


# =============================================================================================
# inertia tensors and eccentricity of tensors
# =============================================================================================
def _rotated(diag, seed=0):
    Q = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]
    return Q @ np.diag(diag) @ Q.T


def test_closed_form_eigenvalues_and_their_reliability():
    A = np.array([_rotated([1.0, 2.0, 3.0]), _rotated([2.0, 2.0, 2.0]), _rotated([1.0, 1.0, 3.0]),
                  _rotated([1.0, 3.0, 3.0]), np.diag([0.0, 4.0, 4.0]), _rotated([1.0, 1.0005, 3.0]),
                  _rotated([1.0, 1.5, 3.0]), _rotated([1.0, 1.0001, 1.0002])])
    lo, hi, ok = sampling.extreme_eigenvalues(A)
    assert abs(lo[0] - 1.0) <= 1e-14 and abs(hi[0] - 3.0) <= 1e-14
    # a degenerate larger pair: I_max to ~1e-8 only (it moves e by less than 1e-8 of that)
    assert abs(lo[4]) <= 1e-14 and abs(hi[4] - 4.0) <= 1e-7
    # reliable: distinct eigenvalues; a single point mass (pair degenerate, I_min / I_max = 0)
    # not: isotropic, a degenerate pair, a near pair (1 - |cos 3 phi| < 1e-3), nearly isotropic
    assert list(ok) == [True, False, False, False, True, False, True, False]
    assert abs(lo[6] - 1.0) <= 1e-14 and abs(hi[6] - 3.0) <= 1e-14
    # the lower triangle is read (as eigvalsh): an upper-triangle change is ignored
    B = A[0].copy()
    B[0, 2] += 5.0
    lo2, hi2, _ = sampling.extreme_eigenvalues(B[None])
    assert lo2[0] == lo[0] and hi2[0] == hi[0]
    assert list(sampling.extreme_eigenvalues(np.zeros((1, 3, 3)))[2]) == [False]


def test_eccentricity_of_tensors():
    e = table1.eccentricity_of(np.array([np.diag([1.0, 2.0, 3.0]), np.diag([0.0, 1.0, 1.0]),
                                         2.0 * np.eye(3), np.zeros((3, 3)),
                                         np.diag([3.0, 1.0, 2.0])]))
    assert abs(e[0] - math.sqrt(8 / 9)) <= 1e-15 and e[1] == 1.0 and e[2] == 0.0
    assert math.isnan(e[3]) and abs(e[4] - math.sqrt(8 / 9)) <= 1e-15
    many = np.array([_rotated([1.0, 2.0, 4.0], k) for k in range(sampling.CLOSED_FORM_MIN)]
                    + [2.0 * np.eye(3), np.zeros((3, 3)), np.diag([1.0, 2.0, 2.0]),
                       np.diag([1.0, 1.0, 3.0])])
    e = table1.eccentricity_of(many)
    assert np.max(np.abs(e[:-4] - math.sqrt(1 - 1 / 16))) <= 1e-14
    assert e[-4] == 0.0 and math.isnan(e[-3])
    # degenerate pairs, handed to LAPACK: I_min 1 and I_max 2 or 3
    assert abs(e[-2] - math.sqrt(0.75)) <= 1e-15 and abs(e[-1] - math.sqrt(8 / 9)) <= 1e-15
    assert table1.eccentricity_of(np.diag([1.0, 2.0, 3.0])).shape == (1,)
    r = sampling._eccentricity_from(np.array([1.0, 0.0, 2.0, -1.0]), np.array([2.0, 0.0, 1.0, 1.0]))
    assert abs(r[0] - math.sqrt(0.75)) <= 1e-15 and math.isnan(r[1]) and r[2] == 0.0
    assert r[3] == 0.0  # |ratio| = 1: clipped at 0


def test_inertia_tensors_of_point_masses():
    s = table1.FourSliders(2.0)
    q = np.array([[2.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    I = table1.inertia_tensors(s, q, 0.5)
    # one mass at 2 u_1 (unit mass): |p|^2 1 - p p^T = 4 (1 - u_1 u_1^T); plus 0.5 1
    assert np.max(np.abs(I[0] - (4 * (np.eye(3) - np.outer(U[0], U[0])) + 0.5 * np.eye(3)))) <= 1e-15
    # all at 1: sum (1 - u u^T) = 4 - 4/3 = 8/3 each axis
    assert np.max(np.abs(I[1] - (8 / 3 + 0.5) * np.eye(3))) <= 1e-14
    S = sampling.point_sums(s, q)
    assert np.max(np.abs(S[1] - 4 / 3 * np.eye(3))) <= 1e-15
    assert np.max(np.abs(sampling.inertia_from_sums(S, 0.5) - I)) <= 1e-15
    assert np.max(np.abs(sampling.inertia_from_sums(S) - (I - 0.5 * np.eye(3)))) <= 1e-15
    f = table1.FourPendulums(PROTOTYPE)
    A = f.sample(np.random.default_rng(23), sampling.CLOSED_FORM_MIN)
    for rows in (A[:3], A):  # the batched product and the elementwise sums
        I = table1.inertia_tensors(f, rows, 0.25)
        for n in (0, 2):
            P = _moving_reference(PROTOTYPE, rows[n])[2]
            ref = 0.25 * np.eye(3) + sum(PROTOTYPE.m * ((p @ p) * np.eye(3) - np.outer(p, p))
                                         for p in P)
            assert np.max(np.abs(I[n] - ref)) <= 1e-15
    assert table1.inertia_tensors(f, A[0]).shape == (1, 3, 3)


class _SomeAtCentre(table1.CableMass):
    """Cable-mass samples of which every third is the centre (I = 0, e undefined)."""

    def sample(self, rng, n):
        q = super().sample(rng, n)
        q[::3] = 0.0
        return q


def test_sampled_eccentricity_statistics(monkeypatch):
    d = table1.FourPendulums(PROTOTYPE)
    stats, e, q = sampling.sampled_eccentricity(d, np.random.default_rng(24), 300, 0.01)
    ref_q = d.sample(np.random.default_rng(24), 300)
    ref = np.array([_ecc_ref(_moving_reference(PROTOTYPE, a)[2], [PROTOTYPE.m] * 4, 0.01)
                    for a in ref_q])
    assert np.array_equal(q, ref_q) and np.max(np.abs(e - ref)) <= 1e-12
    assert abs(stats["mean"] - ref.mean()) <= 1e-12
    assert abs(stats["std_error"] - ref.std(ddof=1) / math.sqrt(300)) <= 1e-12
    assert stats["sampled_min"] == e.min() and stats["sampled_max"] == e.max()
    assert stats["n_samples"] == 300 and stats["undefined_samples"] == 0
    # in chunks: the same numbers
    monkeypatch.setattr(sampling, "CHUNK", 100)
    again, e2, _ = sampling.sampled_eccentricity(d, np.random.default_rng(24), 300, 0.01)
    assert np.max(np.abs(e2 - e)) <= 1e-15 and again["n_samples"] == 300
    monkeypatch.undo()
    c = _SomeAtCentre(2.0)
    stats, e, q = sampling.sampled_eccentricity(c, np.random.default_rng(25), 9)
    assert stats["undefined_samples"] == 3 and stats["n_samples"] == 6 and len(q) == len(e) == 6
    assert np.all(np.abs(e - 1.0) <= 1e-12) and np.all(np.linalg.norm(q, axis=1) > 0)
    one, _, _ = sampling.sampled_eccentricity(c, np.random.default_rng(25), 2)
    assert one["n_samples"] == 1 and one["std_error"] == 0.0
    two, e, _ = sampling.sampled_eccentricity(table1.FourPendulums(PAPER), np.random.default_rng(2), 2)
    assert two["n_samples"] == 2 and two["std_error"] == abs(e[0] - e[1]) / 2 > 0


# =============================================================================================
# the prototype
# =============================================================================================
def test_prototype_figures_closed_forms():
    p = PROTOTYPE
    pr = table1.prototype_figures(p, np.random.default_rng(26), 600)
    _ideal_rod_maximum_by_nelder_mead(pr)
    frac = 4 * p.m / (p.M + 4 * p.m)
    assert abs(pr["power_factor"] - 4 * p.m / p.M) <= 1e-15
    eff = pr["effective_torque_arm"]
    # the support function's range r_p (sqrt 2 / 2 .. sqrt(2/3)) / R, times the moving fraction
    assert abs(eff["moving_mass_fraction"] - frac) <= 1e-15
    assert abs(eff["max"] - frac * p.r_p * math.sqrt(2 / 3) / p.R) <= 1e-12
    assert abs(eff["min"] - frac * p.r_p * math.sqrt(2) / 2 / p.R) <= 1e-12
    ideal = p.R * math.sqrt(2 / 3)
    assert abs(pr["ideal_r_p"] - ideal) <= 1e-15
    w = pr["what_it_takes"]
    assert abs(w["r_p_for_torque_arm_20"] - 0.2 * p.R / frac / math.sqrt(2 / 3)) <= 1e-9
    assert pr["what_it_takes_n_samples"] == 600
    ec = pr["eccentricity"]
    assert ec["n_samples"] == 600 and ec["min"] <= 1e-6 and 0.5 < ec["max"] < 0.95
    v = pr["variants"]
    assert list(v) == ["rp_0.10_solid_sphere", "rp_0.10_thin_shell", "rp_ideal_solid_sphere",
                       "rp_ideal_thin_shell"]
    for label, r_p, kind, k in (("rp_0.10_solid_sphere", p.r_p, "solid_sphere", 0.4),
                                ("rp_0.10_thin_shell", p.r_p, "thin_shell", 2 / 3),
                                ("rp_ideal_solid_sphere", ideal, "solid_sphere", 0.4),
                                ("rp_ideal_thin_shell", ideal, "thin_shell", 2 / 3)):
        assert v[label]["r_p"] == pytest.approx(r_p, abs=1e-15)
        assert v[label]["static_inertia"] == kind and abs(v[label]["k"] - k) <= 1e-12
        assert abs(v[label]["effective_torque_arm_max"] - frac * r_p * math.sqrt(2 / 3) / p.R) <= 1e-12
        assert v[label]["n_samples"] == 600
        assert v[label]["min"] <= v[label]["mean"] <= v[label]["max"]
        assert 0 < v[label]["std_error"] < 0.02
    # a heavier static shell lowers the eccentricity; the ideal rod raises it
    assert v["rp_0.10_thin_shell"]["mean"] < v["rp_0.10_solid_sphere"]["mean"]
    assert v["rp_ideal_solid_sphere"]["mean"] > v["rp_0.10_solid_sphere"]["mean"]
    assert abs(v["rp_0.10_solid_sphere"]["mean"] - ec["mean"]) < 0.05
    assert pr["static_model"] == (f"static mass {p.M} as solid_sphere (I_s = {p.I_s:.6g}); bobs "
                                  f"{p.m} at r_p = {p.r_p}, r_m = R/sqrt(3) = {p.r_m:.6g}")
    # the mean-eccentricity searches: the printed 73 % at the r_p and the k found, by sampling
    A = np.random.default_rng(27).uniform(0, 2 * np.pi, (3000, 4))
    for r_p, k in ((w["r_p_for_mean_73_solid_sphere"], 0.4), (ideal, w["k_for_mean_73_at_ideal_rp"])):
        q = p.replace(r_p=r_p)
        I = table1.inertia_tensors(table1.FourPendulums(q), A, k * p.M * p.R**2)
        assert abs(table1.eccentricity_of(I).mean() - 0.73) < 0.02


def test_prototype_caps_its_sample_counts():
    assert proto.VARIANT_MAX_SAMPLES == 50_000 and proto.COMMON_MAX_SAMPLES == 20_000
    assert proto.TORQUE_ARM_TARGET == 0.2 and proto.MEAN_ECCENTRICITY_TARGET == 0.73


# =============================================================================================
# more edges: thresholds, scales other than R = 1, engines that do not load
# =============================================================================================
def test_printed_number_quoted_by_g_and_axis_figure_per_radius():
    c = {"label": "x", "computed": 10.0, "printed": 20.0, "interval": [15.0, 25.0], "ok": False}
    assert tb._verdict([c])["reason"] == "x: computed 10 vs printed 20 (needs [15, 25))"
    assert tb._printed_text(0.615) == "0.615" and tb._printed_text("< 100") == "< 100"
    # h(u_i) / R = 3 r_p sqrt(8/9) / (4 R): r_p = 1, R = 2 gives 35.36 %
    r = _result()
    r["designs"]["four_pendulums"]["torque_arm"]["min"] = 0.5
    D = copy.deepcopy(r["designs"])
    tb._torque_arm_verdicts(D, PAPER.replace(R=2.0, r_p=1.0))
    assert "h(u_i) = 3 r_p sqrt(8/9) / (4 R) = 35.36 %" in D["four_pendulums"]["torque_arm"][
        "result"]["reason"]


def test_basis_branch_at_exactly_0_9():
    v = np.array([0.9, 0.0, math.sqrt(1 - 0.81)])
    w1, _ = dz._horizontal_basis(v)
    assert abs(w1 @ [0.0, 1.0, 0.0]) <= 1e-15  # |v_x| = 0.9 is not below 0.9: b = e_y
    assert abs(w1 @ [1.0, 0.0, 0.0]) > 0.1
    B = dz._horizontal_bases(np.array([v, [0.5, 0.5, math.sqrt(0.5)]]))
    assert np.array_equal(B[0], np.stack(dz._horizontal_basis(v)))


def test_slider_rate_kinds_at_the_tolerance():
    s = table1.FourSliders(2.0)
    tol = 1e-12 * 2.0  # relative to R
    assert s.rate_kinds(np.array([tol, 1e-12, 2.0 - tol, 2.0 - 1e-12])) == [
        "up", "up", "down", "down"]
    assert s.rate_kinds(np.array([3e-12, 1.0, 2.0 - 3e-12, 1.5])) == ["free"] * 4


def test_slider_rest_configuration_is_inside_the_stroke():
    s = table1.FourSliders(2.0)
    for v in dz._unit(np.random.default_rng(28).normal(size=(5, 3))):
        q = s.rest_configs(v, None)[0]
        # s_i = R (1/2 + u_i . v / 4): within [R/4, 3R/4]
        assert np.all(q >= 0.5 - 1e-15) and np.all(q <= 1.5 + 1e-15)
        assert np.max(np.abs(q - 2.0 * (0.5 + 0.25 * (U @ v)))) <= 1e-15


def test_single_pendulum_rest_at_a_pole_within_rounding():
    sp = table1.SinglePendulum(2.0)
    rng = np.random.default_rng(29)
    for z in (1.0 + 2.2e-16, -(1.0 + 2.2e-16)):  # a unit vector's z rounded just beyond 1
        v = np.array([0.0, 0.0, z])
        configs = sp.rest_configs(v, rng)
        assert len(configs) == 8
        assert {float(q[1]) for q in configs} == {math.acos(max(-1.0, min(1.0, -z)))}
        fam = sp.steer_family(v)
        assert len(fam) == 360 and fam[0][1] == math.acos(max(-1.0, min(1.0, -z)))
    # the free heading at the pole: 8 uniform draws on [0, 2 pi) of the generator given
    r1, r2 = np.random.default_rng(30), np.random.default_rng(30)
    psis = [float(q[0]) for q in sp.rest_configs(np.array([0.0, 0.0, -1.0]), r1)]
    assert psis == list(r2.uniform(0, 2 * np.pi, 8))


def test_four_pendulum_rest_configs_draw_twelve_starts():
    f = table1.FourPendulums(PAPER)
    v = dz._unit(np.array([0.3, -0.5, 0.8]))[0]
    r1, r2 = np.random.default_rng(31), np.random.default_rng(31)
    configs = f.rest_configs(v, r1)
    starts = f.sample(r2, 12)
    assert r1.uniform() == r2.uniform()  # 12 starts of 4 angles drawn, no more
    W = np.stack(dz._horizontal_basis(v))
    first = next(q for q in (f.rest_newton(W, q0) for q0 in starts)
                 if q is not None and f.com(q) @ v > 1e-3 * PAPER.R)
    # a generic orientation: the first acceptable limit already has rank 2, and it is kept alone
    assert len(configs) == 1 and np.array_equal(configs[0], first)
    assert np.linalg.svd(W @ _fd(f.com, first), compute_uv=False)[1] > 1e-3


class _Headings(table1.SinglePendulum):
    """A steering actuator turned through headings ``step`` degrees apart."""

    def __init__(self, step):
        super().__init__(1.0)
        self.step = step

    def steer_family(self, v):
        th = math.acos(float(np.clip(-v[2], -1.0, 1.0)))
        return [np.array([math.radians(a), th]) for a in np.arange(0.0, 360.0, self.step)]


def test_steering_gap_threshold():
    down = np.array([0.0, 0.0, -1.0])
    worst = {"v": down, "best": {"reach": 0.0}, "all": [{"rank": 1}]}
    assert directionality._classify(_Headings(1.25), worst)[0] == "steered"
    verdict, steer = directionality._classify(_Headings(2.0), worst)
    assert verdict == "restricted" and steer == {"headings_tested": 180,
                                                 "max_heading_gap_deg": pytest.approx(2.0)}


class _FixedJacobian(table1.SinglePendulum):
    """A pendulum whose Jacobian is a given matrix (for the rank thresholds)."""

    def __init__(self, J):
        super().__init__(1.0)
        self.J = np.asarray(J, dtype=float)

    def jacobian(self, q):
        return self.J


def test_rank_thresholds_are_relative_to_the_largest_singular_value():
    v = np.array([0.0, 0.0, 1.0])
    w1, w2 = dz._horizontal_basis(v)

    def rank(s0, s1):
        J = np.outer(w1, [s0, 0.0]) + np.outer(w2, [0.0, s1])  # G = diag(s0, s1)
        return directionality._rest_analysis(_FixedJacobian(J), np.zeros(2), v)["rank"]

    assert rank(2.0, 3e-9) == 2 and rank(2.0, 1e-9) == 1  # 1e-9 s_0 = 2e-9
    assert rank(0.5, 7e-10) == 2 and rank(0.5, 4e-10) == 1  # 5e-10
    assert rank(1e-15, 1e-15) == 0 and rank(2e-14, 2e-14) == 2  # s_0 above 1e-14 counts
    fam = [np.zeros(2)] * 3
    assert directionality._family_lines(_FixedJacobian(np.zeros((3, 2))), fam, v) is None
    tiny = np.outer(w1, [1e-15, 0.0])
    assert directionality._family_lines(_FixedJacobian(tiny), fam, v) is None
    one = np.outer(w1, [2.0, 0.0]) + np.outer(w2, [0.0, 1e-9])
    assert directionality._family_lines(_FixedJacobian(one), fam, v) == [0.0] * 3
    half = np.outer(w1, [0.5, 0.0]) + np.outer(w2, [0.0, 7e-10])
    assert directionality._family_lines(_FixedJacobian(half), fam, v) is None
    sv = directionality._rest_analysis(_FixedJacobian(np.outer(w1, [2.0, 0.0])
                                                      + np.outer(w2, [0.0, 0.5])), np.zeros(2), v)
    assert sv["sigma_min"] == 0.5


def test_generic_rest_scales_with_the_radius():
    small = PAPER.replace(R=1e-6, r_p=1e-6 * PAPER.r_p, r_m=1e-6 * PAPER.r_m)
    f = table1.FourPendulums(small)
    r = directionality._generic_rest(f, np.random.default_rng(32), 20)
    big = directionality._generic_rest(table1.FourPendulums(PAPER), np.random.default_rng(32), 20)
    # the reach and sigma per R do not depend on the scale
    assert r["generic_rest_fraction_full_rank"] == big["generic_rest_fraction_full_rank"] == 1.0
    assert abs(r["generic_rest_min_sigma"] - big["generic_rest_min_sigma"]) <= 1e-9
    one = directionality._generic_rest(table1.FourSliders(2.0), np.random.default_rng(0), 1)
    assert one["generic_rest_samples"] == 1 and one["generic_rest_fraction_full_rank"] == 1.0


def _support_scan(G, kinds, n=200_001):
    """min over a dense circle of sum_k max over the feasible rate of d . g_k rate."""
    t = np.linspace(0, 2 * np.pi, n)
    x = np.stack([np.cos(t), np.sin(t)], 1) @ G
    lo = np.array([{"free": -1.0, "up": 0.0, "down": -1.0}[k] for k in kinds])
    hi = np.array([{"free": 1.0, "up": 1.0, "down": 0.0}[k] for k in kinds])
    return np.maximum(x * lo, x * hi).sum(1).min()


def test_reaches_against_a_dense_scan():
    rng = np.random.default_rng(33)
    Gs = 3.0 * rng.normal(size=(6, 2, 3))
    kinds = [["up", "down", "free"], ["up", "free", "free"], ["down", "up", "up"],
             ["free"] * 3, ["up", "up", "up"], ["down", "free", "up"]]
    batched = directionality._planar_reaches(Gs, kinds)
    # three one-sided generators at 120 degrees: every one contributes at the minimum
    tri = np.array([[math.cos(t), math.sin(t)] for t in (0, 2 * math.pi / 3, 4 * math.pi / 3)]).T
    Gs = np.concatenate([Gs, [tri, tri]])
    kinds += [["down"] * 3, ["up"] * 3]
    batched = directionality._planar_reaches(Gs, kinds)
    for G, k, b in zip(Gs, kinds, batched):
        scan = _support_scan(G, k)
        one = table1.planar_reach(G, k)
        # the minimum is at an edge normal: the scan's grid is above it by its resolution
        assert scan - 3e-4 * np.abs(G).max() <= one <= scan + 1e-12
        assert abs(b - one) <= 1e-12


def test_singular_rest_per_radius():
    s, sv = _singular_rest_against_finite_differences(PROTOTYPE, 34)
    assert s["min_sigma2"] <= 1e-6 * sv[0]


def test_gimbal_note_hangs_down():
    # hanging straight down (v = -e_z) the basis is w1 = -e_y, w2 = -e_x; the reach is 1 either
    # way, the basis records the orientation used
    note = directionality.gimbal_hanging_note(1.0)
    hang = directionality._rest_analysis(table1.GimbalPendulum(1.0), np.zeros(2),
                                         np.array([0.0, 0.0, -1.0]))
    assert note == {"rank": hang["rank"], "reach": hang["reach"], "note": note["note"]}
    assert np.array_equal(hang["basis"][0], [0.0, -1.0, 0.0])


class _OffSupport(table1.FourSliders):
    """Sliders whose closed form is off by 0.01 R (what the optimiser check must report)."""

    def support(self, d):
        return super().support(d) + 0.01 * self.R


def test_torque_arm_reports_the_closed_form_error_per_radius():
    t = optimise.torque_arm(_OffSupport(2.0), np.random.default_rng(35), n_check=1, n_starts=3)
    assert abs(t["closed_form_vs_optimiser_max_abs"] - 0.01) <= 1e-9
    assert len(t["checks"]) == 3


def test_compare_normalises_by_the_radius_and_the_mass(monkeypatch):
    from crossval.engines import get_engine

    p = PROTOTYPE
    alphas = np.random.default_rng(36).uniform(0, 2 * np.pi, (2, 4))
    d = table1.FourPendulums(p)
    I = table1.inertia_tensors(d, alphas)
    geometry = {"com": d.com(alphas) + 1e-3, "I": I + 0.02 * 4 * p.m * p.R**2,
                "e": table1.eccentricity_of(I) + 0.003,
                "e_static": table1.eccentricity_of(I + p.I_s * np.eye(3)) - 0.004}
    e = get_engine("pinocchio", p)
    try:
        r = eng._compare(e, p, alphas, geometry)
    finally:
        e.close()
    assert abs(r["com_max_abs_over_R"] - 1e-3 / p.R) <= 1e-12
    assert abs(r["inertia_max_abs_over_4mR2"] - 0.02) <= 1e-12
    assert abs(r["eccentricity_max_abs"] - 0.003) <= 1e-12
    assert abs(r["eccentricity_with_static_max_abs"] - 0.004) <= 1e-12
    e0 = table1.eccentricity_of(I)
    assert abs(r["eccentricity_squared_max_abs"]
               - np.max(np.abs(e0**2 - (e0 + 0.003) ** 2))) <= 1e-12


def test_engines_that_do_not_load_are_skipped(monkeypatch):
    import crossval.engines as engines_pkg

    reg = {**engines_pkg.registry(), "ghost": "crossval_no_such_module:Ghost"}
    monkeypatch.setattr(engines_pkg, "registry", lambda: reg)
    alphas = np.random.default_rng(37).uniform(0, 2 * np.pi, (2, 4))
    out = table1.engine_crosscheck(PAPER, alphas, ["ghost", "pinocchio"])
    assert list(out) == ["ghost", "pinocchio"]
    assert out["ghost"] == {"skipped": "ghost: cannot load crossval_no_such_module:Ghost (No "
                                       "module named 'crossval_no_such_module')"}
    assert out["pinocchio"]["n_configs"] == 2
    arm = {"checks": [{"direction": [0.0, 0.0, 1.0], "config": [0.1, 0.2, 0.3, 0.4]},
                      {"direction": [1.0, 0.0, 0.0], "config": [1.0, 2.0, 3.0, 4.0]}]}
    ecc = {"min_config": [0.5] * 4, "max_config": [0.0, 1.0, 2.0, 3.0]}
    col = eng.engine_column(PAPER, arm, ecc, np.random.default_rng(38), 1, ["ghost", "pinocchio"])
    assert "skipped" in col["ghost"] and col["pinocchio"]["n_configs"] == 5
    assert "column" in col["pinocchio"]  # the engine after a skipped one is still reduced
    names, left_out = eng.select_engines()
    assert "ghost" not in names and left_out["ghost"].startswith("ghost: cannot load")
    col = eng.engine_column(PAPER, arm, ecc, np.random.default_rng(38), 1)
    assert col["ghost"] == {"skipped": left_out["ghost"]}
    assert all(col[n]["n_configs"] == 5 for n in names)
    r = _result()
    r["designs"]["four_pendulums"]["engines"] = {"ghost": col["ghost"], "pinocchio": _engine_record()}
    assert [c["engine"] for c in table1.engine_checks(r)] == ["ghost", "pinocchio"]


def _tight_radial(params, axis, seed=39, n=8):
    """max t with t axis in the CoM set, by SLSQP (ftol 1e-14) on the documented geometry: (the
    value per R, the maximiser)."""
    from scipy.optimize import minimize

    u = axis / np.linalg.norm(axis)
    W = np.stack(dz._horizontal_basis(u))
    best = (-np.inf, None)
    for q0 in np.random.default_rng(seed).uniform(0, 2 * np.pi, (n, 4)):
        res = minimize(lambda q: -(_moving_reference(params, q)[0] @ u), q0, method="SLSQP",
                       constraints=[{"type": "eq",
                                     "fun": lambda q: W @ _moving_reference(params, q)[0]}],
                       options={"ftol": 1e-14, "maxiter": 1000})
        if np.max(np.abs(W @ _moving_reference(params, res.x)[0])) < 1e-10 and -res.fun > best[0]:
            best = (-res.fun, res.x)
    return best[0] / params.R, best[1]


def test_radial_kkt_where_the_constraint_is_active():
    # along a motor axis the radial extent is below the support function: the horizontal
    # constraint binds (a nonzero multiplier), the polish must solve the full KKT system
    f = table1.FourPendulums(PAPER)
    d = U[0]
    W = np.stack(dz._horizontal_basis(d))
    value, q0 = _tight_radial(PAPER, d)
    q = optimise._radial_kkt(f, d, W, q0 + 1e-6)
    assert q is not None
    c = _moving_reference(PAPER, q)[0]
    J = _fd(lambda a: _moving_reference(PAPER, a)[0], q)
    mu = np.linalg.lstsq((W @ J).T, J.T @ d, rcond=None)[0]
    assert np.max(np.abs(W @ c)) <= 1e-13  # feasible
    assert np.max(np.abs(J.T @ (d - W.T @ mu))) <= 1e-8  # stationary
    assert np.linalg.norm(mu) > 0.01  # the constraint is active
    assert abs(c @ d - value * PAPER.R) <= 1e-9


def test_radial_readings_against_a_tight_reference():
    f = table1.FourPendulums(PAPER)
    r = optimise.four_pendulum_readings(f, {"min": 0.0, "max": 0.0}, np.random.default_rng(40))
    c = r["C_radial_on_symmetry_axes"]
    assert abs(c["motor_axis_u1"] - _tight_radial(PAPER, U[0])[0]) <= 1e-7
    assert abs(c["minus_motor_axis"] - _tight_radial(PAPER, -U[0])[0]) <= 1e-7
    # per R: the prototype's edge direction gives its support r_p sqrt(2/3) / R
    p = table1.FourPendulums(PROTOTYPE)
    got = optimise.radial_extent(p, U[0] + U[1], np.random.default_rng(41), n_starts=3)
    assert abs(got - PROTOTYPE.r_p * math.sqrt(2 / 3) / PROTOTYPE.R) <= 1e-9


def _ideal_rod_maximum_by_nelder_mead(pr):
    """The ideal-rod, solid-sphere variant's maximum eccentricity against a Nelder-Mead search on
    the documented geometry (r_p = R sqrt(2/3), r_m = R / sqrt 3)."""
    from scipy.optimize import minimize

    p = PROTOTYPE
    ideal = p.replace(r_p=p.R * math.sqrt(2 / 3), r_m=p.R / math.sqrt(3))

    def e(a):
        return _ecc_ref(_moving_reference(ideal, a)[2], [p.m] * 4, 0.4 * p.M * p.R**2)

    A = np.random.default_rng(43).uniform(0, 2 * np.pi, (300, 4))
    es = np.array([e(a) for a in A])
    best = max(-minimize(lambda a: -e(a), A[k], method="Nelder-Mead",
                         options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000}).fun
               for k in np.argsort(-es)[:2])
    assert abs(pr["variants"]["rp_ideal_solid_sphere"]["max"] - best) <= 1e-6


class _Turned(table1.FourPendulums):
    """The four pendulums with their support function turned by a fixed generic rotation: the
    same range, with its extremes off the frame's symmetry directions (the search must find them)."""

    support_extremes_at_symmetry = False
    TURN = np.linalg.qr(np.random.default_rng(44).normal(size=(3, 3)))[0]

    def support(self, d):
        return super().support(np.atleast_2d(d) @ self.TURN)


def test_support_range_search_finds_extremes_off_the_test_directions():
    d = _Turned(PAPER)
    cand = dz._test_orientations(np.random.default_rng(45), 400)
    h = d.support(cand)
    assert h.min() > 1 / SQ3 + 1e-7 and h.max() < 2 / 3 - 1e-7  # not at a test direction
    r = optimise.support_range(d, np.random.default_rng(45), n_starts=4)
    assert abs(r["min"] - 1 / SQ3) <= 1e-9 and abs(r["max"] - 2 / 3) <= 1e-9
    for key in ("min", "max"):
        assert abs(d.support(np.array(r[key + "_direction"]))[0] - r[key]) <= 1e-12


def test_what_it_takes_roots_reach_the_printed_mean():
    p = PROTOTYPE
    frac = 4 * p.m / p.total_mass
    ideal = p.R * math.sqrt(2 / 3)
    q = np.random.default_rng(46).uniform(0, 2 * np.pi, (300, 4))
    d = np.array([U[0] + U[1]]) / np.linalg.norm(U[0] + U[1])
    need = proto._what_it_takes(p, ideal, frac, d, q)

    def mean(r_p, k):
        P = p.replace(r_p=r_p)
        return np.mean([_ecc_ref(_moving_reference(P, a)[2], [p.m] * 4, k * p.M * p.R**2)
                        for a in q])

    # the means at the roots are the printed 73 % (xtol 1e-5 in r_p, 1e-4 in k)
    assert abs(mean(need["r_p_for_mean_73_solid_sphere"], 0.4) - 0.73) <= 1e-3
    assert abs(mean(ideal, need["k_for_mean_73_at_ideal_rp"]) - 0.73) <= 1e-3
    assert 0.05 < need["r_p_for_mean_73_solid_sphere"] < ideal
    assert 0.3 < need["k_for_mean_73_at_ideal_rp"] < 1.0
