"""The report's closed-loop section (crossval/families/closed_loop/report.py
``closed_loop_section``, crossval/report/templates/sections/closed_loop.html.j2, the figures
``closed_loop_path_figure``, ``closed_loop_sensor_figure`` and ``closed_loop_difference_figure``
of crossval/families/closed_loop/figures.py) on a small hand-made results
dict.

No engine runs. The ``closed_loop`` part has the layout ``crossval run`` writes
(crossval/closedloop/study.py), its numbers taken from a real ``crossval run --quick`` (the line
scenario) and its checks made by ``make_result`` as the study makes them (so their bounds and
reasons are the tolerance table's). Three models ran (the reference pinocchio, lagrangian,
mujoco), pybullet did not; the other scenarios were not run. The series are short (seven
samples), so the three figures draw in a second or two.
"""

from __future__ import annotations

import copy
import math
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from crossval.checks.results import CheckResult, make_result, summarize
from crossval.families.closed_loop import figures
from crossval.families.closed_loop import report as closed_loop_report
from crossval.families.common import figures as draw
from crossval.families.common.format import fmt
from crossval.report import builder
from tests.test_report_known import make_results as known_results

SCENARIO = "line"
DESCRIPTION = "heading 0 at 0.25 R/s along the x axis (cross-track term)"
REFERENCE = "pinocchio"
CHANNELS = ("encoder", "encoder_rate", "gyro", "accel", "tracker")
#: A real quick run's line scenario: tracking, sensor differences and path difference per model.
RUNS = {
    "lagrangian": ({"cross_track_max": 0.0260893494956511, "cross_track_end": 0.011405365168298268,
                    "speed_error_end": 0.025417164118187507},
                   {"encoder": 1.51e-13, "encoder_rate": 2.64e-13, "gyro": 8.04e-14,
                    "accel": 2.22e-12, "tracker": 2.09e-13}, 2.14e-13),
    "pinocchio": ({"cross_track_max": 0.026089349495647833, "cross_track_end": 0.011405365164275842,
                   "speed_error_end": 0.025417164185326246}, None, None),
    "mujoco": ({"cross_track_max": 0.026089349428581977, "cross_track_end": 0.011405365170425187,
                "speed_error_end": 0.02541716180918424},
               {"encoder": 5.115162515778593e-09, "encoder_rate": 7.64176687484408e-08,
                "gyro": 1.8800488922610104e-08, "accel": 3.4572987406278344e-07,
                "tracker": 3.228049161307922e-09}, 1.4643939796402764e-09),
}
PYBULLET_WHY = "no closed_loop_plant (capabilities.closed_loop is False)"
QUICK_WHY = "not run: --closed-loop named others"
COLOURS = {"lagrangian": "#222222", "pinocchio": "#1f77b4", "mujoco": "#d62728",
           "pybullet": "#2ca02c"}


def _series(k: int) -> dict:
    t = np.linspace(0.0, 6.0, 7)
    wave = [np.sin(t + i + 1e-3 * k).tolist() for i in range(4)]
    return {"t": t.tolist(), "x": (0.25 * t).tolist(), "y": (-0.004 * t * (6 - t)).tolist(),
            "speed": [0.25] * 7, "tau_max": [0.1] * 7, "gyro": wave[:3],
            "accel": [w for w in wave[:2]] + [(-0.5 * t).tolist()], "encoder": wave}


def _checks(model: str, tracking: dict, diffs: dict | None, path: float | None) -> list[dict]:
    """The model's checks as crossval.closedloop.study.assemble makes them."""
    out = [make_result("closed_loop", "closed_loop_completed", model, f"{SCENARIO}: {DESCRIPTION}",
                       0.0, case=SCENARIO, details={"stopped": None}),
           make_result("closed_loop", "closed_loop_tracking", model, f"{SCENARIO}: cross_track_max",
                       tracking["cross_track_max"], case=SCENARIO, details=tracking)]
    for channel, value in (diffs or {}).items():
        out.append(make_result("closed_loop", f"closed_loop_{channel}", model,
                               f"{SCENARIO}: {channel} against {REFERENCE}", value, case=SCENARIO))
    if path is not None:
        out.append(make_result("closed_loop", "closed_loop_path", model,
                               f"{SCENARIO}: path against {REFERENCE}", path, case=SCENARIO))
    return [c.as_dict() for c in out]


def make_results() -> dict:
    """The known-answers test's hand-made results with a closed loop added (tests may change it)."""
    r = known_results()
    models, checks = {}, []
    for k, (m, (tracking, diffs, path)) in enumerate(RUNS.items()):
        models[m] = {"stopped": None, "wall_time_s": 5.0 + k, "settings": {"dt": 1e-4},
                     "tracking": tracking, "sensor_diff": diffs, "path_diff": path,
                     "series": _series(k)}
        checks += _checks(m, tracking, diffs, path)
    r["closed_loop"] = {
        "scenarios": {SCENARIO: {"scenario": SCENARIO, "description": DESCRIPTION, "t_end": 6.0,
                                 "reference": REFERENCE, "control_rate_hz": 100.0, "kind": "line",
                                 "models": models, "not_run": {"pybullet": PYBULLET_WHY}}},
        "not_run": {s: QUICK_WHY for s in ("turn", "stop", "disturbance")}}
    for m, colour in COLOURS.items():
        r["engines"].setdefault(m, {"ran": True, "reason": "", "kind": "contact"})["color"] = colour
    _set_checks(r, r["checks"] + checks)
    return r


def _set_checks(r: dict, checks: list[dict]) -> None:
    r["checks"] = checks
    summary = summarize([CheckResult.from_dict(c) for c in checks])
    r["summary"] = {**r["summary"], **summary}


def _check(r: dict, model: str, quantity: str) -> dict:
    (c,) = [c for c in r["checks"] if c["area"] == "closed_loop" and c["engine"] == model
            and c["quantity"] == f"closed_loop_{quantity}"]
    return c


class _Page(HTMLParser):
    """Section ids, navigation links, the cells' texts of each closed-loop table row (by row id)
    and the figures (data-figure) of the page."""

    def __init__(self, html: str):
        super().__init__(convert_charrefs=True)
        self.sections, self.nav, self.rows, self.figures, self.texts = [], [], {}, [], {}
        self._row = self._cell = self._text = None
        self._in_nav = False
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section" and "data-section" in attrs:
            self.sections.append(attrs["id"])
        self._in_nav = self._in_nav or tag == "nav"
        if tag == "a" and self._in_nav:
            self.nav.append(attrs["href"])
        if tag == "tr" and (attrs.get("id") or "").startswith("closed-loop-"):
            self._row = attrs["id"]
            self.rows[self._row] = []
        if tag == "td" and self._row is not None:
            self._cell = ""
        if tag == "br" and self._cell is not None:
            self._cell += " "
        if tag == "figure" and attrs.get("data-figure", "").startswith("closed-loop"):
            self.figures.append(attrs["data-figure"])
        if attrs.get("id") in ("closed-loop-intro", "closed-loop-counts"):
            self._text = attrs["id"]
            self.texts[self._text] = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data
        if self._text is not None:
            self.texts[self._text] += data

    def handle_endtag(self, tag):
        self._in_nav = self._in_nav and tag != "nav"
        if tag == "td" and self._cell is not None:
            self.rows[self._row].append(" ".join(self._cell.split()))
            self._cell = None
        if tag == "tr":
            self._row = None
        if tag == "p":
            self._text = None

    def row(self, model: str) -> list[str]:
        return self.rows[f"closed-loop-{SCENARIO}-{model}"]


@pytest.fixture(scope="module")
def page() -> _Page:
    return _Page(builder.build_html(make_results()))


def _bound(c: dict) -> str:
    return "bound <= " + fmt(c["bound"])


def test_every_model_has_its_tracking_value_bound_and_verdict_from_its_check(page):
    r = make_results()
    for m in RUNS:
        cells = page.row(m)
        c = _check(r, m, "tracking")
        assert c["passed"] and c["bound"] > 0
        # the measure in R, its bound; the verdict once per row (a cell says only FAIL)
        assert cells[1].startswith(f"cross_track_max {fmt(c['value'])} R {_bound(c)}")
        assert "PASS" not in cells[1]
        assert cells[0].startswith(m) and "PASS" in cells[0]
    assert "(reference)" in page.row(REFERENCE)[0]
    assert "compared with it" in page.row(REFERENCE)[3]  # no difference of the reference to itself


def test_every_difference_shows_its_checks_value_bound_and_verdict(page):
    r = make_results()
    for m in ("lagrangian", "mujoco"):
        cells = page.row(m)
        assert len(cells) == 4 + len(CHANNELS)  # model, tracking, completed, path, channels
        for cell, quantity in zip(cells[3:], ("path", *CHANNELS)):
            c = _check(r, m, quantity)
            assert cell.startswith(f"{fmt(c['value'])} {_bound(c)}"), (m, quantity)
            assert "PASS" not in cell and "FAIL" not in cell, (m, quantity)  # the row's says it
        assert cells[0] == f"{m} PASS ({3 + len(CHANNELS)} checks) wall time " \
            f"{fmt(r['closed_loop']['scenarios'][SCENARIO]['models'][m]['wall_time_s'])} s"


def test_a_failed_check_shows_as_failed():
    r = make_results()
    accel = _check(r, "mujoco", "accel")
    failed = make_result("closed_loop", "closed_loop_accel", "mujoco", accel["where"],
                         3.0 * accel["bound"], case=SCENARIO).as_dict()
    assert not failed["passed"] and failed["bound"] == accel["bound"]
    _set_checks(r, [failed if c is accel else c for c in r["checks"]])
    p = _Page(builder.build_html(r))
    cells = p.row("mujoco")
    # its grade: the tightest of the documented tiers its value meets
    grade = next(n for n, b in (("exact", 1e-7), ("tight_contact", 1e-5), ("contact", 1e-3),
                                ("qualitative", 1e-1), ("none", math.inf)) if failed["value"] <= b)
    assert cells[3 + 1 + CHANNELS.index("accel")] == \
        f"{fmt(failed['value'])} {_bound(failed)} grade {grade} FAIL"
    assert cells[0].startswith("mujoco FAIL: accel")
    assert "PASS" in p.row("lagrangian")[0]  # the others untouched
    n = sum(c["area"] == "closed_loop" for c in r["checks"])
    assert " ".join(p.texts["closed-loop-counts"].split()).startswith(
        f"{n - 1} of {n} closed-loop checks within their bounds, 1 not")


def test_a_stopped_run_fails_and_says_why():
    r = make_results()
    r["closed_loop"]["scenarios"][SCENARIO]["models"]["mujoco"]["stopped"] = "gimbal lock at 3 s"
    done = _check(r, "mujoco", "completed")
    stopped = make_result("closed_loop", "closed_loop_completed", "mujoco", done["where"], 1.0,
                          case=SCENARIO).as_dict()
    _set_checks(r, [stopped if c is done else c for c in r["checks"]])
    cells = _Page(builder.build_html(r)).row("mujoco")
    assert cells[2] == "stopped: gimbal lock at 3 s FAIL"
    assert cells[0].startswith("mujoco FAIL: completed")


def test_a_missing_check_is_never_shown_as_passed():
    r = make_results()
    gyro = _check(r, "lagrangian", "gyro")
    _set_checks(r, [c for c in r["checks"] if c is not gyro])
    cells = _Page(builder.build_html(r)).row("lagrangian")
    value = r["closed_loop"]["scenarios"][SCENARIO]["models"]["lagrangian"]["sensor_diff"]["gyro"]
    assert cells[3 + 1 + CHANNELS.index("gyro")] == f"{fmt(value)} bound - grade - NO CHECK"
    assert cells[0].startswith("lagrangian NO CHECK")


def test_models_and_scenarios_not_run_are_listed_with_their_reasons(page):
    assert page.row("pybullet") == ["pybullet not run", f"NOT RUN (not a pass): {PYBULLET_WHY}"]
    counts = " ".join(page.texts["closed-loop-counts"].split())
    assert f"not run (not a pass): turn, stop, disturbance: {QUICK_WHY}" in counts


def test_the_paragraph_says_what_is_compared(page):
    text = " ".join(page.texts["closed-loop-intro"].split())
    for words in ("same controller code", "same simulated sensors", "100 Hz",
                  "sample by sample", f"exact reference's ({REFERENCE})"):
        assert words in text, words


def test_the_section_follows_the_known_answers_in_the_navigation(page):
    assert page.sections.index("closed-loop") == page.sections.index("known-answers") + 1
    assert "#closed-loop" in page.nav
    r = make_results()
    del r["known_answers"]
    ctx = builder.context(r)
    assert ctx["sections"][3:5] == ("scenarios", "closed-loop")


def test_results_without_a_closed_loop_have_no_section():
    r = make_results()
    del r["closed_loop"]
    p = _Page(builder.build_html(r))
    assert "closed-loop" not in p.sections and "#closed-loop" not in p.nav and not p.figures
    assert closed_loop_report.closed_loop_section(r) is None
    assert closed_loop_report.closed_loop_section({**r, "closed_loop": {}}) is None


def test_each_scenario_has_its_three_figures_with_every_model(page):
    # the differences from the reference first: the main figure
    assert page.figures == ["closed-loop-differences", "closed-loop-sensors", "closed-loop-path"]
    r = make_results()
    (job_diff, job_path, job_sensors) = closed_loop_report.closed_loop_jobs(r)
    assert job_path[0] is figures.closed_loop_path_figure
    assert job_sensors[0] is figures.closed_loop_sensor_figure
    assert job_diff[0] is figures.closed_loop_difference_figure
    for fn, args in (job_path, job_sensors):
        svg = fn(*args)
        assert svg.startswith("<svg")
        for m in RUNS:  # every model named in the legend, the reference as such
            assert re.search(rf">{m}( \(reference\))?<", svg), (fn.__name__, m)
        assert f">{REFERENCE} (reference)<" in svg


def _drawn_lines(fn, args, monkeypatch) -> list[list[tuple[str, np.ndarray]]]:
    """(label, y data) of every line of each axes of the figure ``fn(*args)`` as drawn."""
    svg, seen = draw.to_svg, []

    def keep(fig, alt, tight=True):
        seen.append([[(ln.get_label(), np.asarray(ln.get_ydata(), dtype=float)) for ln in ax.lines]
                     for ax in fig.axes])
        return svg(fig, alt, tight)

    monkeypatch.setattr(draw, "to_svg", keep)
    fn(*args)
    monkeypatch.undo()
    (lines,) = seen
    return lines


def test_the_difference_figure_shows_each_models_difference_from_the_reference(monkeypatch):
    """Every model but the reference in the legend, and the lines drawn are the distance and
    the accelerometer difference computed here by hand from the series, a planted difference
    included; an exact match is drawn at the floor, not dropped from the log axis."""
    r = make_results()
    scenario = r["closed_loop"]["scenarios"][SCENARIO]
    models = scenario["models"]
    models["mujoco"]["series"]["x"][3] += 3e-3  # a planted path difference of 5e-3 m at t = 3 s
    models["mujoco"]["series"]["y"][3] += 4e-3
    models["lagrangian"]["series"]["accel"][2][4] += 0.7  # a planted 0.7 m/s^2 in accel z
    (job,) = [j for j in closed_loop_report.closed_loop_jobs(r) if j[0] is figures.closed_loop_difference_figure]
    svg = job[0](*job[1])
    assert svg.startswith("<svg") and 'aria-label="Closed loop: difference from the reference' in svg
    for m in ("lagrangian", "mujoco"):
        assert f">{m}<" in svg, m
    assert f">{REFERENCE}<" not in svg and f">{REFERENCE} (reference)<" not in svg
    ref = models[REFERENCE]["series"]
    floor = figures.DIFF_FLOOR
    want = {}
    for m in ("lagrangian", "mujoco"):
        s = models[m]["series"]
        path = np.hypot(np.subtract(s["x"], ref["x"]), np.subtract(s["y"], ref["y"]))
        accel = np.abs(np.subtract(s["accel"], ref["accel"])).max(axis=0)
        want[m] = (np.maximum(path, floor), np.maximum(accel, floor))
    assert want["mujoco"][0][3] == pytest.approx(5e-3, rel=1e-12)  # the planted distance ...
    assert np.all(want["mujoco"][0][[0, 1, 2, 4, 5, 6]] == floor)  # ... else an exact match
    assert want["lagrangian"][1][4] == pytest.approx(0.7, abs=2e-3)
    got = figures.closed_loop_differences({m: e["series"] for m, e in models.items()}, REFERENCE)
    assert list(got) == ["lagrangian", "mujoco"]
    lines = _drawn_lines(*job, monkeypatch)
    assert [label for label, _ in lines[0]] == ["lagrangian", "mujoco"]  # in the legend
    assert [label[0] for label, _ in lines[1]] == ["_", "_"]  # not again
    for k, m in enumerate(("lagrangian", "mujoco")):
        t, path, accel = got[m]
        np.testing.assert_array_equal(t, models[m]["series"]["t"])
        for i, (drawn, mine) in enumerate(zip((path, accel), want[m])):
            np.testing.assert_array_equal(drawn, mine)
            np.testing.assert_array_equal(lines[i][k][1], mine)
    caption = closed_loop_report.closed_loop_section(r)["scenarios"][0]["captions"]["differences"]
    for words in (f"reference {REFERENCE}", "log scale", "(lagrangian, mujoco)",
                  "|(x, y) - (x_ref, y_ref)|", "accelerometer",
                  "every 100th control tick",  # 1-s samples at 100 Hz
                  "bounds are in the table", "drawn at 1e-16"):
        assert words in caption, words


def test_a_run_that_stopped_early_is_compared_where_it_ran():
    r = make_results()
    series = {m: e["series"] for m, e in r["closed_loop"]["scenarios"][SCENARIO]["models"].items()}
    s = series["mujoco"]
    series["mujoco"] = {**s, "t": s["t"][:4], "x": s["x"][:4], "y": s["y"][:4],
                        "accel": [a[:4] for a in s["accel"]]}
    got = figures.closed_loop_differences(series, REFERENCE)
    assert [len(a) for a in got["mujoco"]] == [4, 4, 4] and len(got["lagrangian"][0]) == 7
    assert figures.closed_loop_differences(series, "drake") == {}  # no reference: nothing drawn


@pytest.mark.parametrize("name", ["closed_loop_path_figure", "closed_loop_sensor_figure",
                                  "closed_loop_difference_figure"])
def test_the_figures_are_drawn_once_and_hold_everything(name, monkeypatch):
    """Laid out by fit (one draw), everything inside the figure with a small margin, and a
    reused figure draws the same SVG as a new one."""
    svg, seen = draw.to_svg, []

    def check(fig, alt, tight=True):
        assert not tight, "drawn twice"
        w, h = fig.get_size_inches()
        box = fig.get_tightbbox(fig.canvas.get_renderer())
        seen.append((box.x0, box.y0, w - box.x1, h - box.y1))
        return svg(fig, alt, tight)

    r = make_results()
    other = copy.deepcopy(r)
    for e in other["closed_loop"]["scenarios"][SCENARIO]["models"].values():
        e["series"]["y"] = [30 * v for v in e["series"]["y"]]
        e["series"]["gyro"] = [[100 * v for v in g] for g in e["series"]["gyro"]]
        e["series"]["accel"] = [[100 * v for v in a] for a in e["series"]["accel"]]
    fn = getattr(figures, name)
    (args,) = [a for f, a in closed_loop_report.closed_loop_jobs(r) if f is fn]
    (args2,) = [a for f, a in closed_loop_report.closed_loop_jobs(other) if f is fn]
    draw._SHELLS.clear()
    new = fn(*args)
    fn(*args2)
    assert fn(*args) == new
    monkeypatch.setattr(draw, "to_svg", check)
    fn(*args)
    fn(*args2)
    for margins in seen:
        assert all(0.02 <= m <= 0.75 for m in margins), (name, margins)
