"""The mass matrices' figure (an inline SVG string, drawn with
:mod:`crossval.families.common.figures`): the heat map of each engine's largest entry-wise
difference from the reference's M(q)."""

from __future__ import annotations

import numpy as np

from crossval.families.common import figures as draw


def heatmap_figure(matrices: dict) -> str:
    """log10 of the worst entry-wise |M_engine - M_lagrangian| over the configurations."""
    plt = draw.pyplot()
    names = list(matrices)
    fig, axes = plt.subplots(1, len(names), figsize=(2.3 * len(names) + 0.9, 2.5), squeeze=False)
    labels = ["phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4"]
    im = None
    for ax, name in zip(axes[0], names):
        E = np.array(matrices[name], dtype=float)
        im = ax.imshow(np.log10(np.maximum(E, 1e-18)), vmin=-18, vmax=-12, cmap="viridis")
        ax.set_title(name)
        ax.set_xticks(range(9), labels, rotation=90, fontsize=draw.FONT_PT)
        ax.set_yticks(range(9), labels, fontsize=draw.FONT_PT)
        ax.grid(False)
    if im is not None:
        fig.colorbar(im, ax=list(axes[0]), shrink=0.8,
                     label="log10 max |M_engine - M_Lagrangian|\n(SI units of each entry)")
    draw.fit(fig, left=0.55, top=0.5, right=0.9)  # titles above, the colour bar's labels right
    return draw.to_svg(fig, "Heat maps of the largest entry-wise difference between each engine's "
                       "mass matrix and the Lagrangian's, log10, one panel per engine.", tight=False)
