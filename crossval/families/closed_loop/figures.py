"""The closed loop's figures (inline SVG strings, drawn with
:mod:`crossval.families.common.figures`): per scenario the paths of the shell's centre, the
sensor readings the controller read, and each model's differences from the reference.

``series``: {model: its stored series} (``t`` in s; ``x``, ``y`` the shell's centre in m;
``accel`` in m/s^2 and ``gyro`` in rad/s, each three lists, the x, y and z components at the
samples, NaN where there is no reading yet); ``engines``: the results' engine table (kind);
``reference``: the model the others are compared with, drawn over them; every model in its own
colour and line style (``draw.style``).
"""

from __future__ import annotations

import numpy as np

from crossval.families.common import figures as draw


def _reference_last(series: dict, engines: dict, reference: str):
    """(name, series, plot keywords) of each model, the reference last (on top, thinner) so
    that the models that coincide with it still show under its gaps; each model in its own
    colour and line style (``draw.style``)."""
    order = [n for n in series if n != reference] + [n for n in series if n == reference]
    for name in order:
        ref = name == reference
        yield name, series[name], {"lw": 1.1 if ref else 1.8, "zorder": 3 if ref else 2,
                                   "label": f"{name} (reference)" if ref else name}


def closed_loop_path_figure(series: dict, engines: dict, reference: str) -> str:
    """A closed-loop scenario's paths of the shell's centre in the plane (x against y, equal
    scales), every model overlaid in its own style, the reference on top; the start marked."""
    xy = np.concatenate([np.column_stack([draw.array(s["x"]), draw.array(s["y"])])
                         for s in series.values()]) if series else np.zeros((0, 2))
    span = np.nanmax(xy, axis=0) - np.nanmin(xy, axis=0) if len(xy) else np.ones(2)
    span = np.maximum(span, 0.05 * max(float(np.max(span)), 1e-9))
    aspect = float(np.clip(span[1] / span[0], 0.35, 1.3))
    fig, ax = draw.subplots("clpath", 1, figsize=(3.4, 0.6 + 3.0 * aspect))
    for name, s, kw in _reference_last(series, engines, reference):
        draw.plot_model(ax, s["x"], s["y"], engines, name, **kw)
    handles = ax.get_legend_handles_labels()[0]
    if len(xy):
        handles.append(ax.plot(xy[0, 0], xy[0, 1], "o", color=draw.NEUTRAL, ms=4, ls="none",
                               label="start")[0])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    draw.few_x_ticks(ax)
    ax.set_aspect("equal", adjustable="datalim")
    draw.legend(ax, handles)
    draw.fit(fig)
    return draw.to_svg(fig, "Closed loop: path of the shell's centre in the plane, x against y in "
                       "metres, one line per model, the reference on top.", tight=False)


#: The closed-loop sensor traces drawn: (channel, component, axis label).
SENSOR_TRACES = (("accel", 2, "accel z (m/s^2)"), ("gyro", 0, "gyro x (rad/s)"),
                 ("gyro", 1, "gyro y (rad/s)"), ("gyro", 2, "gyro z (rad/s)"))


def closed_loop_sensor_figure(series: dict, engines: dict, reference: str) -> str:
    """A closed-loop scenario's sensor readings against time, as the controller read them at
    its ticks: the accelerometer's z component and the gyro's three, every model overlaid, the
    reference on top."""
    fig, axes = draw.subplots("clsensors", len(SENSOR_TRACES), figsize=(draw.WIDTH, 5.2))
    for ax, (channel, i, label) in zip(axes, SENSOR_TRACES):
        for name, s, kw in _reference_last(series, engines, reference):
            draw.plot_model(ax, s["t"], draw.array(s[channel][i]), engines, name,
                            **{**kw, "label": kw["label"] if ax is axes[0] else False})
        ax.set_ylabel(label)
    draw.legend(axes[0])
    return draw.time_figure_svg(fig, "Closed loop: accelerometer z in metres per second squared "
                                "and the three gyro components in radians per second against "
                                "time, one line per model, the reference on top.")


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
        path = np.hypot(draw.array(s["x"][:n]) - draw.array(ref["x"][:n]),
                        draw.array(s["y"][:n]) - draw.array(ref["y"][:n]))
        accel = np.max(np.abs(np.array([draw.array(a[:n]) for a in s["accel"]])
                              - np.array([draw.array(a[:n]) for a in ref["accel"]])), axis=0)
        out[name] = (draw.array(s["t"][:n]), np.maximum(path, DIFF_FLOOR),
                     np.maximum(accel, DIFF_FLOOR))
    return out


def closed_loop_difference_figure(series: dict, engines: dict, reference: str) -> str:
    """A closed-loop scenario's differences from the reference against time, log scale
    (:func:`closed_loop_differences`): the path distance above, the accelerometer's below,
    one line per model in its colour."""
    fig, axes = draw.subplots("cldiff", 2, figsize=(draw.WIDTH, 3.6))
    diffs = closed_loop_differences(series, reference)
    for name, (t, path, accel) in diffs.items():
        draw.plot_model(axes[0], t, path, engines, name)
        draw.plot_model(axes[1], t, accel, engines, name, label=False)
    for ax, label in zip(axes, ("path diff. (m)", "accel diff. (m/s^2)")):
        draw.log_y(ax)
        ax.set_ylabel(label)
    draw.legend(axes[0])
    return draw.time_figure_svg(fig, "Closed loop: difference from the reference against time on "
                                "a log scale, the horizontal distance of the shell's centre in "
                                "metres and the largest accelerometer component's difference in "
                                "metres per second squared, one line per model.")
