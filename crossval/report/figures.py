"""The report's own figure (an inline SVG string, drawn with
:mod:`crossval.families.common.figures`): the robot in its body frame. The families draw
their own figures (``crossval/families/<name>/figures.py``)."""

from __future__ import annotations

import numpy as np

from crossval.families.common import figures as draw


def robot_figure(params) -> str:
    """The robot in its body frame (every angle 0): shell, the four tetrahedral motor axes
    (centre to motor), rods and bobs, seen from the side (x-z) and from above (x-y)."""
    from crossval.foundations.params import bob_positions, motor_positions

    plt = draw.pyplot()
    motors, bobs = motor_positions(params), bob_positions(params, np.zeros(4))
    fig, axes = plt.subplots(1, 2, figsize=(draw.WIDTH, 2.9), gridspec_kw={"wspace": 0.45})
    for ax, (i, j, name) in zip(axes, ((0, 2, "side view (x-z)"), (0, 1, "top view (x-y)"))):
        ax.add_patch(plt.Circle((0, 0), params.R, fill=False, color=draw.NEUTRAL, lw=1.2))
        for k in range(4):
            c = draw.COORD_COLOURS[k]
            ax.plot([0, motors[k, i]], [0, motors[k, j]], color=c, lw=1.0, ls="--")
            ax.plot([motors[k, i], bobs[k, i]], [motors[k, j], bobs[k, j]], color=c, lw=1.6)
            ax.plot(motors[k, i], motors[k, j], "s", color=c, ms=4)
            ax.plot(bobs[k, i], bobs[k, j], "o", color=c, ms=6,
                    label=f"pendulum {k + 1}" if ax is axes[0] else None)
        ax.plot(0, 0, "+", color=draw.NEUTRAL, ms=8)
        ax.set_aspect("equal")
        lim = 1.1 * params.R
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_title(name)
        ax.set_xlabel(f"{'xyz'[i]} (m)")
        ax.set_ylabel(f"{'xyz'[j]} (m)")
    from matplotlib.lines import Line2D

    handles = axes[0].get_legend_handles_labels()[0] + [
        Line2D([], [], color=draw.NEUTRAL, ls="--", lw=1.0, label="motor axis (centre to motor, r_m)"),
        Line2D([], [], color=draw.NEUTRAL, lw=1.6, label="rod (r_p), angle a_i = 0"),
        Line2D([], [], color=draw.NEUTRAL, lw=1.2, label=f"shell, R = {params.R:g} m")]
    draw.legend(axes[1], handles)
    draw.fit(fig, left=0.65, top=0.3)  # titles above
    return draw.to_svg(fig, "Drawing of the robot in its body frame with every angle zero: the shell, "
                       "the four tetrahedral motor axes, rods and bobs, from the side and above.",
                       tight=False)


#: Floor of the sweep figure's value/bound axis: a ratio below it (an exact match: 0) is drawn
#: at it.
RATIO_FLOOR = 1e-8


def sweep_rows(distributions: dict) -> list[tuple[str, str]]:
    """The (quantity, case kind) rows of a sweep summary's distributions, in their order."""
    rows: dict[tuple[str, str], None] = {}
    for quantities in distributions.values():
        for q, kinds in quantities.items():
            for kind in kinds:
                rows[(q, kind)] = None
    return list(rows)


def sweep_ratios(st: dict) -> dict | None:
    """value/bound of a distribution's min, median, p90 and max (one bound), floored at
    RATIO_FLOOR; with several bounds only the max (its ``max_over_bound``). None without a
    finite positive bound."""
    b = st.get("bound")
    if isinstance(b, list) or not isinstance(b, (int, float)) or not b > 0:
        m = st.get("max_over_bound")
        return None if m is None else {"max": max(float(m), RATIO_FLOOR)}
    return {k: max(float(st.get(k, st["median"])) / b, RATIO_FLOOR)
            for k in ("min", "median", "p90", "max")}


def sweep_figure(distributions: dict, engines: dict | None = None) -> str:
    """The sweep's distribution of value/bound per quantity (a row, with its case kind) and
    engine (its colour and line style, one offset line per engine in each row), log scale: a
    thin line from the least to the largest case, a thick one from the median to the 90th
    percentile, a dot at the median and a bar at the largest; the bound at 1. ``engines``: the
    results' engine table (the models' styles, draw.style; their order first)."""
    from matplotlib.lines import Line2D

    rows = sweep_rows(distributions)
    order = list(engines or {})
    engines_drawn = sorted(distributions,
                           key=lambda e: (order.index(e) if e in order else len(order)))
    # every drawn engine in the table, so that one the results do not describe still gets a
    # style of its own (the next spare), not the same default as the others
    table = {**(engines or {}), **{e: {} for e in engines_drawn if e not in order}}
    engines = engines_drawn
    fig, ax = draw.subplots("sweep", 1, figsize=(7.6, 0.5 + 0.09 * len(rows)
                                                 * max(3, len(engines))))
    step = 0.8 / max(len(engines), 1)
    for k, engine in enumerate(engines):
        for i, (q, kind) in enumerate(rows):
            st = distributions[engine].get(q, {}).get(kind)
            r = sweep_ratios(st) if st else None
            if r is None:
                continue
            y = i - 0.4 + step * (k + 0.5)
            if "min" in r:
                draw.plot_model(ax, [r["min"], r["max"]], [y, y], table, engine, label=False,
                                lw=1.0)
                draw.plot_model(ax, [r["median"], r["p90"]], [y, y], table, engine, label=False,
                                lw=4.0, ls="-", solid_capstyle="butt")
                draw.plot_model(ax, [r["median"]], [y], table, engine, label=False, marker="o",
                                ms=4, ls="none")
            draw.plot_model(ax, [r["max"]], [y], table, engine, label=False, marker="|", ms=9,
                            mew=1.6, ls="none")
    ax.axvline(1.0, color=draw.NEUTRAL, lw=1.0, ls=(0, (4, 2)))
    draw.log_x(ax)
    ax.set_yticks(range(len(rows)), [f"{q} ({kind})" for q, kind in rows])
    ax.set_ylim(max(len(rows), 1) - 0.5, -0.5)
    if not rows:
        ax.text(0.5, 0.5, "no distribution in the summary", ha="center", va="center",
                transform=ax.transAxes)
    ax.grid(False, axis="y")
    ax.set_xlabel("value / bound (1: the bound)")
    handles = [Line2D([], [], color=draw.style(table, e)[0], ls=draw.style(table, e)[1], lw=1.2,
                      label=e) for e in engines]
    handles += [Line2D([], [], color=draw.NEUTRAL, ls=(0, (4, 2)), lw=1.0, label="the bound")]
    draw.legend(ax, handles)
    left = 0.2 + 0.075 * max((len(f"{q} ({kind})") for q, kind in rows), default=10)
    draw.fit(fig, left=left)
    return draw.to_svg(fig, "Randomized sweep: the distribution of each check's value over its "
                       "bound, per quantity and engine, on a log scale: from the least to the "
                       "largest case, the median to the 90th percentile thick, the bound at 1.",
                       tight=False)


#: Unit of each sweep quantity's value and bound (the pipeline's checks: crossval.checks.metrics).
QUANTITY_UNITS = {"trajectory_state": "m or rad", "contact_path": "m", "orientation": "rad",
                  "slip": "m/s", "penetration": "m",
                  "energy_drift": "of (M + 4m) g R + max|W|", "constraint_residual": "m/s",
                  "engine_warnings": "count", "lift_off_time": "s",
                  "known_answer": "of the closed form (relative)"}


def sweep_cells(quantity: str, st: dict) -> dict:
    """A sweep table row's unit ("its check's" for a quantity without one here) and the median,
    90th percentile and largest value over the bound ("-" without one bound)."""
    r = sweep_ratios(st) or {}
    b = st.get("bound")
    one = isinstance(b, (int, float)) and b > 0
    return {"unit": QUANTITY_UNITS.get(quantity, "its check's unit"),
            **{f"{k}_ratio": (f"{st[k] / b:.2g}" if one else "-") for k in ("median", "p90")},
            "max_ratio": f"{st['max_over_bound']:.2g}" if st.get("max_over_bound") is not None
            else (f"{r['max']:.2g}" if "max" in r else "-")}
