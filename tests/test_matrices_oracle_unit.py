"""The matrices family's oracle part (crossval.families.matrices.oracle) for a robot other than the
paper's: every reference and every measure's scale is the given robot's (``params``).

The expectations: the reference of a quantity is crossval.lagrangian's (ref.bias for V + G) for
that robot; the bias error is |b - b_ref| / (|b_ref| + |G_ref(q)|) with that robot's gravity
(module docstring of compare_values); a matrices JSON whose top-level ``params.name`` names
another robot is refused in one line naming the field ``params``. The prototype preset
(R = 0.165 m, SI units) differs from the paper's in every quantity, so a reference or scale
taken from the paper's robot instead is told apart.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.errors import DataFileError
from crossval.families.base import FileChecked
from crossval.families.common.submissions import FileConfiguration
from crossval.families.matrices import oracle as mo
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.grading import diagnose
from crossval.grading import reference as ref

Q1 = np.array([0.3, 1.1, -0.4, 0.05, -0.02, 0.7, -1.2, 2.0, 0.4])
QD1 = np.array([0.2, -0.1, 0.5, 0.01, 0.03, 1.5, -0.7, 0.3, 2.2])
Q2 = np.array([-0.6, 0.8, 1.3, 0.0, 0.1, -0.3, 0.9, -2.1, 1.0])
QD2 = np.array([-0.4, 0.3, 0.1, 0.02, -0.01, -1.0, 0.6, 0.9, -0.5])
CONFIGS = [FileConfiguration("c1", Q1, QD1, "row 0"), FileConfiguration("c2", Q2, QD2, "row 1")]

EXACT = {
    "mass_matrix": lambda q, qd, p: L.mass_matrix(q, p),
    "bias": lambda q, qd, p: ref.bias(q, qd, p),
    "gravity": lambda q, qd, p: L.gravity(q, p),
    "energy": lambda q, qd, p: L.energy(q, qd, p),
    "constraint": lambda q, qd, p: L.constraint_matrix(q, p),
}


@pytest.mark.parametrize("kind", list(EXACT))
def test_reference_value_is_the_given_robots(kind):
    got = mo.reference_value(kind, Q1, QD1, PROTOTYPE)
    np.testing.assert_array_equal(got, EXACT[kind](Q1, QD1, PROTOTYPE))
    assert not np.allclose(got, EXACT[kind](Q1, QD1, PAPER))


@pytest.mark.parametrize("kind", list(EXACT))
def test_matrix_check_of_the_given_robots_exact_values_passes(kind, monkeypatch):
    monkeypatch.setattr(mo, "diagnose_matrices", lambda *a, **k: "")
    values = [EXACT[kind](c.q, c.qd, PROTOTYPE) for c in CONFIGS]
    c = mo.matrix_check(kind, values, CONFIGS, params=PROTOTYPE)
    assert c.status == "pass" and c.value <= 1e-12
    assert mo.matrix_check(kind, values, CONFIGS).status == "fail"  # not the paper robot's


def test_bias_error_is_scaled_by_the_given_robots_gravity(monkeypatch):
    seen = {}
    monkeypatch.setattr(mo, "diagnose_matrices",
                        lambda kind, values, configs, err, params=PAPER: seen.update(
                            params=params) or "")
    values = [ref.bias(c.q, c.qd, PROTOTYPE) for c in CONFIGS]
    values[1] = values[1] + 0.5 * np.eye(9)[4]  # 0.5 on b[4] (y) of the second configuration
    r = ref.bias(Q2, QD2, PROTOTYPE)
    expected = 0.5 / (np.linalg.norm(r) + np.linalg.norm(L.gravity(Q2, PROTOTYPE)))
    err, k, quantity = mo.compare_values("bias", CONFIGS, values,
                                         [ref.bias(c.q, c.qd, PROTOTYPE) for c in CONFIGS],
                                         PROTOTYPE)
    assert err == pytest.approx(expected, rel=1e-12) and (k, quantity) == (1, "b[4] (y)")
    c = mo.matrix_check("bias", values, CONFIGS, params=PROTOTYPE)
    assert c.value == pytest.approx(expected, rel=1e-12)
    assert c.status == "fail" and c.quantity == "b[4] (y)" and c.where.startswith("config 'c2'")
    assert seen["params"] is PROTOTYPE


def test_diagnosis_gets_the_given_robot_and_its_measure(monkeypatch):
    seen = {}
    monkeypatch.setattr(diagnose, "diagnose_matrices",
                        lambda kind, values, configs, err_ref, **kw: seen.update(kw) or "")
    values = [ref.bias(c.q, c.qd, PROTOTYPE) + 0.5 for c in CONFIGS]
    mo.diagnose_matrices("bias", values, CONFIGS, 1.0, PROTOTYPE)
    assert seen["params"] is PROTOTYPE
    refs = [ref.bias(c.q, c.qd, PROTOTYPE) for c in CONFIGS]
    got = seen["compare"](CONFIGS, values, refs)
    assert got == mo.compare_values("bias", CONFIGS, values, refs, PROTOTYPE)[0]
    assert got != pytest.approx(mo.compare_values("bias", CONFIGS, values, refs, PAPER)[0])


class _Impl:
    def __init__(self, params):
        self.p = params

    def mass_matrix(self, q):
        return L.mass_matrix(q, self.p)

    def bias(self, q, qd):
        return ref.bias(q, qd, self.p)

    def gravity(self, q):
        return L.gravity(q, self.p)


@pytest.mark.parametrize("kind", ["mass_matrix", "bias", "gravity"])
def test_run_matrix_check_against_the_given_robot(kind):
    assert mo.run_matrix_check(_Impl(PROTOTYPE), kind, True, PROTOTYPE).status == "pass"


def test_part_run_hands_quick_and_params_on(monkeypatch):
    calls = []
    monkeypatch.setattr(mo, "run_matrix_check",
                        lambda impl, kind, quick=False, params=PAPER: calls.append(
                            (impl, kind, quick, params)) or "checked")
    assert mo.PART.run("impl", "bias", params=PROTOTYPE) == "checked"
    mo.PART.run("impl", "gravity", True)
    assert calls == [("impl", "bias", False, PROTOTYPE), ("impl", "gravity", True, PAPER)]


def test_part_check_file_hands_params_on_and_names_the_robot(monkeypatch):
    calls = []
    monkeypatch.setattr(mo, "matrices_file_checks",
                        lambda path, params=PAPER: calls.append((path, params)) or ["c"])
    assert mo.PART.check_file("matrices", "m.json", params=PROTOTYPE) == FileChecked(
        "m.json", ["c"], robot="prototype")
    assert mo.PART.check_file("matrices", "n.json") == FileChecked("n.json", ["c"],
                                                                   robot="paper")
    assert calls == [("m.json", PROTOTYPE), ("n.json", PAPER)]


# -- matrices JSON files of a robot ---------------------------------------------------------------
def _entry(name, q, qd, p):
    return {"name": name, "q": list(q), "qd": list(qd), "M": L.mass_matrix(q, p).tolist(),
            "bias": ref.bias(q, qd, p).tolist(), "gravity": L.gravity(q, p).tolist(),
            "energy": float(L.energy(q, qd, p)),
            "constraint_matrix": L.constraint_matrix(q, p).tolist()}


def _file(tmp_path, params_field, p=PROTOTYPE):
    doc = {"configurations": [_entry("c1", Q1, QD1, p), _entry("c2", Q2, QD2, p)]}
    if params_field is not None:
        doc["params"] = params_field
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def test_file_of_the_given_robot_passes_every_check(tmp_path):
    path = _file(tmp_path, {"name": "prototype", "R": 0.165})
    checks = mo.matrices_file_checks(path, params=PROTOTYPE)
    assert [(c.name, c.status) for c in checks] == [(k, "pass") for k in mo.MATRIX_CHECKS]


@pytest.mark.parametrize("params_field", [{"name": "prototype"}, {"name": "prototype", "R": 1}])
def test_file_of_another_robot_is_refused(tmp_path, params_field):
    path = _file(tmp_path, params_field)
    msg = (f"{path}: column params: the file is for robot 'prototype', checked against robot "
           "'paper' (give its parameter file: --params FILE.toml)")
    with pytest.raises(DataFileError) as exc:
        mo.read_matrices_json(path, "paper")
    assert str(exc.value) == msg
    with pytest.raises(DataFileError) as exc:
        mo.matrices_file_checks(path, params=PAPER)
    assert str(exc.value) == msg


@pytest.mark.parametrize("params_field,robot", [
    ({"name": "prototype"}, "prototype"),
    ({"name": "prototype"}, None),
    ({"R": 0.165}, "paper"),
    ("prototype", "paper"),  # not an object: names no robot
    (["prototype"], "paper"),
    (None, "paper"),
])
def test_file_naming_no_other_robot_is_read(tmp_path, params_field, robot):
    entries = mo.read_matrices_json(_file(tmp_path, params_field), robot)
    assert [e["name"] for e in entries] == ["c1", "c2"]
    np.testing.assert_array_equal(entries[1]["q"], Q2)
