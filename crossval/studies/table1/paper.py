"""What the paper prints: Table 1 (Sect. 5) and the prototype figures of Sect. 5.4.

This module is the one place those numbers and texts live; every verdict, cell and message of
:mod:`crossval.studies.table1` reads them from here. Percentages are stored as printed (percent);
the power factor 4 m / M is a plain ratio.

Each cell is ``{"text": <as printed>, <quantity>: <printed number>, ...}``; the quantities are
``min``, ``max`` and ``mean`` over actuator configurations (torque arm: over horizontal directions,
eccentricity: over configurations, ``mean`` under uniform actuator sampling), and for
directionality the printed class (``omni``, ``steered``).

Reading rule (the paper states no precision, so it is inferred from how the value is printed):
a printed integer percentage p is reproduced by a computed value v in ``[p - 0.5, p + 0.5)`` %
(:data:`INTEGER_HALF_WIDTH`); "about 20 %" is read to one significant figure, ``[15, 25)`` %
(:data:`ABOUT_HALF_WIDTH`); the power factor 0.615 to its three decimals, ``[0.6145, 0.6155)``
(:data:`POWER_FACTOR_HALF_WIDTH`).
"""

from __future__ import annotations

#: Half width of the interval that reproduces a printed integer percentage.
INTEGER_HALF_WIDTH = 0.5
#: Half width for "about 20 %" (one significant figure).
ABOUT_HALF_WIDTH = 5.0
#: Half width for the power factor printed with three decimals.
POWER_FACTOR_HALF_WIDTH = 0.0005

#: Table 1 as printed, per design and cell.
TABLE1 = {
    "single_pendulum": {
        "directionality": {"text": "Steered", "class": "steered"},
        "torque_arm": {"text": "<100 % (any angle)", "min": 100, "max": 100},
        "eccentricity": {"text": "100 %", "min": 100, "max": 100},
    },
    "four_sliders": {
        "directionality": {"text": "Omni", "class": "omni"},
        "torque_arm": {"text": "<29 % (20-29 % by direction)", "min": 20, "max": 29},
        "eccentricity": {"text": "0-20 %", "min": 0, "max": 20},
    },
    "cable_mass": {
        "directionality": {"text": "Omni", "class": "omni"},
        # "not at any angle": the maximum 100 % is reached in some directions only (min < max)
        "torque_arm": {"text": "<100 % (not at any angle)", "max": 100},
        # 100 % off the centre, 0 % with the mass at the centre
        "eccentricity": {"text": "0, 100 %", "min": 100, "max": 100, "at_centre": 0},
    },
    "four_pendulums": {
        "directionality": {"text": "Omni", "class": "omni"},
        "torque_arm": {"text": "<67 % (56-67 % by angle)", "min": 56, "max": 67},
        "eccentricity": {"text": "36-100 %, average 84 %", "min": 36, "max": 100, "mean": 84},
    },
}

#: Sect. 5.4, the prototype (static mass, r_p = 0.10 m): power factor 4 m / M, torque arm,
#: eccentricity.
PROTOTYPE = {
    "power_factor": {"text": "0.615", "value": 0.615},
    "torque_arm": {"text": "closer to 20 %", "max": 20},
    "eccentricity": {"text": "30-92 %, average 73 %", "min": 30, "max": 92, "mean": 73},
}

#: The printed texts alone, per design (and "prototype") and cell.
PRINTED = {**{name: {cell: v["text"] for cell, v in by_cell.items()}
              for name, by_cell in TABLE1.items()},
           "prototype": {cell: v["text"] for cell, v in PROTOTYPE.items()}}


def _interval(printed: float, half: float) -> str:
    return f"[{printed - half:g}, {printed + half:g})"


#: The reading rule in words (recorded in the result's meta).
VERDICT_RULE = (
    f"printed integer p % reproduced by [p-{INTEGER_HALF_WIDTH:g}, p+{INTEGER_HALF_WIDTH:g}) %; "
    f"'about {PROTOTYPE['torque_arm']['max']:g} %' by "
    f"{_interval(PROTOTYPE['torque_arm']['max'], ABOUT_HALF_WIDTH)} %; power factor "
    f"{PROTOTYPE['power_factor']['text']} by "
    f"{_interval(PROTOTYPE['power_factor']['value'], POWER_FACTOR_HALF_WIDTH)}")
