"""The report's sweep figure and the sweep table's cells, against hand-made sweep distributions.

The figure is read back from its matplotlib objects as the figure function hands them to
``draw.to_svg`` (every line's points and style, the legend, the ticks, the layout in inches), and
compared with values divided here by hand: each engine's row of a quantity draws, at its own
offset within the row, a thin line from min / bound to max / bound, a thick one from
median / bound to p90 / bound, a dot at the median and a bar at the largest; a distribution with
several bounds only the bar at its ``max_over_bound``; the bound itself at 1.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from matplotlib import rcParams
from matplotlib.colors import to_hex

from crossval.families.common import figures as draw
from crossval.report import figures

#: The floor of the value/bound axis (figures.RATIO_FLOOR's documented value).
FLOOR = 1e-8
#: What a line that is nobody's is drawn in (draw.NEUTRAL's documented value).
GREY = "#777777"
ALT = ("Randomized sweep: the distribution of each check's value over its bound, per quantity "
       "and engine, on a log scale: from the least to the largest case, the median to the 90th "
       "percentile thick, the bound at 1.")


def _line(ln) -> dict:
    return {"x": [float(v) for v in ln.get_xdata()], "y": [float(v) for v in ln.get_ydata()],
            "lw": ln.get_linewidth(), "ls": ln.get_linestyle(),
            "dash": ln._unscaled_dash_pattern, "marker": ln.get_marker(),
            "ms": ln.get_markersize(), "mew": ln.get_markeredgewidth(),
            "color": to_hex(ln.get_color()), "label": ln.get_label(),
            "model": getattr(ln, "_cv_model", None), "cap": ln.get_solid_capstyle()}


def _drawn(monkeypatch, distributions: dict, engines: dict | None = None) -> dict:
    """What sweep_figure draws, read from its figure when it is turned into SVG."""
    seen: dict = {}
    real = draw.to_svg

    def spy(fig, alt, tight=True):
        (ax,) = fig.axes
        w, h = fig.get_size_inches()
        box = ax.get_position()
        leg = ax.get_legend()
        centre = ax.transAxes.transform((0.5, 0.5))
        seen.update(
            fig=fig, alt=alt, width_in=float(w), axes_left_in=float(box.x0 * w),
            axes_width_in=float(box.width * w), axes_height_in=float(box.height * h),
            lines=[_line(ln) for ln in ax.lines], xscale=ax.get_xscale(),
            legend=None if leg is None else [(t.get_text(), _line(hd)) for t, hd in
                                             zip(leg.get_texts(), leg.legend_handles)],
            yticks=[float(v) for v in ax.get_yticks()],
            yticklabels=[t.get_text() for t in ax.get_yticklabels()],
            ylim=tuple(float(v) for v in ax.get_ylim()), xlabel=ax.get_xlabel(),
            texts=[{"text": t.get_text(), "ha": t.get_ha(), "va": t.get_va(),
                    "at_centre": bool(abs(t.get_transform().transform(t.get_position())
                                          - centre).max() < 1e-6)} for t in ax.texts],
            xgrid=[g.get_visible() for g in ax.get_xgridlines()],
            ygrid=[g.get_visible() for g in ax.get_ygridlines()])
        svg = real(fig, alt, tight=tight)
        seen["svg"] = svg
        return svg

    monkeypatch.setattr(draw, "to_svg", spy)
    figures.sweep_figure(distributions, engines)
    return seen


def _one_bound(engine: str, y: float, ratios: tuple, colour: str, ls: str) -> list[dict]:
    """The four lines of a distribution with one bound: (min, median, p90, max) / bound."""
    lo, med, p90, hi = ratios
    return [{"x": [lo, hi], "y": [y, y], "lw": 1.0, "ls": ls, "marker": "None",
             "model": engine, "color": colour},
            {"x": [med, p90], "y": [y, y], "lw": 4.0, "ls": "-", "cap": "butt",
             "marker": "None", "model": engine, "color": colour},
            {"x": [med], "y": [y], "marker": "o", "ms": 4.0, "ls": "None", "model": engine,
             "color": colour},
            _bar(engine, y, hi, colour)]


def _bar(engine: str, y: float, hi: float, colour: str) -> dict:
    return {"x": [hi], "y": [y], "marker": "|", "ms": 9.0, "mew": 1.6, "ls": "None",
            "model": engine, "color": colour}


def _assert_lines(drawn: list[dict], want: list[dict]) -> None:
    assert len(drawn) == len(want), [(d["model"], d["x"]) for d in drawn]
    for k, (d, w) in enumerate(zip(drawn, want)):
        for key, value in w.items():
            if key in ("x", "y"):
                assert d[key] == pytest.approx(value, rel=1e-12, abs=1e-15), (k, key, d, w)
            else:
                assert d[key] == value, (k, key, d, w)
        assert d["label"].startswith("_"), d  # no data line is labelled: the legend is built


#: Four engines: two the results describe (their order first), two they do not (after them, in
#: the summary's order).
ENGINES = {"mid": {"color": "#1f77b4", "linestyle": ":"},
           "zeta": {"color": "#d62728", "linestyle": "-"}}
DISTRIBUTIONS = {
    "zeta": {"contact_path": {"free": {"n": 5, "min": 2e-7, "median": 1e-6, "p90": 4e-6,
                                       "max": 8e-6, "bound": 1e-5}},
             "penetration": {"torque": {"n": 5, "min": 0.0, "median": 1e-4, "max": 3e-4,
                                        "bound": [1e-3, 2e-3], "max_over_bound": 0.3}}},
    "beta": {"penetration": {"torque": {"n": 4, "min": 0.0, "median": 2e-4, "p90": 5e-4,
                                        "max": 6e-4, "bound": 1e-3}}},
    "mid": {"contact_path": {"free": {"n": 5, "min": 1e-6, "median": 2e-6, "p90": 5e-6,
                                      "max": 1e-5, "bound": 2e-5}},
            "orientation": {"free": {"n": 5, "min": 3e-3, "median": 6e-3, "p90": 9e-3,
                                     "max": 1.2e-2, "bound": 6e-3}}},
    "alpha": {"orientation": {"free": {"n": 5, "min": 1e-9, "median": 1e-8, "p90": 2e-8,
                                       "max": 4e-8, "bound": 1e-6}}}}
ROWS = ["contact_path (free)", "penetration (torque)", "orientation (free)"]


def test_each_engine_draws_its_rows_at_its_offset_in_its_style(monkeypatch):
    seen = _drawn(monkeypatch, DISTRIBUTIONS, ENGINES)
    spare1, spare2 = draw.SPARE_STYLES[0], draw.SPARE_STYLES[1]
    # drawn order mid, zeta (the table's), beta, alpha (the summary's): four offsets in a row
    # of height 0.8 around its centre, -0.3, -0.1, 0.1, 0.3
    want = [*_one_bound("mid", 0 - 0.3, (0.05, 0.1, 0.25, 0.5), "#1f77b4", ":"),
            *_one_bound("mid", 2 - 0.3, (0.5, 1.0, 1.5, 2.0), "#1f77b4", ":"),
            *_one_bound("zeta", 0 - 0.1, (0.02, 0.1, 0.4, 0.8), "#d62728", "-"),
            _bar("zeta", 1 - 0.1, 0.3, "#d62728"),
            *_one_bound("beta", 1 + 0.1, (FLOOR, 0.2, 0.5, 0.6), spare1[0], spare1[1]),
            *_one_bound("alpha", 2 + 0.3, (1e-3, 1e-2, 2e-2, 4e-2), spare2[0], spare2[1])]
    *data, bound = seen["lines"]
    _assert_lines(data, want)
    assert bound["x"] == [1.0, 1.0] and bound["model"] is None
    assert (bound["color"], bound["lw"], bound["dash"]) == (GREY, 1.0, (0, (4, 2)))
    assert seen["xscale"] == "log"
    assert seen["yticks"] == [0.0, 1.0, 2.0] and seen["yticklabels"] == ROWS
    assert seen["ylim"] == (2.5, -0.5)  # the first row on top
    assert seen["texts"] == []
    assert seen["xlabel"] == "value / bound (1: the bound)"
    assert seen["xgrid"] and all(seen["xgrid"]) and not any(seen["ygrid"])


def test_the_legend_names_each_engine_in_its_lines_style_and_the_bound(monkeypatch):
    seen = _drawn(monkeypatch, DISTRIBUTIONS, ENGINES)
    legend = seen["legend"]
    assert [name for name, _ in legend] == ["mid", "zeta", "beta", "alpha", "the bound"]
    thin = {ln["model"]: ln for ln in seen["lines"] if ln["lw"] == 1.0 and ln["model"]}
    for name, handle in legend[:4]:
        assert (handle["color"], handle["ls"], handle["lw"]) == (
            thin[name]["color"], thin[name]["ls"], 1.2), name
    bound = seen["lines"][-1]
    handle = legend[4][1]
    assert (handle["color"], handle["dash"], handle["lw"]) == (
        bound["color"], bound["dash"], bound["lw"])


def test_the_figure_is_laid_out_as_drawn(monkeypatch):
    """Axes of 7.6 in by 0.5 + 0.09 in per row and engine (at least three engines) as a
    matplotlib subplot at its default margins, beside a margin of 0.2 + 0.075 in per character
    of the longest row label; the SVG is that figure, not cropped; the alt text says what is
    drawn; the figure is kept for the next sweep figure."""
    sub = rcParams
    frac_w = sub["figure.subplot.right"] - sub["figure.subplot.left"]
    frac_h = sub["figure.subplot.top"] - sub["figure.subplot.bottom"]
    seen = _drawn(monkeypatch, DISTRIBUTIONS, ENGINES)
    assert seen["axes_width_in"] == pytest.approx(7.6 * frac_w, rel=1e-9)
    assert seen["axes_height_in"] == pytest.approx((0.5 + 0.09 * 3 * 4) * frac_h, rel=1e-9)
    assert seen["axes_left_in"] == pytest.approx(0.2 + 0.075 * len("penetration (torque)"),
                                                 rel=1e-9)
    width = float(re.search(r'<svg[^>]*\bwidth="([\d.]+)pt"', seen["svg"]).group(1))
    assert width == pytest.approx(seen["width_in"] * 72.0, abs=0.01)
    assert seen["alt"] == ALT
    first = seen["fig"]
    one = {"solo": {"contact_path": {"free": DISTRIBUTIONS["zeta"]["contact_path"]["free"]},
                    "slip": {"free": {"n": 1, "median": 3e-6, "bound": 1e-5}}}}
    seen = _drawn(monkeypatch, one, None)
    assert seen["fig"] is first
    assert seen["axes_height_in"] == pytest.approx((0.5 + 0.09 * 2 * 3) * frac_h, rel=1e-9)
    # one engine: its lines at the rows' centres; a statistic it lacks is its median's
    spare = draw.SPARE_STYLES[0]
    _assert_lines(seen["lines"][:-1],
                  [*_one_bound("solo", 0.0, (0.02, 0.1, 0.4, 0.8), *spare),
                   *_one_bound("solo", 1.0, (0.3, 0.3, 0.3, 0.3), *spare)])


def test_an_empty_summary_says_so(monkeypatch):
    seen = _drawn(monkeypatch, {}, ENGINES)
    assert seen["texts"] == [{"text": "no distribution in the summary", "ha": "center",
                              "va": "center", "at_centre": True}]
    assert seen["ylim"] == (0.5, -0.5)
    assert [ln["x"] for ln in seen["lines"]] == [[1.0, 1.0]]
    assert [name for name, _ in seen["legend"]] == ["the bound"]
    assert seen["axes_left_in"] == pytest.approx(0.2 + 0.075 * 10, rel=1e-9)


# -- sweep_ratios and sweep_cells --------------------------------------------------------------

def test_ratios_of_one_bound_each_statistic_over_it_floored():
    st = {"n": 3, "min": 0.0, "median": 2.0, "max": 6.0, "bound": 4}
    assert figures.sweep_ratios(st) == {"min": FLOOR, "median": 0.5, "p90": 0.5, "max": 1.5}
    st = {"n": 3, "min": 1.0, "median": 2.0, "p90": 3.0, "max": 8.0, "bound": 4.0}
    assert figures.sweep_ratios(st) == {"min": 0.25, "median": 0.5, "p90": 0.75, "max": 2.0}


@pytest.mark.parametrize("bound", [[1.0, 2.0], 0.0, -1.0, None, "1e-3"])
def test_ratios_without_one_positive_bound_only_the_largest_over_its_bound(bound):
    st = {"n": 3, "min": 1.0, "median": 2.0, "p90": 3.0, "max": 6.0, "bound": bound}
    assert figures.sweep_ratios({**st, "max_over_bound": 0.25}) == {"max": 0.25}
    assert figures.sweep_ratios({**st, "max_over_bound": 0}) == {"max": FLOOR}
    assert figures.sweep_ratios(st) is None


def test_sweep_cells_units_and_ratios():
    st = {"n": 4, "median": 2e-4, "p90": 5e-4, "max": 8e-4, "bound": 1e-3,
          "max_over_bound": 0.8}
    assert figures.sweep_cells("contact_path", st) == {
        "unit": "m", "median_ratio": "0.2", "p90_ratio": "0.5", "max_ratio": "0.8"}
    assert figures.sweep_cells("my_quantity", st)["unit"] == "its check's unit"
    # without max_over_bound: the largest over the one bound
    no_mob = {k: v for k, v in st.items() if k != "max_over_bound"}
    assert figures.sweep_cells("slip", {**no_mob, "max": 3e-3})["max_ratio"] == "3"
    # several bounds: the recorded max_over_bound as it is (not floored), no median or p90
    several = {**st, "bound": [1e-3, 2e-3], "max_over_bound": 1e-12}
    assert figures.sweep_cells("slip", several) == {
        "unit": "m/s", "median_ratio": "-", "p90_ratio": "-", "max_ratio": "1e-12"}
    # a bound of 0 is no bound to divide by
    zero = {**no_mob, "bound": 0.0}
    assert figures.sweep_cells("penetration", zero) == {
        "unit": "m", "median_ratio": "-", "p90_ratio": "-", "max_ratio": "-"}


# -- robot_figure ------------------------------------------------------------------------------

#: The pendulums' colours, pendulum 1 to 4 (draw.COORD_COLOURS' documented values).
PENDULUM_COLOURS = ("#8c564b", "#e377c2", "#bcbd22", "#17becf")


def _geometry(r_m: float, r_p: float) -> tuple[np.ndarray, np.ndarray]:
    """(motors, bobs) at every a_i = 0 (NOTES.md Eq. 3-5): B_R_1 = 1, B_R_2 = R_eps,
    B_R_3 = R_120 R_eps, B_R_4 = R_120^T R_eps, cos(eps) = -1/3; motor B_R_i (0, 0, r_m), bob
    B_R_i (r_p, 0, r_m)."""
    ce, se = -1.0 / 3.0, math.sqrt(8.0) / 3.0
    r_eps = np.array([[ce, 0, se], [0, 1, 0], [-se, 0, ce]])
    c, s = -0.5, math.sqrt(3.0) / 2.0
    r_120 = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rots = [np.eye(3), r_eps, r_120 @ r_eps, r_120.T @ r_eps]
    return (np.array([b @ [0, 0, r_m] for b in rots]),
            np.array([b @ [r_p, 0, r_m] for b in rots]))


def _robot_drawn(monkeypatch, params) -> dict:
    seen: dict = {}
    real = draw.to_svg

    def spy(fig, alt, tight=True):
        w, h = fig.get_size_inches()
        axes = []
        for ax in fig.axes:
            box = ax.get_position()
            leg = ax.get_legend()
            axes.append({
                "box_in": (box.x0 * w, box.y0 * h, box.width * w, box.height * h),
                "lines": [_line(ln) for ln in ax.lines],
                "circles": [{"centre": tuple(float(v) for v in p.center),
                             "radius": float(p.get_radius()), "fill": p.get_fill(),
                             "edge": to_hex(p.get_edgecolor()), "lw": p.get_linewidth()}
                            for p in ax.patches],
                "xlim": tuple(float(v) for v in ax.get_xlim()),
                "ylim": tuple(float(v) for v in ax.get_ylim()),
                "title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
                "legend": None if leg is None else [(t.get_text(), _line(hd)) for t, hd in
                                                    zip(leg.get_texts(), leg.legend_handles)]})
        seen.update(alt=alt, size_in=(float(w), float(h)), axes=axes)
        svg = real(fig, alt, tight=tight)
        seen["svg"] = svg
        return svg

    monkeypatch.setattr(draw, "to_svg", spy)
    assert figures.robot_figure(params).startswith("<svg")
    return seen


#: A robot of other sizes than the paper's (R = 1 would hide R and 1/R taken for each other).
ROBOT = {"R": 2.5, "r_m": 1.2, "r_p": 0.9}


def test_the_robot_drawing_each_pendulum_in_its_colour(monkeypatch):
    from crossval.foundations.params import PRESETS

    params = dataclasses.replace(PRESETS["paper"], **ROBOT)
    motors, bobs = _geometry(ROBOT["r_m"], ROBOT["r_p"])
    seen = _robot_drawn(monkeypatch, params)
    side, top = seen["axes"]
    for ax, (i, j), name in ((side, (0, 2), "side view (x-z)"), (top, (0, 1), "top view (x-y)")):
        assert (ax["title"], ax["xlabel"], ax["ylabel"]) == (
            name, f"{'xyz'[i]} (m)", f"{'xyz'[j]} (m)")
        assert ax["xlim"] == pytest.approx((-2.75, 2.75)) and ax["ylim"] == pytest.approx(
            (-2.75, 2.75))
        assert ax["circles"] == [{"centre": (0.0, 0.0), "radius": 2.5, "fill": False,
                                  "edge": GREY, "lw": 1.2}]
        want = []
        for k, colour in enumerate(PENDULUM_COLOURS):
            m, b = motors[k, [i, j]], bobs[k, [i, j]]
            want += [{"x": [0.0, m[0]], "y": [0.0, m[1]], "color": colour, "lw": 1.0,
                      "ls": "--", "marker": "None"},
                     {"x": [m[0], b[0]], "y": [m[1], b[1]], "color": colour, "lw": 1.6,
                      "ls": "-", "marker": "None"},
                     {"x": [m[0]], "y": [m[1]], "color": colour, "marker": "s", "ms": 4.0},
                     {"x": [b[0]], "y": [b[1]], "color": colour, "marker": "o", "ms": 6.0,
                      "label": f"pendulum {k + 1}" if ax is side else None}]
        want.append({"x": [0.0], "y": [0.0], "color": GREY, "marker": "+", "ms": 8.0})
        assert len(ax["lines"]) == len(want)
        for k, (d, w) in enumerate(zip(ax["lines"], want)):
            for key, value in w.items():
                if key in ("x", "y"):
                    assert d[key] == pytest.approx(value, abs=1e-12), (k, key)
                elif key == "label" and value is None:
                    assert d["label"].startswith("_"), (k, d)
                else:
                    assert d[key] == value, (k, key, d[key], value)


def test_the_robot_drawings_legend_and_layout(monkeypatch):
    """The legend beside the top view: the four pendulums as their bobs are drawn, then the
    motor axis, the rod and the shell as their lines are drawn, in grey; two square views side
    by side in a subplot grid 5.6 in wide at matplotlib's default margins, 0.45 of a view apart;
    0.65 in left of them and 0.3 in above (the titles); the SVG as laid out."""
    from crossval.foundations.params import PRESETS

    params = dataclasses.replace(PRESETS["paper"], **ROBOT)
    seen = _robot_drawn(monkeypatch, params)
    side, top = seen["axes"]
    assert side["legend"] is None
    labels = [name for name, _ in top["legend"]]
    assert labels == ["pendulum 1", "pendulum 2", "pendulum 3", "pendulum 4",
                      "motor axis (centre to motor, r_m)", "rod (r_p), angle a_i = 0",
                      "shell, R = 2.5 m"]
    handles = [h for _, h in top["legend"]]
    for k, h in enumerate(handles[:4]):
        assert (h["color"], h["marker"]) == (PENDULUM_COLOURS[k], "o")
    axis_line, rod, circle = side["lines"][0], side["lines"][1], side["circles"][0]
    assert [(h["color"], h["ls"], h["lw"]) for h in handles[4:]] == [
        (GREY, axis_line["ls"], axis_line["lw"]), (GREY, rod["ls"], rod["lw"]),
        (GREY, "-", circle["lw"])]
    frac_w = rcParams["figure.subplot.right"] - rcParams["figure.subplot.left"]
    view = 5.6 * frac_w / (2 + 0.45)
    (x0, y0, w0, h0), (x1, y1, w1, h1) = side["box_in"], top["box_in"]
    assert (w0, h0, w1, h1) == pytest.approx((view,) * 4, rel=1e-9)
    assert (y1, x1 - (x0 + w0)) == pytest.approx((y0, 0.45 * view), rel=1e-9)
    assert x0 == pytest.approx(0.65, rel=1e-9)
    assert seen["size_in"][1] - (y0 + h0) == pytest.approx(0.3, rel=1e-9)
    width = float(re.search(r'<svg[^>]*\bwidth="([\d.]+)pt"', seen["svg"]).group(1))
    assert width == pytest.approx(seen["size_in"][0] * 72.0, abs=0.01)
    assert seen["alt"] == (
        "Drawing of the robot in its body frame with every angle zero: the shell, the four "
        "tetrahedral motor axes, rods and bobs, from the side and above.")
