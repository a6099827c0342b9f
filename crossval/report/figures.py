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
        ax.add_patch(plt.Circle((0, 0), params.R, fill=False, color="#555555", lw=1.2))
        for k in range(4):
            c = draw.COORD_COLOURS[k]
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
    draw.legend(axes[1], handles)
    draw.fit(fig, left=0.65, top=0.3)  # titles above
    return draw.to_svg(fig, "Drawing of the robot in its body frame with every angle zero: the shell, "
                       "the four tetrahedral motor axes, rods and bobs, from the side and above.",
                       tight=False)
