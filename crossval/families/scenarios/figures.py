"""The scenario trajectories' figures (inline SVG strings, drawn with
:mod:`crossval.families.common.figures`): the path of the contact point (the common
``path_figure``), the states, the energy balance, the contact-path error and the contact
forces against time.

``series``: {model: one scenario's series} (``t`` in s, ``q`` the nine coordinates in rad and
m, ``energy_minus_e0`` and ``work`` in J, ``path_error`` in m, ``normal_force`` in N, ``slip``
in m/s, ``lift_off_time`` in s or None); ``engines``: the results' engine table (colour, line
style, kind). ``window``: ``{"t_end": s, "horizon": {engine: s or None}}``, the compared window
of each engine (None: the whole horizon); figures without it shade nothing. The part of the
horizon that is not compared is shaded and each lift-off marked, both named in the legend.
"""

from __future__ import annotations

import numpy as np

from crossval.families.common import figures as draw

#: Line styles of the engines in the states figure, where colour names the coordinate.
ENGINE_DASHES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)))
SHADE = "#000000"
SHADE_ALPHA = 0.07
LIFT_OFF_DASH = (0, (2, 2))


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
            color, _ = draw.style(engines, name)
            ax.axvline(t, color=color, lw=0.9, ls=LIFT_OFF_DASH)
            marked = True
    if marked and label:
        ax.plot([], [], color="k", lw=0.9, ls=LIFT_OFF_DASH, label="lift-off (model's colour)")


def _lines(ax, series: dict, engines: dict, key, transform=lambda a: a, log=False, label=True):
    for name, s in series.items():
        y = key(s) if callable(key) else draw.array(s[key])
        y = transform(y)
        if log:
            y = np.where(y > 0, y, np.nan)
        color, ls = draw.style(engines, name)
        ax.plot(s["t"], y, ls=ls, color=color, lw=1.2, label=name if label else None)
    if log:
        draw.log_y(ax)


def states_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """States against time (as Fig. 4b-6b): position, Euler angles and pendulum angles. Colour
    names the coordinate, line style the model."""
    from matplotlib.lines import Line2D

    fig, axes = draw.subplots("states", 3, figsize=(draw.WIDTH, 5.0))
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
                ax.plot(s["t"], q[:, i], ls=dashes[name], color=draw.COORD_COLOURS[k], lw=1.0)
        ax.set_ylabel(ylabel)
        handles = [Line2D([], [], color=draw.COORD_COLOURS[k], lw=1.6, label=c)
                   for k, c in enumerate(coords)]
        if ax is axes[0]:
            handles += [Line2D([], [], color="k", ls=dashes[n], lw=1.0, label=n) for n in names]
            if window and any(h is not None and h < window["t_end"]
                              for h in window.get("horizon", {}).values()):
                from matplotlib.patches import Patch

                handles.append(Patch(color=SHADE, alpha=SHADE_ALPHA * 2, label="not compared"))
        draw.legend(ax, handles)
    return draw.time_figure_svg(fig, "States against time: position in metres, Euler angles and "
                                "pendulum angles in radians; colour names the coordinate, line "
                                "style the model.")


def energy_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """E(t) - E(0) and the motors' work W(t) (as Fig. 5c); below, their difference, the drift."""
    from matplotlib.lines import Line2D

    fig, axes = draw.subplots("energy", 2, figsize=(draw.WIDTH, 3.8))
    _window(axes[0], window, series, engines, label=True)
    _lines(axes[0], series, engines, "energy_minus_e0")
    for s in series.values():
        axes[0].plot(s["t"], s["work"], color="#999999", lw=0.8, zorder=1)
    axes[0].set_ylabel("E - E0 (J)")
    handles = axes[0].get_legend_handles_labels()[0]
    handles.append(Line2D([], [], color="#999999", lw=0.8, label="W, motors' work (each model)"))
    draw.legend(axes[0], handles)
    _window(axes[1], window, series, engines, label=False)
    _lines(axes[1], series, engines,
           lambda s: np.abs(draw.array(s["energy_minus_e0"]) - draw.array(s["work"])), log=True,
           label=False)
    axes[1].set_ylabel("|E - E0 - W| (J)")
    return draw.time_figure_svg(fig, "Energy change and motor work against time in joules, and "
                                "below the energy balance error |E - E0 - W| on a log scale, one "
                                "line per model.")


def error_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """Contact-path error against the Lagrangian, per engine, log scale."""
    fig, ax = draw.subplots("error", 1, figsize=(draw.WIDTH, 2.4))
    _window(ax, window, series, engines, label=True)
    _lines(ax, draw.of_kind(series, engines, "exact", "contact"), engines, "path_error", log=True)
    ax.set_ylabel("|xy - xy_ref| (m)")
    draw.legend(ax)
    return draw.time_figure_svg(fig, "Distance between each engine's contact point and the "
                                "Lagrangian's, in metres on a log scale, against time; the part "
                                "not compared shaded.")


def contact_figure(series: dict, engines: dict, window: dict | None = None,
                   weight: float | None = None) -> str:
    """Normal force (with zero and the contact-safe threshold, 10 % of the weight) and the
    contact engines' slip speed; lift-off marked."""
    fig, axes = draw.subplots("contact", 2, figsize=(draw.WIDTH, 3.8))
    _window(axes[0], window, series, engines, label=True)
    _lines(axes[0], series, engines, "normal_force")
    axes[0].axhline(0.0, color="k", lw=0.6)
    if weight:
        axes[0].axhline(0.1 * weight, color="k", lw=0.6, ls=(0, (4, 2)),
                        label="10 % of the weight")
    ref = next((s for n, s in series.items() if engines.get(n, {}).get("kind") == "reference"),
               None)
    if ref is not None:  # the reference's range: a contact engine's bounce goes off the scale
        n_ref = draw.array(ref["normal_force"])
        lo, hi = np.nanmin(np.append(n_ref, 0.0)), np.nanmax(np.append(n_ref, 0.0))
        pad = 0.25 * max(hi - lo, 1e-9)
        axes[0].set_ylim(lo - pad, hi + pad)
    axes[0].set_ylabel("normal force (N)")
    draw.legend(axes[0])
    contact = draw.of_kind(series, engines, "contact")
    _window(axes[1], window, contact, engines, label=False)
    _lines(axes[1], contact, engines, "slip", log=True, label=False)
    axes[1].set_ylabel("slip speed (m/s)")
    if not contact:
        axes[1].text(0.5, 0.5, "no contact engine ran", ha="center", va="center",
                     transform=axes[1].transAxes)
    return draw.time_figure_svg(fig, "Ground normal force in newtons and, below, the contact "
                                "engines' slip speed in metres per second on a log scale, "
                                "against time.")
