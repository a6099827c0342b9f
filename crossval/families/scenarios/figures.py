"""The scenario trajectories' figures (inline SVG strings, drawn with
:mod:`crossval.families.common.figures`): the path of the contact point (the common
``path_figure``), the contact-path error (the main figure), the states, the energy balance and
the contact forces against time; every model in its own style (``draw.style``).

``series``: {model: one scenario's series} (``t`` in s, ``q`` the nine coordinates in rad and
m, ``energy_minus_e0`` and ``work`` in J, ``path_error`` in m, ``normal_force`` in N, ``slip``
in m/s, ``lift_off_time`` in s or None); ``engines``: the results' engine table (colour, line
style, kind). ``window``: ``{"t_end": s, "horizon": {engine: s or None}}``, the compared window
of each engine (None: the whole horizon); figures without it shade nothing. The part of the
horizon that is not compared is shaded and each lift-off marked, both named in the legend; the
time axes end where ``draw.shown_until`` says (most of a horizon after lift-off is cut).
"""

from __future__ import annotations

import numpy as np

from crossval.families.common import figures as draw

#: Width (inches) of the main figures, the error and the states (the others: draw.WIDTH).
MAIN_WIDTH = 7.6
#: The lift-off marks' dashes (a vertical line in the model's colour).
LIFT_OFF_DASH = (0, (2, 2))
#: The states figure's panels, in the order of ``q``: (column, name, unit).
STATES = ((0, "phi", "rad"), (1, "theta", "rad"), (2, "psi", "rad"), (3, "x", "m"),
          (4, "y", "m"), (5, "a1", "rad"), (6, "a2", "rad"), (7, "a3", "rad"), (8, "a4", "rad"))


def _window(ax, window: dict | None, series: dict, engines: dict, label: bool) -> None:
    """Shade what is not compared (after the earliest end of a compared window) and mark each
    model's lift-off (a dotted line in its colour); both named in the legend when ``label``."""
    if window:
        ends = [h for h in window.get("horizon", {}).values() if h is not None]
        t_end = window["t_end"]
        if ends and min(ends) < t_end:
            draw.shade(ax, min(ends), t_end, label="not compared" if label else None)
    marked = False
    for name, s in series.items():
        t = s.get("lift_off_time")
        if t is not None:
            color, _ = draw.style(engines, name)
            ax.axvline(t, color=color, lw=0.9, ls=LIFT_OFF_DASH)._cv_of = name
            marked = True
    if marked and label:
        ax.plot([], [], color=draw.NEUTRAL, lw=0.9, ls=LIFT_OFF_DASH,
                label="lift-off (model's colour)")


def _lines(ax, series: dict, engines: dict, key, transform=lambda a: a, log=False, label=True):
    for name, s in series.items():
        y = key(s) if callable(key) else draw.array(s[key])
        y = transform(y)
        if log:
            y = np.where(y > 0, y, np.nan)
        draw.plot_model(ax, s["t"], y, engines, name, label=label)
    if log:
        draw.log_y(ax)


def _finish(fig, alt: str, window: dict | None, series: dict) -> str:
    """The figure against time cut where the scenario's time axes end (draw.shown_until)."""
    t_show = draw.shown_until(window, series)
    t_end = window["t_end"] if window else max((s["t"][-1] for s in series.values()),
                                               default=None)
    return draw.time_figure_svg(fig, alt, t_show, t_end)


def states_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """States against time (as Fig. 4b-6b), one panel per coordinate (Euler angles, position,
    pendulum angles), each model in its own colour and line style."""
    fig, grid = draw.subplots("states", 3, figsize=(MAIN_WIDTH, 6.0), ncols=3,
                              wspace=0.4, hspace=0.45)
    for ax, (i, name, unit) in zip(grid.ravel(), STATES):
        _window(ax, window, series, engines, label=ax is grid[0, -1])
        for model, s in series.items():
            q = np.array(s["q"], dtype=float)
            draw.plot_model(ax, s["t"], q[:, i], engines, model, label=ax is grid[0, -1],
                            lw=1.0)
        ax.set_title(f"{name} ({unit})", pad=3)
    draw.legend(grid[0, -1])
    return _finish(fig, "States against time, one panel per coordinate: Euler angles and "
                   "pendulum angles in radians, position in metres; one line per model.",
                   window, series)


def energy_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """E(t) - E(0) and the motors' work W(t) (as Fig. 5c); below, their difference, the drift."""
    from matplotlib.lines import Line2D

    fig, axes = draw.subplots("energy", 2, figsize=(draw.WIDTH, 3.8))
    _window(axes[0], window, series, engines, label=True)
    _lines(axes[0], series, engines, "energy_minus_e0")
    for s in series.values():
        axes[0].plot(s["t"], s["work"], color=draw.WORK_GREY, lw=0.8, zorder=1)
    axes[0].set_ylabel("E - E0 (J)")
    handles = axes[0].get_legend_handles_labels()[0]
    handles.append(Line2D([], [], color=draw.WORK_GREY, lw=0.8,
                          label="W, motors' work (each model)"))
    draw.legend(axes[0], handles)
    _window(axes[1], window, series, engines, label=False)
    _lines(axes[1], series, engines,
           lambda s: np.abs(draw.array(s["energy_minus_e0"]) - draw.array(s["work"])), log=True,
           label=False)
    axes[1].set_ylabel("|E - E0 - W| (J)")
    return _finish(fig, "Energy change and motor work against time in joules, and below the "
                   "energy balance error |E - E0 - W| on a log scale, one line per model.",
                   window, series)


def error_figure(series: dict, engines: dict, window: dict | None = None) -> str:
    """Contact-path error against the Lagrangian, per engine, log scale."""
    fig, ax = draw.subplots("error", 1, figsize=(MAIN_WIDTH, 3.0))
    _window(ax, window, series, engines, label=True)
    _lines(ax, draw.of_kind(series, engines, "exact", "contact"), engines, "path_error", log=True)
    ax.set_ylabel("|xy - xy_ref| (m)")
    draw.legend(ax)
    return _finish(fig, "Distance between each engine's contact point and the Lagrangian's, in "
                   "metres on a log scale, against time; the part not compared shaded.",
                   window, series)


def contact_figure(series: dict, engines: dict, window: dict | None = None,
                   weight: float | None = None) -> str:
    """Normal force (with zero and the contact-safe threshold, 10 % of the weight) and the
    contact engines' slip speed; lift-off marked. The force axis spans the reference's range: a
    contact engine's bounce beyond it is marked at the edge with its value (draw.mark_spikes)."""
    fig, axes = draw.subplots("contact", 2, figsize=(draw.WIDTH, 3.8))
    _window(axes[0], window, series, engines, label=True)
    _lines(axes[0], series, engines, "normal_force")
    axes[0].axhline(0.0, color=draw.NEUTRAL, lw=0.6)
    if weight:
        axes[0].axhline(0.1 * weight, color=draw.NEUTRAL, lw=0.8, ls=(0, (4, 2)),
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
    return _finish(fig, "Ground normal force in newtons and, below, the contact engines' slip "
                   "speed in metres per second on a log scale, against time; a force beyond "
                   "the axis is marked at its edge with its value.", window, series)


#: Markers of an engine's settings in the convergence figure (its colour and line style are the
#: model's), in the order the study lists them.
SETTING_MARKERS = ("o", "s", "^", "D")


def run_label(run: dict) -> str:
    """A convergence run's name: its engine and setting ("mujoco RK4", "pybullet")."""
    return run["engine"] + ("" if run["setting"] in ("-", "") else f" {run['setting']}")


def convergence_figure(study: dict, engines: dict | None = None) -> str:
    """The recorded convergence study (benchmarks/convergence.py's JSON): per scenario a panel of
    the largest contact-path error (m) against the time step dt (s), log-log, one line per
    engine and setting (the model's colour and line style, a marker per setting); the fitted
    orders are the section's table. ``engines``: the results' engine table (the styles)."""
    scenarios = study.get("scenarios", {})
    n = max(len(scenarios), 1)
    fig, axes = draw.subplots(f"convergence{n}", 1, figsize=(3.4 * n, 3.2), ncols=n,
                              wspace=0.3)
    axes = np.atleast_1d(axes).ravel()
    engines = engines or {}
    for ax, (name, s) in zip(axes, scenarios.items()):
        seen: dict[str, int] = {}
        for r in s["runs"]:
            k = seen[r["engine"]] = seen.get(r["engine"], -1) + 1
            draw.plot_model(ax, r["dt_s"], r["error_m"], engines, r["engine"],
                            label=run_label(r), ms=5, mfc="none", mew=1.1,
                            marker=SETTING_MARKERS[k % len(SETTING_MARKERS)])
        draw.log_x(ax)
        draw.log_y(ax)
        ax.set_title(name, pad=3)
        ax.set_xlabel("dt (s)")
    axes[0].set_ylabel("largest path error (m)")
    draw.legend(axes[-1])
    draw.fit(fig, top=0.3)  # titles above
    return draw.to_svg(fig, "Convergence of the contact engines: the largest contact-path error "
                       "in metres against the time step in seconds, log-log, one panel per "
                       "scenario, one line per engine and setting.", tight=False)
