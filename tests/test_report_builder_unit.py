"""The report builder's plumbing (crossval/report/builder.py): which template a family's text
names, a family with its own template folder, figures drawn before the report reaching the
page, the per-area links and the animation without a reference.

Each expectation is the behaviour ReportPart's and the builder's docstrings state: a template is
its source text when it holds a newline, "{" or "<", else a file name under the family's
``template_dir`` (crossval's report/templates/sections when None); ``svgs`` are figures already
drawn, which the report shows and does not draw again. The results dict and the figure stubs are
test_report_unit's (no matplotlib, no engine).
"""

from __future__ import annotations

import dataclasses

import pytest
from markupsafe import Markup

from crossval.families import registry
from crossval.families.base import Family, ReportPart, ReportSummary
from crossval.foundations.params import PAPER
from crossval.report import builder
from tests.test_report_unit import calls, make_results  # noqa: F401 - calls: the figure stubs

GIVEN_ROBOT = '<svg id="given-robot"></svg>'


# -- _render -------------------------------------------------------------------------------------
@pytest.mark.parametrize(("template", "text"), [
    ("{{ word }}!", "alpha!"),                 # a "{" only
    ("<i>word</i>", "<i>word</i>"),            # a "<" only
    ("first line\nsecond line", "first line\nsecond line"),  # a newline only
])
def test_a_template_with_a_brace_a_tag_or_a_newline_is_its_source_text(template, text):
    got = builder._render(builder._env(), template, None, {"word": "alpha"})
    assert got == text and isinstance(got, Markup)


def test_a_template_name_is_a_file_of_crossvals_sections_or_of_the_family_folder(tmp_path):
    env = builder._env()
    page = builder._render(env, "family.html.j2", None,
                           {"anchor": "a1", "title": "T", "body": Markup("<p>b</p>")})
    assert page == '<section id="a1" data-section="a1">\n<h2>T</h2>\n<p>b</p>\n</section>'
    (tmp_path / "mine.html.j2").write_text("<b>{{ word }}</b>")
    assert builder._render(env, "mine.html.j2", str(tmp_path), {"word": "alpha"}) == \
        "<b>alpha</b>"
    # the family's folder, not crossval's, is where its names are looked up
    (tmp_path / "family.html.j2").write_text("own {{ word }}")
    assert builder._render(env, "family.html.j2", str(tmp_path), {"word": "x"}) == "own x"


def test_source_text_of_a_family_with_a_folder_includes_from_that_folder(tmp_path):
    (tmp_path / "part.html.j2").write_text("<u>{{ word }}</u>")
    got = builder._render(builder._env(), "{% include 'part.html.j2' %}", str(tmp_path),
                          {"word": "beta"})
    assert got == "<u>beta</u>"


# -- a family with its own template folder -------------------------------------------------------
class _PluginReport(ReportPart):
    anchor = "plugin-part"
    title = "Plugin <checks>"
    template = "body.html.j2"
    summary_template = "summary.html.j2"

    def __init__(self, folder, data, summary_data):
        self.template_dir, self.data, self.summary_data = folder, data, summary_data

    def section(self, results, svgs=None):
        return self.data

    def summary(self, results):
        return ReportSummary(data=self.summary_data)


@pytest.fixture
def plugin(monkeypatch, tmp_path):
    """Installs plugin families (after the built-ins); returns the folder of their templates."""
    (tmp_path / "body.html.j2").write_text('<p class="plugin-body">{{ word }}</p>\n')
    (tmp_path / "summary.html.j2").write_text('<p class="plugin-summary">{{ word }}</p>\n')
    added: list[Family] = []
    real = registry.with_part

    def with_part(part):
        return real(part) + tuple(f for f in added if getattr(f, part) is not None)
    monkeypatch.setattr(registry, "with_part", with_part)

    def add(name, report):
        added.append(Family(name=name, title=name, report=report))
    return tmp_path, add


def test_a_plugin_familys_section_and_summary_come_from_its_folder(plugin):
    folder, add = plugin
    add("plugin", _PluginReport(str(folder), {"word": "alpha"}, {"word": "beta"}))
    html = builder.build_html(make_results(), {builder.ROBOT_SVG: GIVEN_ROBOT})
    assert ('<section id="plugin-part" data-section="plugin-part">\n<h2>Plugin &lt;checks&gt;'
            '</h2>\n<p class="plugin-body">alpha</p>') in html
    assert '<p class="plugin-summary">beta</p>' in html


def test_summary_parts_need_a_template_and_data(plugin):
    folder, add = plugin
    no_template = _PluginReport(str(folder), None, {"word": "gamma"})
    no_template.summary_template = ""
    no_template.anchor = "plugin-two"
    add("plugin", _PluginReport(str(folder), None, None))  # a template, no data
    add("plugin_two", no_template)                         # data, no template
    add("plugin_three", _PluginReport(str(folder), None, {"word": "delta"}))
    ctx = builder.context(make_results(), {builder.ROBOT_SVG: GIVEN_ROBOT})
    mine = [p for p in ctx["summary_parts"] if p["template_dir"] == str(folder)]
    assert mine == [{"template": "summary.html.j2", "template_dir": str(folder),
                     "data": {"word": "delta"}}]
    # no section data: no section, and the page still renders
    assert "plugin-part" not in [s["anchor"] for s in ctx["family_sections"]]


# -- figures drawn before the report -------------------------------------------------------------
def test_a_given_robot_drawing_is_shown_and_not_drawn_again(calls, tmp_path):  # noqa: F811
    results = make_results()
    results["params"] = {f.name: getattr(PAPER, f.name) for f in dataclasses.fields(PAPER)}
    svgs = {builder.ROBOT_SVG: GIVEN_ROBOT}
    assert builder.drawn(results, svgs)[builder.ROBOT_SVG] == GIVEN_ROBOT
    assert builder.context(results, svgs)["robot_svg"] == GIVEN_ROBOT
    assert GIVEN_ROBOT in builder.build_html(results, svgs)
    _, html_path = builder.write_outputs(results, tmp_path, svgs)
    assert GIVEN_ROBOT in html_path.read_text()
    assert [name for name, _ in calls if name == "robot_figure"] == []
    # without it, the robot is drawn here, once
    assert 'data-figure="robot_figure"' in builder.drawn(results)[builder.ROBOT_SVG]
    assert [name for name, _ in calls if name == "robot_figure"] == ["robot_figure"]


# -- area_rows -----------------------------------------------------------------------------------
def test_area_rows_take_the_first_meaning_and_link_of_each_area():
    results = {"summary": {"areas": {
        "energy": {"passed": 1, "failed": 0, "near": 0},
        "matrices": {"passed": 2, "failed": 1, "near": 0},
        "contact": {"passed": 0, "failed": 0, "near": 1}}}}
    summaries = [ReportSummary(areas={"energy": "E - E0 = W"}, area_links={"energy": "#scen"}),
                 ReportSummary(areas={"energy": "other", "matrices": "M(q)"},
                               area_links={"energy": "#other", "matrices": "#matrices"})]
    assert builder.area_rows(results, summaries) == [
        {"area": "energy", "passed": 1, "failed": 0, "near": 0, "meaning": "E - E0 = W",
         "href": "#scen"},
        {"area": "matrices", "passed": 2, "failed": 1, "near": 0, "meaning": "M(q)",
         "href": "#matrices"},
        {"area": "contact", "passed": 0, "failed": 0, "near": 1, "meaning": "", "href": ""}]


# -- animation -----------------------------------------------------------------------------------
class _Frames:
    def frames(self, results):
        return {"roll": {"t": [0.0, 0.1]}, "spin": {"t": [0.0]}}


def test_animation_without_a_reference_engine(monkeypatch):
    monkeypatch.setattr(builder, "_parts", lambda: [_Frames()])
    results = {"options": {"animation_scenario": "spin"},
               "engines": {"pinocchio": {"kind": "exact", "color": "#1f77b4", "linestyle": "-"}}}
    got = builder.animation(results)
    assert (got["reference"], got["default"], list(got["scenarios"])) == \
        (None, "spin", ["roll", "spin"])
    results["engines"]["exact_ref"] = {"kind": "reference", "color": "#222222"}
    results["options"] = {}
    got = builder.animation(results)
    assert (got["reference"], got["default"]) == ("exact_ref", "roll")



# -- the first screen's tiers and the provenance's settings --------------------------------------
def test_tiers_are_the_documented_bounds_without_a_leading_exponent_zero(monkeypatch):
    results = make_results()
    assert builder.context(results)["tiers"] == [  # crossval/checks/grades.py's docstring
        {"name": "exact", "bound": "1e-7"}, {"name": "tight_contact", "bound": "1e-5"},
        {"name": "contact", "bound": "1e-3"}, {"name": "qualitative", "bound": "1e-1"}]
    monkeypatch.setattr(builder, "tier_bounds", lambda: {"loose": 20.0, "fine": 3e-12})
    assert builder.context(results)["tiers"] == [
        {"name": "loose", "bound": "2e+1"}, {"name": "fine", "bound": "3e-12"}]


def test_setting_and_option_rows_are_json_but_for_text():
    results = make_results()
    results["engine_settings"] = {"lagrangian": {"integrator": "DOP853", "rtol": 1e-10},
                                  "pinocchio": {"dt": 0.001, "contact": None, "names": ["a"]}}
    results["options"] = {"seed": 7, "quick": True, "engines": ["pinocchio"], "preset": "paper"}
    ctx = builder.context(results)
    assert ctx["engine_setting_rows"] == {
        "lagrangian": [("integrator", "DOP853"), ("rtol", "1e-10")],
        "pinocchio": [("dt", "0.001"), ("contact", "null"), ("names", '["a"]')]}
    assert ctx["option_rows"] == [("seed", "7"), ("quick", "true"), ("engines", '["pinocchio"]'),
                                  ("preset", '"paper"')]


def test_the_sweep_figure_draws_the_models_in_the_results_styles(monkeypatch):
    got = []
    monkeypatch.setattr(builder.figures, "sweep_figure",
                        lambda dist, engines=None: got.append((dist, engines)) or "<svg/>")
    engines = {"mujoco": {"color": "#ff7f0e", "linestyle": ":"}}
    sweep = {"source": "out/sweep_summary.json", "summary": {"distributions": {}}}
    assert builder._sweep(sweep, engines)["svg"] == "<svg/>"
    assert got == [({}, engines)]
