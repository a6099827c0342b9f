"""The small parts of the check families that the report and the run read without a check of
their own: Table 1's settings and notes in the report, the planted-bugs job's one check and its
wording, and where a plugin family's source is read from. Expected values are written out by
hand."""

from __future__ import annotations

import pytest

from crossval.checks.planted_bugs import MutationResult
from crossval.errors import ParameterError
from crossval.families import registry
from crossval.families.base import Family
from crossval.families.planted_bugs import run as planted_run
from crossval.families.table1.report import table1_notes, table1_settings


def test_table1_settings_in_their_order_with_the_robot_preset_last():
    table = {"meta": {"scipy": "1.14.1", "seed": 12, "numpy": "2.1.0", "n_samples": 20000,
                      "python": "3.11.7", "params": {"name": "prototype", "R": 0.2},
                      "other": "not shown"}}
    assert table1_settings(table) == [
        ("seed", "12"), ("configurations sampled", "20000"), ("Python", "3.11.7"),
        ("numpy", "2.1.0"), ("scipy", "1.14.1"), ("robot preset", "prototype")]


def test_table1_settings_leave_out_what_the_table_does_not_record():
    assert table1_settings({"meta": {"seed": 0, "scipy": "1"}}) == [("seed", "0"), ("scipy", "1")]
    assert table1_settings({"meta": {"seed": 3, "params": {"R": 1.0}}}) == [("seed", "3")]
    assert table1_settings({"meta": {"seed": 3, "params": None}}) == [("seed", "3")]
    assert table1_settings({"meta": {"params": {"name": ""}}}) == []
    assert table1_settings({}) == []


def test_table1_notes_are_the_lines_after_header_cells_and_reasons():
    text = ("Table 1 header\nsecond header line\n\n"
            "design cell computed\n---\ncells row 1\ncells row 2\n\n"
            "not reproduced because\n\n"
            "reading one\n   \nreading two\n\n"
            "engines agree\n\n\n")
    assert table1_notes(text) == ["reading one", "reading two", "engines agree"]
    assert table1_notes("a\n\nb\n\nc") == []
    assert table1_notes("a b\n\nc d\n\ne f\n\ng h i\nj") == ["g h i", "j"]


def _fake_results(*results):
    calls = []

    def mutation_score(params, n=20):
        calls.append((params, n))
        ran = [r for r in results if not r.skipped]
        return sum(r.caught for r in ran) / len(ran), list(results)

    return mutation_score, calls


def test_the_planted_bugs_job_counts_missed_bugs_and_names_those_not_run(monkeypatch):
    score, calls = _fake_results(
        MutationResult("swap", "swapped rows", caught=True, checks_run=4),
        MutationResult("sign", "gravity sign", caught=False, checks_run=4),
        MutationResult("drake", "drake's inertia", caught=False, skipped="drake not installed"),
        MutationResult("bullet", "bullet's axis", caught=False, skipped="pybullet not installed"))
    monkeypatch.setattr(planted_run.planted_bugs, "mutation_score", score)
    out = planted_run.planted_bugs_job("the robot")
    assert calls == [("the robot", 20)]
    (check,) = out["checks"]
    assert (check.area, check.quantity, check.engine) == ("mutations", "mutations_missed", "*")
    assert check.where == "2 planted bugs (2 not run: engine missing)"
    assert check.value == 1.0 and not check.passed
    assert check.details == {"score": 0.5, "caught": 1, "planted": 2}
    assert [r["name"] for r in out["rows"]] == ["swap", "sign", "drake", "bullet"]
    assert out["rows"][2]["skipped"] == "drake not installed"


def test_the_planted_bugs_job_with_every_bug_run_says_only_how_many(monkeypatch):
    score, _ = _fake_results(MutationResult("a", "A", caught=True),
                             MutationResult("b", "B", caught=True),
                             MutationResult("c", "C", caught=True))
    monkeypatch.setattr(planted_run.planted_bugs, "mutation_score", score)
    (check,) = planted_run.planted_bugs_job(None)["checks"]
    assert check.where == "3 planted bugs"
    assert check.value == 0.0 and check.passed
    assert check.details == {"score": 1.0, "caught": 3, "planted": 3}


class _EntryPoint:
    """An entry point as importlib.metadata gives one; ``dist`` absent when none is known."""

    def __init__(self, value, obj, dist=None):
        self.name, self.value, self._obj = "ep", value, obj
        if dist is not None:
            self.dist = dist

    def load(self):
        return self._obj


def test_a_plugin_family_without_a_distribution_is_from_its_module():
    fam = registry._load(_EntryPoint("pkg_a.families:FAMILY", Family("extra", "Extra")))
    assert fam.source == "pkg_a.families" and fam.name == "extra"
    fam = registry._load(_EntryPoint("pkg_b", Family("extra", "Extra")))
    assert fam.source == "pkg_b"


def test_a_plugin_family_with_a_distribution_is_from_it():
    from types import SimpleNamespace

    fam = registry._load(_EntryPoint("pkg_a.families:FAMILY", Family("extra", "Extra"),
                                     dist=SimpleNamespace(name="crossval-extra")))
    assert fam.source == "crossval-extra"


def test_a_plugin_family_that_is_not_one_is_refused():
    with pytest.raises(ParameterError, match=r"entry point 'ep' = 'm:X' of group "
                                             r"'crossval.families': int is not a"):
        registry._load(_EntryPoint("m:X", 3))


def _mutation_record(**over):
    rec = {"date": "2026-01-02", "command": "python mutation_testing/run.py", "tool": "mutmut 3.8.1",
           "total": 10, "killed": 8, "score": 0.8, "target": 0.9, "unexplained": 1,
           "survivors": [{"name": "a"}, {"name": "b"}], "per_module": {"m.py": {}}}
    rec.update(over)
    return rec


def test_the_checking_code_mutation_record_as_the_report_shows_it(tmp_path):
    import json

    path = tmp_path / "result.json"
    path.write_text(json.dumps(_mutation_record()))
    assert planted_run.checking_code_mutation(path) == {
        "date": "2026-01-02", "command": "python mutation_testing/run.py", "tool": "mutmut 3.8.1",
        "total": 10, "killed": 8, "score": 0.8, "target": 0.9, "unexplained": 1, "survivors": 2}
    assert planted_run.checking_code_mutation(tmp_path / "absent.json") is None


@pytest.mark.parametrize("text, why", [
    ("{not json", "JSONDecodeError"),
    ('{"date": "x"}', "KeyError"),
    (None, "TypeError"),
], ids=["not-json", "missing-field", "survivors-not-a-list"])
def test_a_broken_mutation_record_is_one_line_naming_the_file(tmp_path, text, why):
    import json

    from crossval.errors import DataFileError

    path = tmp_path / "result.json"
    path.write_text(text if text is not None else json.dumps(_mutation_record(survivors=3)))
    with pytest.raises(DataFileError) as exc:
        planted_run.checking_code_mutation(path)
    message = str(exc.value)
    assert message.startswith(f"{path}: not a mutation result ({why}")
    assert "\n" not in message


def test_the_matrices_part_collects_the_reference_settings_beside_the_engines():
    from types import SimpleNamespace

    from crossval.engines import reference_engine
    from crossval.families.base import Plan, RunContext
    from crossval.families.matrices.run import PART as matrices_part
    from crossval.foundations.params import PAPER

    reference = reference_engine()
    ctx = RunContext(options=SimpleNamespace(quick=False, n_configs=7, seed=1), params=PAPER,
                     engines=("mujoco",), reference=reference)
    out = {"checks": ["c1", "c2"], "heatmaps": {"mujoco": [[0.0]]}, "literal": {"mujoco": 0.3},
           "settings": {"mujoco": {"timestep": 0.001}}, "versions": {"mujoco": "3.0"}}
    got = matrices_part.collect(ctx, Plan(), {("matrices",): out}, [])
    assert got.checks == ["c1", "c2"]
    assert got.data == {"matrices": {"entrywise_max_abs": {"mujoco": [[0.0]]},
                                     "paper_literal_min_rel": {"mujoco": 0.3}, "n_configs": 7}}
    assert got.svgs == {}
    assert got.provenance["versions"] == {"mujoco": "3.0"}
    settings = got.provenance["engine_settings"]
    assert list(settings) == [reference, "mujoco"] and settings["mujoco"] == {"timestep": 0.001}
    from crossval.engines import get_engine

    assert settings[reference] == get_engine(reference, PAPER).settings()
    quick = RunContext(options=SimpleNamespace(quick=True, n_configs=7, seed=1), params=PAPER,
                       engines=("mujoco",), reference=reference)
    drawn = matrices_part.collect(quick, Plan(), {("matrices",): {**out, "svgs": {"k": ["<svg/>"]}}},
                                  [])
    assert drawn.svgs == {"k": ["<svg/>"]} and drawn.data["matrices"]["n_configs"] == 20


def _planted(name, caught, skipped="", failing=()):
    return {"name": name, "description": f"{name} planted", "caught": caught,
            "failing": list(failing), "checks_run": 0 if skipped else 5, "skipped": skipped}


def test_the_planted_bugs_section_and_summary_read_each_bug():
    from crossval.families.planted_bugs.report import PART as planted_report
    from crossval.families.planted_bugs.report import mutation_counts

    results = {"mutations": [_planted("swap", True, failing=["M (mujoco) 0.3", "G (drake)"]),
                             _planted("sign", False),
                             _planted("axis", False, skipped="pybullet not installed")],
               "checking_code_mutation": {"killed": 8, "total": 10}, "created": "2026-01-02"}
    assert mutation_counts(results) == {"caught": 1, "planted": 2, "not_run": 1}
    section = planted_report.section(results)
    assert section["mutations"] == [
        {"name": "swap", "description": "swap planted", "caught": "caught",
         "first": "M (mujoco) 0.3", "n_failing": 2, "checks_run": 5},
        {"name": "sign", "description": "sign planted", "caught": "MISSED", "first": "-",
         "n_failing": 0, "checks_run": 5},
        {"name": "axis", "description": "axis planted", "caught": "NOT RUN: pybullet not installed",
         "first": "-", "n_failing": 0, "checks_run": 0}]
    assert section["checking_mutation"] == {"killed": 8, "total": 10}
    assert section["created"] == "2026-01-02"
    summary = planted_report.summary(results)
    assert summary.verdict == "The checks caught 1 of 2 planted physics bugs."
    assert summary.areas == {"mutations": "1/2 planted physics bugs caught (1 not run: engine missing)"}


def test_the_planted_bugs_summary_without_bugs_or_with_all_run():
    from crossval.families.base import ReportSummary
    from crossval.families.planted_bugs.report import PART as planted_report

    assert planted_report.section({"created": "x"}) is None
    assert planted_report.summary({}) == ReportSummary()
    every = {"mutations": [_planted("a", True), _planted("b", True)], "created": "x"}
    assert planted_report.summary(every).areas == {"mutations": "2/2 planted physics bugs caught"}
    assert planted_report.section(every)["checking_mutation"] is None
    none_ran = {"mutations": [_planted("a", False, skipped="no engine")], "created": "x"}
    assert planted_report.summary(none_ran).verdict == ""
    assert planted_report.summary(none_ran).areas == {
        "mutations": "0/0 planted physics bugs caught (1 not run: engine missing)"}


def test_table1_counts_and_summary_from_its_cells(monkeypatch):
    from crossval.families.table1 import report as t1_report

    rows = [{"verdict": "reproduced"}, {"verdict": "not reproduced"}, {"verdict": "reproduced"},
            {"verdict": "reproduced (text)"}]
    assert t1_report.table1_counts(rows) == {"reproduced": 2, "not_reproduced": 2, "total": 4}
    assert t1_report.table1_counts([]) is None
    monkeypatch.setattr(t1_report, "table1_cells", lambda table: table["rows"])
    summary = t1_report.PART.summary({"table1": {"rows": rows}})
    assert summary.verdict == "The paper's Table 1: 2 of 4 cells reproduced, 2 not."
    assert summary.rows == [{"label": "Table 1 cells", "href": "#table1",
                             "text": "2 reproduced, 2 not reproduced (of 4)",
                             "meaning": "findings on the paper, not pass/fail of the engines",
                             "severity": "near"}]
    assert summary.quick == "no Table 1"
    assert summary.areas == {"table1": "the engines' cross-check of the Table 1 geometry"}
    every = t1_report.PART.summary({"table1": {"rows": [{"verdict": "reproduced"}]}})
    assert every.rows[0]["severity"] == "pass"
    assert every.rows[0]["text"] == "1 reproduced, 0 not reproduced (of 1)"
    empty = t1_report.PART.summary({"table1": None})
    assert (empty.verdict, empty.rows, empty.quick) == ("", [], "no Table 1")


def test_table1_links_only_its_own_findings():
    from crossval.families.table1.report import PART as t1_part

    assert t1_part.links({"id": "table1_torque_arm", "title": "x"}, {}) == [("Table 1", "#table1")]
    assert t1_part.links({"id": "eq22", "title": "Table 1 disagrees"}, {}) == [("Table 1", "#table1")]
    assert t1_part.links({"id": "eq22", "title": "table one"}, {}) == []
    assert t1_part.links({}, {}) == []
    assert t1_part.section({}) == {"table1_rows": [], "table1_settings": [], "table1_notes": []}


def _matrix_check(quantity, engine, value, passed=True):
    return {"quantity": quantity, "engine": engine, "value": value, "passed": passed}


def _matrices_results(*extra):
    return {"matrices": {"paper_literal_min_rel": {"mujoco": 0.25, "drake": 0.3}},
            "checks": [_matrix_check("mass_matrix", "mujoco", 1e-13),
                       _matrix_check("mass_matrix", "drake", 2e-13),
                       _matrix_check("paper_literal_disagreement", "mujoco", 0.25),
                       *extra]}


def test_the_eq22_24_finding_says_paper_wrong_on_passing_checks_with_their_figures():
    from crossval.families.matrices.findings import PART as matrices_findings

    (finding,) = matrices_findings.collect(_matrices_results(
        _matrix_check("energy_drift", "mujoco", 1.0, passed=False)))
    assert finding["id"] == "eq22_24_double_counting"
    assert finding["verdict"] == "paper wrong"
    assert finding["figures"]["paper_literal_min_rel"] == {"mujoco": 0.25, "drake": 0.3}
    assert finding["figures"]["corrected_max_rel"] == {"mujoco": 1e-13, "drake": 2e-13}
    assert finding["title"] == "Eq. 22-24 count the pendulum bobs' motion twice"
    assert finding["evidence"] == (
        "The corrected Lagrangian (point-mass bobs, K = 1/2 m |v|^2) agrees with every engine's "
        "M(q) to mujoco 1.0e-13, drake 2.0e-13 (relative Frobenius, worst configuration). The "
        "literal Eq. 22-24 (adding the parallel-axis rotational term) differs from every engine "
        "by at least mujoco 25.0%, drake 30.0%. At a typical pose each pendulum's diagonal entry "
        "of M is exactly 2.00 times the engines'. The parallel-axis term 1/2 w_i^T I_i w_i with "
        "I_i = m (|p_i|^2 1 - p_i p_i^T) is exactly 1/2 m |w_i x p_i|^2, the bob's motion about "
        "the centre, which the translational energy 1/2 m |v_i|^2 (Eq. 20) already contains.")
    # point-mass bobs: the literal parallel-axis term repeats the bob's m |w x p|^2, so each
    # pendulum's diagonal entry is the corrected one twice (up to the bob's own small inertia)
    ratio = finding["figures"]["pendulum_diagonal_ratio"]
    assert len(ratio) == 4 and all(abs(r - 2.0) < 1e-9 for r in ratio)


def test_the_eq22_24_finding_is_not_shown_when_its_checks_fail():
    from crossval.families.matrices.findings import eq22_24_double_counting

    results = _matrices_results(_matrix_check("mass_matrix", "pybullet", 0.1, passed=False),
                                _matrix_check("paper_literal_disagreement", "drake", 0.0,
                                              passed=False),
                                _matrix_check("mass_matrix", "pybullet", 0.2, passed=False))
    assert eq22_24_double_counting(results)["verdict"] == (
        "not shown: mass_matrix (pybullet), paper_literal_disagreement (drake) failed")


def test_the_pendulum_ratio_text_tells_equal_from_unequal_ratios():
    import numpy as np

    from crossval.families.matrices.findings import _ratio_text

    assert _ratio_text(np.array([2.0, 2.0, 2.0, 2.0])) == (
        "At a typical pose each pendulum's diagonal entry of M is exactly 2.00 times the engines'.")
    assert _ratio_text(np.array([1.5, 2.25, 1.75, 2.0])) == (
        "At a typical pose the pendulum diagonal entries are 1.50x to 2.25x the engines'.")
    assert _ratio_text(np.array([2.0, 2.0 + 1e-6])).startswith(
        "At a typical pose the pendulum diagonal entries are 2.00x to 2.00x")


def test_the_models_job_turns_each_finding_of_the_model_checks_into_its_check(monkeypatch):
    from types import SimpleNamespace

    from crossval.families.models import run as models_run
    from crossval.families.models.run import PART as models_part

    calls = []

    def parity_run(**kw):
        calls.append(kw)
        return SimpleNamespace(
            n_samples=kw["n_samples"],
            parity=[SimpleNamespace(engine="mujoco", preset="paper", max_error=1e-14, worst=[0.1]),
                    SimpleNamespace(engine="drake", preset="paper", max_error=2e-3, worst=[0.2])],
            lint={"a.urdf": ["no inertia"], "b.xml": ["x", "y"]},
            stale=["models/urdf/old.urdf"],
            rest_warnings={("paper", "pybullet"): {"contact": 2, "joint": 1},
                           ("paper", "mujoco"): {}})

    monkeypatch.setattr(models_run.model_parity, "run", parity_run)
    checks = models_run.models_checks("the robot", ("mujoco", "drake"), False, 7)
    assert calls == [{"presets": ["the robot"], "n_samples": 50, "seed": 7,
                      "engines": ("mujoco", "drake")}]
    got = [(c.quantity, c.engine, c.where, c.value, c.details) for c in checks]
    assert got == [
        ("model_parity", "mujoco", "paper, 50 angle sets", 1e-14, {"worst": [0.1]}),
        ("model_parity", "drake", "paper, 50 angle sets", 2e-3, {"worst": [0.2]}),
        ("lint_problems", "*", "all model files", 3.0,
         {"problems": {"a.urdf": ["no inertia"], "b.xml": ["x", "y"]}}),
        ("stale_model_files", "*", "models/", 1.0, {"stale": ["models/urdf/old.urdf"]}),
        ("engine_warnings", "pybullet", "paper, 1 s at rest", 3.0,
         {"warnings": {"contact": 2, "joint": 1}}),
        ("engine_warnings", "mujoco", "paper, 1 s at rest", 0.0, {"warnings": {}})]
    assert all(c.area == "models" for c in checks)
    models_run.models_checks("the robot", ("mujoco",), True, 3)
    assert calls[-1]["n_samples"] == 10 and calls[-1]["seed"] == 3

    from crossval.engines import reference_engine
    from crossval.families.base import RunContext

    ctx = RunContext(options=SimpleNamespace(quick=True, seed=5), params="the robot",
                     engines=("mujoco",), reference=reference_engine())
    plan = models_part.plan(ctx)
    (job,) = plan.jobs
    assert (job.key, job.fn, job.args, job.in_parent, job.label) == (
        ("models",), models_run.models_checks, ("the robot", ("mujoco",), True, 5), True,
        "models check")
    assert models_part.collect(ctx, plan, {("models",): ("c1", "c2")}, []).checks == ["c1", "c2"]


def test_the_heat_map_draws_log10_of_each_engine_worst_entrywise_difference(monkeypatch):
    import numpy as np

    from crossval.families.matrices import figures as matrices_figures

    drawn = {}

    def keep(fig, alt, tight=True):
        drawn["fig"], drawn["alt"] = fig, alt
        return "<svg>heat</svg>"

    monkeypatch.setattr(matrices_figures.draw, "to_svg", keep)
    a = np.full((9, 9), 1e-15)
    a[3, 4] = 0.0
    b = np.arange(81, dtype=float).reshape(9, 9) * 1e-16
    assert matrices_figures.heatmap_figure({"mujoco": a.tolist(), "drake": b.tolist()}) == (
        "<svg>heat</svg>")
    fig = drawn["fig"]
    panels = [ax for ax in fig.axes if ax.images]
    assert [ax.get_title() for ax in panels] == ["mujoco", "drake"]
    want_a = np.full((9, 9), -15.0)
    want_a[3, 4] = -18.0
    np.testing.assert_allclose(np.asarray(panels[0].images[0].get_array()), want_a, atol=1e-12)
    want_b = np.log10(np.maximum(b, 1e-18))
    np.testing.assert_allclose(np.asarray(panels[1].images[0].get_array()), want_b, atol=1e-12)
    assert panels[0].images[0].get_clim() == (-18, -12)
    labels = ["phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4"]
    assert [t.get_text() for t in panels[1].get_xticklabels()] == labels
    assert [t.get_text() for t in panels[1].get_yticklabels()] == labels
    colourbar = [ax for ax in fig.axes if not ax.images and ax.get_ylabel()]
    assert colourbar and colourbar[0].get_ylabel().startswith("log10 max |M_engine - M_Lagrangian|")
    assert drawn["alt"] == ("Heat maps of the largest entry-wise difference between each "
                            "engine's mass matrix and the Lagrangian's, log10, one panel per "
                            "engine.")
    matrices_figures.draw.pyplot().close(fig)


def test_the_heat_map_layout_size_colours_and_labels(monkeypatch):
    import numpy as np

    from crossval.families.matrices import figures as matrices_figures

    drawn = {}
    monkeypatch.setattr(matrices_figures.draw, "to_svg",
                        lambda fig, alt, tight=True: drawn.setdefault("fig", fig) and "")
    # no entry below 1e-18 and none above 1e-12: the colour limits are the fixed ones, not the
    # data's
    E = np.full((9, 9), 1e-14)
    E[0, 0], E[8, 8] = 1e-16, 1e-13
    matrices_figures.heatmap_figure({"a": E.tolist(), "b": E.tolist(), "c": E.tolist()})
    fig = drawn["fig"]
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 3
    for ax in panels:
        image = ax.images[0]
        assert image.get_clim() == (-18, -12) and image.get_cmap().name == "viridis"
        assert all(t.get_rotation() == 90 for t in ax.get_xticklabels())
        sizes = {t.get_fontsize() for t in ax.get_xticklabels() + ax.get_yticklabels()}
        assert sizes == {matrices_figures.draw.FONT_PT}
        assert not any(line.get_visible() for line in ax.get_xgridlines() + ax.get_ygridlines())
    (colourbar,) = [ax for ax in fig.axes if not ax.images]
    assert colourbar.get_position().y1 > 0 and len(fig.axes) == 4
    matrices_figures.draw.pyplot().close(fig)


def test_the_matrices_section_summary_links_and_figures():
    from crossval.families.matrices import report as mreport

    results = {"matrices": {"n_configs": 12, "paper_literal_min_rel": {"mujoco": 0.2512},
                            "entrywise_max_abs": {"mujoco": [[0.0]]}},
               "checks": [{"area": "matrices", "engine": "mujoco", "quantity": "mass_matrix",
                           "value": 2.5e-13, "bound": 1e-10, "severity": "pass", "where": "12 q"},
                          {"area": "known", "engine": "mujoco", "quantity": "period",
                           "value": 1.0, "bound": 2.0, "severity": "pass", "where": "x"}]}
    section = mreport.PART.section(results, {mreport.HEATMAP_SVG: "<svg>h</svg>"})
    assert [r["quantity"] for r in section["matrix_rows"]] == ["mass_matrix"]
    row = section["matrix_rows"][0]
    assert (row["engine"], row["severity"], row["where"]) == ("mujoco", "pass", "12 q")
    assert row["value"] == mreport.fmt(2.5e-13) and row["bound"] == mreport.fmt(1e-10)
    assert section["matrix_n"] == 12
    assert str(section["heatmap_svg"]) == "<svg>h</svg>"
    assert section["literal"] == {"mujoco": "25.1%"}
    assert str(mreport.PART.section(results)["heatmap_svg"]) == ""
    assert mreport.PART.section({"checks": []}) is None
    assert mreport.PART.summary(results).quick == "12 configurations"
    assert mreport.PART.summary({}).quick == ""
    assert mreport.PART.links({"evidence": "the Mass Matrix of x"}, {}) == [
        ("mass matrices", "#matrices")]
    assert mreport.PART.links({"figures": {"paper_literal_min_rel": 1}}, {}) == [
        ("mass matrices", "#matrices")]
    assert mreport.PART.links({"evidence": "the period"}, {}) == []
    assert mreport.PART.figures(results, {}) == {
        mreport.HEATMAP_SVG: (mreport.figures.heatmap_figure, ({"mujoco": [[0.0]]},))}
    assert mreport.PART.figures(results, {mreport.HEATMAP_SVG: "drawn"}) == {}
    assert mreport.PART.figures({"matrices": {}}, {}) == {}
    assert mreport.heatmap_svgs({}) == {}


def _cell(design, cell, verdict, reason=""):
    return {"design": design, "cell": cell, "paper": "p", "computed": "c", "verdict": verdict,
            "reason": reason}


def test_the_table1_finding_lists_each_cell_not_reproduced(monkeypatch):
    from crossval.families.table1 import findings as t1_findings
    from crossval.studies import table1 as t1_study

    cells = [_cell("four pendulums", "torque arm", "reproduced"),
             _cell("single pendulum", "eccentricity", "not reproduced", "too round"),
             _cell("four sliders", "directionality", "not reproduced", "rank 2")]
    monkeypatch.setattr(t1_study, "cells", lambda table: table["cells"])
    (finding,) = t1_findings.PART.collect({"table1": {"cells": cells}})
    assert finding["id"] == "table1" and finding["title"] == "Table 1 cells not reproduced"
    assert finding["verdict"] == "2 of 3 cells not reproduced"
    assert finding["evidence"] == (
        "single pendulum / eccentricity: paper p, computed c: too round. "
        "four sliders / directionality: paper p, computed c: rank 2.")
    assert finding["figures"] == {"not_reproduced": cells[1:]}
    (every,) = t1_findings.PART.collect({"table1": {"cells": cells[:1]}})
    assert every["verdict"] == "0 of 1 cells not reproduced"
    assert every["evidence"] == "Every cell reproduced."
    assert t1_findings.PART.collect({"table1": None}) == []
    assert t1_findings.PART.collect({}) == []


def _ctx(quick, engines=("mujoco",), seed=4, draw=False, n_configs=30, mutations=True):
    from types import SimpleNamespace

    from crossval.engines import reference_engine
    from crossval.families.base import RunContext

    options = SimpleNamespace(quick=quick, seed=seed, n_configs=n_configs, mutations=mutations)
    return RunContext(options=options, params="the robot", engines=engines,
                      reference=reference_engine(), draw=draw)


def test_the_table1_part_plans_one_pool_job_unless_quick(monkeypatch):
    from crossval.families.table1 import run as t1_run

    assert t1_run.PART.plan(_ctx(quick=True)).jobs == []
    (job,) = t1_run.PART.plan(_ctx(quick=False, engines=("mujoco", "drake"), seed=9)).jobs
    assert (job.key, job.fn, job.args, job.cost_s, job.in_parent, job.label) == (
        ("table1",), t1_run.table1_job, ("the robot", 9, ("mujoco", "drake")), 25.0, False,
        "table 1")
    monkeypatch.setattr(t1_run, "table1_checks", lambda table: ["cross-check of", table])
    got = t1_run.PART.collect(_ctx(quick=False), None, {("table1",): {"t": 1}}, [])
    assert got.checks == ["cross-check of", {"t": 1}] and got.data == {"table1": {"t": 1}}
    none = t1_run.PART.collect(_ctx(quick=True), None, {}, [])
    assert none.checks == [] and none.data == {"table1": None}


def test_the_planted_bugs_part_runs_in_the_parent_only_when_asked(monkeypatch):
    from crossval.families.planted_bugs import run as p_run

    assert p_run.PART.plan(_ctx(quick=False, mutations=False)).jobs == []
    (job,) = p_run.PART.plan(_ctx(quick=True)).jobs
    assert (job.key, job.fn, job.args, job.in_parent, job.label) == (
        ("planted",), p_run.planted_bugs_job, ("the robot",), True, "mutations")
    monkeypatch.setattr(p_run, "checking_code_mutation", lambda: {"score": 0.9})
    got = p_run.PART.collect(_ctx(quick=True), None,
                             {("planted",): {"checks": ["c"], "rows": [{"name": "a"}]}}, [])
    assert got.checks == ["c"]
    assert got.data == {"mutations": [{"name": "a"}], "checking_code_mutation": {"score": 0.9}}
    empty = p_run.PART.collect(_ctx(quick=True), None, {}, [])
    assert empty.checks == [] and empty.data["mutations"] == []


def test_the_matrices_part_plans_one_parent_job_with_the_configurations():
    from crossval.families.matrices import run as m_run

    plan = m_run.PART.plan(_ctx(quick=False, engines=("mujoco", "drake"), seed=3, draw=True,
                                n_configs=30))
    (job,) = plan.jobs
    assert (job.key, job.fn, job.args, job.in_parent, job.label) == (
        ("matrices",), m_run.matrices_job, ("the robot", ("mujoco", "drake"), 30, 3, True), True,
        "M, V, G against the reference")
    assert plan.options == {"n_configs": 30}
    assert m_run.PART.plan(_ctx(quick=True, n_configs=30)).options == {"n_configs": 20}
    assert m_run.n_configs(_ctx(quick=True).options) == 20


def test_the_matrices_job_on_real_engines_for_another_robot():
    """The prototype (SI units, not the paper robot) on MuJoCo and Pinocchio: every engine's
    four checks at the asked configurations and seed, each passing (M, V + G and G of the
    corrected Lagrangian; the literal Eq. 22-24 far enough from the engines)."""
    import numpy as np

    from crossval.families.matrices import report as mreport
    from crossval.families.matrices import run as m_run
    from crossval.foundations.params import PROTOTYPE

    out = m_run.matrices_job(PROTOTYPE, ("mujoco", "pinocchio"), 3, 11, True)
    assert sorted(out) == ["checks", "heatmaps", "literal", "settings", "svgs", "versions"]
    for engine in ("mujoco", "pinocchio"):
        heat = np.asarray(out["heatmaps"][engine])
        assert heat.shape == (9, 9) and heat.max() < 1e-8
        assert out["literal"][engine] > 1e-3
    assert [(c.engine, c.quantity) for c in out["checks"]] == [
        (e, q) for e in ("mujoco", "pinocchio")
        for q in ("mass_matrix", "bias", "gravity", "paper_literal_disagreement")]
    assert all(c.where.startswith("prototype, 3 configs, seed 11, ") for c in out["checks"])
    assert all(c.passed for c in out["checks"])
    from crossval.engines import get_engine

    for engine in ("mujoco", "pinocchio"):
        loaded = get_engine(engine, PROTOTYPE)
        try:
            assert out["settings"][engine] == loaded.settings()
            assert set(loaded.versions()) <= set(out["versions"])
        finally:
            loaded.close()
    assert set(out["settings"]) == {"mujoco", "pinocchio"}
    assert list(out["svgs"]) == [mreport.HEATMAP_SVG] and "<svg" in out["svgs"][mreport.HEATMAP_SVG]
    assert "svgs" not in m_run.matrices_job(PROTOTYPE, ("mujoco",), 2, 11, False)
