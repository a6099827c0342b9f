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

#: Colour and line style of an engine the results do not describe.
DEFAULT_STYLE = ("#7f7f7f", "-")
#: Colours of four things told apart by colour (the coordinates of a group, the four pendulums;
#: colour-blind-safe, Okabe-Ito).
COORD_COLOURS = ("#0072b2", "#d55e00", "#009e73", "#cc79a7")
WIDTH = 5.6  # inches: every time-series figure has the same width, so their time axes align
#: Margins (inches) around the axes of a figure laid out by :func:`fit`: left for the y tick
#: labels and the y label (at most ~0.7 in here), bottom for the x tick labels and label, top
#: for half a tick label; the right one is the legends' width plus ``PAD``.
MARGIN_LEFT, MARGIN_BOTTOM, MARGIN_TOP, PAD = 0.8, 0.5, 0.12, 0.1
#: Worker processes of :func:`render`.
WORKERS = 2


def style(engines: dict, name: str) -> tuple[str, str]:
    """(colour, line style) from the engine's declared capabilities (results["engines"])."""
    e = engines.get(name, {})
    return e.get("color", DEFAULT_STYLE[0]), e.get("linestyle", DEFAULT_STYLE[1])


def of_kind(series: dict, engines: dict, *kinds: str) -> dict:
    """The series of the engines whose kind ("reference", "exact", "contact") is in kinds."""
    return {k: v for k, v in series.items() if engines.get(k, {}).get("kind") in kinds}


def pyplot():
    """matplotlib's pyplot on the Agg backend, with crossval's figure style (fonts, grid,
    legends, a fixed SVG hash salt so that the same figure gives the same SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"svg.hashsalt": "crossval", "font.size": 8, "axes.grid": True,
                         "grid.alpha": 0.3, "svg.fonttype": "none", "legend.fontsize": 7,
                         "legend.frameon": False, "axes.titlesize": 8,
                         "font.family": "DejaVu Sans"})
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


def to_svg(fig, alt: str, tight: bool = True) -> str:
    """The figure as an SVG string: no comments, no date, ``role="img"`` and the alt text as
    ``aria-label`` and ``<title>`` (what a screen reader and a search see). ``tight``: cropped
    to its contents (two draws); else as laid out (by :func:`fit`: one draw)."""
    for k, ax in enumerate(fig.axes):
        ax.patch.set_gid(f"cv-axes-{k}")
        leg = ax.get_legend()
        if leg is not None:
            leg.set_gid(f"cv-legend-{k}")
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
    return re.sub(r"<svg\b", f'<svg role="img" aria-label="{alt}"', text, count=1).replace(
        ">", f"><title>{alt}</title>", 1)


def time_figure_svg(fig, alt: str) -> str:
    """A figure against time, finished: "t (s)" under its last axes, laid out by :func:`fit`,
    as an SVG string (one draw, :func:`to_svg`)."""
    fig.axes[-1].set_xlabel("t (s)")
    fit(fig)
    return to_svg(fig, alt, tight=False)


#: Figures kept for reuse, by kind (this process's): making the axes and their ticks is a third
#: of the cost of a figure; a reused one is emptied and laid out again, and gives the same SVG as
#: a new one (tests/test_report_figures.py).
_SHELLS: dict = {}


def subplots(kind: str, nrows: int, figsize: tuple[float, float]):
    """``plt.subplots(nrows, 1, figsize=figsize, sharex=True)``, the figure of this kind drawn
    last (by :func:`to_svg`) reused if there is one: same axes, ticks kept, nothing drawn on."""
    pyplot()
    fig = _SHELLS.pop(kind, None)  # popped: a figure that fails half-made is never reused
    if fig is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        fig.subplots(nrows, 1, sharex=True)
        fig._cv_reuse = kind
    fig.set_size_inches(figsize)
    for ax in fig.axes:
        ax.set_position(ax.get_subplotspec().get_position(fig))
    return fig, (fig.axes[0] if nrows == 1 else np.array(fig.axes))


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
        ax.set_yscale("linear")
        ax.dataLim = Bbox.null()  # as a new Axes' (ignore_existing_data_limits is not enough:
        ax.ignore_existing_data_limits = True  # an axvspan updates x only and clears it)
        ax.set_xlim(0, 1, auto=True)
        ax.set_ylim(0, 1, auto=True)
        ax.set_aspect("auto", adjustable="box")
        ax.set_prop_cycle(None)
        ax.set_xlabel("")
        ax.set_ylabel("")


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


def path_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """Path of the contact point in the plane (as the paper's Fig. 4a-6a), equal scales, the
    figure sized to the path; start and lift-off marked. ``series``: {model: {"t": [s], "q":
    [[9 coordinates]], "lift_off_time": s or None}} (x, y: columns 3 and 4, metres); a
    scenario's figure and the conformance page's."""
    xy = np.concatenate([np.array(s["q"], dtype=float)[:, 3:5] for s in series.values()])
    span = np.ptp(xy, axis=0) if xy.size else np.ones(2)
    span = np.maximum(span, 0.05 * max(span.max(), 1e-9))
    aspect = float(np.clip(span[1] / span[0], 0.35, 1.3))
    fig, ax = subplots("path", 1, figsize=(3.4, 0.6 + 3.0 * aspect))
    for name, s in series.items():
        q = np.array(s["q"], dtype=float)
        color, ls = style(engines, name)
        ax.plot(q[:, 3], q[:, 4], ls=ls, color=color, lw=1.2, label=name)
        t = s.get("lift_off_time")
        if t is not None:
            k = int(np.searchsorted(np.asarray(s["t"]), t))
            if k < len(q):
                ax.plot(q[k, 3], q[k, 4], "x", color=color, ms=6, mew=1.4)
    first = next(iter(series.values()), None)
    handles = ax.get_legend_handles_labels()[0]
    if first is not None:
        q0 = np.array(first["q"], dtype=float)[0]
        handles.append(ax.plot(q0[3], q0[4], "o", color="k", ms=4, ls="none", label="start")[0])
    if any(s.get("lift_off_time") is not None for s in series.values()):
        handles.append(ax.plot([], [], "x", color="k", ms=6, ls="none", label="lift-off")[0])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    legend(ax, handles)
    fit(fig)
    return to_svg(fig, "Path of the contact point in the plane, x against y in metres, one line "
                  "per model; start and lift-off marked.", tight=False)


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
