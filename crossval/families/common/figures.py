"""The drawing primitives of crossval's figures (matplotlib, Agg backend): every figure is an
inline SVG string, a pure function of its arguments.

In the style of a paper's figures: SI units on every axis (the parameters are SI: the paper's
preset has R = 1 m, M = 1 kg); every line named in a legend placed beside the axes
(:func:`legend`), never over the data; text kept as text (``svg.fonttype: none``: searchable,
selectable) and an ``aria-label`` with the figure's alt text on the root ``<svg>``
(:func:`to_svg`, which every figure goes through).

Each axes background carries the SVG id ``cv-axes-<k>`` and each legend ``cv-legend-<k>``, so
that the browser test can measure that no legend overlaps an axes area.

Speed: a figure is laid out at fixed margins around its axes (:func:`fit`) and drawn once, not
twice as with ``bbox_inches="tight"``; log-axis tick labels are plain text with Unicode
superscripts ("10⁻⁵", :func:`plain_tick_label`), not mathtext, whose parser is a third of the
time; a figure of a kind drawn before is reused, emptied (:func:`subplots`); and :func:`render`
draws many figures in two worker processes.

A figure function::

    from crossval.families.common import figures as draw

    def speed_figure(series: dict, engines: dict) -> str:
        fig, ax = draw.subplots("speed", 1, figsize=(draw.WIDTH, 2.4))
        for name, s in series.items():
            color, ls = draw.style(engines, name)
            ax.plot(s["t"], s["speed"], color=color, ls=ls, label=name)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("speed (m/s)")
        draw.legend(ax)
        draw.fit(fig)
        return draw.to_svg(fig, "Speed against time, one line per model.", tight=False)
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import html
import io
import os
import re
import sys

import numpy as np

from crossval.foundations.workers import terminate, worker_initializer

#: Styles for a model whose declared colour is near a colour already taken (:func:`style`);
#: each colour at least ``MIN_DISTANCE`` from the others and from the reserved ones (the marks',
#: the pendulums'), so that each can be taken.
SPARE_STYLES = (("#9467bd", "--"), ("#393b79", "-."), ("#e7ba52", ":"), ("#e7298a", "-"))
#: Colour and line style of an engine the results do not describe.
DEFAULT_STYLE = SPARE_STYLES[0]
#: What is not a model: annotation lines and marks (zero, thresholds, the start), the motors'
#: work, the shading of what is not compared.
NEUTRAL = "#777777"
WORK_GREY = "#999999"
SHADE = "#808080"
#: Colours of four things told apart by colour (the four pendulums, a group's coordinates), no
#: model's (tab10's brown, pink, olive, cyan; :func:`style` keeps the models off them).
COORD_COLOURS = ("#8c564b", "#e377c2", "#bcbd22", "#17becf")
#: Least RGB distance (0-255 per channel, Euclidean) between two colours that must not be
#: taken for each other.
MIN_DISTANCE = 60.0
WIDTH = 5.6  # inches: every time-series figure has the same width, so their time axes align
#: Margins (inches) around the axes of a figure laid out by :func:`fit`: left for the y tick
#: labels and the y label (at most ~0.8 in here), bottom for the x tick labels and label, top
#: for half a tick label; the right one is the legends' width plus ``PAD``.
MARGIN_LEFT, MARGIN_BOTTOM, MARGIN_TOP, PAD = 0.85, 0.55, 0.14, 0.1
#: Worker processes of :func:`render`.
WORKERS = 2
#: Font size (pt) of every text of a figure at its natural size; the page shows a figure at its
#: natural size up to ``CONTENT_PX`` wide (the report's column at a 1400-px window), so no text
#: is smaller than this on screen there (tests/test_report_figure_rules.py, tests/test_browser.py).
FONT_PT = 9.0
CONTENT_PX = 1100
#: At most this fraction of a time axis lies after the last compared instant or lift-off
#: (the rest of the horizon is cut; :func:`cut_time_axis`).
TAIL_FRACTION = 0.2


def _rgb(colour: str) -> np.ndarray:
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(colour)) * 255.0


def distance(a: str, b: str) -> float:
    """RGB distance of two colours (0-255 per channel)."""
    return float(np.linalg.norm(_rgb(a) - _rgb(b)))


def distinct(colour: str, others) -> bool:
    """Whether ``colour`` is at least ``MIN_DISTANCE`` from every one of ``others``."""
    return all(distance(colour, o) >= MIN_DISTANCE for o in others)


def _reserved() -> list[str]:
    return [NEUTRAL, WORK_GREY, SHADE, *COORD_COLOURS]


def style(engines: dict, name: str) -> tuple[str, str]:
    """(colour, line style) of a model in every figure. The one table of them is the engines'
    (results["engines"]: each engine's declared ``Capabilities.color`` and ``linestyle``, as
    results.json records them); a model keeps its declared pair unless its colour is near
    (:func:`distinct`) a colour no model may take (the marks', the pendulums') or an earlier
    model's in that table, when it gets the first spare style (:data:`SPARE_STYLES`) near none
    taken. A model the table lacks comes after the others."""
    taken = _reserved()
    for n in [*engines, *([] if name in engines else [name])]:
        e = engines.get(n, {})
        declared = (e.get("color"), e.get("linestyle", "-"))
        pick = (declared if declared[0] and distinct(declared[0], taken)
                else next((st for st in SPARE_STYLES if distinct(st[0], taken)), DEFAULT_STYLE))
        if n == name:
            return pick
        taken.append(pick[0])
    return DEFAULT_STYLE


def plot_model(ax, x, y, engines: dict, name: str, label: bool | str = True, **kw):
    """A model's line in its style (:func:`style`), marked as the model's for the figure's data
    (:func:`to_svg`); labelled with its name (``label`` True), ``label`` (a string) or not."""
    color, ls = style(engines, name)
    kw = {"lw": 1.2, **kw}
    text = name if label is True else (label or None)
    (line,) = ax.plot(x, y, color=color, ls=kw.pop("ls", ls), label=text, **kw)
    line._cv_model = name
    return line


def of_kind(series: dict, engines: dict, *kinds: str) -> dict:
    """The series of the engines whose kind ("reference", "exact", "contact") is in kinds."""
    return {k: v for k, v in series.items() if engines.get(k, {}).get("kind") in kinds}


def pyplot():
    """matplotlib's pyplot on the Agg backend, with crossval's figure style (fonts, grid,
    legends, a fixed SVG hash salt so that the same figure gives the same SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"svg.hashsalt": "crossval", "font.size": FONT_PT, "axes.grid": True,
                         "grid.alpha": 0.3, "svg.fonttype": "none", "legend.fontsize": FONT_PT,
                         "legend.frameon": False, "axes.titlesize": FONT_PT,
                         "axes.labelsize": FONT_PT, "xtick.labelsize": FONT_PT,
                         "ytick.labelsize": FONT_PT, "font.family": "DejaVu Sans"})
    return plt


_SUPERSCRIPT = str.maketrans("0123456789-\u2212", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁻")


def plain_tick_label(label: str) -> str:
    """Matplotlib's log-axis tick label (mathtext: ``$\\mathdefault{10^{-5}}$``,
    ``$\\mathdefault{2\\times10^{-5}}$``) as the plain text a reader sees ("10⁻⁵", "2×10⁻⁵";
    a minus is U+2212 as mathtext draws it), so that no mathtext is parsed. Any other label is
    returned as it is."""
    m = re.fullmatch(r"\$\\mathdefault\{(.*)\}\$", label)
    if m is None:
        return label
    body = m.group(1)
    m = re.fullmatch(r"(-?)(?:([0-9.e+-]+)\\times)?([0-9.]+)\^\{(-?[0-9]+)\}", body)
    if m is not None:
        sign, coeff, base, exponent = m.groups()
        return ((sign and "\u2212") + (coeff + "×" if coeff else "") + base
                + exponent.translate(_SUPERSCRIPT))
    if re.fullmatch(r"-?[0-9.]+(?:e[+-]?[0-9]+)?", body):
        return body.replace("-", "\u2212")
    return label


@functools.cache
def _plain_log_formatter():
    from matplotlib.ticker import LogFormatterSciNotation

    class PlainLogFormatter(LogFormatterSciNotation):
        """Matplotlib's log formatter (same ticks labelled, same numbers), plain-text labels."""

        def __call__(self, x, pos=None):
            return plain_tick_label(super().__call__(x, pos))

    return PlainLogFormatter


def log_y(ax) -> None:
    """A log y axis labelled as matplotlib's default (LogScale's formatters), in plain text."""
    ax.set_yscale("log")
    formatter = _plain_log_formatter()
    ax.yaxis.set_major_formatter(formatter(10))
    ax.yaxis.set_minor_formatter(formatter(10, labelOnlyBase=False))


def log_x(ax) -> None:
    """A log x axis labelled as :func:`log_y` labels its y axis."""
    ax.set_xscale("log")
    formatter = _plain_log_formatter()
    ax.xaxis.set_major_formatter(formatter(10))
    ax.xaxis.set_minor_formatter(formatter(10, labelOnlyBase=False))


def fit(fig, left: float = MARGIN_LEFT, bottom: float = MARGIN_BOTTOM, top: float = MARGIN_TOP,
         right: float = PAD) -> None:
    """Lay the figure out without a trial draw: its axes keep their sizes and places relative to
    each other, at fixed margins (inches) around them, and the figure grows to the right to hold
    the legends beside the axes (measured: only their few texts are laid out). Replaces
    ``bbox_inches="tight"``, which draws the whole figure twice; tests/test_report_figures.py
    checks that everything drawn is inside the figure."""
    w, h = fig.get_size_inches()
    for ax in fig.axes:  # a box of fixed aspect (image, colour bar, equal axes) as drawn
        if ax.get_box_aspect() is not None or (ax.get_adjustable() == "box"
                                               and ax.get_aspect() != "auto"):
            ax.apply_aspect()
    boxes = [ax.get_position() for ax in fig.axes]
    x0, x1 = min(b.x0 for b in boxes) * w, max(b.x1 for b in boxes) * w
    y0, y1 = min(b.y0 for b in boxes) * h, max(b.y1 for b in boxes) * h
    left, right, bottom, top = x0 - left, x1 + right, y0 - bottom, y1 + top
    renderer = None
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is not None:
            renderer = renderer or fig.canvas.get_renderer()
            e = leg.get_window_extent(renderer)
            right = max(right, e.x1 / fig.dpi + PAD)
            bottom, top = min(bottom, e.y0 / fig.dpi - PAD), max(top, e.y1 / fig.dpi + PAD)
    fig.set_size_inches(right - left, top - bottom)
    for ax, b in zip(fig.axes, boxes):
        ax.set_position([(b.x0 * w - left) / (right - left), (b.y0 * h - bottom) / (top - bottom),
                         b.width * w / (right - left), b.height * h / (top - bottom)])


def _hex(colour) -> str | None:
    from matplotlib.colors import to_hex

    try:
        return to_hex(colour)
    except (ValueError, TypeError):
        return None


def _dash(line) -> str:
    ls = getattr(line, "_cv_dash", None) or line.get_linestyle()
    return ls if isinstance(ls, str) else str(ls)


def figure_data(fig) -> dict:
    """What the figure draws, for tests and readers of the SVG: its natural width (pt) and per
    axes (``id`` the SVG id of its background) the limits, scales, labels, and every line (SVG id
    ``gid``, label, the model whose data it is (``model``) or whose mark (``of``: a lift-off, a
    spike's marker), None for neither, colour, line style, marker, number of points) and shaded span (colour); ``facts``: what the figure function
    added (``fig._cv_facts``: e.g. the time axis' cut, the spikes marked)."""
    out = {"width_pt": float(fig.get_size_inches()[0] * 72.0), "axes": [],
           "facts": getattr(fig, "_cv_facts", {})}
    for k, ax in enumerate(fig.axes):
        lines = [{"gid": ln.get_gid(), "label": ln.get_label(),
                  "model": getattr(ln, "_cv_model", None), "of": getattr(ln, "_cv_of", None),
                  "color": _hex(ln.get_color()),
                  "dash": _dash(ln), "marker": str(ln.get_marker()),
                  "n": int(np.size(ln.get_xdata()))} for ln in ax.lines]
        spans = [{"color": _hex(p.get_facecolor())} for p in ax.patches if p is not ax.patch
                 and getattr(p, "_cv_span", False)]
        out["axes"].append({"id": f"cv-axes-{k}", "xlim": [float(v) for v in ax.get_xlim()],
                            "ylim": [float(v) for v in ax.get_ylim()],
                            "xscale": ax.get_xscale(), "yscale": ax.get_yscale(),
                            "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
                            "title": ax.get_title(), "lines": lines, "spans": spans})
    return out


def to_svg(fig, alt: str, tight: bool = True) -> str:
    """The figure as an SVG string: no comments, no date, ``role="img"`` and the alt text as
    ``aria-label`` and ``<title>`` (what a screen reader and a search see), and what it draws as
    JSON in ``<metadata class="cv-figure-data">`` (:func:`figure_data`; each line's SVG id is
    ``cv-line-<axes>-<k>``). ``tight``: cropped to its contents (two draws); else as laid out
    (by :func:`fit`: one draw)."""
    import json

    for k, ax in enumerate(fig.axes):
        ax.patch.set_gid(f"cv-axes-{k}")
        leg = ax.get_legend()
        if leg is not None:
            leg.set_gid(f"cv-legend-{k}")
        for j, ln in enumerate(ax.lines):
            ln.set_gid(f"cv-line-{k}-{j}")
    data = html.escape(json.dumps(figure_data(fig), separators=(",", ":")), quote=False)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight" if tight else None,
                metadata={"Date": None})
    key = getattr(fig, "_cv_reuse", None)
    if key is None:
        pyplot().close(fig)
    else:  # emptied now (it keeps no data) and kept for the next figure of its kind
        _empty(fig)
        _SHELLS[key] = fig
    text = buf.getvalue()
    text = re.sub(r"<!--.*?-->", "", text[text.index("<svg"):], flags=re.S)
    alt = html.escape(alt, quote=True)
    text = re.sub(r"<svg\b", f'<svg role="img" aria-label="{alt}"', text, count=1)
    return text.replace(">", f"><title>{alt}</title><metadata class=\"cv-figure-data\">{data}"
                        "</metadata>", 1)


def facts(fig, **kw) -> None:
    """Add to what :func:`figure_data` reports of the figure (``facts``)."""
    if not hasattr(fig, "_cv_facts"):
        fig._cv_facts = {}
    fig._cv_facts.update(kw)


def shade(ax, x0: float, x1: float, label: str | None = None):
    """The span [x0, x1] of a time axis shaded (what is not compared), in :data:`SHADE`."""
    span = ax.axvspan(x0, x1, color=SHADE, alpha=0.15, lw=0, label=label)
    span._cv_span = True
    return span


def _visible(line, x0: float, x1: float, log: bool) -> np.ndarray:
    x = np.asarray(line.get_xdata(), dtype=float)
    y = np.asarray(line.get_ydata(), dtype=float)
    if x.size != y.size or x.size < 2 or (x.size == 2 and x[0] == x[1]):  # a vertical mark
        return np.zeros(0)
    y = y[(x >= x0) & (x <= x1) & np.isfinite(y)]
    return y[y > 0] if log else y


def autoscale_visible(ax) -> None:
    """The y limits of the data within the x limits (matplotlib's autoscale takes all of it),
    with matplotlib's 5 % margin (in decades on a log axis); axes whose y limits were set are
    left as they are."""
    if not ax.get_autoscaley_on():
        return
    x0, x1 = ax.get_xlim()
    log = ax.get_yscale() == "log"
    ys = [v for ln in ax.lines for v in _visible(ln, x0, x1, log)]
    if not ys:
        return
    lo, hi = min(ys), max(ys)
    if log:
        lo, hi = np.log10(lo), np.log10(hi)
    pad = 0.05 * (hi - lo) if hi > lo else 0.5 if log else max(abs(hi), 1.0) * 0.05
    lo, hi = lo - pad, hi + pad
    ax.set_ylim(*((10 ** lo, 10 ** hi) if log else (lo, hi)))


def mark_spikes(ax) -> list[dict]:
    """Mark each model's data beyond the y limits within the x limits: a triangle at the edge it
    leaves by (its colour) at the time of its extreme there, and that extreme's value written
    beside it, so that nothing is clipped silently. Returns the marks (model, side, t, value)."""
    x0, x1 = ax.get_xlim()
    lo, hi = sorted(ax.get_ylim())
    marks = []
    for ln in [ln for ln in ax.lines if getattr(ln, "_cv_model", None)]:
        x = np.asarray(ln.get_xdata(), dtype=float)
        y = np.asarray(ln.get_ydata(), dtype=float)
        keep = (x >= x0) & (x <= x1) & np.isfinite(y)
        for side, beyond in (("above", keep & (y > hi)), ("below", keep & (y < lo))):
            if not beyond.any():
                continue
            k = int(np.flatnonzero(beyond)[np.argmax(np.abs(y[beyond]))])
            marks.append({"model": ln._cv_model, "side": side, "t": float(x[k]),
                          "value": float(y[k]), "color": ln.get_color()})
    for n, m in enumerate(marks):
        edge = hi if m["side"] == "above" else lo
        (tri,) = ax.plot([m["t"]], [edge], "^" if m["side"] == "above" else "v", ls="none",
                         color=m["color"], ms=8, clip_on=False, zorder=5)
        tri._cv_of = m["model"]
        frac = (m["t"] - x0) / (x1 - x0) if x1 > x0 else 0.5
        ax.annotate(f"{m['model']} {m['value']:.3g}", (m["t"], edge), color="#333333",
                    xytext=(-4 if frac > 0.6 else 4, -11 - 11 * n if m["side"] == "above"
                            else 11 + 11 * n), textcoords="offset points", va="center",
                    ha="right" if frac > 0.6 else "left", fontsize=FONT_PT)
    return [{k: v for k, v in m.items() if k != "color"} for m in marks]


def cut_time_axis(axes, t_show: float | None, t_end: float) -> None:
    """Show the time axes from 0 to ``t_show`` (None or ``t_end``: the whole horizon), their y
    limits from the data shown (:func:`autoscale_visible`)."""
    t1 = t_end if t_show is None else min(t_show, t_end)
    for ax in axes:
        ax.set_xlim(0.0, t1)
        autoscale_visible(ax)


def time_figure_svg(fig, alt: str, t_show: float | None = None,
                    t_end: float | None = None) -> str:
    """A figure against time, finished: its time axes cut at ``t_show`` (:func:`cut_time_axis`;
    None: the whole horizon), each model's data beyond an axes' y limits marked
    (:func:`mark_spikes`), "t (s)" under its bottom axes (with where the axis is cut), laid out
    by :func:`fit`, as an SVG string (one draw, :func:`to_svg`)."""
    if t_end is not None:
        cut_time_axis(fig.axes, t_show, t_end)
    cut = t_show is not None and t_end is not None and t_show < t_end
    grid = any(ax.get_subplotspec() is not None and ax.get_subplotspec().get_gridspec().ncols > 1
               for ax in fig.axes)
    label = (f"t (s), drawn to {t_show:.3g} s of 0-{t_end:g} s" if cut and not grid
             else "t (s)")  # a grid's panels are narrow: its caption says where it is cut
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is None or spec.is_last_row():
            ax.set_xlabel(label)
    facts(fig, spikes=[m for ax in fig.axes for m in mark_spikes(ax)],
          time_axis={"shown_to": fig.axes[-1].get_xlim()[1], "t_end": t_end, "cut": cut})
    fit(fig, top=0.3 if any(ax.get_title() for ax in fig.axes) else MARGIN_TOP)  # titles above
    return to_svg(fig, alt, tight=False)


#: Figures kept for reuse, by kind (this process's): making the axes and their ticks is a third
#: of the cost of a figure; a reused one is emptied and laid out again, and gives the same SVG as
#: a new one (tests/test_report_figures.py).
_SHELLS: dict = {}


def subplots(kind: str, nrows: int, figsize: tuple[float, float], ncols: int = 1, **grid):
    """``plt.subplots(nrows, ncols, figsize=figsize, sharex=True, gridspec_kw=grid)``, the figure
    of this kind drawn last (by :func:`to_svg`) reused if there is one: same axes, ticks kept,
    nothing drawn on. The axes: one, or an array (of shape (nrows,) or (nrows, ncols))."""
    pyplot()
    fig = _SHELLS.pop(kind, None)  # popped: a figure that fails half-made is never reused
    if fig is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        fig.subplots(nrows, ncols, sharex=True, gridspec_kw=grid or None)
        fig._cv_reuse = kind
    fig.set_size_inches(figsize)
    for ax in fig.axes:
        ax.set_position(ax.get_subplotspec().get_position(fig))
    fig._cv_facts = {}
    if nrows * ncols == 1:
        return fig, fig.axes[0]
    axes = np.array(fig.axes)
    return fig, (axes if ncols == 1 else axes.reshape(nrows, ncols))


def _empty(fig) -> None:
    """Remove what was drawn on the figure's axes and reset what the figure functions change
    (scale, limits, autoscaling, colour cycle), as on new axes."""
    from matplotlib.transforms import Bbox

    for ax in fig.axes:
        for artist in [*ax.lines, *ax.patches, *ax.collections, *ax.texts, *ax.images,
                       *ax.tables, *ax.artists]:
            artist.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.set_xscale("linear")
        ax.set_yscale("linear")
        ax.dataLim = Bbox.null()  # as a new Axes' (ignore_existing_data_limits is not enough:
        ax.ignore_existing_data_limits = True  # an axvspan updates x only and clears it)
        ax.set_xlim(0, 1, auto=True)
        ax.set_ylim(0, 1, auto=True)
        ax.set_aspect("auto", adjustable="box")
        ax.set_prop_cycle(None)
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.set_title("")


def legend(ax, handles=None, **kw):
    """A legend beside the axes (right of them), so that it never covers data."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0, handlelength=2.6, **kw)


def array(values) -> np.ndarray:
    """``values`` (a list that may hold None) as a float array, None as NaN (a gap)."""
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def few_x_ticks(ax, nbins: int = 4) -> None:
    """At most ``nbins`` intervals between x ticks: a plane figure's narrow x axis has room for
    no more labels like "−0.025" side by side at FONT_PT."""
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]))


def shown_until(window: dict | None, series: dict) -> float | None:
    """Where a scenario's time axes end: None (the whole horizon) without a window or when every
    model is compared to the end; else the last instant of interest (the latest end of a
    compared window before the horizon's end and the latest lift-off) over 1 - TAIL_FRACTION,
    so that at most ``TAIL_FRACTION`` of the axis lies after it; at most the horizon's end."""
    if not window:
        return None
    t_end = window["t_end"]
    ends = [h for h in window.get("horizon", {}).values() if h is not None and h < t_end]
    if not ends:
        return None
    lifts = [s["lift_off_time"] for s in series.values()
             if s.get("lift_off_time") is not None and s["lift_off_time"] <= t_end]
    t_mark = max(ends + lifts)
    return min(t_end, t_mark / (1.0 - TAIL_FRACTION))


def path_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """Path of the contact point in the plane (as the paper's Fig. 4a-6a), equal scales, the
    figure sized to the path up to :func:`shown_until` (the time figures' end; the path goes on
    beyond the axes after it); after the earliest end of a compared window each path is faded;
    start and lift-off marked. ``series``: {model: {"t": [s], "q": [[9 coordinates]],
    "lift_off_time": s or None}} (x, y: columns 3 and 4, metres); a scenario's figure and the
    conformance page's."""
    from matplotlib.lines import Line2D

    t_show = shown_until(window, series)
    ends = [h for h in (window or {}).get("horizon", {}).values() if h is not None]
    t_fade = min(ends) if ends and t_show is not None else None
    shown = [np.array(s["q"], dtype=float)[np.asarray(s["t"]) <= (t_show or np.inf), 3:5]
             for s in series.values()]
    xy = np.concatenate(shown) if shown else np.zeros((0, 2))
    span = np.ptp(xy, axis=0) if xy.size else np.ones(2)
    span = np.maximum(span, 0.05 * max(span.max(), 1e-9))
    aspect = float(np.clip(span[1] / span[0], 0.35, 1.3))
    fig, ax = subplots("path", 1, figsize=(4.4, 0.6 + 3.8 * aspect))
    handles = []
    for name, s in series.items():
        q, t = np.array(s["q"], dtype=float), np.asarray(s["t"])
        color, ls = style(engines, name)
        faded = t_fade is not None
        plot_model(ax, q[:, 3], q[:, 4], engines, name, alpha=0.3 if faded else 1.0)
        if faded:
            k = t <= t_fade
            plot_model(ax, q[k, 3], q[k, 4], engines, name, label=False)
        handles.append(Line2D([], [], color=color, ls=ls, lw=1.2, label=name))
        t_lift = s.get("lift_off_time")
        if t_lift is not None:
            k = int(np.searchsorted(t, t_lift))
            if k < len(q):
                mark = ax.plot(q[k, 3], q[k, 4], "x", color=color, ms=6, mew=1.4)[0]
                mark._cv_of = name
    first = next(iter(series.values()), None)
    if first is not None:
        q0 = np.array(first["q"], dtype=float)[0]
        handles.append(ax.plot(q0[3], q0[4], "o", color=NEUTRAL, ms=4, ls="none",
                               label="start")[0])
    if any(s.get("lift_off_time") is not None for s in series.values()):
        handles.append(ax.plot([], [], "x", color=NEUTRAL, ms=6, ls="none",
                               label="lift-off (model's colour)")[0])
    if t_fade is not None:
        handles.append(Line2D([], [], color=NEUTRAL, alpha=0.3, lw=1.2,
                              label=f"after {t_fade:.3g} s (faded)"))
    if t_show is not None and xy.size:
        pad = 0.08 * span
        ax.set_xlim(xy[:, 0].min() - pad[0], xy[:, 0].max() + pad[0])
        ax.set_ylim(xy[:, 1].min() - pad[1], xy[:, 1].max() + pad[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    few_x_ticks(ax)
    ax.set_aspect("equal", adjustable="box" if t_show is not None else "datalim")
    legend(ax, handles)
    facts(fig, shown_until=t_show, faded_after=t_fade)
    fit(fig)
    cut = (f" to t = {t_show:.3g} s (beyond, the path leaves the axes)" if t_show is not None
           else "")
    return to_svg(fig, "Path of the contact point in the plane, x against y in metres, one line "
                  f"per model{cut}; start and lift-off marked.", tight=False)


def _importable(fn) -> bool:
    """Whether a worker process can find ``fn`` by its module and name (as pickle sends it)."""
    module = sys.modules.get(getattr(fn, "__module__", None) or "")
    return getattr(module, getattr(fn, "__qualname__", ""), None) is fn


def render(jobs: list, workers: int | None = None) -> list[str]:
    """The SVG of every ``(figure function, args)`` job, in order. Drawn in ``workers`` (default
    ``WORKERS``, at most the CPU count) processes when there are several jobs and every function
    is one a worker can import (a module-level function); else one after the other, here.
    Every figure is a pure function of its arguments, so the result is the same either way."""
    workers = min(WORKERS if workers is None else workers, os.cpu_count() or 1, len(jobs))
    if workers < 2 or not all(_importable(fn) for fn, _ in jobs):
        return [fn(*args) for fn, args in jobs]
    pyplot()  # matplotlib imported once, here: the workers (forked where possible) inherit it
    pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=worker_initializer)
    try:
        futures = [pool.submit(fn, *args) for fn, args in jobs]
        out = [f.result() for f in futures]
    except BaseException:  # a failed figure or Ctrl-C: stop the workers now, not after their jobs
        terminate(pool)
        raise
    pool.shutdown()
    return out


def prepare() -> None:
    """Import what drawing needs (matplotlib's pyplot, set up as :func:`pyplot` sets it), e.g.
    before a process pool forks its workers: each inherits it instead of importing it again
    (1-2 s a process)."""
    pyplot()
