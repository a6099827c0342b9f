"""Parameters: presets as documented, every invalid value rejected with the field named."""

import math

import pytest

from crossval.errors import CrossvalError, ParameterError
from crossval.foundations.params import (
    PAPER,
    PROTOTYPE,
    TETRAHEDRAL_ANGLE,
    bob_positions,
    get_preset,
    motor_axes,
)


def test_paper_preset_values():
    assert (PAPER.R, PAPER.M, PAPER.m, PAPER.g) == (1.0, 1.0, 0.25, 9.81)
    assert PAPER.I_s == pytest.approx(0.4, abs=1e-15)  # homogeneous sphere 2/5 M R^2
    # "arcs touch at the shell": the bob sits on the shell, r_m^2 + r_p^2 = R^2
    assert PAPER.r_m**2 + PAPER.r_p**2 == pytest.approx(1.0, abs=1e-15)
    assert PAPER.r_p == pytest.approx(0.8165, abs=5e-5)


def test_prototype_preset_values():
    assert (PROTOTYPE.R, PROTOTYPE.M, PROTOTYPE.m, PROTOTYPE.r_p) == (0.165, 2.6, 0.4, 0.10)
    assert PROTOTYPE.power_factor == pytest.approx(1.6 / 2.6, abs=1e-15)
    assert math.hypot(PROTOTYPE.r_m, PROTOTYPE.r_p) < PROTOTYPE.R


def test_tetrahedral_axes():
    axes = motor_axes()
    for i in range(4):
        assert abs(axes[i] @ axes[i] - 1.0) < 1e-15
        for j in range(i + 1, 4):
            # every pair of tetrahedral axes is eps apart: cos = -1/3
            assert abs(axes[i] @ axes[j] + 1.0 / 3.0) < 1e-15
    assert abs(math.cos(TETRAHEDRAL_ANGLE) + 1.0 / 3.0) < 1e-15


def test_bobs_on_shell_for_paper():
    import numpy as np

    p = bob_positions(PAPER, np.array([0.1, 1.2, -2.0, 3.0]))
    assert np.allclose(np.linalg.norm(p, axis=1), 1.0, atol=1e-15, rtol=0)


@pytest.mark.parametrize(
    "field, value",
    [("M", 0.0), ("M", -1.0), ("m", 0.0), ("m", -0.25), ("R", 0.0), ("r_p", -0.1),
     ("g", -9.81), ("bob_inertia", -1e-12), ("b_motor", -0.1), ("b_roll", -1.0),
     ("M", float("nan")), ("R", float("inf")), ("m", "heavy"), ("static_inertia", "cube")],
)
def test_invalid_value_names_the_field(field, value):
    with pytest.raises(ParameterError, match=rf"params\.{field}"):
        PAPER.replace(**{field: value})


def test_bob_outside_shell_rejected():
    with pytest.raises(ParameterError, match=r"params\.r_p: .*leave the shell"):
        PAPER.replace(r_p=0.9)


def test_unknown_preset():
    with pytest.raises(CrossvalError, match=r"unknown preset 'moon'.*paper, prototype"):
        get_preset("moon")


def test_params_are_frozen():
    with pytest.raises(AttributeError):
        PAPER.m = 1.0  # type: ignore[misc]


def test_thin_shell_inertia():
    assert PAPER.replace(static_inertia="thin_shell").I_s == pytest.approx(2.0 / 3.0, abs=1e-15)
