"""Table 1 computed end to end once, small (100 samples, one engine), every cell's figures
against their closed forms and the record's structure against its documentation.

One test, so that under mutation testing (which runs, for each mutant, the tests that reach the
mutated function) the whole computation is judged by every check below. The printed-value
verdicts of the full-size table are in tests/test_table1.py.
"""

from __future__ import annotations

import json
import math

import numpy as np

from crossval.foundations.params import PAPER, PROTOTYPE, motor_axes
from crossval.studies import table1

U = motor_axes()
SQ3 = math.sqrt(3.0)
#: the support function's extremes over all directions (R = 1), by hand (see each design's
#: ``support``)
EXTREMES = {"single_pendulum": (1.0, 1.0), "four_sliders": (1 / (2 * math.sqrt(6)), 0.5 / SQ3),
            "cable_mass": (1 / 3, 1.0), "four_pendulums": (1 / SQ3, 2 / 3)}


def test_small_table_end_to_end():
    calls = []
    # the defaults but the sample count and the engines: seed 20161, 20 engine angle sets
    r = table1.compute_table(n_samples=100, engines=("pinocchio",),
                             progress=lambda *c: calls.append(c))
    names = list(table1.DESIGNS)
    assert calls == ([(f"Table 1: {n.replace('_', ' ')}", k, 6) for k, n in enumerate(names)]
                     + [("Table 1: engine cross-check", 4, 6), ("Table 1: prototype", 5, 6),
                        ("Table 1: done", 6, 6)])
    assert json.loads(json.dumps(r)) == r  # plain JSON types throughout
    assert r["meta"]["seed"] == 20161 and r["meta"]["n_samples"] == 100
    assert r["meta"]["params"] == PAPER.as_dict() and r["meta"]["prototype"] == PROTOTYPE.as_dict()
    D = r["designs"]
    assert list(D) == names
    for name in names:
        d = D[name]
        # directionality: the printed classes; 48 Fibonacci directions and 38 symmetry ones
        dr = d["directionality"]
        assert dr["verdict"] == ("steered" if name == "single_pendulum" else "omni"), name
        assert dr["orientations_tested"] == 86 and dr["generic_rest_samples"] == 2000
        assert dr["result"] == {"verdict": "reproduced"}
        # torque arm: the closed-form range, checked at 8 directions by the optimiser
        t = d["torque_arm"]
        lo, hi = EXTREMES[name]
        assert abs(t["min"] - lo) <= 1e-9 and abs(t["max"] - hi) <= 1e-9, name
        assert len(t["checks"]) == 8 and t["closed_form_vs_optimiser_max_abs"] <= 1e-9
        # eccentricity over 100 uniform samples and its optimised extremes
        e = d["eccentricity"]
        assert e["n_samples"] == 100 and e["undefined_samples"] == 0
        assert e["min"] <= e["sampled_min"] <= e["mean"] <= e["sampled_max"] <= e["max"]
        if name in ("single_pendulum", "cable_mass"):  # one point mass: e = 1 everywhere
            assert abs(e["min"] - 1) <= 1e-12 and abs(e["mean"] - 1) <= 1e-12
        else:  # isotropic configurations (e = 0) and collinear ones (e = 1) exist
            assert e["min"] <= 1e-6 and e["max"] >= 1 - 1e-6
    assert D["single_pendulum"]["directionality"]["steering"]["headings_tested"] == 360
    gimbal = D["single_pendulum"]["directionality"]["gimbal_variant_at_hanging_rest"]
    assert gimbal["rank"] == 2 and abs(gimbal["reach"] - 1.0) <= 1e-15
    verdicts = {(n, c): D[n][c]["result"]["verdict"] for n in names
                for c in ("torque_arm", "eccentricity")}
    assert {k for k, v in verdicts.items() if v != "reproduced"} == {
        ("four_sliders", "eccentricity"), ("four_pendulums", "torque_arm"),
        ("four_pendulums", "eccentricity")}
    assert D["cable_mass"]["eccentricity"]["at_centre"]["inertia"] == 0.0
    # the readings
    fp = D["four_pendulums"]
    rd = fp["torque_arm"]["readings"]
    assert rd["A_all_orientations"] == {"min": fp["torque_arm"]["min"],
                                        "max": fp["torque_arm"]["max"]}
    assert abs(rd["A2_two_axes_horizontal"]["min"] - 1 / SQ3) <= 1e-9
    assert abs(rd["A2_two_axes_horizontal"]["max"] - 2 / 3) <= 1e-9
    assert abs(rd["C_radial_on_symmetry_axes"]["edge_u1_plus_u2"] - 2 / 3) <= 1e-9
    sl = D["four_sliders"]["torque_arm"]["readings"]
    assert abs(sl["A2_two_axes_horizontal"]["min"] - 1 / (2 * math.sqrt(6))) <= 1e-8
    assert abs(sl["A2_two_axes_horizontal"]["max"] - 0.5 / SQ3) <= 1e-8
    assert set(sl) == {"A2_two_axes_horizontal", "B_spoke_1_vertical"}
    # the engine column: 20 uniform angle sets, the 2 eccentricity extremes, the 8 maximisers
    assert list(fp["engines"]) == ["pinocchio"]
    p = fp["engines"]["pinocchio"]
    assert p["n_configs"] == 30 and p["com_max_abs_over_R"] <= 1e-12
    assert abs(p["column"]["torque_arm_min"] - 1 / SQ3) <= 1e-9
    assert abs(p["column"]["torque_arm_max"] - 2 / 3) <= 1e-9
    assert p["column"]["eccentricity_min"] <= 1e-6 and p["column"]["eccentricity_max"] >= 1 - 1e-6
    assert len(p["support_at_geometry_maximisers"]) == 8
    s = fp["singular_rest_configuration"]
    assert s["min_sigma2"] <= 1e-6 and len(s["alpha"]) == 4 and s["com_offset"] > 1e-3
    # the prototype (100 samples: the mean's searches may have no root; the text says n/a)
    pr = r["prototype"]
    frac = 4 * PROTOTYPE.m / PROTOTYPE.total_mass
    assert abs(pr["power_factor"] - 4 * PROTOTYPE.m / PROTOTYPE.M) <= 1e-15
    assert abs(pr["effective_torque_arm"]["max"]
               - frac * PROTOTYPE.r_p * math.sqrt(2 / 3) / PROTOTYPE.R) <= 1e-12
    assert pr["what_it_takes_n_samples"] == 100 and pr["eccentricity"]["n_samples"] == 100
    assert all(v["n_samples"] == 100 for v in pr["variants"].values())
    assert pr["power_factor_result"]["verdict"] == "reproduced"
    assert pr["torque_arm_result"]["verdict"] == "reproduced"
    assert pr["eccentricity_result"]["verdict"] == "not reproduced"
    rows = table1.cells(r)
    assert len(rows) == 15
    text = table1.format_table(r)
    assert text.startswith("Table 1 (DeJong et al. 2016), computed: seed 20161, n_samples 100")
    assert "engine pinocchio: 30 configs" in text
    assert [c["engine"] for c in table1.engine_checks(r)] == ["pinocchio"]
    assert np.isfinite(table1.engine_checks(r)[0]["value"])
    # reproducible: the same seed gives the same table (no engine this time, no progress)
    again = table1.compute_table(n_samples=100, engines=())
    assert again["designs"]["four_pendulums"].pop("engines") == {}
    del r["designs"]["four_pendulums"]["engines"]
    assert again == r
