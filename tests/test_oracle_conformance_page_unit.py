"""Unit tests of the conformance report's pieces (crossval/oracle/conformance.py), fast: hand-made
checks and profiles, the expected rows, texts and settings written here, the figures read back
through what the SVG carries (its ``cv-figure-data`` metadata, read with the json module) and
through matplotlib's own objects, the files read back with json."""

from __future__ import annotations

import html
import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from markupsafe import Markup

from crossval import __version__
from crossval.errors import ParameterError
from crossval.families.common import figures as draw
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.grading import reference as ref
from crossval.grading.bounds import tolerance
from crossval.grading.verdict import OracleCheck
from crossval.oracle import conformance as C
from crossval.oracle.checks import Report

TIERS = ("exact", "tight_contact", "contact", "qualitative")
BOUNDS = {"exact": 1e-7, "tight_contact": 1e-5, "contact": 1e-3, "qualitative": 1e-1}


def _tiers(left=None, held=None):
    """Per-tier horizons: ``left[name]`` the time it was left (None: held the whole 0.5 s)."""
    left, held = left or {}, held or {}
    return {n: {"bound": BOUNDS[n], "held_until_s": held.get(n, 0.5), "left_at_s": left.get(n),
                "whole_horizon": left.get(n) is None} for n in TIERS}


def _profile(**kw):
    p = {"tiers": _tiers(), "grade": "exact", "tier": "exact", "bound": 1e-7, "horizon_s": 0.5,
         "n_samples": 51, "first_divergence_s": None, "groups": {}, "lift_off": {},
         "series": {"t": [0.0, 0.25, 0.5], "path": [1e-9, 2e-9, 3e-9],
                    "orientation": [1e-10, 0.0, 4e-10], "pendulum": [None, 1e-8, 2e-8]}}
    p.update(kw)
    return p


# -- recording the submission's samples -----------------------------------------------------------
class Submission:
    __marker__ = "dunder of the submission"
    name = "sub"

    def __init__(self, out=None):
        self.out = out
        self.calls = []

    def mass_matrix(self, q):
        return "M of " + q

    def simulate(self, scenario, t):
        self.calls.append((scenario, t))
        return self.out


def test_recording_keeps_what_simulate_returns_and_passes_the_rest_through():
    t = [0.0, 0.01, 0.02]
    out = np.arange(30.0).reshape(3, 10)
    sub = Submission(out)
    rec = C.RecordingImplementation(sub)
    assert rec.name == "sub" and rec.samples == {} and rec.mass_matrix("q") == "M of q"
    assert rec.simulate("s1", t) is out and sub.calls == [("s1", t)]
    kept = rec.samples["trajectory:s1"]
    assert list(kept) == ["t", "q"] and kept["t"].dtype == float and kept["t"].tolist() == t
    assert kept["q"].tolist() == out[:, :9].tolist()
    out[0, 0] = -1.0
    assert kept["q"][0, 0] == 0.0  # a copy
    with pytest.raises(AttributeError) as e:
        rec.__marker__  # noqa: B018 - dunders are never delegated
    assert e.value.args == ("__marker__",)
    with pytest.raises(AttributeError):
        rec.missing  # noqa: B018
    with pytest.raises(AttributeError):
        object.__new__(C.RecordingImplementation).anything  # noqa: B018 - no _impl: no recursion


@pytest.mark.parametrize("out", [np.zeros((3, 8)), np.zeros((2, 9)), np.zeros(27),
                                 np.zeros((3, 9, 1)), "not numbers", [[1, 2], [3]], None],
                         ids=["8 columns", "2 rows", "flat", "3-d", "text", "ragged", "None"])
def test_recording_ignores_what_is_not_a_trajectory(out):
    rec = C.RecordingImplementation(Submission(out))
    assert rec.simulate("s", [0.0, 0.1, 0.2]) is out and rec.samples == {}


def test_recording_keeps_numbers_as_floats():
    rec = C.RecordingImplementation(Submission([[k] * 9 for k in range(3)]))
    rec.simulate("s", [0, 1, 2])
    kept = rec.samples["trajectory:s"]
    assert kept["t"].dtype == float and kept["q"].dtype == float
    assert kept["q"][2].tolist() == [2.0] * 9


def test_recording_keeps_exactly_nine_columns_and_names_a_nameless_one():
    class Nameless:
        def simulate(self, scenario, t):
            return np.ones((len(t), 9))

    rec = C.RecordingImplementation(Nameless())
    assert rec.name == "Nameless"
    rec.simulate("s", np.array([0.0, 1.0]))
    assert rec.samples["trajectory:s"]["q"].shape == (2, 9)
    assert not hasattr(C.RecordingImplementation(object()), "simulate")


def test_samples_from_trajectory_file_reads_the_trajectory_kind(monkeypatch):
    from crossval.oracle import files

    got = []
    monkeypatch.setattr(files, "file_samples",
                        lambda path, kind, scenario: got.append((path, kind, scenario)) or {"x": 1})
    assert C.samples_from_trajectory_file("a.csv") == {"x": 1}
    assert C.samples_from_trajectory_file("b.csv", "paper_free") == {"x": 1}
    assert got == [("a.csv", "trajectory", None), ("b.csv", "trajectory", "paper_free")]


# -- formatting -----------------------------------------------------------------------------------
def test_numbers_seconds_and_anchors():
    assert [C._fmt(v) for v in (math.nan, np.float64("nan"), None, 0.0, 0.5, 1e-5, 12345.0, 3,
                                "x")] == ["-", "-", "-", "0", "0.5", "1.00e-05", "1.23e+04",
                                          "3", "x"]
    assert C._seconds(0.123456) == "0.1235 s" and C._seconds(5) == "5 s"
    assert C._anchor("trajectory:paper free/x_y-Z9") == "check-trajectory-paper-free-x_y-Z9"
    assert C._anchor("a.b") == "check-a-b"


def test_tier_cells_say_how_long_each_tier_held():
    p = {"tiers": _tiers(left={"exact": 0.0, "tight_contact": 0.0, "contact": 0.13},
                         held={"exact": 0.0, "tight_contact": 0.0, "contact": 0.12})}
    p["tiers"]["tight_contact"]["left_at_s"] = 0.0
    assert C.tier_cells(p) == [
        {"tier": "exact", "bound": "1e-07", "text": "never", "cls": "fail", "left_at": "0 s"},
        {"tier": "tight_contact", "bound": "1e-05", "text": "never", "cls": "fail",
         "left_at": "0 s"},
        {"tier": "contact", "bound": "1e-03", "text": "until 0.12 s", "cls": "near",
         "left_at": "0.13 s"},
        {"tier": "qualitative", "bound": "1e-01", "text": "whole", "cls": "pass",
         "left_at": None}]


def _check(name="mass_matrix", status="pass", value=1e-12, tol=1e-10, **kw):
    return OracleCheck(name=name, status=status, value=value, tolerance=tol,
                       tolerance_name=kw.pop("tolerance_name", "oracle_mass_matrix"),
                       quantity=kw.pop("quantity", "mass matrix"),
                       where=kw.pop("where", "configuration 'paper_pose'"), **kw)


def test_check_row_of_a_matrix_check():
    c = _check(note="a note", seconds=1.236)
    assert C.check_row(c, "r1-") == {
        "name": "mass_matrix", "id": "r1-check-mass_matrix", "status": "pass", "cls": "pass",
        "quantity": "mass matrix", "value": "1.00e-12", "bound": "<= 1e-10",
        "tolerance_name": "oracle_mass_matrix", "where": "configuration 'paper_pose'",
        "note": "a note", "tier": "-", "grade": None, "horizon": "",
        "no_grade": "not graded (a matrix check)", "tiers": [], "seconds": "1.24"}
    row = C.check_row(_check(status="fail", value=1e-10 * (1 + 1e-12)))
    assert (row["cls"], row["bound"], row["value"], row["id"]) == (
        "fail", "> 1e-10", "1.00e-10", "check-mass_matrix")
    assert C.check_row(_check(value=1e-10))["bound"] == "<= 1e-10"


def test_check_row_of_a_skipped_and_of_a_trajectory_check():
    row = C.check_row(_check("trajectory:paper_free", "skip", note="no simulate"))
    assert (row["value"], row["bound"], row["cls"], row["status"]) == ("-", "-", "near", "skip")
    assert row["no_grade"] == "not graded (no samples compared)"
    p = _profile(grade="contact", tier="contact", horizon_s=0.42,
                 tiers=_tiers(left={"exact": 0.0, "tight_contact": 0.2},
                              held={"exact": 0.0, "tight_contact": 0.19}))
    row = C.check_row(_check("trajectory:paper_free", value=2e-4, tol=1e-3,
                             details={"profile": p}), "r0-")
    assert (row["tier"], row["grade"], row["horizon"], row["no_grade"]) == (
        "contact", "contact", "0.42 s", "")
    assert [h["text"] for h in row["tiers"]] == ["never", "until 0.19 s", "whole", "whole"]
    assert row["value"] == "2.00e-04" and row["bound"] == "<= 1e-03"


def test_plain_extras_structure_rows_and_compact_values():
    d = {"name": "n", "text": "t", "residual": 0.1, "factor": 0.25, "count": 3,
         "columns": ["x", "y"], "entries": np.arange(50).reshape(5, 10), "pair": (1, 2.5),
         "equivalent": [{"name": "a", "residual": 1e-5}, {}], 7: None}
    assert C._plain_extras(d) == [
        ("factor", "0.25"), ("count", "3"), ("columns", "x, y"),
        ("entries", ", ".join(str(k) for k in range(40))), ("pair", "1.0, 2.5"),
        ("equivalent", "a (residual 1.00e-05); ? (residual -)"), ("7", "None")]
    assert C._structure_rows(None) == [] and C._structure_rows(["a"]) == []
    assert C._structure_rows({"kind": "offset", "worst": {"entry": (5, 5), "by": 1e-4},
                              "n": 2}) == [("kind", "offset"),
                                           ("worst", "entry: [5, 5]; by: 1.00e-04"), ("n", "2")]
    assert C._compact({"a": [0.5, {"b": math.nan}], "c": "d"}) == "{a: [0.5, {b: -}], c: d}"
    assert C._compact(list(range(41))) == "[" + ", ".join(map(str, range(40))) + " ...]"
    assert C._compact(tuple(range(40))) == "[" + ", ".join(map(str, range(40))) + "]"
    assert C._compact(2.0) == "2" and C._compact(None) == "None"


def test_headline_and_failure():
    c = _check("bias", "fail", 1.23456e-5, 1e-10, tolerance_name="oracle_bias", quantity="bias",
               where="configuration 'x'", diagnosis="degrees", note="see below",
               details={"diagnoses": [{"name": "degrees", "text": "angles in degrees",
                                       "residual": 1e-14, "factor": 57.3},
                                      {"text": "no name", "residual": None},
                                      {"name": "no text"}],
                        "per_column_max_error": {"phi": 0.5, "x": math.nan},
                        "error_structure": {"kind": "scale"}})
    message = "FAIL bias: bias error 1.23e-05 > 1e-10 (oracle_bias) at configuration 'x'"
    assert C._headline(c) == message
    assert C._headline(_check(value=1e-10)) == ("PASS mass_matrix: mass matrix error 1e-10 <= "
                                                "1e-10 (oracle_mass_matrix) at configuration "
                                                "'paper_pose'")
    assert C._headline(_check("t:s", "skip", note="why")) == "SKIP t:s: why"
    assert C.failure(c, "r2-", "impl") == {
        "name": "bias", "id": "r2-check-bias-diagnosis", "implementation": "impl",
        "message": message, "has_extras": True, "note": "see below", "diagnosis": "degrees",
        "diagnoses": [{"name": "degrees", "text": "angles in degrees", "residual": "1.00e-14",
                       "extras": [("factor", "57.3")]},
                      {"name": "?", "text": "no name", "residual": "-", "extras": []},
                      {"name": "no text", "text": "", "residual": "-", "extras": []}],
        "structure": [("kind", "scale")], "columns": [("phi", "0.5"), ("x", "-")]}
    bare = C.failure(_check("gravity", "fail", 1.0, 1e-10))
    assert (bare["diagnosis"], bare["diagnoses"], bare["structure"], bare["columns"],
            bare["has_extras"], bare["implementation"], bare["id"]) == (
        "no recognised pattern", [], [], [], False, "", "check-gravity-diagnosis")
    plain = C.failure(_check("gravity", "fail", 1.0, 1e-10, details={"diagnoses": [
        {"name": "a", "text": "b", "residual": 0.0}]}))
    assert plain["has_extras"] is False and plain["diagnoses"][0]["residual"] == "0"


# -- figures --------------------------------------------------------------------------------------
def _capture(monkeypatch, render=False):
    """What each figure given to draw.to_svg draws, read from matplotlib's objects; its SVG
    (``render``) or, faster, only the SVG's figure data (draw.figure_data)."""
    from matplotlib.colors import to_hex

    shots = []
    real = draw.to_svg

    def to_svg(fig, alt, tight=True):
        ax = fig.axes[0]
        leg = ax.get_legend()
        shots.append({
            "alt": alt, "size": tuple(fig.get_size_inches()),
            "lines": [{"label": ln.get_label(), "lw": ln.get_linewidth(), "color": to_hex(
                ln.get_color()), "dash": ln._unscaled_dash_pattern, "draw": ln.get_drawstyle(),
                "x": np.asarray(ln.get_xdata(), dtype=float).tolist(),
                "y": np.asarray(ln.get_ydata(), dtype=float).tolist(), "marker": ln.get_marker(),
                "kinds": (np.asarray(ln.get_xdata()).dtype.kind,
                          np.asarray(ln.get_ydata()).dtype.kind),
                "mfc": ln.get_markerfacecolor(), "mec": to_hex(ln.get_markeredgecolor()),
                "ms": ln.get_markersize()} for ln in ax.lines],
            "legend": [t.get_text() for t in leg.get_texts()],
            "handles": [(h.get_linewidth(), to_hex(h.get_color()), h._unscaled_dash_pattern,
                         h.get_marker(), h.get_linestyle(), h.get_markerfacecolor(),
                         to_hex(h.get_markeredgecolor()), h.get_markersize())
                        for h in leg.legend_handles],
            "legend_anchor": leg.get_bbox_to_anchor()._bbox.bounds[:2],
            "ylim": ax.get_ylim(), "xlim": ax.get_xlim(), "yscale": ax.get_yscale(),
            "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(), "title": ax.get_title()})
        if render:
            return real(fig, alt, tight)
        data = draw.figure_data(fig)
        draw.pyplot().close(fig)
        return f'<svg aria-label="{html.escape(alt)}"><metadata class="cv-figure-data">' + \
            html.escape(json.dumps(data), quote=False) + "</metadata></svg>"

    monkeypatch.setattr(draw, "to_svg", to_svg)
    return shots


def _figure_data(svg: str) -> dict:
    text = re.search(r'<metadata class="cv-figure-data">(.*?)</metadata>', svg, flags=re.S)
    return json.loads(html.unescape(text.group(1)))


SOLID, DOT = (0, None), (0, (1.0, 2.0))
TIER_DASH = [SOLID, (0, (6.0, 2.0)), (0, (3.0, 2.0)), (0, (1.0, 2.0))]
ALT = ("contact path in shell radii, orientation and pendulum angles in radians, log scale, "
       "with the four tier bounds as horizontal lines and the checked horizon as a vertical line.")


def test_error_figure_of_a_check_that_held_every_tier(monkeypatch):
    shots = _capture(monkeypatch)
    svg = C.error_figure(_profile())
    s = shots[0]
    assert s["alt"] == "Error against the reference over time: " + ALT
    assert f'aria-label="{html.escape(s["alt"])}"' in svg and s["title"] == ""
    assert s["size"] == (5.6, 2.7)
    labels = ["contact path |(x, y) - ref| / R (R)", "orientation angle (rad)",
              "largest pendulum angle error (rad)"]
    lines = s["lines"]
    assert [ln["label"] for ln in lines[:3]] == labels
    assert [ln["color"] for ln in lines[:3]] == ["#8c564b", "#e377c2", "#bcbd22"]
    assert {ln["lw"] for ln in lines[:3]} == {1.3} and {ln["draw"] for ln in lines[:3]} == {"default"}
    assert lines[0]["y"] == [1e-9, 2e-9, 3e-9] and lines[1]["y"] == [1e-10, 1e-16, 4e-10]
    assert math.isnan(lines[2]["y"][0]) and lines[2]["y"][1:] == [1e-8, 2e-8]
    assert lines[0]["x"] == [0.0, 0.25, 0.5]
    tiers = lines[3:7]
    assert [ln["y"] for ln in tiers] == [[BOUNDS[n]] * 2 for n in TIERS]
    assert [ln["dash"] for ln in tiers] == TIER_DASH and {ln["lw"] for ln in tiers} == {0.9}
    assert {ln["color"] for ln in tiers} == {"#444444"}
    horizon = lines[7]
    assert len(lines) == 8 and horizon["x"] == [0.5, 0.5] and horizon["color"] == "#000000"
    assert horizon["lw"] == 1.0
    assert s["legend"] == labels + [f"tier {n}: {BOUNDS[n]:.0e}" for n in TIERS] + [
        "checked horizon: 0.5 s", "(error 0 drawn at 1e-16)"]
    assert [h[2] for h in s["handles"][3:7]] == TIER_DASH
    assert {h[:2] for h in s["handles"][3:7]} == {(0.9, "#444444")}
    assert s["handles"][7][:2] == (1.0, "#000000") and s["handles"][8][4] == "None"
    assert s["legend_anchor"] == (1.01, 1.0)
    assert s["ylim"] == pytest.approx((1e-16 / 3, 0.3), rel=1e-12)
    assert s["ylim"][0] == 1e-16 / 3  # a third of the zero floor, below every tier
    assert s["xlim"] == pytest.approx((0.0, 0.51), rel=1e-12)
    assert (s["yscale"], s["xlabel"], s["ylabel"]) == ("log", "t (s)", "error (R; rad)")
    data = _figure_data(svg)["axes"][0]
    assert data["yscale"] == "log" and [ln["label"] for ln in data["lines"][:3]] == labels


def test_error_figure_of_a_check_that_left_tiers(monkeypatch):
    shots = _capture(monkeypatch)
    p = _profile(tier="tight_contact", first_divergence_s=0.2, horizon_s=0.4,
                 tiers=_tiers(left={"exact": 0.1, "tight_contact": 0.2}),
                 series={"t": [0.0, 0.4], "path": [1e-9, 0.5], "orientation": [-1.0, 1e-3],
                         "pendulum": [1e-9, 2e-9]})
    C.error_figure(p, "impl: trajectory:s")
    s = shots[0]
    assert s["alt"] == "Error against the reference over time of impl: trajectory:s: " + ALT
    assert s["title"] == "impl: trajectory:s"
    lines = s["lines"]
    assert {ln["draw"] for ln in lines[:3]} == {"steps-post"}  # two samples: steps
    assert math.isnan(lines[1]["y"][0]) and lines[1]["y"][1] == 1e-3  # negative: not drawn
    rings = [ln for ln in lines if ln["marker"] == "o"]
    assert [(r["x"], r["y"]) for r in rings] == [([0.1], [1e-7]), ([0.2], [1e-5])]
    assert {(r["mfc"], r["mec"], r["ms"]) for r in rings} == {("none", "#444444", 5.0)}
    assert [ln["marker"] for ln in lines[3:9]] == ["None", "o", "None", "o", "None", "None"]
    first = lines[-1]
    assert first["x"] == [0.2, 0.2] and first["color"] == "#d55e00" and first["lw"] == 1.0
    assert first["dash"] == (0, (2.0, 2.0)) and lines[-2]["x"] == [0.4, 0.4]
    assert s["legend"][7:] == ["error first above a tier", "checked horizon: 0.4 s",
                               "first above tier tight_contact: 0.2 s"]
    ring, _, div = s["handles"][7:]
    assert ring[3] == "o" and ring[4] == "None" and div[:3] == (1.0, "#d55e00", (0, (2.0, 2.0)))
    assert ring[5:] == ("none", "#444444", 5.0)
    assert s["ylim"] == pytest.approx((1e-16 / 3, 1.5), rel=1e-12)
    assert s["xlim"] == pytest.approx((0.0, 0.408), rel=1e-12)


def test_error_figure_of_an_empty_horizon(monkeypatch):
    shots = _capture(monkeypatch)
    C.error_figure(_profile(horizon_s=0.0, series={"t": [0.0], "path": [math.inf],
                                                   "orientation": [None], "pendulum": [5.0]}))
    s = shots[0]
    assert s["xlim"] == (0.0, 1.0) and s["ylim"] == pytest.approx((1e-16 / 3, 15.0), rel=1e-12)
    assert "(error 0 drawn at 1e-16)" not in s["legend"]
    C.error_figure(_profile(series={"t": [0, 1, 2], "path": [0.0, 1e-9, math.nan]}))
    assert {ln["kinds"] for ln in shots[-1]["lines"][:3]} == {("f", "f")}  # numbers as floats
    C.error_figure(_profile(series={"t": [0.0, 0.1, 0.2]}))  # no group in the series
    assert shots[2]["ylim"] == pytest.approx((1e-16 / 3, 0.3), rel=1e-12)
    assert all(math.isnan(y) for ln in shots[2]["lines"][:3] for y in ln["y"])


def test_path_figure_is_the_reports_with_the_submission_dashed(monkeypatch):
    got = []
    monkeypatch.setattr(draw, "path_figure", lambda series, engines: got.append(
        (series, engines)) or "<svg/>")
    q_ref, q_sub = np.zeros((2, 9)), np.ones((2, 9))
    assert C.path_figure({"t": np.array([0.0, 0.5]), "q": q_sub}, (0.0, 0.25), q_ref,
                         "mine") == "<svg/>"
    series, engines = got[0]
    assert list(series) == ["reference", "mine"]
    assert series["reference"]["t"] == [0.0, 0.25] and series["mine"]["t"] == [0.0, 0.5]
    assert all(type(v) is float for s in series.values() for v in s["t"])
    assert np.array_equal(series["reference"]["q"], q_ref)
    assert np.array_equal(series["mine"]["q"], q_sub)
    assert engines == {"reference": {"color": "#000000", "linestyle": "-"},
                       "mine": {"color": "#d55e00", "linestyle": "--"}}
    C.path_figure({"t": [0.0], "q": q_sub}, [0.0], q_ref)
    assert list(got[1][0]) == ["reference", "submission"] and "submission" in got[1][1]


def test_path_figure_draws_both_paths():
    t = np.linspace(0.0, 0.3, 4)
    q = np.zeros((4, 9))
    q[:, 3] = t
    svg = C.path_figure({"t": t, "q": q + 0.01}, t, q, "mine")
    data = _figure_data(svg)
    models = {ln["model"] for ax in data["axes"] for ln in ax["lines"]}
    assert {"reference", "mine"} <= models



# -- a trajectory's section -----------------------------------------------------------------------
def _figures(monkeypatch):
    calls = {"error": [], "path": []}
    monkeypatch.setattr(C, "error_figure", lambda p, title="": calls["error"].append(
        (p, title)) or "<svg>error</svg>")
    monkeypatch.setattr(C, "path_figure", lambda sample, t, q: calls["path"].append(
        (sample, np.asarray(t), np.asarray(q))) or "<svg>path</svg>")
    return calls


def _section(p, samples, params=PROTOTYPE, quick=True, scenario="double_half"):
    c = _check(f"trajectory:{scenario}", "fail", 1e-3, 1e-7, details={"profile": p})
    report = SimpleNamespace(implementation="impl", quick=quick)
    return C._trajectory_section(c, report, params, samples, "r3-")


def test_trajectory_section_without_samples(monkeypatch):
    calls = _figures(monkeypatch)
    p = _profile()
    out = _section(p, None)
    assert out == {"name": "trajectory:double_half", "implementation": "impl",
                   "id": "r3-check-trajectory-double_half-figures", "status": "fail",
                   "summary": "grade exact (exact whole 0.5 s); checked 0-0.5 s",
                   "error_svg": "<svg>error</svg>", "path_svg": None,
                   "path_note": "the submission's samples were not given: no contact-path figure "
                                "(crossval check --html records them for --trajectory and "
                                "--impl)",
                   "facts": [("grade", "exact"), ("pass/fail tier", "exact (1e-07)"),
                             ("checked", "0-0.5 s, 51 samples"),
                             ("first above the chosen tier", "none")]}
    assert isinstance(out["error_svg"], Markup)
    assert calls["error"] == [(p, "impl: trajectory:double_half")] and calls["path"] == []
    other = {"impl": {"trajectory:paper_free": {}}, "trajectory:free_slow": {}}
    assert _section(p, other)["path_svg"] is None and calls["path"] == []


def test_trajectory_section_draws_the_path_up_to_the_horizon(monkeypatch):
    calls = _figures(monkeypatch)
    ts = np.array([0.0, 0.05, 0.1, 0.15])
    q = np.arange(36.0).reshape(4, 9)
    q[3, 3] = np.nan  # after the horizon: not drawn, and not in the way
    for samples in ({"trajectory:double_half": {"t": ts, "q": q}},
                    {"impl": {"trajectory:double_half": {"t": list(ts), "q": q.tolist()}}}):
        out = _section(_profile(horizon_s=0.1), samples)
        assert out["path_svg"] == "<svg>path</svg>" and isinstance(out["path_svg"], Markup)
        assert out["path_note"] == ""
        sample, t_ref, q_ref = calls["path"][-1]
        assert sample["t"].tolist() == [0.0, 0.05, 0.1] and sample["q"].tolist() == q[:3].tolist()
        traj = ref.reference_trajectory("double_half", 0.5, params=PROTOTYPE)
        assert t_ref.tolist() == traj.t[:11].tolist() and np.array_equal(q_ref, traj.q[:11])
    paper = ref.reference_trajectory("double_half", 0.5, params=PAPER)
    assert not np.allclose(paper.q[1:11], q_ref[1:])  # the robot's own reference


def test_trajectory_section_defaults_and_its_scenario_after_the_first_colon(monkeypatch):
    calls = _figures(monkeypatch)
    c = _check("trajectory:double_half", details={"profile": _profile()})
    report = SimpleNamespace(implementation="impl", quick=True)
    assert C._trajectory_section(c, report, PAPER, None)["id"] == \
        "check-trajectory-double_half-figures"
    odd = _check("trajectory:double_half:x", details={"profile": _profile()})
    samples = {"trajectory:double_half:x": {"t": [0.0, 0.5], "q": np.zeros((2, 9))}}
    with pytest.raises(ParameterError, match="unknown scenario 'double_half:x'"):
        C._trajectory_section(odd, report, PAPER, samples)
    assert calls["path"] == []


def test_trajectory_section_horizon_includes_a_sample_within_1e_9(monkeypatch):
    """A sample up to 1e-9 s after the horizon is drawn (the submission's and the reference's)."""
    calls = _figures(monkeypatch)
    traj = ref.reference_trajectory("double_half", 0.5, params=PAPER)
    j = next(j for j in range(5, 40) if (traj.t[j] - 1e-9) + 1e-9 == traj.t[j])
    h = traj.t[j] - 1e-9
    ts = np.array([0.0, h / 2, h + 1e-9, h + 0.1])
    _section(_profile(horizon_s=h), {"trajectory:double_half": {"t": ts, "q": np.zeros((4, 9))}},
             params=PAPER)
    sample, t_ref, _ = calls["path"][-1]
    assert len(sample["t"]) == 3 and len(t_ref) == j + 1
    ints = {"trajectory:double_half": {"t": [0, 1, 2], "q": [[0] * 9] * 3}}
    _section(_profile(horizon_s=1.0), ints, params=PAPER)
    sample = calls["path"][-1][0]
    assert sample["t"].dtype == float and sample["q"].dtype == float and len(sample["t"]) == 2


def test_trajectory_section_past_the_quick_reference_and_at_time_zero(monkeypatch):
    calls = _figures(monkeypatch)
    ts = np.linspace(0.0, 1.0, 101)
    samples = {"trajectory:double_half": {"t": ts, "q": np.zeros((101, 9))}}
    _section(_profile(horizon_s=0.7), samples, params=PAPER)
    sample, t_ref, _ = calls["path"][-1]
    assert len(t_ref) == 51 and len(sample["t"]) == 71  # the quick reference ends at 0.5 s
    _section(_profile(horizon_s=0.0), samples)
    sample, t_ref, _ = calls["path"][-1]
    assert len(t_ref) == 2 and len(sample["t"]) == 2  # at least a segment


def test_trajectory_section_of_a_non_finite_path(monkeypatch):
    calls = _figures(monkeypatch)
    for j in (3, 4):
        q = np.zeros((3, 9))
        q[1, j] = np.inf
        out = _section(_profile(horizon_s=0.1), {"trajectory:double_half": {
            "t": [0.0, 0.05, 0.1], "q": q}})
        assert out["path_svg"] is None and calls["path"] == []
        assert out["path_note"] == "the submission's contact path is not finite: not drawn"
    q = np.zeros((3, 9))
    q[:, [0, 1, 2, 5, 6, 7, 8]] = np.nan  # only x, y are drawn
    assert _section(_profile(horizon_s=0.1), {"trajectory:double_half": {
        "t": [0.0, 0.05, 0.1], "q": q}})["path_svg"] is not None


def test_sample_of_one_or_several_implementations():
    s1, s2 = {"t": [0.0]}, {"t": [1.0]}
    assert C._sample_of(None, "a", "n") is None and C._sample_of({}, "a", "n") is None
    assert C._sample_of({"n": s1}, "a", "n") is s1
    assert C._sample_of({"a": {"n": s2}, "n": s1}, "a", "n") is s2
    assert C._sample_of({"a": {"m": s2}, "n": s1}, "a", "n") is s1
    assert C._sample_of({"a": "not a dict", "n": s1}, "a", "n") is s1


def test_profile_facts_with_slip_and_lift_off():
    p = _profile(grade="contact", tier="tight_contact", bound=1e-5, horizon_s=1.25,
                 n_samples=126, first_divergence_s=0.123456,
                 groups={"path": 1e-6, "rates": 0.5},
                 slip={"max_speed": 2e-4, "at_s": 0.5, "relative": 0.01, "qd_source": "columns"},
                 lift_off={"reference_s": 0.44, "source": "height", "submission_s": 0.45})
    assert C._profile_facts(p) == [
        ("grade", "contact"), ("pass/fail tier", "tight_contact (1e-05)"),
        ("checked", "0-1.25 s, 126 samples"), ("first above the chosen tier", "0.1235 s"),
        ("max path error", "1.00e-06"), ("max rates error", "0.5"),
        ("slip speed |A(q) qd|", "2.00e-04 m/s at 0.5 s (0.01 of the rolling speed; qd from "
                                 "columns)"),
        ("lift-off", "reference 0.44 s; submission (height) 0.45 s")]
    facts = dict(C._profile_facts(_profile(slip={"error": "ValueError"}, lift_off={
        "reference_s": None, "source": "normal_force", "submission_s": None})))
    assert facts["lift-off"] == "reference none; submission (normal_force) none"
    assert "slip speed |A(q) qd|" not in facts
    facts = dict(C._profile_facts(_profile(lift_off={"reference_s": 0.3, "source": "reference"})))
    assert facts["lift-off"] == "reference 0.3 s"
    assert "lift-off" not in dict(C._profile_facts(_profile(lift_off=None, slip=None)))
    bare = _profile()
    for k in ("groups", "slip", "lift_off"):
        bare.pop(k, None)
    assert [k for k, _ in C._profile_facts(bare)] == ["grade", "pass/fail tier", "checked",
                                                       "first above the chosen tier"]


# -- the page -------------------------------------------------------------------------------------
def test_robot_rows_give_every_parameter_its_unit_and_meaning():
    rows = C._robot_rows(PROTOTYPE)
    assert [r[0] for r in rows] == list(PROTOTYPE.as_dict())
    d = {r[0]: r[1:] for r in rows}
    assert d["name"] == ("prototype", "", "preset name")
    assert d["R"] == ("0.165", "m", "shell radius")
    assert d["static_inertia"] == ("solid_sphere", "", "model of the static body's inertia "
                                                       "I_s = k M R^2")
    assert d["bob_inertia"] == ("1.00e-12", "kg m^2", "each bob's own isotropic inertia (a "
                                                      "point mass, nearly)")
    assert d["b_roll"] == ("0", "N s/m", "rolling damping (paper Eq. 30)")


def test_robot_rows_of_a_parameter_without_a_description(monkeypatch):
    from crossval.report import builder

    monkeypatch.setattr(builder, "PARAM_INFO", {"R": ("m", "shell radius")})
    params = SimpleNamespace(as_dict=lambda: {"R": 0.5, "k": 2.0, "label": None, "n": 3})
    assert C._robot_rows(params) == [("R", "0.5", "m", "shell radius"), ("k", "2", "", ""),
                                     ("label", "None", "", ""), ("n", "3", "", "")]


def _reports():
    matrix = _check(details={"n_configurations": 10}, seconds=0.5)
    energy = _check("energy", details={"n_configurations": 4})
    traj = _check("trajectory:double_half", value=1e-9, tol=1e-7,
                  details={"profile": _profile()})
    bad = _check("bias", "fail", 1.0, 1e-10, details={"n_configurations": 10})
    skip = _check("trajectory:paper_free", "skip", note="no simulate")
    return [Report("alpha", [matrix, energy, traj], quick=True),
            Report("beta", [bad, skip], quick=False)]


SETTINGS_BOUNDS = {"oracle_mass_matrix": 1e-10, "oracle_bias": 1e-10, "oracle_gravity": 1e-10,
                   "oracle_energy": 1e-10, "oracle_constraint": 1e-10,
                   "oracle_diagnosis": tolerance("oracle_diagnosis").bound,
                   "oracle_diagnosis_trajectory": tolerance("oracle_diagnosis_trajectory").bound}
HORIZON = ", ending before the reference's normal force falls below 0.1 weight"


def test_settings_are_the_engine_independent_ones():
    reports = _reports()
    assert C.settings(reports, PROTOTYPE, "contact") == {
        "crossval_version": __version__, "data_version": 2, "tier": "contact",
        "tier_bounds": BOUNDS, "quick": True, "robot": PROTOTYPE.as_dict(),
        "reference": "crossval.lagrangian (DOP853, rtol 1e-12, atol 1e-14), evaluated at the "
                     "checked times",
        "sample_spacing_s": 0.01, "horizon": "quick: at most 0.5 s" + HORIZON,
        "configurations": [4, 10], "bounds": SETTINGS_BOUNDS}
    full = C.settings(reports[1:], PAPER, "exact")
    assert full["quick"] is False and full["horizon"] == "each scenario's whole horizon" + HORIZON
    assert full["configurations"] == [10] and full["robot"]["name"] == "paper"
    assert C.settings([Report("x", [])], PAPER, "exact")["configurations"] == []


def test_context_is_what_the_page_shows(monkeypatch):
    sections = []
    monkeypatch.setattr(C, "_trajectory_section", lambda c, r, params, samples, pre: sections.append(
        (c.name, r.implementation, params, samples, pre)) or {"section": c.name})
    reports = _reports()
    marker = {"samples": 1}
    ctx = C.context(reports, PROTOTYPE, "contact", marker)
    assert ctx["title"] == "crossval conformance report: alpha, beta"
    assert isinstance(ctx["main_css"], Markup) and "font" in ctx["main_css"]
    assert "<style>" not in ctx["main_css"] and len(ctx["main_css"]) > 1000
    assert (ctx["ok"], ctx["verdict"], ctx["tier"], ctx["tier_bound"]) == (False, "FAIL",
                                                                           "contact", "1e-03")
    assert ctx["counts"] == {"pass": 3, "fail": 1, "skip": 1}
    imps = ctx["implementations"]
    assert [(i["name"], i["quick"], i["passed"], i["n"], i["id"]) for i in imps] == [
        ("alpha", True, True, 3, "r0-checks"), ("beta", False, False, 2, "r1-checks")]
    assert [r["id"] for i in imps for r in i["rows"]] == [
        "r0-check-mass_matrix", "r0-check-energy", "r0-check-trajectory-double_half",
        "r1-check-bias", "r1-check-trajectory-paper_free"]
    assert ctx["robot_name"] == "prototype" and ctx["robot_rows"] == C._robot_rows(PROTOTYPE)
    assert ctx["settings"] == C.settings(reports, PROTOTYPE, "contact")
    assert ctx["tier_rows"] == [(n, f"{BOUNDS[n]:.0e}", tolerance(f"oracle_tier_{n}").reason)
                                for n in TIERS]
    assert ctx["bound_rows"] == [(n, f"{b:.0e}") for n, b in SETTINGS_BOUNDS.items()]
    assert ctx["tiers"] == list(TIERS)
    assert sections == [("trajectory:double_half", "alpha", PROTOTYPE, marker, "r0-")]
    assert ctx["trajectories"] == [{"section": "trajectory:double_half"}]
    assert [(f["name"], f["id"], f["implementation"]) for f in ctx["failures"]] == [
        ("bias", "r1-check-bias-diagnosis", "beta")]
    one = C.context(reports[:1], PAPER, "exact")
    assert (one["ok"], one["verdict"], one["failures"], one["tier_bound"]) == (True, "PASS", [],
                                                                               "1e-07")
    twice = C.context([reports[0], reports[0]], PAPER, "exact")
    assert twice["title"] == "crossval conformance report: alpha"
    assert sections[-1][3] is None


def test_build_html_renders_the_page_of_the_chosen_tier(monkeypatch):
    reports = _reports()
    reports[0].checks.pop()  # no trajectory: no figure to draw
    page = C.build_html(reports, PROTOTYPE, "contact")
    assert page.startswith("<!DOCTYPE html>")
    assert "<title>crossval conformance report: alpha, beta</title>" in page
    assert "FAIL at tier contact (1e-03): 2 passed, 1 failed, 1 skipped" in page
    assert '<b id="robot-name">prototype</b>' in page
    default = C.build_html(reports[:1])
    assert "PASS at tier exact (1e-07): 2 passed, 0 failed, 0 skipped" in default
    assert '<b id="robot-name">paper</b>' in default
    with pytest.raises(ParameterError, match="tier 'loose'"):
        C.build_html(reports, PAPER, "loose")
    seen = []
    section = {"id": "sec", "implementation": "alpha", "name": "trajectory:double_half",
               "status": "pass", "summary": "grade exact", "error_svg": "<svg>e</svg>",
               "path_svg": None, "path_note": "no path", "facts": [("grade", "exact")]}
    monkeypatch.setattr(C, "_trajectory_section", lambda c, r, params, samples, pre: seen.append(
        (c.name, params, samples)) or section)
    reports = _reports()
    page = C.build_html(reports, PROTOTYPE, None, {"s": 1})
    assert seen == [("trajectory:double_half", PROTOTYPE, {"s": 1})]
    assert "<h3 id=\"sec\">alpha, trajectory:double_half: PASS, grade exact</h3>" in page


def test_conformance_json_adds_the_settings():
    reports = _reports()
    text = C.conformance_json(reports, PROTOTYPE, "contact")
    assert text.endswith("}\n") and text.startswith('{\n "format": "crossval-oracle-report"')
    doc = json.loads(text)
    assert list(doc) == ["format", "data_version", "passed", "reports", "conformance"]
    assert doc["passed"] is False and [r["implementation"] for r in doc["reports"]] == [
        "alpha", "beta"]
    conf = doc["conformance"]
    assert conf["tier"] == "contact" and conf["robot"] == PROTOTYPE.as_dict()
    assert conf["bounds"] == SETTINGS_BOUNDS and conf["configurations"] == [4, 10]
    assert conf["tier_bounds"] == BOUNDS and conf["quick"] is True
    assert json.loads(C.conformance_json(reports[1:]))["conformance"]["tier"] == "exact"
    assert json.loads(C.conformance_json(reports[1:]))["conformance"]["robot"]["name"] == "paper"


def test_write_conformance_writes_both_files(tmp_path, monkeypatch):
    reports = _reports()
    reports[0].checks.pop()
    got = []
    real = C.build_html
    monkeypatch.setattr(C, "build_html", lambda r, params, tier, samples: got.append(
        (params, tier, samples)) or real(r, params, tier, samples))
    path = C.write_conformance(iter(reports), tmp_path, params=PROTOTYPE, tier="contact",
                               samples={"x": 1})
    assert path == tmp_path / "index.html" and got == [(PROTOTYPE, "contact", {"x": 1})]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["conformance.json", "index.html"]
    assert path.read_text(encoding="utf-8") == real(reports, PROTOTYPE, "contact", None)
    doc = json.loads((tmp_path / "conformance.json").read_text(encoding="utf-8"))
    assert doc["conformance"]["tier"] == "contact" and doc["conformance"]["robot"]["name"] == \
        "prototype"
    C.write_conformance(reports, tmp_path / "d")
    assert got[-1] == (PAPER, "exact", None)
    assert json.loads((tmp_path / "d" / "conformance.json").read_text())["conformance"][
        "tier"] == "exact"


def test_write_conformance_refuses_what_it_cannot_write(tmp_path):
    with pytest.raises(ParameterError) as e:
        C.write_conformance([], tmp_path)
    assert str(e.value) == "conformance report: no report to write"
    traj = _check("trajectory:double_half", details={"profile": _profile(tier="contact")})
    with pytest.raises(ParameterError) as e:
        C.write_conformance([Report("a", [_check(), traj])], tmp_path)
    assert str(e.value) == ("conformance report: trajectory:double_half was judged at tier "
                            "'contact', the report is for tier 'exact'")
    with pytest.raises(ParameterError, match="tier 'exact', the report is for tier 'qualitative'"):
        C.write_conformance([Report("a", [_check("trajectory:x", details={"profile": _profile()})])],
                            tmp_path, tier="qualitative")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match="tier 'none'"):
        C.write_conformance([Report("a", [])], tmp_path, tier="none")


def test_context_takes_the_main_reports_css_from_its_template(monkeypatch):
    from crossval.report import builder

    real = builder._env()
    asked = []

    class Loader:
        def __init__(self, text):
            self.text = text

        def get_source(self, environment, name):
            asked.append((environment is env, name))
            return self.text, None, None

    env = SimpleNamespace(loader=Loader("<html><style>\nbody { margin: 0 }\n</style></html>"))
    monkeypatch.setattr(builder, "_env", lambda: env)
    reports = [Report("a", [_check()])]
    assert C.context(reports, PAPER, "exact")["main_css"] == "\nbody { margin: 0 }\n"
    assert asked == [(True, "report.html.j2")]
    env.loader = Loader("<html>no style sheet</html>")
    assert C.context(reports, PAPER, "exact")["main_css"] == ""
    main = real.loader.get_source(real, "report.html.j2")[0]
    assert "<style>" in main  # the shipped template has one
