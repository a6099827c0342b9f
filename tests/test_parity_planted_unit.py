"""Unit tests of crossval.checks.model_parity and crossval.checks.planted_bugs with fake engines:
the report text, the worst-error bookkeeping, the argument plumbing and the mutation score.
No engine is loaded; every test runs in milliseconds."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from crossval import models
from crossval.checks import model_parity as mp
from crossval.checks import planted_bugs as pb
from crossval.engines.base import expected_facts
from crossval.errors import EngineNotAvailable, ParameterError
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.params import PAPER, PRESETS, TETRAHEDRAL_ANGLE

# -- model_parity.format_report -----------------------------------------------------------------
_EXAMPLE = {
    "total_mass": 3.14159265358979,
    "com": [0.0, 0.5, -1e-07],
    "inertia_diag": [0.1, 0.25, 12.5],
    "joint_axes": [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.5, -0.25, 0.125]],
    "bob_positions": [[0.1, 0.2, 0.3], [-0.1, 0.0, 0.0], [0.0, 0.0, -0.5], [1.0, 2.0, 3.0]],
}

_BLOCK_LINES = [
    "  total mass 3.14159265358979; CoM at alpha=0 (0, 0.5, -1e-07)",
    "  inertia about centre (diag, alpha=0) (0.1, 0.25, 12.5)",
    "  pendulum 1: axis (+1.000000, +0.000000, +0.000000)  bob at alpha=0 (+0.100000, +0.200000, +0.300000)",
    "  pendulum 2: axis (+0.000000, -1.000000, +0.000000)  bob at alpha=0 (-0.100000, +0.000000, +0.000000)",
    "  pendulum 3: axis (+0.000000, +0.000000, +1.000000)  bob at alpha=0 (+0.000000, +0.000000, -0.500000)",
    "  pendulum 4: axis (+0.500000, -0.250000, +0.125000)  bob at alpha=0 (+1.000000, +2.000000, +3.000000)",
]


def _failing_report() -> mp.ModelCheckReport:
    ok = mp.EngineParity(engine="eA", preset="pX", worst={"total_mass": 1e-12, "shell_pose": 2.5e-13},
                         example=_EXAMPLE)
    bad = mp.EngineParity(engine="eB", preset="pY", worst={"com": 3e-3}, example=_EXAMPLE)
    return mp.ModelCheckReport(
        parity=[ok, bad], lint={"a.urdf": [], "b.xml": ["b.xml: bad thing", "b.xml: other"]},
        stale=["s1.urdf", "s2.xml"], rest_warnings={("pX", "eA"): {}, ("pY", "eB"): {"contact": 3}},
        n_samples=7, seed=42, bound=1e-12)


def test_format_report_exact_text_failing():
    expected = "\n".join([
        "crossval models check: 7 pendulum-angle sets and paper poses per engine, seed 42, bound 1e-12",
        "",
        "[pX / eA]  largest disagreement with params: 1.00e-12  ok",  # error == bound is ok
        *_BLOCK_LINES,
        "  worst: total_mass 1.0e-12, shell_pose 2.5e-13",
        "",
        "[pY / eB]  largest disagreement with params: 3.00e-03  FAIL",
        *_BLOCK_LINES,
        "  worst: com 3.0e-03",
        "",
        "lint: 1/2 model files clean",
        "  b.xml: bad thing",
        "  b.xml: other",
        "fresh: STALE: s1.urdf, s2.xml",
        "eA 1 s at rest (pX): no warnings",
        "eB 1 s at rest (pY): WARNINGS {'contact': 3}",
        "",
        "result: FAIL",
    ])
    assert mp.format_report(_failing_report()) == expected


def test_format_report_exact_text_passing():
    ok = mp.EngineParity(engine="eA", preset="pX", worst={"inertia": 0.0}, example=_EXAMPLE)
    report = mp.ModelCheckReport(parity=[ok], lint={"a.urdf": [], "b.xml": []}, stale=[],
                                 rest_warnings={}, n_samples=1, seed=3, bound=1e-12)
    expected = "\n".join([
        "crossval models check: 1 pendulum-angle sets and paper poses per engine, seed 3, bound 1e-12",
        "",
        "[pX / eA]  largest disagreement with params: 0.00e+00  ok",
        *_BLOCK_LINES,
        "  worst: inertia 0.0e+00",
        "",
        "lint: 2/2 model files clean",
        "fresh: all committed model files match the generator",
        "",
        "result: PASS",
    ])
    assert mp.format_report(report) == expected


# -- model_parity.engine_parity -----------------------------------------------------------------
class _FakeEngine:
    """Returns the parameters' own facts, plus ``mass_err`` on the total mass and ``pose_err`` on
    the shell position at sample 0 only, so the worst error is the first sample's."""

    name = "fake"

    def __init__(self, params, mass_err=0.0, pose_err=0.0):
        self.params, self.mass_err, self.pose_err = params, mass_err, pose_err
        self.alphas, self.qs = [], []
        self.capabilities = SimpleNamespace(warning_counters=True)
        self.rest_args, self.closed = [], 0

    def facts(self, alpha):
        facts = expected_facts(self.params, alpha)
        if not self.alphas:
            facts = dataclasses.replace(facts, total_mass=facts.total_mass + self.mass_err)
        self.alphas.append(np.array(alpha, dtype=float))
        return facts

    def shell_pose(self, q):
        first = not self.qs
        self.qs.append(np.array(q))
        p = np.array([q[3], q[4], self.params.R]) + (self.pose_err if first else 0.0)
        return p, euler_zxz_to_matrix(*q[:3])

    def rest_warnings(self, t):
        self.rest_args.append(t)
        return {}

    def close(self):
        self.closed += 1


def test_engine_parity_samples_and_example():
    eng = _FakeEngine(PAPER)
    res = mp.engine_parity(eng, PAPER, 4, 123)
    assert (res.engine, res.preset) == ("fake", "paper")
    assert len(eng.alphas) == 4
    np.testing.assert_array_equal(eng.alphas[0], np.zeros(4))  # the first sample is alpha = 0
    later = np.array(eng.alphas[1:])
    assert np.all(np.abs(later) <= math.pi) and np.all(later != 0.0)
    assert later.min() < 0.0 < later.max()  # drawn from [-pi, pi], not one point
    exp0 = expected_facts(PAPER, np.zeros(4))
    assert res.example == {
        "total_mass": PAPER.total_mass, "com": exp0.com.tolist(),
        "inertia_diag": np.diag(exp0.inertia).tolist(),
        "joint_axes": exp0.joint_axes.tolist(), "bob_positions": exp0.bob_positions.tolist(),
    }
    assert set(res.worst) == {"total_mass", "com", "inertia", "joint_axes", "bob_positions", "shell_pose"}
    assert max(res.worst.values()) < 1e-12
    # seeded: the same seed gives the same draws, another seed other draws
    eng2, eng3 = _FakeEngine(PAPER), _FakeEngine(PAPER)
    mp.engine_parity(eng2, PAPER, 4, 123)
    mp.engine_parity(eng3, PAPER, 4, 124)
    np.testing.assert_array_equal(np.array(eng.alphas), np.array(eng2.alphas))
    np.testing.assert_array_equal(np.array(eng.qs), np.array(eng2.qs))
    assert not np.array_equal(np.array(eng.alphas[1:]), np.array(eng3.alphas[1:]))


def test_engine_parity_keeps_the_worst_sample():
    eng = _FakeEngine(PAPER, mass_err=1e-3, pose_err=2e-3)
    res = mp.engine_parity(eng, PAPER, 3, 5)
    assert res.worst["total_mass"] == pytest.approx(1e-3, rel=1e-9)
    assert res.worst["shell_pose"] == pytest.approx(2e-3, rel=1e-9)
    assert res.max_error == pytest.approx(2e-3, rel=1e-9)
    assert res.example["total_mass"] == pytest.approx(PAPER.total_mass + 1e-3, rel=1e-12)


# -- model_parity.run ---------------------------------------------------------------------------
@pytest.fixture
def fake_run(monkeypatch):
    log = SimpleNamespace(get=[], parity=[], engines=[])

    def get_engine(name, params):
        eng = _FakeEngine(params)
        eng.name = name
        log.get.append((name, params.name))
        log.engines.append(eng)
        return eng

    def engine_parity(engine, params, n_samples, seed):
        log.parity.append((engine.name, params.name, n_samples, seed))
        return mp.EngineParity(engine=engine.name, preset=params.name, worst={"com": 0.0})

    monkeypatch.setattr(mp, "available_engines", lambda: {"e1": None, "e2": "not installed"})
    monkeypatch.setattr(mp, "get_engine", get_engine)
    monkeypatch.setattr(mp, "engine_parity", engine_parity)
    monkeypatch.setattr(mp.models, "build", lambda check: [Path("x/stale.urdf")] if check else [])
    monkeypatch.setattr(mp.models, "generate_all", lambda: [Path("a.urdf"), Path("b.xml")])
    monkeypatch.setattr(mp.models, "lint", lambda p: ["bad"] if p.name == "b.xml" else [])
    return log


def test_run_plumbing(fake_run):
    report = mp.run(seed=77)
    assert fake_run.get == [("e1", p.name) for p in PRESETS.values()]  # every preset, loadable engines
    assert fake_run.parity == [("e1", p.name, 50, 77) for p in PRESETS.values()]  # default n = 50
    assert (report.n_samples, report.seed) == (50, 77)
    assert report.stale == [str(Path("x/stale.urdf"))]
    assert report.lint == {"a.urdf": [], "b.xml": ["bad"]}
    assert report.rest_warnings == {(p.name, "e1"): {} for p in PRESETS.values()}
    assert all(e.rest_args == [1.0] and e.closed == 1 for e in fake_run.engines)  # 1 s at rest


def test_run_explicit_presets_and_one_sample(fake_run):
    report = mp.run(presets=[PAPER], n_samples=1, seed=4, engines=["e9"])
    assert fake_run.parity == [("e9", "paper", 1, 4)]
    assert report.n_samples == 1


@pytest.mark.parametrize("bad", [0, -3, True, 1.5, "2"])
def test_run_rejects_bad_sample_count(fake_run, bad):
    with pytest.raises(ParameterError) as exc:
        mp.run(presets=[PAPER], n_samples=bad, engines=["e1"])
    assert str(exc.value) == f"-n: {bad!r} must be an integer >= 1"
    assert fake_run.get == []


# -- planted_bugs helpers -----------------------------------------------------------------------
def test_written_files_names_and_text(tmp_path):
    angle = TETRAHEDRAL_ANGLE + 0.01
    files = pb._written_files(PAPER, tmp_path, edit=lambda t: t + "<!--e-->",
                              tetrahedral_angle=angle)
    assert files.floating_urdf == tmp_path / "floating.urdf"
    assert files.paper_urdf == tmp_path / "paper_coords.urdf"
    assert files.mjcf == tmp_path / "model.xml"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["floating.urdf", "model.xml", "paper_coords.urdf"]
    assert files.floating_urdf.read_text() == models.urdf_text(
        PAPER, "floating", tetrahedral_angle=angle) + "<!--e-->"
    assert files.paper_urdf.read_text() == models.urdf_text(
        PAPER, "paper_coords", tetrahedral_angle=angle) + "<!--e-->"
    assert files.mjcf.read_text() == models.mjcf_text(PAPER, tetrahedral_angle=angle) + "<!--e-->"
    assert files.floating_urdf.read_text() != models.urdf_text(PAPER, "floating") + "<!--e-->"


def test_run_matrix_checks_concatenates(monkeypatch):
    calls = []

    def check_matrices(e, params, n=None):
        calls.append((e, params, n))
        return [f"{e}-1", f"{e}-2"]

    monkeypatch.setattr(pb, "check_matrices", check_matrices)
    assert pb._run_matrix_checks(["a", "b"], PAPER, 7) == ["a-1", "a-2", "b-1", "b-2"]
    assert calls == [("a", PAPER, 7), ("b", PAPER, 7)]


def test_run_trajectory_check_arguments(monkeypatch):
    seen = {}

    class Eng:
        capabilities = "caps"

        def simulate(self, sc, **kw):
            seen["sim"] = (sc, kw)
            return "traj"

    def reference_trajectory(sc, params, n):
        seen["ref"] = (sc, params, n)
        return "ref"

    def check_trajectory(tr, ref, caps, params):
        seen["check"] = (tr, ref, caps, params)
        return ["r"]

    monkeypatch.setattr(pb, "reference_trajectory", reference_trajectory)
    monkeypatch.setattr(pb, "check_trajectory", check_trajectory)
    assert pb._run_trajectory_check(Eng(), PAPER) == ["r"]
    sc, kw = seen["sim"]
    assert sc.name == "free_slow" and sc.t_end == 1.0  # 1 s of the free_slow scenario
    assert kw == {"t_end": 1.0, "n_samples": 101, "dt": 2e-3}
    assert seen["ref"] == (sc, PAPER, 101)
    assert seen["check"] == ("traj", "ref", "caps", PAPER)


@pytest.fixture
def fake_model_files(monkeypatch):
    import crossval.engines as engines_pkg

    log = SimpleNamespace(written=[], got=[], closed=[], names=("m1", "m2"))

    def written(params, tmp, edit=lambda t: t, tetrahedral_angle=TETRAHEDRAL_ANGLE):
        log.written.append((params, tmp, edit, tetrahedral_angle))
        return "files"

    class Eng:
        def __init__(self, name):
            self.name = name

        def close(self):
            log.closed.append(self.name)

    def get_engine(e, params, files):
        log.got.append((e, params, files))
        return Eng(e)

    monkeypatch.setattr(pb, "_written_files", written)
    monkeypatch.setattr(pb, "get_engine", get_engine)
    monkeypatch.setattr(pb, "_run_matrix_checks", lambda engines, params, n: [(e.name, n) for e in engines])
    monkeypatch.setattr(engines_pkg, "engines_declaring", lambda cap: log.names)
    return log


def test_model_file_results_tetrahedral_angle(fake_model_files, tmp_path):
    out = pb._model_file_results("tetrahedral_angle", PAPER, tmp_path, 5)
    assert out == [("m1", 5), ("m2", 5)]
    ((params, tmp, edit, angle),) = fake_model_files.written
    assert params is PAPER and tmp == tmp_path and edit("abc") == "abc"
    assert angle == pytest.approx(TETRAHEDRAL_ANGLE + math.pi / 180.0, abs=1e-15)  # + 1 degree
    assert fake_model_files.got == [("m1", PAPER, "files"), ("m2", PAPER, "files")]
    assert fake_model_files.closed == ["m1", "m2"]


def test_model_file_results_swap_and_thin_shell(fake_model_files, tmp_path):
    pb._model_file_results("swap_pendulums_3_4", PAPER, tmp_path, 5)
    ((params, _, edit, angle),) = fake_model_files.written
    assert params is PAPER and angle == TETRAHEDRAL_ANGLE
    assert edit('"pendulum_3" "bob_4" "pendulum_1"') == '"pendulum_4" "bob_3" "pendulum_1"'
    fake_model_files.written.clear()
    pb._model_file_results("thin_shell_inertia", PAPER, tmp_path, 5)
    ((params, _, edit, angle),) = fake_model_files.written
    assert params.static_inertia == "thin_shell" and angle == TETRAHEDRAL_ANGLE
    assert edit('"pendulum_3"') == '"pendulum_3"'


def test_model_file_results_no_engine(fake_model_files, tmp_path):
    fake_model_files.names = ()
    with pytest.raises(EngineNotAvailable) as exc:
        pb._model_file_results("tetrahedral_angle", PAPER, tmp_path, 5)
    assert str(exc.value) == "tetrahedral_angle: no engine with capabilities.model_file_mutations loads"


# -- planted_bugs.run_mutation / mutation_score -------------------------------------------------
def test_run_mutation_unknown_name():
    with pytest.raises(ParameterError) as exc:
        pb.run_mutation("nope")
    assert str(exc.value) == f"mutation: unknown mutation 'nope'; known: {', '.join(pb.MUTATIONS)}"


def test_run_mutation_model_files(monkeypatch):
    seen = []

    def results(name, params, tmp, n):
        seen.append((name, params, n))
        return [SimpleNamespace(passed=True, message="m ok"), SimpleNamespace(passed=False, message="m bad")]

    monkeypatch.setattr(pb, "_model_file_results", results)
    r = pb.run_mutation("tetrahedral_angle")
    assert seen == [("tetrahedral_angle", PAPER, 20)]  # default n = 20
    assert (r.name, r.description) == ("tetrahedral_angle", pb.MUTATIONS["tetrahedral_angle"])
    assert r.caught and r.failing == ["m bad"] and r.checks_run == 2 and r.skipped == ""


def test_mutation_score(monkeypatch):
    monkeypatch.setattr(pb, "MUTATIONS", {"a": "A desc", "b": "B desc", "c": "C desc"})
    calls = []

    def run_mutation(name, params, n):
        calls.append((name, params, n))
        if name == "b":
            raise EngineNotAvailable("b: engine absent")
        return pb.MutationResult(name=name, description="d", caught=(name == "a"))

    monkeypatch.setattr(pb, "run_mutation", run_mutation)
    score, results = pb.mutation_score()
    assert calls == [("a", PAPER, 20), ("b", PAPER, 20), ("c", PAPER, 20)]
    assert score == 0.5  # 1 caught of the 2 that ran; the skipped one counts in neither
    assert [r.name for r in results] == ["a", "b", "c"]
    skipped = results[1]
    assert (skipped.name, skipped.description, skipped.caught, skipped.skipped) == (
        "b", "B desc", False, "b: engine absent")
    assert [r.skipped for r in results] == ["", "b: engine absent", ""]
    score, _ = pb.mutation_score(PRESETS["prototype"], 3)
    assert calls[-1] == ("c", PRESETS["prototype"], 3)


def test_mutation_score_nothing_ran(monkeypatch):
    monkeypatch.setattr(pb, "MUTATIONS", {"a": "A desc"})

    def run_mutation(name, params, n):
        raise EngineNotAvailable("none")

    monkeypatch.setattr(pb, "run_mutation", run_mutation)
    score, results = pb.mutation_score()
    assert score == 0.0 and len(results) == 1 and results[0].caught is False
