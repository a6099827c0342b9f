"""Figures as inline SVG strings (matplotlib, Agg backend). Pure functions of the results dict.

In the style of a paper's figures: SI units on every axis (the parameters are SI: the paper's
preset has R = 1 m, M = 1 kg); every line named in a legend placed beside the axes, never over
the data; the part of the horizon that is not compared shaded and each lift-off marked, both
named in the legend; text kept as text (``svg.fonttype: none``: searchable, selectable) and an
``aria-label`` with the figure's alt text on the root ``<svg>``.

Each axes background carries the SVG id ``cv-axes-<k>`` and each legend ``cv-legend-<k>``, so
that the browser test can measure that no legend overlaps an axes area.

``window``: ``{"t_end": s, "horizon": {engine: s or None}}``, the compared window of each engine
(None: the whole horizon); figures without it shade nothing.

Speed (the report's ~32 figures took ~23 s): the time-series and path figures are laid out at
fixed margins around their axes (:func:`_fit`) and drawn once, not twice as with
``bbox_inches="tight"``; log-axis tick labels are plain text with Unicode superscripts
("10⁻⁵", :func:`plain_tick_label`), not mathtext, whose parser was a third of the time; and
:func:`render` draws a report's figures in two worker processes.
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
#: Line styles of the engines in the states figure, where colour names the coordinate.
ENGINE_DASHES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)))
#: Colours of the coordinates in the states figure (colour-blind-safe, Okabe-Ito).
COORD_COLOURS = ("#0072b2", "#d55e00", "#009e73", "#cc79a7")
SHADE = "#000000"
SHADE_ALPHA = 0.07
LIFT_OFF_DASH = (0, (2, 2))
WIDTH = 5.6  # inches: every time-series figure has the same width, so their time axes align
#: Margins (inches) around the axes of a figure laid out by :func:`_fit`: left for the y tick
#: labels and the y label (at most ~0.7 in here), bottom for the x tick labels and label, top
#: for half a tick label; the right one is the legends' width plus ``PAD``.
MARGIN_LEFT, MARGIN_BOTTOM, MARGIN_TOP, PAD = 0.8, 0.5, 0.12, 0.1
#: Worker processes of :func:`render`.
WORKERS = 2


def _style(engines: dict, name: str) -> tuple[str, str]:
    """(colour, line style) from the engine's declared capabilities (results["engines"])."""
    e = engines.get(name, {})
    return e.get("color", DEFAULT_STYLE[0]), e.get("linestyle", DEFAULT_STYLE[1])


def _of_kind(series: dict, engines: dict, *kinds: str) -> dict:
    """The series of the engines whose kind ("reference", "exact", "contact") is in kinds."""
    return {k: v for k, v in series.items() if engines.get(k, {}).get("kind") in kinds}


def _plt():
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


def _log_y(ax) -> None:
    """A log y axis labelled as matplotlib's default (LogScale's formatters), in plain text."""
    ax.set_yscale("log")
    formatter = _plain_log_formatter()
    ax.yaxis.set_major_formatter(formatter(10))
    ax.yaxis.set_minor_formatter(formatter(10, labelOnlyBase=False))


def _fit(fig, left: float = MARGIN_LEFT, bottom: float = MARGIN_BOTTOM, top: float = MARGIN_TOP,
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


def _svg(fig, alt: str, tight: bool = True) -> str:
    """The figure as an SVG string: no comments, no date, ``role="img"`` and the alt text as
    ``aria-label`` and ``<title>`` (what a screen reader and a search see). ``tight``: cropped
    to its contents (two draws); else as laid out (by :func:`_fit`: one draw)."""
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
        _plt().close(fig)
    else:  # emptied now (it keeps no data) and kept for the next figure of its kind
        _empty(fig)
        _SHELLS[key] = fig
    text = buf.getvalue()
    text = re.sub(r"<!--.*?-->", "", text[text.index("<svg"):], flags=re.S)
    alt = html.escape(alt, quote=True)
    return re.sub(r"<svg\b", f'<svg role="img" aria-label="{alt}"', text, count=1).replace(
        ">", f"><title>{alt}</title>", 1)


#: Figures kept for reuse, by kind (this process's): making the axes and their ticks is a third
#: of the cost of a figure; a reused one is emptied and laid out again, and gives the same SVG as
#: a new one (tests/test_report_figures.py).
_SHELLS: dict = {}


def _subplots(kind: str, nrows: int, figsize: tuple[float, float]):
    """``plt.subplots(nrows, 1, figsize=figsize, sharex=True)``, the figure of this kind drawn
    last (by :func:`_svg`) reused if there is one: same axes, ticks kept, nothing drawn on."""
    _plt()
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


def _legend(ax, handles=None, **kw):
    """A legend beside the axes (right of them), so that it never covers data."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0, handlelength=2.6, **kw)


def _array(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _window(ax, window: dict | None, series: dict, engines: dict, label: bool) -> None:
    """Shade what is not compared (after the earliest end of a compared window) and mark each
    model's lift-off (a dotted line in its colour); both named in the legend when ``label``."""
    if window:
        ends = [h for h in window.get("horizon", {}).values() if h is not None]
        t_end = window["t_end"]
        if ends and min(ends) < t_end:
            ax.axvspan(min(ends), t_end, color=SHADE, alpha=SHADE_ALPHA, lw=0,
                       label="not compared" if label else None)
    marked = False
    for name, s in series.items():
        t = s.get("lift_off_time")
        if t is not None:
            color, _ = _style(engines, name)
            ax.axvline(t, color=color, lw=0.9, ls=LIFT_OFF_DASH)
            marked = True
    if marked and label:
        ax.plot([], [], color="k", lw=0.9, ls=LIFT_OFF_DASH, label="lift-off (model's colour)")


def _lines(ax, series: dict, engines: dict, key, transform=lambda a: a, log=False, label=True):
    for name, s in series.items():
        y = key(s) if callable(key) else _array(s[key])
        y = transform(y)
        if log:
            y = np.where(y > 0, y, np.nan)
        color, ls = _style(engines, name)
        ax.plot(s["t"], y, ls=ls, color=color, lw=1.2, label=name if label else None)
    if log:
        _log_y(ax)


def path_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """Path of the contact point in the plane (as the paper's Fig. 4a-6a), equal scales, the
    figure sized to the path; start and lift-off marked."""
    xy = np.concatenate([np.array(s["q"], dtype=float)[:, 3:5] for s in series.values()])
    span = np.ptp(xy, axis=0) if xy.size else np.ones(2)
    span = np.maximum(span, 0.05 * max(span.max(), 1e-9))
    aspect = float(np.clip(span[1] / span[0], 0.35, 1.3))
    fig, ax = _subplots("path", 1, figsize=(3.4, 0.6 + 3.0 * aspect))
    for name, s in series.items():
        q = np.array(s["q"], dtype=float)
        color, ls = _style(engines, name)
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
    _legend(ax, handles)
    _fit(fig)
    return _svg(fig, "Path of the contact point in the plane, x against y in metres, one line "
                     "per model; start and lift-off marked.", tight=False)


def states_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """States against time (as Fig. 4b-6b): position, Euler angles and pendulum angles. Colour
    names the coordinate, line style the model."""
    from matplotlib.lines import Line2D

    fig, axes = _subplots("states", 3, figsize=(WIDTH, 5.0))
    groups = [("position (m)", (3, 4), ("x", "y")),
              ("Euler angles (rad)", (0, 1, 2), ("phi", "theta", "psi")),
              ("pendulum angles (rad)", (5, 6, 7, 8), ("a1", "a2", "a3", "a4"))]
    names = list(series)
    dashes = {n: ENGINE_DASHES[k % len(ENGINE_DASHES)] for k, n in enumerate(names)}
    for ax, (ylabel, idx, coords) in zip(axes, groups):
        _window(ax, window, series, engines, label=False)
        for name, s in series.items():
            q = np.array(s["q"], dtype=float)
            for k, i in enumerate(idx):
                ax.plot(s["t"], q[:, i], ls=dashes[name], color=COORD_COLOURS[k], lw=1.0)
        ax.set_ylabel(ylabel)
        handles = [Line2D([], [], color=COORD_COLOURS[k], lw=1.6, label=c)
                   for k, c in enumerate(coords)]
        if ax is axes[0]:
            handles += [Line2D([], [], color="k", ls=dashes[n], lw=1.0, label=n) for n in names]
            if window and any(h is not None and h < window["t_end"]
                              for h in window.get("horizon", {}).values()):
                from matplotlib.patches import Patch

                handles.append(Patch(color=SHADE, alpha=SHADE_ALPHA * 2, label="not compared"))
        _legend(ax, handles)
    axes[-1].set_xlabel("t (s)")
    _fit(fig)
    return _svg(fig, "States against time: position in metres, Euler angles and pendulum "
                     "angles in radians; colour names the coordinate, line style the model.",
                tight=False)


def energy_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """E(t) - E(0) and the motors' work W(t) (as Fig. 5c); below, their difference, the drift."""
    from matplotlib.lines import Line2D

    fig, axes = _subplots("energy", 2, figsize=(WIDTH, 3.8))
    _window(axes[0], window, series, engines, label=True)
    _lines(axes[0], series, engines, "energy_minus_e0")
    for s in series.values():
        axes[0].plot(s["t"], s["work"], color="#999999", lw=0.8, zorder=1)
    axes[0].set_ylabel("E - E0 (J)")
    handles = axes[0].get_legend_handles_labels()[0]
    handles.append(Line2D([], [], color="#999999", lw=0.8, label="W, motors' work (each model)"))
    _legend(axes[0], handles)
    _window(axes[1], window, series, engines, label=False)
    _lines(axes[1], series, engines,
           lambda s: np.abs(_array(s["energy_minus_e0"]) - _array(s["work"])), log=True,
           label=False)
    axes[1].set_ylabel("|E - E0 - W| (J)")
    axes[1].set_xlabel("t (s)")
    _fit(fig)
    return _svg(fig, "Energy change and motor work against time in joules, and below the "
                     "energy balance error |E - E0 - W| on a log scale, one line per model.",
                tight=False)


def error_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """Contact-path error against the Lagrangian, per engine, log scale."""
    fig, ax = _subplots("error", 1, figsize=(WIDTH, 2.4))
    _window(ax, window, series, engines, label=True)
    _lines(ax, _of_kind(series, engines, "exact", "contact"), engines, "path_error", log=True)
    ax.set_ylabel("|xy - xy_ref| (m)")
    ax.set_xlabel("t (s)")
    _legend(ax)
    _fit(fig)
    return _svg(fig, "Distance between each engine's contact point and the Lagrangian's, in "
                     "metres on a log scale, against time; the part not compared shaded.",
                tight=False)


def contact_figure(series: dict, engines: dict, window: dict | None = None,
                   weight: float | None = None) -> str:
    """Normal force (with zero and the contact-safe threshold, 10 % of the weight) and the
    contact engines' slip speed; lift-off marked."""
    fig, axes = _subplots("contact", 2, figsize=(WIDTH, 3.8))
    _window(axes[0], window, series, engines, label=True)
    _lines(axes[0], series, engines, "normal_force")
    axes[0].axhline(0.0, color="k", lw=0.6)
    if weight:
        axes[0].axhline(0.1 * weight, color="k", lw=0.6, ls=(0, (4, 2)),
                        label="10 % of the weight")
    ref = next((s for n, s in series.items() if engines.get(n, {}).get("kind") == "reference"),
               None)
    if ref is not None:  # the reference's range: a contact engine's bounce goes off the scale
        n_ref = _array(ref["normal_force"])
        lo, hi = np.nanmin(np.append(n_ref, 0.0)), np.nanmax(np.append(n_ref, 0.0))
        pad = 0.25 * max(hi - lo, 1e-9)
        axes[0].set_ylim(lo - pad, hi + pad)
    axes[0].set_ylabel("normal force (N)")
    _legend(axes[0])
    contact = _of_kind(series, engines, "contact")
    _window(axes[1], window, contact, engines, label=False)
    _lines(axes[1], contact, engines, "slip", log=True, label=False)
    axes[1].set_ylabel("slip speed (m/s)")
    axes[1].set_xlabel("t (s)")
    if not contact:
        axes[1].text(0.5, 0.5, "no contact engine ran", ha="center", va="center",
                     transform=axes[1].transAxes)
    _fit(fig)
    return _svg(fig, "Ground normal force in newtons and, below, the contact engines' slip "
                     "speed in metres per second on a log scale, against time.", tight=False)


#: The closed-loop reference's dashes, drawn over the other models' solid lines.
REFERENCE_DASH = (0, (4, 2))


def _reference_last(series: dict, engines: dict, reference: str):
    """(name, series, plot keywords) of each model, the reference last (dashed, on top) so
    that the models that coincide with it still show under its gaps."""
    order = [n for n in series if n != reference] + [n for n in series if n == reference]
    for name in order:
        color, _ = _style(engines, name)
        ref = name == reference
        yield name, series[name], {"color": color, "lw": 1.1 if ref else 1.8,
                                   "ls": REFERENCE_DASH if ref else "-", "zorder": 3 if ref else 2,
                                   "label": f"{name} (reference)" if ref else name}


def closed_loop_path_figure(series: dict, engines: dict, reference: str) -> str:
    """A closed-loop scenario's paths of the shell's centre in the plane (x against y, equal
    scales), every model overlaid, the reference's dashed; the start marked."""
    xy = np.concatenate([np.column_stack([_array(s["x"]), _array(s["y"])])
                         for s in series.values()]) if series else np.zeros((0, 2))
    span = np.nanmax(xy, axis=0) - np.nanmin(xy, axis=0) if len(xy) else np.ones(2)
    span = np.maximum(span, 0.05 * max(float(np.max(span)), 1e-9))
    aspect = float(np.clip(span[1] / span[0], 0.35, 1.3))
    fig, ax = _subplots("clpath", 1, figsize=(3.4, 0.6 + 3.0 * aspect))
    for _, s, kw in _reference_last(series, engines, reference):
        ax.plot(s["x"], s["y"], **kw)
    handles = ax.get_legend_handles_labels()[0]
    if len(xy):
        handles.append(ax.plot(xy[0, 0], xy[0, 1], "o", color="k", ms=4, ls="none",
                               label="start")[0])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    _legend(ax, handles)
    _fit(fig)
    return _svg(fig, "Closed loop: path of the shell's centre in the plane, x against y in "
                     "metres, one line per model, the reference dashed.", tight=False)


#: The closed-loop sensor traces drawn: (channel, component, axis label).
SENSOR_TRACES = (("accel", 2, "accel z (m/s^2)"), ("gyro", 0, "gyro x (rad/s)"),
                 ("gyro", 1, "gyro y (rad/s)"), ("gyro", 2, "gyro z (rad/s)"))


def closed_loop_sensor_figure(series: dict, engines: dict, reference: str) -> str:
    """A closed-loop scenario's sensor readings against time, as the controller read them at
    its ticks: the accelerometer's z component and the gyro's three, every model overlaid, the
    reference's dashed."""
    fig, axes = _subplots("clsensors", len(SENSOR_TRACES), figsize=(WIDTH, 5.2))
    for ax, (channel, i, label) in zip(axes, SENSOR_TRACES):
        for _, s, kw in _reference_last(series, engines, reference):
            ax.plot(s["t"], _array(s[channel][i]), **{**kw, "label": kw["label"]
                                                      if ax is axes[0] else None})
        ax.set_ylabel(label)
    _legend(axes[0])
    axes[-1].set_xlabel("t (s)")
    _fit(fig)
    return _svg(fig, "Closed loop: accelerometer z in metres per second squared and the three "
                     "gyro components in radians per second against time, one line per model, "
                     "the reference dashed.", tight=False)


#: Floor of the closed-loop difference figure's log axes: a difference below it (an exact
#: match: 0) is drawn at it, so that it neither breaks the log axis nor disappears.
DIFF_FLOOR = 1e-16


def closed_loop_differences(series: dict, reference: str) -> dict:
    """{model: (t, path distance, accelerometer difference)} of every model but the reference,
    at the samples both have (a run that stopped early has fewer): the horizontal distance
    |(x, y) - (x_ref, y_ref)| of the shell's centre and the largest |difference| of the
    accelerometer's three components, each clipped below at ``DIFF_FLOOR``; a sample without a
    reading (NaN: the first tick) stays NaN, a gap. Empty without the reference's series."""
    ref = series.get(reference)
    if ref is None:
        return {}
    out = {}
    for name, s in series.items():
        if name == reference:
            continue
        n = min(len(s["t"]), len(ref["t"]))
        path = np.hypot(_array(s["x"][:n]) - _array(ref["x"][:n]),
                        _array(s["y"][:n]) - _array(ref["y"][:n]))
        accel = np.max(np.abs(np.array([_array(a[:n]) for a in s["accel"]])
                              - np.array([_array(a[:n]) for a in ref["accel"]])), axis=0)
        out[name] = (_array(s["t"][:n]), np.maximum(path, DIFF_FLOOR),
                     np.maximum(accel, DIFF_FLOOR))
    return out


def closed_loop_difference_figure(series: dict, engines: dict, reference: str) -> str:
    """A closed-loop scenario's differences from the reference against time, log scale
    (:func:`closed_loop_differences`): the path distance above, the accelerometer's below,
    one line per model in its colour."""
    fig, axes = _subplots("cldiff", 2, figsize=(WIDTH, 3.6))
    diffs = closed_loop_differences(series, reference)
    for name, (t, path, accel) in diffs.items():
        color, _ = _style(engines, name)
        axes[0].plot(t, path, color=color, lw=1.2, label=name)
        axes[1].plot(t, accel, color=color, lw=1.2)
    for ax, label in zip(axes, ("path diff. (m)", "accel diff. (m/s^2)")):
        _log_y(ax)
        ax.set_ylabel(label)
    _legend(axes[0])
    axes[-1].set_xlabel("t (s)")
    _fit(fig)
    return _svg(fig, "Closed loop: difference from the reference against time on a log scale, "
                     "the horizontal distance of the shell's centre in metres and the largest "
                     "accelerometer component's difference in metres per second squared, one "
                     "line per model.", tight=False)


def heatmap_figure(matrices: dict) -> str:
    """log10 of the worst entry-wise |M_engine - M_lagrangian| over the configurations."""
    plt = _plt()
    names = list(matrices)
    fig, axes = plt.subplots(1, len(names), figsize=(2.3 * len(names) + 0.9, 2.5), squeeze=False)
    labels = ["phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4"]
    im = None
    for ax, name in zip(axes[0], names):
        E = np.array(matrices[name], dtype=float)
        im = ax.imshow(np.log10(np.maximum(E, 1e-18)), vmin=-18, vmax=-12, cmap="viridis")
        ax.set_title(name)
        ax.set_xticks(range(9), labels, rotation=90, fontsize=6)
        ax.set_yticks(range(9), labels, fontsize=6)
        ax.grid(False)
    if im is not None:
        fig.colorbar(im, ax=list(axes[0]), shrink=0.8,
                     label="log10 max |M_engine - M_Lagrangian|\n(SI units of each entry)")
    _fit(fig, left=0.45, top=0.45, right=0.8)  # titles above, the colour bar's labels right
    return _svg(fig, "Heat maps of the largest entry-wise difference between each engine's "
                     "mass matrix and the Lagrangian's, log10, one panel per engine.", tight=False)


def robot_figure(params) -> str:
    """The robot in its body frame (every angle 0): shell, the four tetrahedral motor axes
    (centre to motor), rods and bobs, seen from the side (x-z) and from above (x-y)."""
    from crossval.foundations.params import bob_positions, motor_positions

    plt = _plt()
    motors, bobs = motor_positions(params), bob_positions(params, np.zeros(4))
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 2.9), gridspec_kw={"wspace": 0.45})
    for ax, (i, j, name) in zip(axes, ((0, 2, "side view (x-z)"), (0, 1, "top view (x-y)"))):
        ax.add_patch(plt.Circle((0, 0), params.R, fill=False, color="#555555", lw=1.2))
        for k in range(4):
            c = COORD_COLOURS[k]
            ax.plot([0, motors[k, i]], [0, motors[k, j]], color=c, lw=1.0, ls="--")
            ax.plot([motors[k, i], bobs[k, i]], [motors[k, j], bobs[k, j]], color=c, lw=1.6)
            ax.plot(motors[k, i], motors[k, j], "s", color=c, ms=4)
            ax.plot(bobs[k, i], bobs[k, j], "o", color=c, ms=6,
                    label=f"pendulum {k + 1}" if ax is axes[0] else None)
        ax.plot(0, 0, "+", color="k", ms=8)
        ax.set_aspect("equal")
        lim = 1.1 * params.R
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_title(name)
        ax.set_xlabel(f"{'xyz'[i]} (m)")
        ax.set_ylabel(f"{'xyz'[j]} (m)")
    from matplotlib.lines import Line2D

    handles = axes[0].get_legend_handles_labels()[0] + [
        Line2D([], [], color="k", ls="--", lw=1.0, label="motor axis (centre to motor, r_m)"),
        Line2D([], [], color="k", lw=1.6, label="rod (r_p), angle a_i = 0"),
        Line2D([], [], color="#555555", lw=1.2, label=f"shell, R = {params.R:g} m")]
    _legend(axes[1], handles)
    _fit(fig, left=0.65, top=0.3)  # titles above
    return _svg(fig, "Drawing of the robot in its body frame with every angle zero: the shell, "
                     "the four tetrahedral motor axes, rods and bobs, from the side and above.",
                tight=False)


def _importable(fn) -> bool:
    """Whether a worker process can find ``fn`` by its module and name (as pickle sends it)."""
    module = sys.modules.get(getattr(fn, "__module__", None) or "")
    return getattr(module, getattr(fn, "__qualname__", ""), None) is fn


def render(jobs: list, workers: int | None = None) -> list[str]:
    """The SVG of every ``(figure function, args)`` job, in order. Drawn in ``workers`` (default
    ``WORKERS``, at most the CPU count) processes when there are several jobs and every function
    is one a worker can import (a figure function of this module); else one after the other, here.
    Every figure is a pure function of its arguments, so the result is the same either way."""
    workers = min(WORKERS if workers is None else workers, os.cpu_count() or 1, len(jobs))
    if workers < 2 or not all(_importable(fn) for fn, _ in jobs):
        return [fn(*args) for fn, args in jobs]
    _plt()  # matplotlib imported once, here: the workers (forked where possible) inherit it
    pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=worker_initializer)
    try:
        futures = [pool.submit(fn, *args) for fn, args in jobs]
        out = [f.result() for f in futures]
    except BaseException:  # a failed figure or Ctrl-C: stop the workers now, not after their jobs
        terminate(pool)
        raise
    pool.shutdown()
    return out
