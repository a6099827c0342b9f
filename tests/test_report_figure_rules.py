"""The report's figure rules, read back from the page a real quick run writes: what each SVG
draws (its paths, turned back into data through its axes' box and limits; its texts' font sizes)
against the checked quantities in results.json, the rules' own numbers written here.

* every model has one colour and line style in every figure, no two models share a colour, and
  nothing that is not a model's (a mark, a threshold, the shading, the pendulums) takes one;
* no text smaller than 9 pt at the width the page shows it at 1400 px;
* the scenario's main figure, the error against the reference, draws each engine's checked path
  distance: its largest drawn value over the compared window is the check's value;
* at most a fifth of a time axis lies after the last compared instant or lift-off;
* a value beyond an axis' limits is marked at the edge with its value, never clipped silently;
* the convergence figure draws the recorded study, and its table the study's fitted orders;
* the sweep figure draws each distribution's value / bound;
* the provenance names the git commit, or says the copy is not a git checkout.

Colours are compared as RGB distances (0-255 a channel): two colours closer than 60 are taken
for each other here.
"""

from __future__ import annotations

import html
import json
import math
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from crossval.errors import DataFileError
from crossval.families.common import figures as draw
from crossval.families.scenarios import figures as scenarios_figures
from crossval.families.scenarios import report as scenarios_report
from crossval.foundations import provenance
from crossval.report import figures as report_figures

pytestmark = pytest.mark.xdist_group("report")

ROOT = Path(__file__).resolve().parent.parent
SVG_PATH, SVG_USE = "{http://www.w3.org/2000/svg}path", "{http://www.w3.org/2000/svg}use"
#: Two colours nearer than this (RGB, 0-255 a channel) are taken for each other.
NEAR = 60.0
#: The page's column at a 1400-px window: body max-width 1150 px less 1.5 em (24 px) each side.
COLUMN_PX = 1150 - 2 * 24
#: The least font size on screen, pt.
MIN_PT = 9.0
#: The most of a time axis after the last compared instant or lift-off.
MAX_TAIL = 0.2
#: The built-in models and the colour each is drawn in (crossval's engines' declared ones, as
#: results.json records them).
MODELS = {"lagrangian": "#222222", "pinocchio": "#1f77b4", "mujoco": "#d62728",
          "pybullet": "#2ca02c", "drake": "#ff7f0e"}


def _distance(a: str, b: str) -> float:
    return float(np.linalg.norm((np.array(to_rgb(a)) - np.array(to_rgb(b))) * 255.0))


# -- reading an SVG back ----------------------------------------------------------------------

def svgs_of(page: str) -> list[str]:
    return re.findall(r"<svg\b.*?</svg>", page, flags=re.S)


def data_of(svg: str) -> dict:
    m = re.search(r'<metadata class="cv-figure-data">(.*?)</metadata>', svg, flags=re.S)
    assert m, "a figure without its data"
    return json.loads(html.unescape(m.group(1)))


def _tree(svg: str) -> ET.Element:
    return ET.fromstring(svg)


def _group(tree: ET.Element, gid: str) -> ET.Element:
    (g,) = [e for e in tree.iter() if e.get("id") == gid]
    return g


def _points(d: str) -> np.ndarray:
    return np.array([(float(x), float(y)) for x, y in
                     re.findall(r"[ML]\s*(-?[\d.]+)\s+(-?[\d.]+)", d)]).reshape(-1, 2)


def axes_box(tree: ET.Element, axes_id: str) -> tuple[float, float, float, float]:
    """(left, right, top, bottom) of an axes' background in SVG units."""
    (path,) = _group(tree, axes_id).iter(SVG_PATH)
    pts = _points(path.get("d"))
    return pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max()


def _to_data(v: np.ndarray, a: float, b: float, lo: float, hi: float, log: bool) -> np.ndarray:
    if log:
        lo, hi = math.log10(lo), math.log10(hi)
    out = lo + (v - a) / (b - a) * (hi - lo)
    return 10.0 ** out if log else out


def drawn_line(svg: str, gid: str) -> np.ndarray:
    """(x, y) in data units of every vertex of a line's path (a marker's: its position)."""
    tree, d = _tree(svg), data_of(svg)
    k = int(gid.split("-")[2])
    ax = d["axes"][k]
    left, right, top, bottom = axes_box(tree, ax["id"])
    g = _group(tree, gid)
    uses = list(g.iter(SVG_USE))
    if uses:
        pts = np.array([(float(u.get("x")), float(u.get("y"))) for u in uses])
    else:
        pts = np.concatenate([_points(p.get("d")) for p in g.iter(SVG_PATH)])
    x = _to_data(pts[:, 0], left, right, *ax["xlim"], ax["xscale"] == "log")
    y = _to_data(pts[:, 1], bottom, top, *ax["ylim"], ax["yscale"] == "log")
    return np.column_stack([x, y])


def font_sizes(svg: str) -> list[float]:
    return [float(s) for s in re.findall(r"font-size:\s*([\d.]+)px", svg)]


def width_pt(svg: str) -> float:
    return float(re.search(r'width="([\d.]+)pt"', svg).group(1))


# -- the page of a quick run -----------------------------------------------------------------

@pytest.fixture(scope="module")
def page(quick_report) -> str:
    return (quick_report[1] / "index.html").read_text()


def _scenario_part(page: str, name: str) -> str:
    start = page.index(f'<h3 id="scenario-{name}"')
    end = page.find("<h3 ", start + 1)
    return page[start:end if end > 0 else len(page)]


def _figure(part: str, kind: str) -> str:
    i = part.index(f'data-figure="{kind}"')
    return part[part.index("<svg", i):part.index("</svg>", i) + len("</svg>")]


def test_each_model_has_one_style_and_no_other_series_takes_its_colour(quick_report, page):
    """In every figure of the page, each model's lines are in its colour and its line style
    (the same everywhere), and every other line, mark or shaded span is in a colour at least
    NEAR from every model's. The models' colours are NEAR apart from each other."""
    engines = quick_report[0]["engines"]
    for a in MODELS:
        for b in MODELS:
            if a < b:
                assert _distance(MODELS[a], MODELS[b]) >= NEAR, (a, b)
    seen: dict[str, set] = {}
    figures = svgs_of(page)
    assert len(figures) >= 2 + 5 * 2 + 3
    for svg in figures:
        for ax in data_of(svg)["axes"]:
            for ln in ax["lines"]:
                owner = ln["model"] or ln["of"]
                if owner is not None:
                    assert ln["color"] == MODELS[owner] == engines[owner]["color"], ln
                    if ln["model"] and ln["marker"] == "None":
                        seen.setdefault(owner, set()).add(ln["dash"])
                elif ln["color"] is not None:
                    near = [m for m, c in MODELS.items() if _distance(ln["color"], c) < NEAR]
                    assert near == [], (ax["ylabel"] or ax["title"], ln)
            for span in ax["spans"]:
                assert all(_distance(span["color"], c) >= NEAR for c in MODELS.values()), span
    assert set(seen) == set(MODELS)
    # one line style per model (a sweep's thick median-to-p90 bar aside: none on this page)
    assert all(len(d) == 1 for d in seen.values()), seen
    assert len({next(iter(d)) + MODELS[m] for m, d in seen.items()}) == len(MODELS)


def test_the_style_table_keeps_the_models_and_the_marks_apart(quick_report):
    """The one table is the engines' (results.json's engine entries): each built-in model is
    drawn in the colour and line style its engine declares; a plugin model declaring a colour
    already taken, or none, gets one far from all of them; the pendulums' colours and the
    marks' greys are far from every model's."""
    engines = quick_report[0]["engines"]
    for m, colour in MODELS.items():
        assert draw.style(engines, m) == (engines[m]["color"], engines[m]["linestyle"])
        assert engines[m]["color"] == colour
    more = {**engines, "twin": {"color": MODELS["pinocchio"]}, "other": {}}
    twin, other = draw.style(more, "twin")[0], draw.style(more, "other")[0]
    assert all(_distance(twin, c) >= NEAR and _distance(other, c) >= NEAR
               for c in MODELS.values())
    assert _distance(twin, other) >= NEAR  # two plugins apart too
    assert draw.style(more, "pinocchio")[0] == MODELS["pinocchio"]  # the earlier one keeps it
    for c in (*draw.COORD_COLOURS, draw.NEUTRAL, draw.WORK_GREY, draw.SHADE):
        assert all(_distance(c, m) >= NEAR for m in MODELS.values()), c


def test_no_text_is_smaller_than_9_pt_at_1400_px(page):
    """Every text of every figure, at the width the page shows it (its natural width, 1 pt =
    4/3 px, or the column's when wider): at least MIN_PT."""
    for svg in svgs_of(page):
        natural_px = width_pt(svg) * 4.0 / 3.0
        shown = min(natural_px, COLUMN_PX) / natural_px
        sizes = font_sizes(svg)
        assert sizes, "no text in a figure"
        assert min(sizes) * shown >= MIN_PT - 1e-9, (data_of(svg)["axes"][0]["ylabel"],
                                                      min(sizes), shown)


@pytest.mark.parametrize("name", ["paper_free", "double_half"])
def test_the_main_figure_draws_each_engines_checked_path_distance(quick_report, page, name):
    """The scenario's first figure is the error against the reference: for each engine (not the
    reference), the largest value its line draws up to its check's horizon, read from the SVG
    path, is its contact_path (trajectory_state's path distance for an exact model) within the
    drawing's resolution (a thousandth of a decade)."""
    r = quick_report[0]
    part = _scenario_part(page, name)
    assert part.index('data-figure="error"') < part.index('data-figure="states"') \
        < part.index('data-figure="path"')
    svg = _figure(part, "error")
    (ax,) = data_of(svg)["axes"]
    assert ax["yscale"] == "log" and ax["ylabel"].endswith("(m)")
    lines = {ln["model"]: ln for ln in ax["lines"] if ln["model"]}
    assert set(lines) == {"pinocchio", "mujoco", "pybullet", "drake"}
    for engine, ln in lines.items():
        (c,) = [c for c in r["checks"] if c["engine"] == engine and c["where"].startswith(name)
                and c["quantity"] in ("contact_path", "trajectory_state")]
        want = c["details"]["distances"]["path"] if c["quantity"] == "trajectory_state" \
            else c["value"]
        xy = drawn_line(svg, ln["gid"])
        h = c["details"].get("horizon")
        keep = xy[:, 0] <= (h if h is not None else np.inf) + 1e-6
        assert abs(math.log10(np.nanmax(xy[keep, 1])) - math.log10(want)) < 1e-3, (engine,
                                                                                 want)


def _last_instant(r: dict, name: str) -> tuple[float, float | None]:
    """(the latest end of a compared window before the horizon's end and the latest lift-off,
    the horizon's end) of a scenario, from its checks and series; None when every check runs
    to the end."""
    t_end = r["scenarios"][name]["t_end"]
    ends = [c["details"]["horizon"] for c in r["checks"] if c["where"].split(",")[0] == name
            and c.get("details", {}).get("horizon") is not None
            and c["details"]["horizon"] < t_end]
    lifts = [s["lift_off_time"] for s in r["scenarios"][name]["series"].values()
             if s["lift_off_time"] is not None]
    return (max(ends + lifts) if ends else None), t_end


@pytest.mark.parametrize("name", ["paper_free", "double_half"])
def test_at_most_a_fifth_of_a_time_axis_lies_after_lift_off(quick_report, page, name):
    """Every time axis of the scenario shows every compared window and lift-off and at most
    MAX_TAIL of its length after the last of them (paper_free lifts off at 0.43 s of 1 s, so
    drawn whole 57 % would be); a scenario compared to its end is drawn to its end."""
    r = quick_report[0]
    t_mark, t_end = _last_instant(r, name)
    part = _scenario_part(page, name)
    for kind in ("error", "states", "energy", "contact"):
        for ax in data_of(_figure(part, kind))["axes"]:
            x0, x1 = ax["xlim"]
            if t_mark is None:
                assert x1 >= t_end - 1e-9, (kind, ax["xlim"])
                continue
            assert x0 <= 0.0 and t_mark <= x1 <= t_end + 1e-9, (kind, ax["xlim"])
            assert (x1 - t_mark) / (x1 - x0) <= MAX_TAIL + 1e-9, (kind, ax["xlim"], t_mark)
    if name == "paper_free":
        assert t_mark is not None and t_mark < 0.5 * t_end


def test_a_force_beyond_the_axis_is_marked_with_its_value():
    """A contact engine's normal force far beyond the reference's range (the axis) gets a
    triangle at the axis' top edge at the time of its largest value, in its colour, and that
    value written; a force within the range gets none."""
    t = np.linspace(0.0, 1.0, 101)
    base = {"t": t.tolist(), "q": np.zeros((101, 9)).tolist(), "energy_minus_e0": [0.0] * 101,
            "work": [0.0] * 101, "slip": [1e-6] * 101, "path_error": [1e-9] * 101,
            "lift_off_time": None}
    ref = {**base, "normal_force": (20.0 + 5.0 * np.sin(3 * t)).tolist()}
    spike = 20.0 + 5.0 * np.sin(3 * t)
    spike[63] = 400.0  # 15 times the reference's range
    engines = {"lagrangian": {"kind": "reference", "color": MODELS["lagrangian"]},
               "mujoco": {"kind": "contact", "color": MODELS["mujoco"]},
               "pybullet": {"kind": "contact", "color": MODELS["pybullet"]}}
    series = {"lagrangian": ref, "mujoco": {**base, "normal_force": spike.tolist()},
              "pybullet": {**base, "normal_force": (19.0 + 5.0 * np.sin(3 * t)).tolist()}}
    svg = scenarios_figures.contact_figure(series, engines, None, 19.62)
    d = data_of(svg)
    top = d["axes"][0]
    assert top["ylim"][1] < 400.0  # the axis is the reference's: the spike is beyond it
    assert d["facts"]["spikes"] == [{"model": "mujoco", "side": "above", "t": t[63],
                                     "value": 400.0}]
    (mark,) = [ln for ln in top["lines"] if ln["of"] == "mujoco" and ln["marker"] == "^"]
    assert mark["color"] == MODELS["mujoco"]
    ((x, y),) = drawn_line(svg, mark["gid"])
    assert x == pytest.approx(t[63], abs=1e-4)
    assert y == pytest.approx(top["ylim"][1], rel=1e-4)  # at the edge
    assert ">mujoco 400<" in svg  # its value written beside it


def test_the_convergence_figure_draws_the_recorded_study(tmp_path, monkeypatch):
    """From a study file written here: each run's points (dt, error) as drawn, and the section's
    table of fitted orders, each the least-squares slope of log error on log dt computed here
    (closed form); the record's date and command shown."""
    dts = [1e-3, 5e-4, 2e-4, 1e-4]

    def slope(errors) -> float:
        x, y = np.log(dts), np.log(errors)
        return float(np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2))

    rk4, first = [7e-7, 2e-7, 8e-8, 1e-7], [5e-2 * dt / 1e-3 for dt in dts]
    runs = [{"engine": "mujoco", "setting": "RK4", "dt_s": dts, "error_m": rk4,
             "steps_per_s": [1.0] * 4, "order": slope(rk4)},
            {"engine": "pybullet", "setting": "-", "dt_s": dts, "error_m": first,
             "steps_per_s": [1.0] * 4, "order": slope(first)}]
    study = {"date": "2026-12-24T17:00:00+00:00", "command": "python benchmarks/convergence.py",
             "machine": {"cpu": "X", "cpu_count": 2, "platform": "Linux"},
             "versions": {"mujoco": "4.2.0"},
             "scenarios": {"free_slow": {"t_end_s": 5.0, "horizon_s": None, "runs": runs}}}
    path = tmp_path / "convergence.json"
    path.write_text(json.dumps(study))
    monkeypatch.setattr(scenarios_report, "CONVERGENCE_RECORD", path)
    loaded = scenarios_report.convergence_study()
    svg = scenarios_figures.convergence_figure(loaded)
    (ax,) = data_of(svg)["axes"]
    assert ax["xscale"] == ax["yscale"] == "log" and ax["xlabel"] == "dt (s)"
    lines = [ln for ln in ax["lines"] if ln["model"]]
    assert [ln["model"] for ln in lines] == ["mujoco", "pybullet"]
    for ln, run in zip(lines, runs):
        xy = drawn_line(svg, ln["gid"])
        np.testing.assert_allclose(xy[:, 0], run["dt_s"], rtol=1e-4)
        np.testing.assert_allclose(xy[:, 1], run["error_m"], rtol=1e-4)
    part = scenarios_report.convergence_part(loaded, svg)
    assert [r["run"] for r in part["rows"]] == ["mujoco RK4", "pybullet"]
    assert [r["cells"][0][0] for r in part["rows"]] == [f"{slope(rk4):.2f}", "1.00"]
    assert part["date"] == study["date"] and part["command"] == study["command"]
    path.write_text("{}")
    with pytest.raises(DataFileError, match="not a convergence study"):
        scenarios_report.convergence_study()


def test_the_recorded_convergence_study_is_in_the_report(quick_report, page):
    """The repository's record (benchmarks/convergence.json) drawn in the scenarios section,
    with its date; its orders are the slopes of its own points."""
    record = json.loads((ROOT / "benchmarks" / "convergence.json").read_text())
    assert record["date"] in page and 'data-figure="convergence"' in page
    for s in record["scenarios"].values():
        for run in s["runs"]:
            x, y = np.log(run["dt_s"]), np.log(run["error_m"])
            slope = np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2)
            assert run["order"] == pytest.approx(slope, rel=1e-9)
            assert f"<td>{run['order']:.2f}</td>" in page


def test_the_sweep_figure_draws_each_distribution_over_its_bound():
    """Per quantity and engine: the thin line from min / bound to max / bound and the median
    dot at median / bound (values divided here), on a log axis with the bound at 1."""
    dist = {"pinocchio": {"contact_path": {"free": {"n": 8, "min": 1e-10, "median": 1e-9,
                                                    "p90": 2.5e-8, "max": 5e-7, "bound": 1e-6}}},
            "drake": {"contact_path": {"free": {"n": 8, "min": 1e-5, "median": 1e-4,
                                                "p90": 2e-4, "max": 6e-4, "bound": 1e-3}},
                      "penetration": {"free": {"n": 8, "min": 0.0, "median": 1e-6, "p90": 1e-5,
                                               "max": 2e-5, "bound": 3e-5}}}}
    svg = report_figures.sweep_figure(dist, {"pinocchio": {"color": MODELS["pinocchio"]},
                                             "drake": {"color": MODELS["drake"]}})
    (ax,) = data_of(svg)["axes"]
    assert ax["xscale"] == "log"
    lines = [ln for ln in ax["lines"] if ln["model"]]
    # drake's rows first (the table's order: pinocchio, then drake), a row per quantity
    by_model: dict[str, list] = {}
    for ln in lines:
        by_model.setdefault(ln["model"], []).append(drawn_line(svg, ln["gid"]))
    thin = [xy for xy in by_model["pinocchio"] if len(xy) == 2 and xy[0, 0] != xy[1, 0]]
    np.testing.assert_allclose(sorted(thin[0][:, 0]), [1e-10 / 1e-6, 5e-7 / 1e-6], rtol=1e-4)
    drake = [xy for xy in by_model["drake"] if len(xy) == 2 and xy[0, 0] != xy[1, 0]]
    spans = sorted(tuple(sorted(xy[:, 0])) for xy in drake)
    want = sorted([(1e-5 / 1e-3, 6e-4 / 1e-3), (1e-4 / 1e-3, 2e-4 / 1e-3),
                   (report_figures.RATIO_FLOOR, 2e-5 / 3e-5), (1e-6 / 3e-5, 1e-5 / 3e-5)])
    np.testing.assert_allclose(np.ravel(spans), np.ravel(want), rtol=1e-4)
    (bound,) = [ln for ln in ax["lines"] if ln["model"] is None and ln["n"] == 2]
    assert drawn_line(svg, bound["gid"])[0, 0] == pytest.approx(1.0, rel=1e-4)


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                          check=True).stdout.strip()


def test_provenance_names_the_commit(quick_report, page):
    """The page's commit is the run's recorded one, `git rev-parse HEAD` of the checkout, with
    " + uncommitted changes" when a tracked file was changed at the time of the run (other
    tests, the browser test's screenshots among them, change tracked files while this session
    runs, so that part is checked in a repository of its own below)."""
    recorded = quick_report[0]["versions"]["crossval_commit"]
    if not (ROOT / ".git").exists():  # a copy of the source that is no checkout
        assert recorded == "not a git checkout"
    else:
        head = _git(ROOT, "rev-parse", "HEAD")
        assert recorded in (head, head + " + uncommitted changes"), (recorded, head)
    m = re.search(r'<td id="provenance-commit"><code>(.*?)</code></td>', page)
    assert m and m.group(1) == recorded


def test_the_commit_of_a_fresh_repository_and_of_no_checkout(tmp_path):
    assert provenance.git_commit(tmp_path) == "not a git checkout"
    repo = tmp_path / "repo"
    repo.mkdir()
    for args in (("init", "-q"), ("config", "user.email", "t@t"), ("config", "user.name", "t")):
        _git(repo, *args)
    (repo / "f.txt").write_text("one\n")
    _git(repo, "add", "f.txt")
    _git(repo, "commit", "-q", "-m", "one")
    head = _git(repo, "rev-parse", "HEAD")
    assert re.fullmatch(r"[0-9a-f]{40}", head)
    assert provenance.git_commit(repo) == head
    (repo / "f.txt").write_text("two\n")
    assert provenance.git_commit(repo) == head + " + uncommitted changes"
    (repo / "new.txt").write_text("untracked\n")  # an untracked file is no change of the commit
    (repo / "f.txt").write_text("one\n")
    assert provenance.git_commit(repo) == head


def test_the_sweep_figure_gives_engines_the_results_do_not_describe_styles_of_their_own():
    """Without an engine table (a sweep folder on its own) each engine still gets its own
    colour: the spares in order, not one default for all."""
    import re

    from crossval.families.common import figures as draw
    from crossval.report import figures

    st = {"n": 3, "min": 1e-5, "median": 2e-5, "p90": 3e-5, "max": 4e-5, "bound": 1e-3,
          "max_over_bound": 0.04}
    dist = {e: {"contact_path": {"torque": dict(st)}} for e in ("a", "b", "c")}
    svg = figures.sweep_figure(dist, None)
    used = set(re.findall(r"stroke: ?(#[0-9a-f]{6})", svg))
    spares = [c for c, _ in draw.SPARE_STYLES[:3]]
    assert set(spares) <= used, (spares, used)
    assert len({draw.style({e: {} for e in dist}, e) for e in dist}) == 3
