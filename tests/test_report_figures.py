"""The report's figures as drawn (matplotlib): the fixed layout holds everything drawn, a reused
figure gives the same SVG as a new one, and figures drawn in worker processes are the same as
figures drawn here (crossval/families/common/figures.py: fit, subplots/_empty, render; the
figures of crossval/families/*/figures.py and crossval/report/figures.py).

Synthetic series (three engines of the three kinds, 201 samples), so no engine runs; a few
seconds.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossval.families.common import figures as draw
from crossval.families.matrices import figures as matrices_figures
from crossval.families.scenarios import figures as scenarios_figures
from crossval.foundations.params import PRESETS
from crossval.report import figures as report_figures

#: The module of each figure function tested here.
MODULES = {"path_figure": draw, "states_figure": scenarios_figures,
           "energy_figure": scenarios_figures, "error_figure": scenarios_figures,
           "contact_figure": scenarios_figures, "heatmap_figure": matrices_figures,
           "robot_figure": report_figures}


def _figure(name: str):
    return getattr(MODULES[name], name)

ENGINES = {"lagrangian": {"kind": "reference", "color": "#000000", "linestyle": "-"},
           "pinocchio": {"kind": "exact", "color": "#1f77b4", "linestyle": "--"},
           "mujoco": {"kind": "contact", "color": "#d62728", "linestyle": "-."}}


def _series(names=tuple(ENGINES), n: int = 201, scale: float = 1.0, lift_off=True) -> dict:
    t = np.linspace(0.0, 3.0, n)
    out = {}
    for k, name in enumerate(names):
        q = np.column_stack([np.sin(t * (i + 1) + k) * scale * (i + 1) for i in range(9)])
        q[:, 3] = 5.0 * t * scale
        out[name] = {
            "t": t.tolist(), "q": q.tolist(),
            "energy_minus_e0": (-scale * t ** 2 - k).tolist(),
            "work": (-scale * t ** 2).tolist(),
            "normal_force": (40.0 * np.cos(3 * t + k) * scale + 10.0).tolist(),
            "slip": (10.0 ** (-8 + 7 * t / 3 + k)).tolist(),
            "path_error": (10.0 ** (-12 + 4 * t + k) if k else np.zeros(n)).tolist(),
            "lift_off_time": (0.4 + 0.1 * k) if lift_off else None,
        }
    return out


WINDOW = {"t_end": 3.0, "horizon": {"lagrangian": None, "pinocchio": 0.45, "mujoco": 0.42}}
#: Two figures' arguments of each kind, different in every part the figures draw (engines, data,
#: window, lift-off, weight, no contact engine).
CASES = {
    "path_figure": [(_series(), ENGINES, WINDOW), (_series(("lagrangian",), scale=3.0,
                                                            lift_off=False), ENGINES, None)],
    "states_figure": [(_series(), ENGINES, WINDOW),
                      (_series(("lagrangian", "pinocchio"), scale=20.0), ENGINES, None)],
    "energy_figure": [(_series(), ENGINES, WINDOW),
                      (_series(("pinocchio",), scale=1e3, lift_off=False), ENGINES, None)],
    "error_figure": [(_series(), ENGINES, WINDOW), (_series(("mujoco",)), ENGINES, None)],
    "contact_figure": [(_series(), ENGINES, WINDOW, 19.62),
                       (_series(("lagrangian",), scale=5.0), ENGINES, None, None)],
    "heatmap_figure": [({"pinocchio": np.full((9, 9), 1e-15).tolist(),
                         "mujoco": np.full((9, 9), 1e-13).tolist()},)],
    "robot_figure": [(PRESETS["paper"],)],
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_fixed_layout_holds_everything_drawn(name, monkeypatch):
    """What bbox_inches="tight" would keep (every text, tick label, legend) lies inside the
    figure laid out by fit, with a margin of at least 0.02 in, and nowhere is there more than
    0.75 in of empty margin (the figure is cropped about as tightly as before)."""
    svg, seen = draw.to_svg, []

    def check(fig, alt, tight=True):
        assert not tight, "drawn twice"
        w, h = fig.get_size_inches()
        box = fig.get_tightbbox(fig.canvas.get_renderer())
        seen.append((box.x0, box.y0, w - box.x1, h - box.y1))
        return svg(fig, alt, tight)

    monkeypatch.setattr(draw, "to_svg", check)
    for args in CASES[name]:
        assert _figure(name)(*args).startswith("<svg")
    assert len(seen) == len(CASES[name])
    for margins in seen:
        assert all(0.02 <= m <= 0.75 for m in margins), (name, margins)


@pytest.mark.parametrize("name", ["path_figure", "states_figure", "energy_figure",
                                  "error_figure", "contact_figure"])
def test_a_reused_figure_draws_the_same_svg_as_a_new_one(name):
    first, other = CASES[name]
    fn = _figure(name)
    draw._SHELLS.clear()
    new = fn(*first)
    assert name.split("_")[0] in draw._SHELLS  # kept for reuse ...
    fn(*other)
    assert fn(*first) == new  # ... and nothing of the other figure is left in it
    fn(*other)
    draw._SHELLS.clear()
    assert fn(*other) == fn(*other)


def test_render_in_workers_is_the_same_as_here():
    jobs = [(scenarios_figures.error_figure, CASES["error_figure"][0]),
            (draw.path_figure, CASES["path_figure"][1]),
            (scenarios_figures.error_figure, CASES["error_figure"][1])]
    here = draw.render(jobs, workers=1)
    assert draw.render(jobs, workers=2) == here
    assert here[0] != here[2]


def test_render_runs_here_what_a_worker_could_not_import():
    made = []

    def local(x):
        made.append(x)
        return f"<svg>{x}</svg>"

    assert draw.render([(local, (1,)), (local, (2,))], workers=2) == ["<svg>1</svg>",
                                                                    "<svg>2</svg>"]
    assert made == [1, 2]  # drawn in this process, in order
    assert draw._importable(scenarios_figures.error_figure) and not draw._importable(local)
