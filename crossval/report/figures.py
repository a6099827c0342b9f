"""Figures as inline SVG strings (matplotlib, Agg backend). Pure functions of the results dict."""

from __future__ import annotations

import io
import re

import numpy as np

#: Colour and line style of an engine the results do not describe.
DEFAULT_STYLE = ("#7f7f7f", "-")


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
                         "grid.alpha": 0.3, "svg.fonttype": "path"})
    return plt


def _svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None})
    _plt().close(fig)
    text = buf.getvalue()
    text = text[text.index("<svg"):]
    return re.sub(r"<!--.*?-->", "", text, flags=re.S)


def _lines(ax, series: dict, engines: dict, key, ylabel, transform=lambda a: a, log=False,
           label=True):
    for name, s in series.items():
        y = np.array([np.nan if v is None else v for v in s[key]], dtype=float) if not callable(key) else key(s)
        y = transform(y)
        if log:
            y = np.where(y > 0, y, np.nan)
        color, ls = _style(engines, name)
        ax.plot(s["t"], y, ls, color=color, lw=1.2, label=name if label else None)
    ax.set_ylabel(ylabel)
    if log:
        ax.set_yscale("log")


def path_figure(series: dict, engines: dict) -> str:
    """Path of the contact point in the plane (as the paper's Fig. 4a-6a)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(3.6, 3.2))
    for name, s in series.items():
        q = np.array(s["q"])
        color, ls = _style(engines, name)
        ax.plot(q[:, 3], q[:, 4], ls, color=color, lw=1.2, label=name)
    ax.set_xlabel("x (R)")
    ax.set_ylabel("y (R)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    ax.set_title("path in the plane")
    return _svg(fig)


def states_figure(series: dict, engines: dict) -> str:
    """States vs time (as Fig. 4b-6b): position, Euler angles and pendulum angles."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(5.2, 5.0), sharex=True)
    names = [("x, y (R)", (3, 4)), ("phi, theta, psi (rad)", (0, 1, 2)), ("a1..a4 (rad)", (5, 6, 7, 8))]
    for ax, (label, idx) in zip(axes, names):
        for name, s in series.items():
            q = np.array(s["q"])
            for k, i in enumerate(idx):
                color, ls = _style(engines, name)
                ax.plot(s["t"], q[:, i], ls, color=color, lw=1.0, label=name if k == 0 else None)
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7, ncol=4)
    axes[-1].set_xlabel("t (s)")
    return _svg(fig)


def energy_figure(series: dict, engines: dict) -> str:
    """E(t) - E(0) and applied work W(t) (as Fig. 5c); their difference is the drift."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(5.2, 3.6), sharex=True)
    _lines(axes[0], series, engines, "energy_minus_e0", "E - E0")
    for s in series.values():
        axes[0].plot(s["t"], s["work"], color="#999999", lw=0.8)
    axes[0].legend(fontsize=7, ncol=4)
    _lines(axes[1], series, engines, lambda s: np.abs(np.array(s["energy_minus_e0"]) - np.array(s["work"])),
           "|E - E0 - W|", log=True, label=False)
    axes[1].set_xlabel("t (s)")
    return _svg(fig)


def error_figure(series: dict, engines: dict) -> str:
    """Contact-path error against the Lagrangian, per engine, log scale."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.2, 2.4))
    _lines(ax, _of_kind(series, engines, "exact", "contact"), engines, "path_error",
           "|xy - xy_ref| (R)", log=True)
    ax.legend(fontsize=7)
    ax.set_xlabel("t (s)")
    return _svg(fig)


def contact_figure(series: dict, engines: dict) -> str:
    """Normal force and slip speed, lift-off times marked."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(5.2, 3.6), sharex=True)
    _lines(axes[0], series, engines, "normal_force", "normal force")
    axes[0].axhline(0.0, color="k", lw=0.6)
    _lines(axes[1], _of_kind(series, engines, "contact"), engines, "slip",
           "slip speed", log=True, label=False)
    for name, s in series.items():
        if s.get("lift_off_time") is not None:
            for ax in axes:
                color, ls = _style(engines, name)
                ax.axvline(s["lift_off_time"], color=color, lw=0.8, ls=ls)
    axes[0].legend(fontsize=7, ncol=4)
    axes[1].set_xlabel("t (s)")
    return _svg(fig)


def heatmap_figure(matrices: dict) -> str:
    """log10 of the worst entry-wise |M_engine - M_lagrangian| over the configurations."""
    plt = _plt()
    names = list(matrices)
    fig, axes = plt.subplots(1, len(names), figsize=(2.4 * len(names) + 0.6, 2.4), squeeze=False)
    labels = ["phi", "th", "psi", "x", "y", "a1", "a2", "a3", "a4"]
    im = None
    for ax, name in zip(axes[0], names):
        E = np.array(matrices[name], dtype=float)
        im = ax.imshow(np.log10(np.maximum(E, 1e-18)), vmin=-18, vmax=-12, cmap="viridis")
        ax.set_title(name)
        ax.set_xticks(range(9), labels, rotation=90, fontsize=6)
        ax.set_yticks(range(9), labels, fontsize=6)
        ax.grid(False)
    if im is not None:
        fig.colorbar(im, ax=list(axes[0]), shrink=0.8, label="log10 max |dM|")
    return _svg(fig)
