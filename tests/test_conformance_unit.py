"""Unit tests of ``crossval conformance``'s pieces on hand-built inputs: the finding's sentences,
the page's cells, rows and tables, the velocity maps, the adapters' shared mapping, the
install figures and the run's statuses and JSON entries.

The expected sentences and HTML fragments are written out here; the velocity maps are checked
against rotations built by hand (z-x'-z'' angles as products of elementary rotations, their
derivatives in closed form) and against finite differences.
"""

from __future__ import annotations

import importlib.metadata as md
import json
import math
import re

import numpy as np
import pytest

from crossval.conformance import findings, installs, maps
from tests.rotations import rx, rz

# --- the finding's sentences --------------------------------------------------------------


def _c(name, status="pass", value=1e-12, bound=1e-10, grade=None, tier=None,
       diagnosis=None, note=""):
    return {"name": name, "status": status, "value": value, "bound": bound, "grade": grade,
            "tier": tier, "diagnosis": diagnosis, "note": note}


def _rep(rep, label, checks=(), measured=None, default=False, errors=None):
    out = {"representation": rep, "label": label, "documented": rep,
           "measured": rep if measured is None else measured, "default": default,
           "checks": list(checks)}
    if errors is not None:
        out["errors"] = errors
    return out


def test_ratio_is_value_over_bound_and_zero_or_inf_on_a_zero_bound():
    assert findings.ratio({"value": 3.0, "bound": 4.0}) == 0.75
    assert findings.ratio({"value": 2.0, "bound": 0.5}) == 4.0
    assert findings.ratio({"value": 0.0, "bound": 0.0}) == 0.0
    assert findings.ratio({"value": 0.5, "bound": 0.0}) == math.inf
    assert findings.ratio({"value": -1.0, "bound": 0.0}) == 0.0
    # a bound below one is still a bound (value / bound, not 0)
    assert findings.ratio({"value": 0.2, "bound": 0.4}) == 0.5


def test_grades_are_ranked_tightest_first_with_counts_and_none_last():
    checks = [{"grade": "contact"}, {"grade": "none"}, {"grade": "exact"}, {"grade": None},
              {"grade": "contact"}, {}, {"grade": "qualitative"}]
    assert findings.grades(checks) == "exact, contact (2), qualitative, none"
    assert findings.grades([{"grade": "none"}, {"grade": "tight_contact"}]) == \
        "tight_contact, none"
    assert findings.grades([{"grade": None}]) == ""


def test_cause_is_the_first_clause_and_a_missing_diagnosis_is_named():
    assert findings.cause("mass matrix off (3e-2); then more; and more") == \
        "mass matrix off (3e-2)"
    assert findings.cause(None) == "no recognised pattern"
    assert findings.cause("") == "no recognised pattern"
    assert findings.cause("a;b; c") == "a;b"


def test_the_convention_sentence_as_documented_with_its_margin():
    one = [_rep("body", "LOCAL", default=True,
                errors={"body": 1e-15, "mixed": 0.5, "free_joint": 0.25, "inertial": 2.0})]
    assert findings.convention_sentence(one) == (
        "Velocity representation measured as documented: body (LOCAL, default); every other "
        "velocity map misses the reference M by 25% or more.")
    two = [_rep("mixed", "A", default=True), _rep("body", "B")]
    assert findings.convention_sentence(two) == (
        "Velocity representation measured as documented in each of its 2: mixed (A, default), "
        "body (B).")
    # errors of None: no margin
    assert findings.convention_sentence([_rep("mixed", "M", errors=None)]) == \
        "Velocity representation measured as documented: mixed (M)."


def test_the_convention_sentence_names_each_mismatch_and_its_closest_map():
    reps = [_rep("mixed", "A", default=True, errors={"mixed": 0.0, "body": 0.3}),
            _rep("body", "B", measured="none",
                 errors={"free_joint": 0.5, "mixed": 0.0123, "body": 0.7}),
            _rep("inertial", "C", measured="mixed", errors={})]
    assert findings.convention_sentence(reps) == (
        "Velocity representation: B is documented as body but measured as none (closest: "
        "mixed, M off by 0.012); C is documented as inertial but measured as mixed.")


def test_the_agree_sentence_names_the_passes_and_the_closest_to_its_bound():
    assert findings.agree_sentence([_rep("body", "L", [_c("bias", "fail")])]) == \
        "No check agrees with the reference."
    one = [_rep("body", "L", [_c("mass_matrix", value=1e-12), _c("bias", value=5e-11),
                              _c("gravity", "fail", value=1.0)])]
    assert findings.agree_sentence(one) == (
        "Agrees with the reference: mass_matrix, bias (2 of 3 checks; closest to its bound: "
        "bias, 5e-11 against 1e-10).")
    # two representations: a check passes only if it passes in both; trajectories graded
    two = [_rep("mixed", "A", [_c("mass_matrix", value=2e-11),
                               _c("trajectory:roll", value=0.2, bound=1.0, grade="contact"),
                               _c("energy", value=1e-12)]),
           _rep("body", "B", [_c("mass_matrix", value=1e-12),
                              _c("trajectory:roll", value=0.1, bound=1.0, grade="contact"),
                              _c("energy", "fail", value=1.0),
                              _c("trajectory:turn", value=3e-3, bound=1e-2, grade="exact")])]
    assert findings.agree_sentence(two) == (
        "Agrees with the reference in every representation: mass_matrix, trajectory:roll, "
        "trajectory:turn (3 of 4 checks; closest to its bound: trajectory:turn, 0.003 "
        "against 1e-02; trajectories graded exact, contact (2)).")


def test_the_differ_sentences_group_by_cause_without_its_figures():
    reps = [_rep("mixed", "A", [
                _c("bias", "fail", value=1e-6, diagnosis="the map's derivative (1e-6); x"),
                _c("energy", "fail", value=3e-8, diagnosis="the map's derivative (3e-8)"),
                _c("trajectory:roll", "fail", value=5.0, bound=1.0, grade="qualitative",
                   tier="exact", diagnosis="contact slips"),
                _c("gravity", "fail", value=2e-9, diagnosis=None),
                _c("constraint", "fail", value=1e-9, diagnosis="slip (2) at the contact"),
                _c("bias:w", "fail", value=3e-9, diagnosis="slip at the contact")]),
            _rep("body", "B", [
                _c("bias", "fail", value=4e-6, diagnosis="the map's derivative (4e-6)")])]
    assert findings.differ_sentences(reps) == [
        "Differs: bias, energy (body, mixed) fail (worst 4e-06 > 1e-10); likely cause: the "
        "map's derivative (4e-6).",
        "Differs: trajectory:roll (mixed) fails at tier exact (worst 5 > 1e+00, graded "
        "qualitative); likely cause: contact slips.",
        "Differs: gravity (mixed) fails (worst 2e-09 > 1e-10); likely cause: no recognised "
        "pattern.",
        "Differs: constraint, bias:w (mixed) fail (worst 3e-09 > 1e-10); likely cause: slip "
        "at the contact."]
    # one representation: no representation named
    assert findings.differ_sentences([_rep("body", "L", [_c("bias", "fail", value=1e-3,
                                                            diagnosis="x (1); y")])]) == [
        "Differs: bias fails (worst 0.001 > 1e-10); likely cause: x (1)."]


def test_the_finding_of_a_library_not_run_and_of_one_that_ran():
    assert findings.finding({"status": "not installed", "install": 'pip install "x==1"'}) == \
        ['Not installed here: pip install "x==1".']
    assert findings.finding({"status": "error", "error": "RuntimeError: boom"}) == \
        ["The adapter raised: RuntimeError: boom."]
    doc = {"status": "ran", "can": ["matrices", "known"],
           "representations": [_rep("body", "L", [
               _c("mass_matrix"), _c("known:drop", "skip", note="n/a"),
               _c("constraint", "skip"), _c("bias", "fail", value=1.0, diagnosis="d")],
               errors={"body": 0.0, "mixed": 0.5})]}
    assert findings.finding(doc, ("its gravity is float32", "a note ending in a dot.")) == [
        "Velocity representation measured as documented: body (L); every other velocity map "
        "misses the reference M by 50% or more.",
        "Agrees with the reference: mass_matrix (1 of 4 checks; closest to its bound: "
        "mass_matrix, 1e-12 against 1e-10).",
        "Differs: bias fails (worst 1 > 1e-10); likely cause: d.",
        "Skipped: constraint, known:drop.",
        "Not offered by the adapter: simulate, closed loop.",
        "Its gravity is float32.",
        "A note ending in a dot."]
    doc["can"] = ["matrices", "simulate", "known", "closed_loop"]
    assert findings.finding(doc)[-1] == "Skipped: constraint, known:drop."


# --- the velocity maps --------------------------------------------------------------------

#: A configuration off gimbal lock, a velocity, and a shell radius (any: the maps take it).
Q = np.array([0.7, 1.1, -0.4, 0.3, -0.8, 0.2, -0.5, 0.9, 0.1])
QD = np.array([0.3, -0.6, 0.9, 0.5, -0.2, 1.1, -0.7, 0.4, 0.8])
RADIUS = 0.37


def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _rotation_and_rate(q, qd):
    """W_R_B = Rz(phi) Rx(theta) Rz(psi) and its time derivative (d Rz(a)/da = Rz(a) [e_z]x)."""
    ez, ex = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    A, B, C = rz(q[0]), rx(q[1]), rz(q[2])
    R = A @ B @ C
    R_dot = (A @ _hat(ez) @ B @ C * qd[0] + A @ B @ _hat(ex) @ C * qd[1]
             + A @ B @ C @ _hat(ez) * qd[2])
    return R, R_dot


def _nu(rep, q, qd, R_shell=RADIUS):
    """The floating-base velocity [v, omega, alpha_d] of ``rep`` (the maps' table) at (q, qd)."""
    R, R_dot = _rotation_and_rate(q, qd)
    skew = R.T @ R_dot
    B_w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    W_w = R @ B_w
    p, p_dot = np.array([q[3], q[4], R_shell]), np.array([qd[3], qd[4], 0.0])
    v, w = {"free_joint": (p_dot, B_w), "mixed": (p_dot, W_w), "body": (R.T @ p_dot, B_w),
            "inertial": (p_dot + np.cross(p, W_w), W_w)}[rep]
    return np.concatenate([v, w, qd[5:]])


def _T(rep, q, R_shell=RADIUS):
    return np.column_stack([_nu(rep, q, e, R_shell) for e in np.eye(9)])


@pytest.mark.parametrize("rep", maps.REPRESENTATIONS)
def test_the_velocity_map_is_the_representations_velocity(rep):
    T = maps.velocity_map(rep, list(Q), RADIUS)
    assert T.shape == (10, 9)
    np.testing.assert_allclose(T, _T(rep, Q), atol=1e-13)
    np.testing.assert_allclose(T @ QD, _nu(rep, Q, QD), atol=1e-13)


@pytest.mark.parametrize("rep", maps.REPRESENTATIONS)
def test_the_velocity_maps_derivative_is_its_rate_along_qd(rep):
    h = 1e-6
    fd = (_T(rep, Q + h * QD) - _T(rep, Q - h * QD)) / (2 * h)
    Td = maps.velocity_map_dot(rep, list(Q), list(QD), RADIUS)
    assert Td.shape == (10, 9)
    np.testing.assert_allclose(Td, fd, atol=1e-8)
    assert np.max(np.abs(Td)) > 0.1


def test_an_unknown_representation_is_named_with_the_known_ones():
    msg = "unknown representation 'world'; known: free_joint, mixed, body, inertial"
    with pytest.raises(ValueError, match=msg):
        maps.velocity_map("world", Q, RADIUS)
    with pytest.raises(ValueError, match=msg):
        maps.velocity_map_dot("world", Q, QD, RADIUS)


def test_the_base_pose_is_the_rotation_and_the_centre_at_height_R():
    H = maps.base_pose([int(x) for x in (1, 2, 3, 4, 5, 0, 0, 0, 0)], 0.5)
    want = np.eye(4)
    want[:3, :3] = rz(1.0) @ rx(2.0) @ rz(3.0)
    want[:3, 3] = [4.0, 5.0, 0.5]
    assert H.shape == (4, 4) and H.dtype == float
    np.testing.assert_allclose(H, want, atol=1e-15)


def _spd(n, seed):
    a = np.random.default_rng(seed).normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


@pytest.mark.parametrize("rep", ["mixed", "inertial"])
def test_to_paper_maps_m_bias_and_gravity(rep):
    rng = np.random.default_rng(3)
    M_lib, h_lib, g_lib = _spd(10, 1), rng.normal(size=10), rng.normal(size=10)
    T = _T(rep, Q)
    h = 1e-6
    Td = (_T(rep, Q + h * QD) - _T(rep, Q - h * QD)) / (2 * h)
    M, b, G = maps.to_paper(rep, Q, QD, RADIUS, M_lib, h_lib, g_lib)
    np.testing.assert_allclose(M, T.T @ M_lib @ T, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(G, T.T @ g_lib, atol=1e-12)
    np.testing.assert_allclose(b, T.T @ (M_lib @ Td @ QD + h_lib), atol=1e-7)
    M2, b2, G2 = maps.to_paper(rep, Q, None, RADIUS, M_lib, h_lib, g_lib)
    np.testing.assert_allclose(M2, M, atol=0)
    assert b2 is None
    np.testing.assert_allclose(G2, G, atol=0)
    M3, b3, G3 = maps.to_paper(rep, Q, QD, RADIUS, M_lib, None, None)
    assert b3 is None and G3 is None
    np.testing.assert_allclose(M3, M, atol=0)


def test_a_frame_twist_is_turned_into_world_velocities():
    H = np.eye(4)
    H[:3, :3] = rz(math.pi / 2)
    H[:3, 3] = [1.0, 2.0, 3.0]
    J = np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    Jp, Jw = maps.frame_twist_to_world("mixed", H, J)
    np.testing.assert_allclose(Jp, J[:3], atol=0)
    np.testing.assert_allclose(Jw, J[3:], atol=0)
    # body: both rotated into the world (Rz(90 deg): x -> y, y -> -x)
    Jp, Jw = maps.frame_twist_to_world("body", H, J)
    np.testing.assert_allclose(Jp, [[0.0, -2.0], [1.0, 0.0], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(Jw, [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]], atol=1e-15)
    # inertial: v = p_dot + p x omega, so p_dot = v - p x omega; p x e_z = (2, -1, 0)
    Jp, Jw = maps.frame_twist_to_world("inertial", H, J)
    np.testing.assert_allclose(Jp, [[-1.0, 0.0], [1.0, 2.0], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(Jw, J[3:], atol=0)
    for rep in ("free_joint", "world"):
        with pytest.raises(ValueError, match=f"frame twists in '{rep}' are not converted; "
                                             "known: mixed, body, inertial"):
            maps.frame_twist_to_world(rep, H, J)


def test_the_contact_rows_are_the_lowest_points_velocity():
    # omega x (0, 0, -R): e_x -> (0, R, 0), e_y -> (-R, 0, 0), e_z -> 0
    R = 0.25
    rows = maps.contact_rows(np.zeros((3, 3)), np.eye(3), R)
    np.testing.assert_allclose(rows, [[0.0, -R, 0.0], [R, 0.0, 0.0], [0.0, 0.0, 0.0]], atol=0)
    rows = maps.contact_rows(np.eye(3), np.zeros((3, 3)), R)
    np.testing.assert_allclose(rows, np.eye(3), atol=0)


# --- the adapters' shared mapping (base.FloatingBaseAdapter) -------------------------------


class _Library:
    """A floating-base library of fixed matrices: M_lib, h_lib = C nu, g_lib, contact rows K,
    energy w . nu; it rejects a non-float alpha as a compiled binding would, and records what
    it was given."""

    M_lib, C = _spd(10, 5), np.random.default_rng(6).normal(size=(10, 10))
    g_lib, K = np.random.default_rng(7).normal(size=10), np.random.default_rng(8).normal(size=(3, 10))
    w = np.random.default_rng(9).normal(size=10)

    def _given(self, H, alpha, nu=None):
        assert alpha.dtype == np.float64, alpha.dtype
        self.seen = (H, alpha, nu)

    def library_terms(self, H, alpha, nu):
        self._given(H, alpha, nu)
        return self.M_lib, None if nu is None else self.C @ nu, self.g_lib

    def library_energy(self, H, alpha, nu):
        self._given(H, alpha, nu)
        return self.w @ nu

    def library_contact_rows(self, H, alpha):
        self._given(H, alpha)
        return self.K


def _adapter(rep="inertial", **kw):
    from crossval.conformance.base import FloatingBaseAdapter
    from crossval.foundations.params import PAPER

    class Adapter(_Library, FloatingBaseAdapter):
        representation = rep

    return Adapter(PAPER, **kw), PAPER.R


def _pose(q, R):
    H = np.eye(4)
    H[:3, :3], H[:3, 3] = _rotation_and_rate(q, QD)[0], [q[3], q[4], R]
    return H


def test_the_adapter_maps_the_librarys_terms_with_its_representations_map():
    a, R = _adapter()
    assert a.mapped_as == "inertial" and a.tdot is True
    T = _T("inertial", Q, R)
    h = 1e-6
    Td = (_T("inertial", Q + h * QD, R) - _T("inertial", Q - h * QD, R)) / (2 * h)
    L = _Library
    np.testing.assert_allclose(a.mass_matrix(Q), T.T @ L.M_lib @ T, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.gravity(Q), T.T @ L.g_lib, atol=1e-12)
    np.testing.assert_allclose(a.bias(Q, QD), T.T @ (L.C @ T @ QD + L.M_lib @ Td @ QD),
                               atol=1e-7)
    H, alpha, nu = a.seen
    np.testing.assert_allclose(H, _pose(Q, R), atol=1e-14)
    np.testing.assert_allclose(alpha, Q[5:], atol=0)
    np.testing.assert_allclose(nu, T @ QD, atol=1e-13)
    np.testing.assert_allclose(a.constraint_matrix(Q), L.K[:2] @ T, atol=1e-12)
    assert a.energy(Q, QD) == pytest.approx(L.w @ T @ QD, abs=1e-12)
    # without the Tdot term (the planted mistake) and mapped as another representation
    b, _ = _adapter(tdot=False)
    np.testing.assert_allclose(b.bias(Q, QD), T.T @ L.C @ T @ QD, atol=1e-12)
    c, _ = _adapter(mapped_as="body")
    assert c.mapped_as == "body"
    Tb = _T("body", Q, R)
    np.testing.assert_allclose(c.mass_matrix(Q), Tb.T @ L.M_lib @ Tb, rtol=1e-12, atol=1e-12)
    assert c.energy(Q, QD) == pytest.approx(L.w @ Tb @ QD, abs=1e-12)


def test_the_adapter_passes_float_angles_for_an_integer_configuration():
    a, R = _adapter()
    q, qd = [0, 1, 2, 1, -1, 1, 0, 2, -1], [1, 0, -1, 2, 1, 0, 1, 1, 0]
    T = _T("inertial", np.array(q, float), R)
    np.testing.assert_allclose(a.mass_matrix(q), T.T @ _Library.M_lib @ T, rtol=1e-12,
                               atol=1e-12)
    assert a.bias(q, qd).shape == (9,)
    assert a.constraint_matrix(q).shape == (2, 9)
    assert a.energy(q, qd) == pytest.approx(_Library.w @ T @ np.array(qd, float), abs=1e-12)


def test_the_base_adapter_leaves_the_library_terms_to_its_subclass():
    from crossval.conformance.base import FloatingBaseAdapter

    a = FloatingBaseAdapter()
    assert a.representation == "mixed" == a.mapped_as and a.tdot is True
    H = np.eye(4)
    for call in (lambda: a.library_terms(H, np.zeros(4), None),
                 lambda: a.library_energy(H, np.zeros(4), np.zeros(10)),
                 lambda: a.library_contact_rows(H, np.zeros(4))):
        with pytest.raises(NotImplementedError):
            call()


# --- the install figures --------------------------------------------------------------------


def test_crossvals_requirements_are_followed_past_extras_and_markers(monkeypatch):
    graph = {"crossval": ['numpy>=1.26', 'adam-robotics==0.5.0; extra == "conformance"',
                          "Jinja2[i18n] (>=3)", "not-installed", "scipy ; python_version > '3'"],
             "jinja2": ['Babel>=2.7; extra == "i18n"', "MarkupSafe>=2.0"],
             "numpy": None, "scipy": ["numpy<3,>=1.23"], "markupsafe": []}

    def requires(name):
        if name not in graph:
            raise md.PackageNotFoundError(name)
        return graph[name]

    monkeypatch.setattr(installs.md, "requires", requires)
    assert installs.crossval_requirements() == {"numpy", "jinja2", "not-installed", "scipy",
                                                "markupsafe"}


def _dist_info(target, name, version, sizes):
    info = target / f"{name}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    rows = []
    for k, n in enumerate(sizes):
        f = target / name / f"f{k}.bin"
        f.parent.mkdir(exist_ok=True)
        f.write_bytes(b"\0" * n)
        rows.append(f"{name}/f{k}.bin,sha256=x,{n}")
    rows += [f"{name}/gone.py,,", ""]
    (info / "RECORD").write_text("\n".join(rows) + "\n")


def test_measure_installs_into_a_fresh_folder_and_sums_the_records(monkeypatch):
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    calls = []

    def run(command, check):
        calls.append((command, check))
        target = Path(command[command.index("--target") + 1])
        assert target.is_dir() and not any(target.iterdir())
        assert target.name.startswith("crossval-install-")
        # sizes by a byte either side of a rounding boundary: 1.349999 MB, 2.650001 MB
        _dist_info(target, "Zlib_Thing", "2.0", [1_300_000, 49_999])
        _dist_info(target, "numpy", "2.4.6", [2_650_001])

    clock = iter([100.0, 112.34])
    monkeypatch.setattr(installs.subprocess, "run", run)
    monkeypatch.setattr(installs, "time", SimpleNamespace(perf_counter=lambda: next(clock)))
    monkeypatch.setattr(installs, "crossval_requirements", lambda: {"numpy", "scipy"})
    got = installs.measure("zlib-thing==2.0")
    (command, check), = calls
    # the fresh folder goes whatever removing it says (best effort)
    real_rmtree = installs.shutil.rmtree

    def rmtree(path, ignore_errors=False):
        real_rmtree(path)
        if not ignore_errors:
            raise OSError("cannot remove")

    monkeypatch.setattr(installs.shutil, "rmtree", rmtree)
    clock = iter([0.0, 1.0])
    assert installs.measure("zlib-thing==2.0")["seconds"] == 1.0
    assert check is True
    assert command[:6] == [sys.executable, "-m", "pip", "install", "--quiet", "--target"]
    assert command[7:] == ["zlib-thing==2.0"]
    assert not Path(command[6]).exists()
    assert got == {"spec": "zlib-thing==2.0", "command": "pip install --target DIR zlib-thing==2.0",
                   "seconds": 12.3, "size_mb": 4.0, "beyond_crossval_mb": 1.3,
                   "brings": [{"name": "Zlib_Thing", "version": "2.0", "size_mb": 1.3,
                               "crossval_requires": False},
                              {"name": "numpy", "version": "2.4.6", "size_mb": 2.7,
                               "crossval_requires": True}]}


def test_main_records_each_measurement_with_its_machine(monkeypatch, tmp_path, capsys):
    import datetime as dt
    import platform
    import sys

    path = tmp_path / "installs.json"
    path.write_text(json.dumps({"budget": {"seconds": 1.0, "size_mb": 1.0},
                                "libraries": {"old": {"spec": "old==1"}}}))
    entry = {"seconds": 3.5, "size_mb": 10.25, "beyond_crossval_mb": 4.5}
    monkeypatch.setattr(installs, "INSTALLS", path)
    monkeypatch.setattr(installs, "load", lambda: json.loads(path.read_text()))
    monkeypatch.setattr(installs, "measure", lambda spec: {"spec": spec, **entry})
    monkeypatch.setattr(sys, "argv", ["installs", "lib-a==1.0"])
    monkeypatch.setattr(installs.os, "getloadavg", lambda: (1.5, 2.5, 3.5))
    assert installs.main() == 0
    assert capsys.readouterr().out == \
        "lib-a==1.0: 3.5 s, 10.25 MB (4.5 MB beyond crossval's own requirements)\n"
    assert installs.main(["lib-b==2"]) == 0
    text = path.read_text()
    assert text.endswith("}\n") and text.startswith('{\n "budget": {\n  "seconds": 120.0')
    doc = json.loads(text)
    assert doc["budget"] == {"seconds": 120.0, "size_mb": 350.0}
    assert doc["libraries"] == {"old": {"spec": "old==1"}, "lib-a": {"spec": "lib-a==1.0", **entry},
                                "lib-b": {"spec": "lib-b==2", **entry}}
    on = doc["measured_on"]
    assert set(on) == {"date", "python", "platform", "pip", "load_average"}
    assert on["date"] == dt.date.today().isoformat()
    assert on["python"] == platform.python_version() and on["pip"] == md.version("pip")
    assert on["platform"] == platform.platform() and on["load_average"] == 1.5


def test_load_reads_the_figures_or_says_what_is_wrong(tmp_path):
    from crossval.errors import DataFileError

    assert installs.load(tmp_path / "absent.json") == {
        "budget": {"seconds": 120.0, "size_mb": 350.0}, "libraries": {}}
    bad = tmp_path / "bad.json"
    bad.write_text('{"budget":\n oops}')
    with pytest.raises(DataFileError, match=r"bad\.json: not JSON \(Expecting value, line 2\)"):
        installs.load(bad)


def test_the_install_table_is_the_figures_with_their_provenance():
    doc = {"budget": {"seconds": 120.0, "size_mb": 350.0},
           "measured_on": {"date": "2030-01-02", "python": "3.12.1", "pip": "24.0",
                           "platform": "Linux-x", "load_average": 1.26},
           "libraries": {
               "Lib_A": {"spec": "Lib_A==1", "seconds": 17.5, "size_mb": 93.7,
                         "beyond_crossval_mb": 22.3,
                         "brings": [{"name": "lib-a", "version": "1", "size_mb": 22.3,
                                     "crossval_requires": False},
                                    {"name": "numpy", "version": "2", "size_mb": 71.4,
                                     "crossval_requires": True},
                                    {"name": "tiny", "version": "0.1", "size_mb": 0.5,
                                     "crossval_requires": False}]},
               "heavy": {"spec": "heavy==3", "seconds": 200.0, "size_mb": 400.0,
                         "beyond_crossval_mb": 400.0,
                         "brings": [{"name": "heavy", "version": "3", "size_mb": 400.0,
                                     "crossval_requires": False}]}}}
    assert installs.install_table(doc) == (
        "Measured 2030-01-02 (Python 3.12.1, pip 24.0, Linux-x, load average 1.3); CI budget "
        "120 s and 350 MB beyond crossval's own requirements:\n\n"
        "| distribution | install time | size | beyond crossval | in CI | brings |\n"
        "|---|---|---|---|---|---|\n"
        "| Lib_A==1 | 17.5 s | 93.7 MB | 22.3 MB | yes | numpy 2 (71.4 MB, crossval has it), "
        "tiny 0.1 (0.5 MB) |\n"
        "| heavy==3 | 200 s | 400 MB | 400 MB | no (the marked test) | nothing else |\n")
    # the budget the table states is the one its "in CI" column uses
    doc["budget"] = {"seconds": 300.0, "size_mb": 500.0}
    assert "| 400 MB | yes | nothing else |" in installs.install_table(doc)
    bare = {"budget": {"seconds": 1.0, "size_mb": 2.5}, "libraries": {}}
    assert installs.install_table(bare) == (
        "Measured ? (Python ?, pip ?, ?); CI budget 1 s and 2.5 MB beyond crossval's own "
        "requirements:\n\n| distribution | install time | size | beyond crossval | in CI | "
        "brings |\n|---|---|---|---|---|---|\n")


# --- the page: cells, rows, tables ------------------------------------------------------------

LONG = "x" * 290 + "0123456789abcdef"


def _entries():
    """A library that ran (two representations), one not installed with a recorded result,
    one whose adapter raised."""
    ran = {"library": "LibA", "distribution": "lib-a", "version": "1.0",
           "version_measured": "1.0", "status": "ran", "install": 'pip install "lib-a==1.0"',
           "install_cost": {"seconds": 17.46, "beyond_crossval_mb": 22.34, "size_mb": 93.71},
           "ci": True, "error": "", "finding": ["F1.", "F2."],
           "representations": [
               _rep("mixed", "MIXED", [_c("mass_matrix"),
                                       _c("trajectory:roll", "fail", 0.5, 1e-2, grade="contact",
                                          diagnosis="slip")]),
               _rep("body", "BODY", [_c("mass_matrix", value=2e-12),
                                     _c("bias", "skip", value=0.0, bound=1e-10,
                                        note="no bias")], measured="none")]}
    missing = {"library": "LibB", "distribution": "lib-b", "version": None,
               "version_measured": "2.0", "status": "not installed",
               "install": 'pip install "lib-b==2.0"', "install_cost": None, "ci": False,
               "error": "", "finding": ['Not installed here: pip install "lib-b==2.0".'],
               "representations": [],
               "last_measured": {"library": "LibB", "version": "1.9", "status": "ran",
                                 "created": "2030-05-06T07:08:09+00:00",
                                 "finding": ["Old1.", "Old2."],
                                 "representations": [
                                     _rep("body", "LOCAL", [
                                         _c("mass_matrix", value=3e-12),
                                         _c("known:drop", value=1e-5, bound=1e-4,
                                            grade="exact")])]}}
    raised = {"library": "LibC", "distribution": "lib-c", "version": "3",
              "version_measured": "3", "status": "error", "install": 'pip install "lib-c==3"',
              "install_cost": None, "ci": None, "error": "RuntimeError: x",
              "finding": ["The adapter raised: RuntimeError: x."], "representations": []}
    return [ran, missing, raised]


COLUMNS = [{"name": "mass_matrix", "group": "matrices", "short": "mass_matrix"},
           {"name": "bias", "group": "matrices", "short": "bias"},
           {"name": "trajectory:roll", "group": "trajectories (scenario)", "short": "roll"},
           {"name": "known:drop", "group": "known answers", "short": "drop"}]
NA = {"cls": "na", "text": "-", "bound": "", "grade": "", "href": "", "title": ""}


def test_the_check_groups_and_the_columns_in_group_order():
    from crossval.conformance import page

    assert page.group_of("trajectory:roll") == ("trajectories (scenario)", "roll")
    assert page.group_of("known:drop") == ("known answers", "drop")
    assert page.group_of("closed_loop:line:gyro") == ("closed loop", "line:gyro")
    assert page.group_of("bias") == ("matrices", "bias")
    assert page.columns(_entries()) == COLUMNS
    loop = {"status": "ran", "representations": [_rep("mixed", "M", [
        _c("closed_loop:line:path"), _c("known:a"), _c("energy"), _c("trajectory:x")]),
        _rep("body", "B", [_c("energy"), _c("bias")])]}
    assert [c["name"] for c in page.columns([loop])] == [
        "energy", "bias", "trajectory:x", "known:a", "closed_loop:line:path"]


def test_a_cell_shows_value_bound_grade_and_links_a_failure():
    from crossval.conformance import page

    assert page.cell(None, "a") == NA
    assert page.cell(_c("bias", "skip", note="why"), "a") == {
        "cls": "near", "text": "skip", "bound": "", "grade": "", "href": "", "title": "why"}
    assert page.cell(_c("bias", value=2.5e-11), "a") == {
        "cls": "pass", "text": "2.50e-11", "bound": "<= 1e-10", "grade": "", "href": "",
        "title": ""}
    assert page.cell(_c("trajectory:roll", "fail", 0.25, 3e-2, grade="none",
                        diagnosis="slip; more"), "l1-x") == {
        "cls": "fail", "text": "0.25", "bound": "> 3e-02", "grade": "none", "href": "#l1-x",
        "title": "slip; more"}
    assert page.cell(_c("bias", "fail", diagnosis=None), "a")["title"] == \
        "no recognised pattern"
    assert page.cell(_c("bias", "fail", diagnosis=LONG), "a")["title"] == LONG[:300]
    assert page.cause_title(_c("bias", "pass", diagnosis="d")) == ""
    assert page.cause_title(_c("bias", "skip", diagnosis="d")) == ""


def test_the_anchor_keeps_letters_digits_dash_and_underscore():
    from crossval.conformance import page

    assert page._anchor(2, "body", "Known:Drop two_b-1") == "l2-body-Known-Drop-two_b-1"


def test_the_matrix_rows_per_representation_and_per_library_not_run():
    from crossval.conformance import page

    rows = page.matrix_rows(_entries(), COLUMNS)
    mass = {"cls": "pass", "bound": "<= 1e-10", "grade": "", "href": "", "title": ""}
    assert rows == [
        {"library": "LibA", "status": "ran", "span": False, "recorded": False, "version": "1.0",
         "date": "", "representation": "mixed", "label": "MIXED", "measured": "mixed",
         "as_documented": True,
         "cells": [{**mass, "text": "1.00e-12"}, NA,
                   {"cls": "fail", "text": "0.5", "bound": "> 1e-02", "grade": "contact",
                    "href": "#l0-mixed-trajectory-roll", "title": "slip"}, NA]},
        {"library": "LibA", "status": "ran", "span": False, "recorded": False, "version": "1.0",
         "date": "", "representation": "body", "label": "BODY", "measured": "none",
         "as_documented": False,
         "cells": [{**mass, "text": "2.00e-12"},
                   {"cls": "near", "text": "skip", "bound": "", "grade": "", "href": "",
                    "title": "no bias"}, NA, NA]},
        {"library": "LibB", "status": "not installed", "span": True,
         "text": 'not installed: pip install "lib-b==2.0"; its last measured result (1.9, '
                 '2030-05-06) below'},
        {"library": "LibB", "status": "not installed", "span": False, "recorded": True,
         "version": "1.9", "date": "2030-05-06", "representation": "body", "label": "LOCAL",
         "measured": "body", "as_documented": True,
         "cells": [{**mass, "text": "3.00e-12"}, NA, NA,
                   {"cls": "pass", "text": "1.00e-05", "bound": "<= 1e-04", "grade": "exact",
                    "href": "", "title": ""}]},
        {"library": "LibC", "status": "error", "span": True, "text": "error: RuntimeError: x"}]
    bare = dict(_entries()[1], last_measured=None)
    assert page.matrix_rows([bare], COLUMNS) == [
        {"library": "LibB", "status": "not installed", "span": True,
         "text": 'not installed: pip install "lib-b==2.0"'}]


def test_the_summary_rows_per_library():
    from crossval.conformance import page

    assert page.summary_rows(_entries()) == [
        {"library": "LibA", "distribution": "lib-a", "version": "1.0", "status": "ran",
         "install": 'pip install "lib-a==1.0"',
         "cost": "17.5 s, 22.3 MB beyond crossval (93.7 MB in all)", "ci": "yes",
         "conventions": [("MIXED", "mixed", "mixed"), ("BODY", "body", "none")],
         "finding": ["F1.", "F2."]},
        {"library": "LibB", "distribution": "lib-b", "version": "not installed (2.0 measured)",
         "status": "not installed", "install": 'pip install "lib-b==2.0"',
         "cost": "not measured", "ci": "no: too heavy, run by the marked test",
         "conventions": [("LOCAL", "body", "body")],
         "finding": ['Not installed here: pip install "lib-b==2.0".',
                     "Last measured (1.9, 2030-05-06): Old1. Old2."]},
        {"library": "LibC", "distribution": "lib-c", "version": "3", "status": "error",
         "install": 'pip install "lib-c==3"', "cost": "not measured", "ci": "-",
         "conventions": [], "finding": ["The adapter raised: RuntimeError: x."]}]


def test_a_commit_is_cut_to_twelve_digits():
    from crossval.conformance import page

    full = "0123456789abcdef0123456789abcdef01234567"
    assert page.short_commit(full) == "0123456789ab"
    assert page.short_commit(full + " + uncommitted changes") == \
        "0123456789ab + uncommitted changes"
    assert page.short_commit("not a checkout") == "not a checkout"
    assert page.short_commit(None) == ""


def _doc(entries=None, **kw):
    return {"format": "crossval-conformance-matrix", "created": "2030-05-06T07:08:09+00:00",
            "quick": True, "tier": "exact", "commit": "0123456789abcdef0123456789abcdef01234567",
            "versions": {"crossval": "0.9", "python": "3.12", "numpy": "2.0"},
            "machine": {"platform": "Linux-x", "cpu_count": 2},
            "install_budget": {"seconds": 120.0, "size_mb": 350.0},
            "libraries": _entries() if entries is None else entries, **kw}


def _trajectory_only():
    return {"library": "LibD", "version": "0.1", "status": "ran", "representations": [
        _rep("free_joint", "FJ", [_c("trajectory:roll", value=1e-3, bound=1e-2,
                                     grade="exact")])]}


def test_the_markdown_tables_of_the_readmes():
    from crossval.conformance import page

    ran, missing, raised = _entries()
    doc = _doc([ran, _trajectory_only(), missing, raised])
    head = ("Measured 2030-05-06 (quick checks, tier exact; crossval 0.9, commit 0123456789ab; "
            "Linux-x, 2 CPUs):")
    assert page.markdown_table(doc) == "\n".join([
        head, "",
        "| library | version | representation | measured | mass_matrix | bias | "
        "trajectories (scenario) |",
        "|---|---|---|---|---|---|---|",
        "| LibA | 1.0 | `MIXED` | mixed | 1.00e-12 | - | 0 of 1 pass, graded contact, worst "
        "0.5 |",
        "| LibA | 1.0 | `BODY` | none | 2.00e-12 | 0 (skip) | - |",
        "| LibD | 0.1 | `FJ` | free_joint | - | - | 1 of 1 pass, graded exact, worst 0.001 |",
        ""])
    assert page.summary_table(doc) == "\n".join([
        head, "",
        "| library | version | measured | matrix checks | trajectories (scenario) |",
        "|---|---|---|---|---|",
        "| LibA | 1.0 | mixed, none | 2 of 3 pass, worst 2.00e-12 | 0 of 1 pass, graded "
        "contact, worst 0.5 |",
        "| LibD | 0.1 | free_joint | 0 of 0 pass, worst nan | 1 of 1 pass, graded exact, worst "
        "0.001 |",
        ""])
    full = _doc([ran], quick=False, commit=None)
    assert page.markdown_table(full).split("\n")[0] == (
        "Measured 2030-05-06 (full checks, tier exact; crossval 0.9; Linux-x, 2 CPUs):")


def test_a_group_cell_counts_the_passes_of_all_and_the_worst_of_those_run():
    from crossval.conformance import page

    assert page._group_summary([]) == "-"
    assert page._group_summary([_c("known:a", "skip"), _c("known:b", "skip")]) == \
        "0 of 2 pass"
    assert page._group_summary([_c("known:a", value=2e-5, grade="exact"),
                                _c("known:b", "skip", value=9.0),
                                _c("known:c", "fail", value=3e-3, grade="none")]) == \
        "1 of 3 pass, graded exact, none, worst 0.003"


def test_fill_readme_replaces_each_block_over_several_lines(monkeypatch):
    from crossval.conformance import page

    monkeypatch.setattr(page, "readme_blocks", lambda: {"a": "NEW\n", "b": "B\n"})
    text = "x\n<!-- a -->\nold 1\nold 2\n<!-- /a -->\ny\n<!-- b -->\n<!-- /b -->\n"
    assert page.fill_readme(text) == "x\n<!-- a -->\nNEW\n<!-- /a -->\ny\n<!-- b -->\nB\n<!-- /b -->\n"


def test_the_page_inlines_the_main_reports_css():
    from pathlib import Path

    from crossval.conformance import page

    main = (Path(page.__file__).parents[1] / "report" / "templates" / "report.html.j2").read_text()
    start = main.index("<style>") + len("<style>")
    css = main[start:main.index("</style>", start)]
    assert "\n" in css.strip() and page._main_css() == css


def test_the_page_shows_the_rows_cells_and_groups():
    import jinja2

    from crossval.conformance import page

    html = page.build_html(_doc(), [])
    for fragment in (
            "<title>crossval conformance: outside libraries</title>",
            "<h1>crossval conformance: outside libraries</h1>",
            "crossval 0.9 (commit <code>0123456789ab</code>), Python 3.12, numpy 2.0; Linux-x, "
            "2 CPUs; 2030-05-06T07:08:09+00:00.",
            '<th colspan="2">matrices</th><th colspan="1">trajectories (scenario)</th><th '
            'colspan="1">known answers</th></tr>',
            '<td class="fail" title="slip"><a href="#l0-mixed-trajectory-roll">0.5</a><br>'
            "<small>&gt; 1e-02</small><br><small>grade contact</small></td>",
            '<td colspan="5">not installed: pip install &#34;lib-b==2.0&#34;; its last measured '
            "result (1.9, 2030-05-06) below</td>",
            '<tr class="recorded"><td><b>LibB</b> 1.9<br><small>last measured 2030-05-06'
            "</small></td>",
            "<li>Last measured (1.9, 2030-05-06): Old1. Old2.</li>",
            # block tags keep their line ends (trim_blocks off)
            "</tr>\n\n</table>", '<p id="no-failures">No check failed.</p>\n\n</section>'):
        assert fragment in html, fragment
    assert page._main_css() in html
    assert "(commit" not in page.build_html(_doc(commit=None), [])
    # text is escaped; a field the template needs and the document lacks is an error
    odd = _doc()
    odd["libraries"][0]["library"] = "Lib<A>"
    html = page.build_html(odd, [])
    assert "<b>Lib&lt;A&gt;</b>" in html and "Lib<A>" not in html
    del odd["versions"]["numpy"]
    with pytest.raises(jinja2.UndefinedError):
        page.build_html(odd, [])


def test_write_puts_the_page_and_the_json_side_by_side(tmp_path):
    from crossval.conformance import page

    doc = _doc()
    path = page.write(doc, [], tmp_path / "out")
    assert path == tmp_path / "out" / "index.html"
    assert path.read_text().startswith("<!DOCTYPE html>")
    text = (tmp_path / "out" / "conformance.json").read_text()
    assert text.startswith('{\n "format": "crossval-conformance-matrix",\n "created": ')
    assert text.endswith("\n}\n") and json.loads(text) == doc
    bad = _doc()
    bad["libraries"][0]["representations"][0]["checks"][0]["value"] = float("nan")
    with pytest.raises(ValueError):
        page.write(bad, [], tmp_path / "bad")
    assert not (tmp_path / "bad" / "conformance.json").exists()
    assert not (tmp_path / "bad" / "index.html").exists()


def test_each_failure_is_diagnosed_under_its_anchor_with_its_figure(monkeypatch):
    from types import SimpleNamespace

    from markupsafe import Markup

    from crossval.conformance import page
    from crossval.grading.verdict import OracleCheck

    drawn = []

    def figure(profile, title):
        drawn.append(profile)
        return f"<svg>{title}</svg>"

    monkeypatch.setattr(page.page_parts, "error_figure", figure)

    def result(impl, rep, checks):
        return SimpleNamespace(offers=[SimpleNamespace(
            offer=SimpleNamespace(representation=rep),
            report=SimpleNamespace(implementation=impl, checks=checks))])

    profile = {"grade": "none"}
    results = [result("A (mixed)", "mixed", [OracleCheck("mass_matrix", "pass", 1e-12, 1e-10)]),
               result("B (body)", "body", [
                   OracleCheck("bias", "fail", 1.0, 1e-10, diagnosis="d"),
                   OracleCheck("energy", "skip", note="n"),
                   OracleCheck("trajectory:roll", "fail", 2.0, 1e-2,
                               details={"profile": profile})])]
    got = page.failures(results)
    assert [(f["id"], f["name"], f["implementation"]) for f in got] == [
        ("l1-body-bias", "bias", "B (body)"),
        ("l1-body-trajectory-roll", "trajectory:roll", "B (body)")]
    assert got[0]["svg"] is None
    assert got[1]["svg"] == Markup("<svg>B (body): trajectory:roll</svg>")
    assert isinstance(got[1]["svg"], Markup) and drawn == [profile]
    html = page.build_html(_doc(), results)
    assert '<div class="diagnosis" id="l1-body-bias">' in html
    assert "<svg>B (body): trajectory:roll</svg>" in html and "no-failures" not in html


# --- the run: check names, measured representation, statuses, JSON entries ----------------

MATRIX_NAMES = ["mass_matrix", "bias", "gravity", "energy", "constraint"]


def _lib(name="Lib", can=("matrices",), offers=None, distribution="crossval-no-such-dist",
         notes=()):
    from crossval.conformance.libraries import Library, Offer

    offers = offers or (Offer("_Adapter", "body", "LOCAL", True),)
    return Library(name, distribution, "1.0", "tests.test_conformance_unit", tuple(offers),
                   can=tuple(can), notes=tuple(notes))


class _Adapter:
    """An adapter class as the registry builds it: ``cls(representation=..., **kwargs)``."""

    def __init__(self, representation, **kwargs):
        self.representation, self.kwargs = representation, kwargs


def test_the_checks_a_librarys_capabilities_bring():
    from crossval.conformance.run import check_names
    from crossval.oracle import check_names as every

    names = every(None)
    traj = [n for n in names if n.startswith("trajectory:")]
    known = [n for n in names if n.startswith("known:")]
    deriv = [n for n in names if n.startswith("derivatives:")]
    assert traj and known and deriv
    assert check_names(_lib(), True) == MATRIX_NAMES
    assert check_names(_lib(), False) == MATRIX_NAMES
    full = _lib(can=("matrices", "simulate", "known", "derivatives"))
    assert check_names(full, True) == MATRIX_NAMES + traj + known + deriv
    assert check_names(full, False) == MATRIX_NAMES
    assert check_names(_lib(can=("simulate",)), True) == traj
    assert check_names(_lib(can=("known",)), True) == known
    assert check_names(_lib(can=("simulate",)), True, [traj[1][len("trajectory:"):]]) == \
        [traj[1]]


def _planted(rep, params, *, nan=False, float32=False):
    """An impl whose M_lib maps to the Lagrangian's M with ``rep``'s velocity map (built by
    hand here): M_lib = P^T M P with P the left inverse of T."""
    from crossval import lagrangian
    from crossval.foundations import conventions as cv

    class Impl:
        def library_terms(self, H, alpha, nu):
            assert nu is None and H[2, 3] == params.R and alpha.shape == (4,)
            q = np.concatenate([cv.matrix_to_euler_zxz(H[:3, :3]), H[:2, 3], alpha])
            P = np.linalg.pinv(_T(rep, q, params.R))
            M = P.T @ lagrangian.mass_matrix(q, params) @ P
            if nan:
                M[0, 0] = np.nan
            if float32:
                M = M.astype(np.float32)
            return M, None, None

    return Impl()


def _errors(rep, params, n=4, seed=20161):
    """The worst relative M error of each candidate map for the impl planted with ``rep``."""
    from crossval import lagrangian
    from crossval.foundations.sampling import random_configurations

    impl, out = _planted(rep, params), dict.fromkeys(maps.REPRESENTATIONS, 0.0)
    for q, _ in random_configurations(n, seed):
        M_lib = impl.library_terms(maps.base_pose(q, params.R), q[5:], None)[0]
        M_ref = lagrangian.mass_matrix(q, params)
        for cand in out:
            T = _T(cand, q, params.R)
            out[cand] = max(out[cand], np.max(np.abs(T.T @ M_lib @ T - M_ref)) / np.max(np.abs(M_ref)))
    return out


def _heavier():
    import dataclasses

    from crossval.foundations.params import PAPER

    return dataclasses.replace(PAPER, name="heavier", R=PAPER.R * 1.3, m=PAPER.m * 2.0)


def test_the_measured_representation_is_the_one_within_the_m_bound():
    from crossval.conformance.run import measure_representation

    params = _heavier()
    got = measure_representation(_planted("inertial", params), params)
    assert set(got) == {"measured", "precision", "errors", "bound", "configurations"}
    assert (got["measured"], got["precision"], got["bound"], got["configurations"]) == \
        ("inertial", "float64", 1e-10, 4)
    want = _errors("inertial", params)
    assert got["errors"]["inertial"] < 1e-12 and min(want.values()) < 1e-12
    for rep in ("free_joint", "mixed", "body"):
        assert got["errors"][rep] == pytest.approx(want[rep], rel=1e-6) and want[rep] > 1e-3
    assert measure_representation(_planted("body", params), params, n=2)["configurations"] == 2


def test_a_float32_library_is_named_to_its_rounding_and_none_when_nothing_fits():
    from crossval.conformance.run import measure_representation
    from crossval.foundations.params import PAPER

    got = measure_representation(_planted("mixed", PAPER, float32=True), PAPER)
    assert (got["measured"], got["precision"]) == ("mixed", "float32")
    assert 1e-10 < got["errors"]["mixed"] <= 1e-5
    got = measure_representation(_planted("mixed", PAPER, nan=True), PAPER)
    assert (got["measured"], got["precision"]) == ("none", "none")
    assert got["errors"] == dict.fromkeys(maps.REPRESENTATIONS, math.inf)
    assert measure_representation(object(), PAPER) == {
        "measured": "not measured (no library_terms)", "errors": {}, "bound": 1e-10,
        "configurations": 0}


def test_the_measurement_uses_its_seeded_configurations_and_an_inclusive_bound(monkeypatch):
    from types import SimpleNamespace

    from crossval.conformance import run
    from crossval.foundations.params import PAPER
    from crossval.foundations.sampling import random_configurations

    asked = []

    def configurations(n, seed):
        asked.append((n, seed))
        return random_configurations(n, seed)

    monkeypatch.setattr(run, "random_configurations", configurations)
    first = run.measure_representation(_planted("body", PAPER), PAPER)
    run.measure_representation(_planted("body", PAPER), PAPER, n=3, seed=7)
    assert asked == [(4, 20161), (3, 7)]
    # a candidate exactly at the bound is within it (float64, then float32)
    at = first["errors"]["body"]
    assert at > 0
    monkeypatch.setattr(run, "tolerance", lambda name: SimpleNamespace(bound=at))
    got = run.measure_representation(_planted("body", PAPER), PAPER)
    assert (got["measured"], got["precision"]) == ("body", "float64")
    bounds = {"oracle_mass_matrix": at / 2, "conformance_float32_representation": at}
    monkeypatch.setattr(run, "tolerance", lambda name: SimpleNamespace(bound=bounds[name]))
    got = run.measure_representation(_planted("body", PAPER), PAPER)
    assert (got["measured"], got["precision"]) == ("body", "float32")


def test_several_candidates_within_the_bound_are_all_named(monkeypatch):
    from types import SimpleNamespace

    from crossval.conformance import run
    from crossval.foundations.params import PAPER

    errors = _errors("body", PAPER)
    wide = sorted(errors.values())[2] * 1.01  # the three closest within it
    monkeypatch.setattr(run, "tolerance", lambda name: SimpleNamespace(bound=wide))
    got = run.measure_representation(_planted("body", PAPER), PAPER)
    assert got["measured"] == " or ".join(r for r in maps.REPRESENTATIONS if errors[r] < wide)
    assert got["measured"].count(" or ") == 2 and got["precision"] == "float64"


def test_a_check_as_the_json_holds_it():
    from crossval.conformance.run import check_record
    from crossval.grading.verdict import OracleCheck

    c = OracleCheck("trajectory:roll", "fail", 0.5, 1e-2, "tier_exact", "state", "t = 1 s",
                    diagnosis="slip", note="a note",
                    details={"profile": {"grade": "contact", "tier": "exact"},
                             "diagnoses": [{"name": "slip"}, {"text": "no name"}]})
    assert check_record(c) == {
        "name": "trajectory:roll", "status": "fail", "value": 0.5, "bound": 1e-2,
        "tolerance_name": "tier_exact", "quantity": "state", "where": "t = 1 s",
        "grade": "contact", "tier": "exact", "diagnosis": "slip", "diagnoses": ["slip", None],
        "note": "a note"}
    plain = check_record(OracleCheck("bias", "pass", 1e-12, 1e-10))
    assert (plain["grade"], plain["tier"], plain["diagnoses"]) == (None, None, [])


def test_a_librarys_entry_of_conformance_json(monkeypatch):
    from types import SimpleNamespace

    from crossval.conformance import run
    from crossval.conformance.libraries import Offer
    from crossval.grading.verdict import OracleCheck

    cost = {"seconds": 500.0, "beyond_crossval_mb": 10.0, "size_mb": 20.0}
    monkeypatch.setattr(run.installs, "load",
                        lambda: {"budget": {}, "libraries": {"lib-x": cost, "other": {}}})
    offers = (Offer("_Adapter", "mixed", "MIXED", True), Offer("_Adapter", "body", "BODY"))
    lib = _lib("LibX", ("matrices", "simulate"), offers, "lib-x", notes=("a quirk",))
    measured = {"measured": "mixed", "precision": "float64", "errors": {"mixed": 0.0},
                "bound": 1e-10, "configurations": 4}
    report = SimpleNamespace(passed=True, checks=[OracleCheck("bias", "pass", 1e-12, 1e-10)])
    res = run.LibraryResult(lib, "1.1", seconds=1.23456,
                            offers=[run.OfferResult(offers[0], measured, report)])
    doc = run.library_record(res)
    check = run.check_record(report.checks[0])
    assert doc == {
        "library": "LibX", "distribution": "lib-x", "version": "1.1", "version_measured": "1.0",
        "status": "ran", "install": 'pip install "lib-x==1.0"', "install_cost": cost,
        "ci": False, "can": ["matrices", "simulate"], "error": "", "seconds": 1.23,
        "representations": [{
            "representation": "mixed", "label": "MIXED",
            "adapter": "tests.test_conformance_unit._Adapter", "default": True,
            "documented": "mixed", "measured": "mixed", "precision": "float64",
            "errors": {"mixed": 0.0}, "bound": 1e-10, "configurations": 4, "passed": True,
            "checks": [check]}],
        "finding": doc["finding"]}
    assert doc["finding"][-2:] == ["Not offered by the adapter: known, closed loop.",
                                   "A quirk."]
    assert run.library_record(run.LibraryResult(_lib(), None))["status"] == "not installed"
    assert run.library_record(run.LibraryResult(_lib(), "1", error="E: x"))["finding"] == \
        ["The adapter raised: E: x."]


def test_the_recorded_document_by_library(tmp_path):
    from crossval.conformance.run import recorded
    from crossval.errors import DataFileError

    path = tmp_path / "measured.json"
    assert recorded(path) == {}
    path.write_text(json.dumps({"created": "2030-01-01", "commit": "abc", "libraries": [
        {"library": "A", "status": "ran", "x": 1}, {"library": "B", "status": "error"}]}))
    assert recorded(path) == {"A": {"library": "A", "status": "ran", "x": 1,
                                    "created": "2030-01-01", "commit": "abc"}}
    path.write_text("{}")
    assert recorded(path) == {}
    path.write_text("[\n\n nope")
    with pytest.raises(DataFileError, match=r"measured\.json: not JSON \(Expecting value, line 3\)"):
        recorded(path)


def test_run_library_statuses_and_its_default_offer(monkeypatch):
    from types import SimpleNamespace

    from crossval.conformance import run
    from crossval.conformance.libraries import Offer
    from crossval.errors import ParameterError
    from crossval.foundations.params import PAPER

    with pytest.raises(ParameterError, match="conformance registry: Lib: unknown capability "
                                             "'fly'; known: matrices, simulate, known, "
                                             "closed_loop, derivatives"):
        run.run_library(_lib(can=("matrices", "fly", "swim")), quick=True, tier="exact")
    missing = run.run_library(_lib(), quick=True, tier="exact")
    assert (missing.version, missing.status, missing.offers, missing.error) == \
        (None, "not installed", [], "")
    calls = []

    def run_offer(lib, offer, **kw):
        calls.append((offer.representation, kw))
        if offer.representation == "inertial":
            raise RuntimeError("inside")
        return offer.representation

    monkeypatch.setattr(run, "run_offer", run_offer)
    clock = iter([10.0, 12.5, 20.0, 20.25])
    monkeypatch.setattr(run, "time", SimpleNamespace(perf_counter=lambda: next(clock)))
    offers = (Offer("_Adapter", "mixed", "M"), Offer("_Adapter", "body", "B", True))
    res = run.run_library(_lib(offers=offers, distribution="numpy"), quick=False,
                          tier="contact", params=_heavier(), scenarios=["x"])
    assert (res.version, res.status, res.offers, res.seconds) == \
        (md.version("numpy"), "ran", ["mixed", "body"], 2.5)
    common = {"quick": False, "tier": "contact", "params": _heavier(), "scenarios": ["x"]}
    assert calls == [("mixed", {"default": False, **common}), ("body", {"default": True, **common})]
    calls.clear()
    offers = (Offer("_Adapter", "mixed", "M"), Offer("_Adapter", "inertial", "I"),
              Offer("_Adapter", "body", "B"))
    res = run.run_library(_lib(offers=offers, distribution="numpy"), quick=True, tier="exact")
    assert res.status == "error" and res.error == "RuntimeError: inside"
    assert res.offers == ["mixed"] and res.seconds == 0.25
    assert [(r, kw["default"]) for r, kw in calls] == [("mixed", True), ("inertial", False)]
    assert calls[0][1]["params"] == PAPER and calls[0][1]["scenarios"] is None


def test_run_offer_measures_then_runs_each_check_and_the_closed_loop(monkeypatch):
    import crossval.oracle as oracle
    from crossval.conformance import run
    from crossval.conformance.libraries import Offer
    from crossval.grading.verdict import OracleCheck

    asked = []
    monkeypatch.setattr(run, "measure_representation",
                        lambda impl, params: asked.append(("measure", impl, params)) or {"m": 1})
    monkeypatch.setattr(oracle, "run_check", lambda impl, n, quick, *, tier, params: (
        asked.append(("check", n, quick, tier, params)) or OracleCheck(n, "pass", 0.0, 1.0)))
    monkeypatch.setattr(run, "closed_loop_checks", lambda impl, params, quick, tier: (
        asked.append(("loop", quick, tier, params)) or [OracleCheck("closed_loop:l:a", "fail")]))
    params = _heavier()
    lib = _lib(can=("matrices", "known", "closed_loop"))
    offer = Offer("_Adapter", "body", "LOCAL", True)
    got = run.run_offer(lib, offer, default=True, quick=True, tier="contact", params=params,
                        scenarios=["none_such"])
    impl = asked[0][1]
    assert isinstance(impl, _Adapter) and impl.representation == "body"
    known = [n for n in run.check_names(lib, True) if n.startswith("known:")]
    assert asked == [("measure", impl, params),
                     *[("check", n, True, "contact", params) for n in MATRIX_NAMES + known],
                     ("loop", True, "contact", params)]
    assert got.offer is offer and got.measurement == {"m": 1}
    assert got.report.implementation == "Lib (body)" and got.report.quick is True
    assert got.report.robot == "heavier"
    assert [c.name for c in got.report.checks] == MATRIX_NAMES + known + ["closed_loop:l:a"]
    asked.clear()
    got = run.run_offer(lib, offer, default=False, quick=False, tier="exact", params=params)
    assert [a[0] for a in asked] == ["measure"] + ["check"] * 5 and got.report.quick is False


def test_the_closed_loop_checks_are_renamed_by_scenario(monkeypatch):
    import crossval.closedloop.scenarios as scenarios
    import crossval.families.closed_loop.oracle as loop_oracle
    from crossval.conformance import run
    from crossval.foundations.params import PAPER
    from crossval.grading.verdict import OracleCheck

    seen = []

    def run_scenario(sc, impl, params, t_end):
        seen.append(("run", sc, impl, params, t_end))
        return sc

    def write_log(r, path):
        seen.append(("write", r, path.name, path.parent.name))
        return path

    def file_checks(path, sc, tier, t_end):
        seen.append(("check", path.name, sc, tier, t_end))
        return None, [OracleCheck("closed_loop:completed", "pass", where=f"t = 1 s ({path.name})"),
                      OracleCheck("closed_loop:path (not closed_loop:x)", "fail", where="end")]

    monkeypatch.setattr(scenarios, "run_scenario", run_scenario)
    monkeypatch.setattr(loop_oracle, "write_closed_loop_log", write_log)
    monkeypatch.setattr(loop_oracle, "closed_loop_file_checks", file_checks)
    monkeypatch.setattr(run, "CLOSED_LOOP_SCENARIOS", ("line", "turn"))
    got = run.closed_loop_checks("impl", PAPER, True, "contact")
    assert [(c.name, c.where) for c in got] == [
        ("closed_loop:line:completed", "t = 1 s"),
        ("closed_loop:line:path (not closed_loop:x)", "end"),
        ("closed_loop:turn:completed", "t = 1 s"),
        ("closed_loop:turn:path (not closed_loop:x)", "end")]
    assert seen[0] == ("run", "line", "impl", PAPER, 0.2)
    assert seen[1][:3] == ("write", "line", "line.csv")
    assert seen[1][3].startswith("crossval-conformance-")
    assert seen[2] == ("check", "line.csv", "line", "contact", 0.2)
    seen.clear()
    run.closed_loop_checks("impl", PAPER, False, "exact")
    assert seen[0][-1] is None and seen[2][-2:] == ("exact", None)


def test_the_document_holds_provenance_settings_and_each_entry(monkeypatch):
    from types import SimpleNamespace

    import crossval.oracle.conformance as oracle_page
    from crossval.conformance import run

    monkeypatch.setattr(run, "provenance", lambda: {"created": "c", "commit": "h"})
    monkeypatch.setattr(run, "recorded", lambda: {"Lib": {"version": "0.9"}, "Other": {}})
    monkeypatch.setattr(run.installs, "load", lambda: {"budget": {"seconds": 1.0},
                                                       "libraries": {}})
    got = []
    monkeypatch.setattr(oracle_page, "settings",
                        lambda reports, params, tier: got.append((reports, params, tier)) or "S")
    report = SimpleNamespace(passed=True, checks=[])
    offer = _lib().offers[0]
    results = [run.LibraryResult(_lib(), None),
               run.LibraryResult(_lib("Ran"), "2", offers=[run.OfferResult(
                   offer, {"measured": "body", "errors": {}}, report)]),
               run.LibraryResult(_lib("Other"), "3", error="E")]
    params = _heavier()
    doc = run.document(results, quick=True, tier="contact", params=params)
    assert got == [([report], params, "contact")]
    assert {k: doc[k] for k in ("format", "quick", "tier", "created", "commit",
                                "install_budget", "settings")} == {
        "format": "crossval-conformance-matrix", "quick": True, "tier": "contact",
        "created": "c", "commit": "h", "install_budget": {"seconds": 1.0}, "settings": "S"}
    assert [e["library"] for e in doc["libraries"]] == ["Lib", "Ran", "Other"]
    assert doc["libraries"][0]["last_measured"] == {"version": "0.9"}
    assert "last_measured" not in doc["libraries"][2]


def test_provenance_names_the_machine_in_utc(monkeypatch):
    import datetime as dt
    import os
    import platform

    from crossval.conformance import run
    from crossval.foundations.provenance import git_commit

    monkeypatch.setattr(platform, "processor", lambda: "")
    p = run.provenance()
    assert p["created"].endswith("+00:00")
    assert abs(dt.datetime.fromisoformat(p["created"]) - dt.datetime.now(dt.UTC)).total_seconds() < 60
    assert p["commit"] == git_commit()
    assert p["machine"] == {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                            "processor": platform.machine()}
    assert "crossval" in p["versions"]


# --- the registry and the command line -----------------------------------------------------


def test_the_registry_builds_an_adapter_and_names_the_known_libraries(monkeypatch):
    from crossval.conformance import libraries
    from crossval.errors import ParameterError

    lib = _lib()
    a = lib.adapter(lib.offers[0], tdot=False)
    assert isinstance(a, _Adapter) and a.representation == "body" and a.kwargs == {"tdot": False}
    monkeypatch.setattr(libraries, "LIBRARIES", (_lib("One"), _lib("Two", distribution="two-d")))
    with pytest.raises(ParameterError, match="--libraries: unknown library 'x'; registered: "
                                             "One, Two$"):
        libraries.by_name(["TWO-D", "x"])
    assert [x.name for x in libraries.by_name(["TWO-D", "one"])] == ["One", "Two"]


def _fake_run(monkeypatch, results):
    """``crossval conformance`` with run_library replaced: each library's result from
    ``results`` (a name -> LibraryResult builder); returns the calls' tiers."""
    from crossval.conformance import libraries
    from crossval.conformance import run as conformance_run

    calls = []

    def run_library(lib, *, quick, tier):
        calls.append((lib.name, quick, tier))
        return results[lib.name](lib)

    monkeypatch.setattr(conformance_run, "run_library", run_library)
    monkeypatch.setattr(conformance_run, "recorded", lambda: {})
    monkeypatch.setattr(libraries, "LIBRARIES", tuple(_lib(n) for n in results))
    return calls


def test_the_command_prints_each_librarys_summary_and_writes_the_page(monkeypatch, tmp_path,
                                                                     capsys):
    from crossval.cli import main
    from crossval.conformance import run
    from crossval.conformance.libraries import Offer
    from crossval.grading.verdict import OracleCheck
    from crossval.oracle import Report

    def ran(lib):
        checks = [OracleCheck("mass_matrix", "pass", 1e-12, 1e-10),
                  OracleCheck("bias", "fail", 1.0, 1e-10),
                  OracleCheck("gravity", "pass", 1e-12, 1e-10),
                  OracleCheck("energy", "skip", note="n")]
        rep = Report(implementation="A (body)", checks=checks, quick=False, robot="paper")
        other = Report(implementation="A (mixed)", checks=checks[:1], quick=False,
                       robot="paper")
        return run.LibraryResult(lib, "2.0", seconds=3.26, offers=[
            run.OfferResult(Offer("_Adapter", "body", "B", True),
                            {"measured": "body", "errors": {}}, rep),
            run.OfferResult(Offer("_Adapter", "mixed", "M"),
                            {"measured": "none", "errors": {}}, other)])

    calls = _fake_run(monkeypatch, {"A": ran, "Gone": lambda lib: run.LibraryResult(lib, None)})
    out = tmp_path / "out"
    assert main(["conformance", "--out", str(out), "--tier", "contact"]) == 0
    std = capsys.readouterr()
    assert std.out.splitlines() == [
        "A 2.0: 3 passed, 1 failed, 1 skipped (body: measured body, mixed: measured none; 3.3 s)",
        'NOT INSTALLED: Gone (pip install "crossval-no-such-dist==1.0")',
        f"wrote {out / 'index.html'} and {out / 'conformance.json'}"]
    assert std.err.splitlines() == ["conformance: A ...", "conformance: Gone ..."]
    assert calls == [("A", False, "contact"), ("Gone", False, "contact")]
    doc = json.loads((out / "conformance.json").read_text())
    assert doc["tier"] == "contact" and doc["quick"] is False
    assert main(["conformance", "--out", str(out), "--quick"]) == 0
    assert calls[-1] == ("Gone", True, "exact")


def test_the_command_names_its_out_option_in_its_errors(monkeypatch, tmp_path, capsys):
    from crossval.cli import main
    from crossval.conformance import run
    from crossval.foundations.outputs import folder_lock

    calls = _fake_run(monkeypatch, {"A": lambda lib: run.LibraryResult(lib, None)})
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert main(["conformance", "--out", str(a_file)]) == 2
    assert f"--out: cannot write to {a_file}" in capsys.readouterr().err
    busy = tmp_path / "busy"
    busy.mkdir()
    with folder_lock(busy, "test"):
        assert main(["conformance", "--out", str(busy)]) == 2
    assert f"--out {busy}: in use by another crossval run" in capsys.readouterr().err
    assert calls == []


def test_the_commands_help(monkeypatch, capsys):
    from crossval.cli import main

    monkeypatch.setenv("COLUMNS", "1000")
    with pytest.raises(SystemExit):
        main(["conformance", "--help"])
    text = capsys.readouterr().out
    for fragment in (
            "[--out DIR] [--libraries NAME [NAME ...]] [--quick]",
            "[--tier {exact,tight_contact,contact,qualitative}]",
            "Run every registered outside library (crossval/conformance/libraries.py) through "
            "the oracle",
            "Exit status: 0 when every installed library's checks completed",
            "registered libraries to run, by name or pip distribution (default: all)",
            "the oracle's quick checks: 10 configurations, trajectories over at most 0.5 s "
            "(closed loop 0.2 s)",
            "the trajectories' pass/fail tier (default exact; every trajectory is graded on all "
            "tiers whatever this is)"):
        assert fragment in text, fragment
    assert re.search(r"--out DIR +output folder \(default reports/conformance/\), checked before "
                     "any work", text)
    assert re.search(r"--libraries NAME \[NAME \.\.\.\]\n +registered libraries", text)


def test_a_library_run_here_shows_its_own_result_over_a_recorded_one():
    from crossval.conformance import page

    ran = _entries()[0]
    ran["last_measured"] = _entries()[1]["last_measured"]
    rows = page.matrix_rows([ran], COLUMNS)
    assert [(r["version"], r["date"], r["recorded"], r["label"]) for r in rows] == [
        ("1.0", "", False, "MIXED"), ("1.0", "", False, "BODY")]
    (row,) = page.summary_rows([ran])
    assert row["conventions"] == [("MIXED", "mixed", "mixed"), ("BODY", "body", "none")]
    assert row["finding"] == ["F1.", "F2."]
    raised = dict(_entries()[2])
    del raised["representations"]
    assert page.summary_rows([raised])[0]["conventions"] == []


def test_two_candidates_within_the_bound_are_both_named(monkeypatch):
    from types import SimpleNamespace

    from crossval.conformance import run
    from crossval.foundations.params import PAPER

    errors = _errors("free_joint", PAPER)
    s = sorted(errors.values())
    assert s[1] < s[2]
    monkeypatch.setattr(run, "tolerance", lambda name: SimpleNamespace(bound=(s[1] + s[2]) / 2))
    got = run.measure_representation(_planted("free_joint", PAPER), PAPER)
    assert got["measured"] == "free_joint or mixed"


def test_run_offer_runs_only_the_scenarios_asked_for(monkeypatch):
    import crossval.oracle as oracle
    from crossval.conformance import run
    from crossval.conformance.libraries import Offer
    from crossval.foundations.params import PAPER
    from crossval.grading.verdict import OracleCheck

    monkeypatch.setattr(run, "measure_representation", lambda impl, params: {})
    monkeypatch.setattr(oracle, "run_check", lambda impl, n, quick, *, tier, params:
                        OracleCheck(n, "pass", 0.0, 1.0))
    traj = [n for n in oracle.check_names(None) if n.startswith("trajectory:")]
    one = traj[-1][len("trajectory:"):]
    lib = _lib(can=("matrices", "simulate"))
    offer = Offer("_Adapter", "body", "LOCAL", True)
    got = run.run_offer(lib, offer, default=True, quick=True, tier="exact", params=PAPER,
                        scenarios=[one])
    assert [c.name for c in got.report.checks] == MATRIX_NAMES + [traj[-1]]
    got = run.run_offer(lib, offer, default=False, quick=True, tier="exact", params=PAPER,
                        scenarios=[one])
    assert [c.name for c in got.report.checks] == MATRIX_NAMES


def test_grades_put_a_grade_that_is_no_tier_after_the_tiers():
    assert findings.grades([{"grade": "unheard_of"}, {"grade": "contact"}, {"grade": "exact"},
                            {"grade": "unheard_of"}]) == "exact, contact, unheard_of (2)"


def test_measure_keeps_a_tenth_of_a_megabyte(monkeypatch):
    """Totals of sizes that are not whole megabytes: 1.3 + 2.6 = 3.9 MB (not rounded to 4)."""
    from pathlib import Path
    from types import SimpleNamespace

    def run(command, check):
        target = Path(command[command.index("--target") + 1])
        _dist_info(target, "lib_a", "1.0", [1_300_000])
        _dist_info(target, "lib_b", "2.0", [2_600_000])

    clock = iter([0.0, 2.0])
    monkeypatch.setattr(installs.subprocess, "run", run)
    monkeypatch.setattr(installs, "time", SimpleNamespace(perf_counter=lambda: next(clock)))
    monkeypatch.setattr(installs, "crossval_requirements", lambda: set())
    got = installs.measure("lib-a==1.0")
    assert got["size_mb"] == pytest.approx(3.9, abs=1e-9)
    assert got["beyond_crossval_mb"] == pytest.approx(3.9, abs=1e-9)
