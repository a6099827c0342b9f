"""The oracle's derivative checks (crossval/families/derivatives/oracle.py): fake submissions with
one planted mistake each get their diagnosis and fail; the exact model and Pinocchio's route pass
on the exact tier; the export carries the reference derivatives; files round-trip and a corrupted
file is one line naming file, configuration and field.

Every fake builds its derivatives itself from the model's terms (numpy solves of the KKT system
written here, central differences of the accelerations, a velocity map's chain rule), never
through the hypotheses of crossval.grading.diagnose_derivatives that name them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.errors import DataFileError
from crossval.families.derivatives import oracle as dor
from crossval.foundations.params import PAPER
from crossval.grading import reference as ref
from crossval.grading.diagnose import velocity_map_in
from crossval.lagrangian import derivatives as D

ACC, MASS = dor.DERIVATIVE_CHECKS


def _forces(qd, tau, params=PAPER):
    F = np.zeros(9)
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    return F


def kkt_derivatives(q, qd, tau, *, drop: str = "", params=PAPER) -> dict:
    """The constrained derivatives by the test's own implicit differentiation of
    [[M, -A^T], [A, 0]] [qdd; lam] = [F - h; -c], with the term ``drop`` left out."""
    t = D.terms(q, qd, params)
    K = np.block([[t.M, -t.A.T], [t.A, np.zeros((2, 2))]])
    z = np.linalg.solve(K, np.concatenate([_forces(qd, tau, params) - t.h, -t.c]))
    qdd, lam = z[:9], z[9:]
    dM_qdd = np.einsum("kjl,j->kl", t.dM, qdd)
    Dq = (0 if drop == "dM_dq" else dM_qdd) + (0 if drop == "dh_dq" else t.dh_dq)
    rhs_q = np.vstack([-Dq + np.einsum("jkl,j->kl", t.dA, lam),
                       -(np.einsum("jkl,k->jl", t.dA, qdd) + t.dc_dq)])
    dF_dqd = -np.diag([0, 0, 0, params.b_roll, params.b_roll] + [params.b_motor] * 4)
    rhs_qd = np.vstack([dF_dqd - t.dh_dqd, -t.dc_dqd])
    rhs_tau = np.vstack([np.zeros((5, 4)), np.eye(4), np.zeros((2, 4))])
    Kinv = np.linalg.inv(K)
    return {"dqdd_dq": (Kinv @ rhs_q)[:9], "dqdd_dqd": (Kinv @ rhs_qd)[:9],
            "dqdd_dtau": (Kinv @ rhs_tau)[:9]}


class Exact:
    """The exact model's own derivatives."""

    name = "exact_derivatives"

    def acceleration_derivatives(self, q, qd, tau):
        return D.acceleration_derivatives(q, qd, tau)

    def mass_matrix_derivative(self, q):
        return D.mass_matrix_derivative(q)


class Transposed:
    """dqdd/dq returned transposed."""

    def acceleration_derivatives(self, q, qd, tau):
        d = kkt_derivatives(q, qd, tau)
        return {**d, "dqdd_dq": d["dqdd_dq"].T}


class Unprojected:
    """The unconstrained dynamics qdd = M^-1 (F - h), differentiated: no rolling rows."""

    def acceleration_derivatives(self, q, qd, tau):
        t = D.terms(q, qd)
        qdd = np.linalg.solve(t.M, _forces(qd, tau) - t.h)
        Minv = np.linalg.inv(t.M)
        return {"dqdd_dq": -Minv @ (np.einsum("kjl,j->kl", t.dM, qdd) + t.dh_dq),
                "dqdd_dqd": -Minv @ t.dh_dqd, "dqdd_dtau": Minv[:, 5:]}


class FiniteDifferences:
    """Central differences of the exact accelerations at step ``h`` in q, qd and tau."""

    def __init__(self, h):
        self.h = h

    def acceleration_derivatives(self, q, qd, tau):
        out = {}
        for block, v in (("dqdd_dq", 0), ("dqdd_dqd", 1), ("dqdd_dtau", 2)):
            x = [np.array(q, float), np.array(qd, float), np.array(tau, float)]
            cols = []
            for ll in range(len(x[v])):
                plus, minus = [a.copy() for a in x], [a.copy() for a in x]
                plus[v][ll] += self.h
                minus[v][ll] -= self.h
                cols.append((L.accelerations(*plus) - L.accelerations(*minus)) / (2 * self.h))
            out[block] = np.column_stack(cols)
        return out


class Dropped:
    """One term of the KKT derivatives left out (``drop``: "dh_dq" or "dM_dq")."""

    def __init__(self, drop):
        self.drop = drop

    def acceleration_derivatives(self, q, qd, tau):
        return kkt_derivatives(q, qd, tau, drop=self.drop)


class Perturbed:
    """The exact derivatives with ``change(blocks)`` applied: errors with a structure no listed
    mistake has."""

    def __init__(self, change):
        self.change = change

    def acceleration_derivatives(self, q, qd, tau):
        d = kkt_derivatives(q, qd, tau)
        self.change(d)
        return d


class BodyVelocityLibrary:
    """A library with a floating base in body-fixed velocities nu = T(q) qd (Pinocchio's
    free-flyer [B_v, B_omega]) that differentiates qdd at fixed nu, as its own state holds it,
    and reports that as the derivative at fixed qd: the term dqdd/dnu (dT/dq qd) missing."""

    rep = "body"

    def acceleration_derivatives(self, q, qd, tau, h=1e-4):
        d = kkt_derivatives(q, qd, tau)
        nu = velocity_map_in(self.rep, q) @ qd

        def qdd_at_fixed_nu(qq):  # qd recovered from the library's nu at the configuration qq
            return L.accelerations(qq, np.linalg.pinv(velocity_map_in(self.rep, qq)) @ nu, tau)

        def central(ll, step):
            e = np.zeros(9)
            e[ll] = step
            return (qdd_at_fixed_nu(q + e) - qdd_at_fixed_nu(q - e)) / (2 * step)

        # Richardson's extrapolation of central differences: truncation O(h^4)
        cols = [(4 * central(ll, h / 2) - central(ll, h)) / 3 for ll in range(9)]
        return {**d, "dqdd_dq": np.column_stack(cols)}


class MassDerivativeFirstIndex(Exact):
    """dM with the differentiated coordinate first: [l, k, j]."""

    def mass_matrix_derivative(self, q):
        return np.moveaxis(D.mass_matrix_derivative(q), 2, 0)


def _run(impl, name=ACC, tier=None):
    return dor.run_derivative_check(impl, name, quick=True, tier=tier)


def test_the_test_kkt_derivatives_are_the_exact_ones():
    """The fakes' own KKT assembly, unplanted, equals the exact model's (and central
    differences of qdd at h = 1e-6 to truncation): the planted mistake is the only one."""
    for c, tau in zip(ref.configurations(True)[:4], dor.torques(ref.configurations(True)[:4])):
        mine, exact = kkt_derivatives(c.q, c.qd, tau), D.acceleration_derivatives(c.q, c.qd, tau)
        fd = FiniteDifferences(1e-6).acceleration_derivatives(c.q, c.qd, tau)
        for b in ("dqdd_dq", "dqdd_dqd", "dqdd_dtau"):
            scale = np.abs(getattr(exact, b)).max() + 1.0
            assert np.abs(mine[b] - getattr(exact, b)).max() <= 1e-12 * scale
            assert np.abs(fd[b] - getattr(exact, b)).max() <= 1e-6 * scale


@pytest.mark.parametrize("impl, name, fragment", [
    (Transposed(), "transposed", "dqdd/dq is the transpose"),
    (Unprojected(), "unprojected", "constraint projection missing"),
    (FiniteDifferences(1e-2), "fd_step_too_large", "step too large"),
    (FiniteDifferences(1e-13), "fd_step_too_small", "step too small"),
    (Dropped("dh_dq"), "dropped_term", "dh/dq (h = V + G) is missing"),
    (Dropped("dM_dq"), "dropped_term", "dM/dq . qdd is missing"),
    (BodyVelocityLibrary(), "velocity_map_derivative", "[B_v, B_omega]"),
], ids=lambda x: x if isinstance(x, str) and " " not in x else None)
def test_planted_mistake_fails_with_its_diagnosis(impl, name, fragment):
    chk = _run(impl)
    assert chk.status == "fail", chk.message
    assert chk.value > chk.tolerance == 1e-7
    names = [d["name"] for d in chk.details["diagnoses"]]
    assert names == [name], (names, chk.diagnosis)
    assert fragment in chk.diagnosis
    assert "\n" not in chk.diagnosis


def test_finite_difference_steps_are_estimated():
    """The too-large step is recovered to 1e-6 from the truncation fit (central, h = 1e-2);
    the too-small one within a factor 10 from the rounding noise (h = 1e-13)."""
    big = _run(FiniteDifferences(1e-2)).details["diagnoses"][0]
    assert big["scheme"] == "central"
    assert big["steps"]["dqdd_dq"] == pytest.approx(1e-2, rel=1e-6)
    assert "h = 0.01" in big["text"]
    small = _run(FiniteDifferences(1e-13)).details["diagnoses"][0]
    assert 1e-14 <= small["step"] <= 1e-12


@pytest.mark.parametrize("change, structure", [
    (lambda d: d["dqdd_dq"].__setitem__((2, 6), d["dqdd_dq"][2, 6] + 0.5),
     "dqdd/dq rows psi, columns a2"),
    (lambda d: d["dqdd_dqd"].__imul__(1.01), "dqdd/dqd rows"),
], ids=["one-entry", "scaled-block"])
def test_an_unlisted_error_is_not_named_and_gets_its_structure(change, structure):
    """One entry off, or a block 1 % too large: no mistake named (not rounding noise either:
    structure or no spread), the error's rows and columns instead."""
    chk = _run(Perturbed(change))
    assert chk.status == "fail" and chk.details["diagnoses"] == []
    assert chk.diagnosis.startswith("no recognised pattern; error structure: ")
    assert structure in chk.diagnosis


def test_the_diagnosed_velocity_representation_is_the_librarys():
    """Each representation's library is named by its own; the free joint's [W_v, B_omega] and
    the body-fixed [B_v, B_omega] differ only in the linear velocity's frame, and qdd does not
    depend on the rates of x, y here (no rolling damping), so the two give the same
    derivatives and are named together."""
    for rep, named in (("free_joint", {"free_joint", "body"}), ("mixed", {"mixed"}),
                       ("body", {"free_joint", "body"})):
        lib = BodyVelocityLibrary()
        lib.rep = rep
        diagnoses = _run(lib).details["diagnoses"]
        assert len(diagnoses) == 1 and diagnoses[0]["name"] == "velocity_map_derivative"
        got = {diagnoses[0]["representation"]} | {
            d["representation"] for d in diagnoses[0].get("equivalent", [])}
        assert got == named


def test_mass_matrix_derivative_index_order_is_diagnosed():
    chk = _run(MassDerivativeFirstIndex(), MASS)
    assert chk.status == "fail"
    assert [d["name"] for d in chk.details["diagnoses"]] == ["transposed"]
    assert "differentiated coordinate last" in chk.diagnosis


def test_exact_model_passes_every_tier_at_rounding():
    for name in (ACC, MASS):
        chk = dor.run_derivative_check(Exact(), name, quick=False)
        assert chk.passed and chk.details["grade"] == "exact", chk.message
        assert chk.value == 0.0
        assert chk.details["n_configurations"] == len(ref.CONFIGURATIONS)


def test_pinocchio_route_passes_the_exact_tier():
    """EngineImplementation("pinocchio") (crossval.oracle.adapters) offers its RNEA-derivative
    route; it agrees with the exact model to the derivatives/pinocchio bound (1e-10), 1000 x
    inside the exact tier."""
    pytest.importorskip("pinocchio")
    from crossval.oracle import adapters

    impl = adapters.pinocchio()
    for name in (ACC, MASS):
        chk = dor.run_derivative_check(impl, name, quick=False)
        assert chk.passed and chk.details["grade"] == "exact", chk.message
        assert chk.value <= 1e-10


def test_a_submission_without_derivatives_skips():
    class MatricesOnly:
        def mass_matrix(self, q):
            return L.mass_matrix(q)

    for name in (ACC, MASS):
        chk = _run(MatricesOnly(), name)
        assert chk.status == "skip" and not chk.passed
        assert dor.METHODS[name] in chk.note


def test_grading_follows_the_chosen_tier():
    """FD at h = 1e-2 (truncation h^2 / 6 times qdd's third derivative: 4e-2 near the gimbal
    lock) fails exact, is graded on a looser tier and passes there; FD at h = 1e-5 passes
    exact."""
    chk = _run(FiniteDifferences(1e-2))
    grade = chk.details["grade"]
    assert grade != "exact" and f"grade {grade}" in chk.message
    assert _run(FiniteDifferences(1e-2), tier=grade).passed
    assert _run(FiniteDifferences(1e-5)).passed  # near eps^(1/3): exact tier


def test_wrong_shape_and_nan_are_one_line_failures():
    class WrongShape(Exact):
        def acceleration_derivatives(self, q, qd, tau):
            d = D.acceleration_derivatives(q, qd, tau)
            return {"dqdd_dq": d.dqdd_dq, "dqdd_dqd": d.dqdd_dqd, "dqdd_dtau": d.dqdd_dtau.T}

    chk = _run(WrongShape())
    assert chk.status == "fail" and "(4, 9), expected (9, 4) (transposed?" in chk.note


def test_torques_are_seeded_and_recorded():
    configs = ref.configurations(False)
    taus = dor.torques(configs)
    rng = np.random.default_rng(dor.TORQUE_SEED)
    unit = PAPER.m * PAPER.g * PAPER.r_p
    for c, t in zip(configs, taus):
        assert np.array_equal(t, unit * rng.normal(size=4)), c.name
    chk = _run(Exact())
    assert chk.details["torques"]["paper_pose"] == taus[0].tolist()


# -- the export and files -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from crossval.oracle import export

    out = tmp_path_factory.mktemp("deriv_export")
    export(out, quick=True, scenarios=["double_half"], jobs=1)
    return out


def test_export_carries_the_exact_derivatives(exported):
    doc = json.loads((exported / "oracle.json").read_text())
    assert len(doc["configurations"]) == 10
    for c in doc["configurations"]:
        d = c["derivatives"]
        q, qd, tau = np.array(c["q"]), np.array(c["qd"]), np.array(d["tau"])
        mine = kkt_derivatives(q, qd, tau)
        for b in ("dqdd_dq", "dqdd_dqd", "dqdd_dtau"):
            assert np.abs(np.array(d[b]) - mine[b]).max() <= 1e-12 * (np.abs(mine[b]).max() + 1)
        qdd = L.accelerations(q, qd, tau)
        assert np.abs(np.array(d["qdd"]) - qdd).max() <= 1e-12 * (np.abs(qdd).max() + 1)
        h = 1e-6  # dM by the test's central differences of M
        fd = np.stack([(L.mass_matrix(q + h * e) - L.mass_matrix(q - h * e)) / (2 * h)
                       for e in np.eye(9)], axis=2)
        assert np.abs(np.array(d["dM"]) - fd).max() <= 1e-8
    ver = doc["derivatives_verification"]
    assert ver["engine"] == "pinocchio" and ver["max_error"] <= ver["bound"] == 1e-10


def test_export_schema_describes_the_derivatives(exported):
    jsonschema = pytest.importorskip("jsonschema")
    doc = json.loads((exported / "oracle.json").read_text())
    schema = json.loads((exported / "oracle.schema.json").read_text())
    jsonschema.validate(doc, schema)
    doc["configurations"][0]["derivatives"]["dqdd_dtau"] = [[0.0] * 9] * 4
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, schema)


def test_export_round_trip_passes(exported, tmp_path):
    """oracle.json checked as derivatives, and a derivatives file built from it checked by its
    content, both pass at the exact tier with error 0 (the same numbers)."""
    checks = dor.derivatives_file_checks(exported / "oracle.json")
    assert [c.status for c in checks] == ["pass", "pass"], [c.message for c in checks]
    doc = json.loads((exported / "oracle.json").read_text())
    rows = [{"name": c["name"], "q": c["q"], "qd": c["qd"], **c["derivatives"]}
            for c in doc["configurations"]]
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"derivatives": rows}))
    checks = dor.derivatives_file_checks(path)
    assert all(c.passed and c.value == 0.0 for c in checks), [c.message for c in checks]


def test_written_file_of_a_fake_fails_with_its_diagnosis(tmp_path):
    path = dor.write_derivatives_file(Transposed(), tmp_path / "t.json", quick=True)
    chk = dor.derivatives_file_checks(path)[0]
    assert chk.status == "fail" and "t.json" in chk.where
    assert [d["name"] for d in chk.details["diagnoses"]] == ["transposed"]


def _corrupt(exported, tmp_path, change):
    doc = json.loads((exported / "oracle.json").read_text())
    rows = [{"name": c["name"], "q": c["q"], "qd": c["qd"], **c["derivatives"]}
            for c in doc["configurations"]]
    change(rows)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"derivatives": rows}))
    return path


@pytest.mark.parametrize("change, expected", [
    (lambda r: r[2].__setitem__("dqdd_dq", [[0.0] * 9] * 8),
     "bad.json: row 2 (derivatives[2]), column dqdd_dq: expected shape (9, 9), got (8, 9)"),
    (lambda r: r[3]["dqdd_dtau"][1].__setitem__(2, float("nan")),
     "bad.json: row 3 (derivatives[3]), column dqdd_dtau: NaN or infinity at index (1, 2)"),
    (lambda r: r[1].pop("dqdd_dqd"), "bad.json: row 1 (derivatives[1]), column dqdd_dqd: "
                                     "missing field"),
    (lambda r: r[0].pop("tau"), "bad.json: row 0 (derivatives[0]), column tau: missing field"),
])
def test_corrupted_file_is_one_line_naming_file_configuration_and_field(exported, tmp_path,
                                                                       change, expected):
    path = _corrupt(exported, tmp_path, change)
    with pytest.raises(DataFileError) as exc:
        dor.derivatives_file_checks(path)
    assert str(exc.value) == f"{path.parent}/{expected}"
    assert "\n" not in str(exc.value)


def test_command_line_checks_the_export_and_a_file_by_its_content(exported, tmp_path, capsys):
    """``crossval check --derivatives oracle.json`` and ``crossval check FILE`` of a derivatives
    file (told by its top-level "derivatives") pass with status 0; a planted mistake fails with
    status 1 and prints its diagnosis; ``crossval check oracle.json`` stays a matrices check."""
    from crossval import cli

    assert cli.main(["check", "--derivatives", str(exported / "oracle.json")]) == 0
    out = capsys.readouterr().out
    assert "PASS derivatives:acceleration" in out and "PASS derivatives:mass_matrix" in out
    path = dor.write_derivatives_file(Exact(), tmp_path / "exact.json", quick=True)
    assert cli.main(["check", str(path)]) == 0
    assert "2 passed, 0 failed" in capsys.readouterr().out
    path = dor.write_derivatives_file(Unprojected(), tmp_path / "free.json", quick=True)
    assert cli.main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    assert "FAIL derivatives:acceleration" in out and "constraint projection missing" in out
    assert cli.main(["check", str(exported / "oracle.json")]) == 0
    out = capsys.readouterr().out
    assert "PASS mass_matrix" in out and "derivatives:" not in out
