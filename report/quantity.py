"""Units at the edge: parse ``"0.01 deg/h"``-style quantities into SI and format SI values back.

Every quantity has a *dimension* (``"angle"`` [rad], ``"angular_rate"`` [rad/s],
``"acceleration"`` [m/s²], ``"length"`` [m], ``"speed"`` [m/s], ``"time"`` [s]);
:data:`UNITS` maps each unit spelling accepted in configuration files to its dimension and
the factor that turns a value in that unit into SI. Nothing here guesses: an unknown unit
is an error for the caller to report.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from navbase.units import (
    ARCMIN_TO_RAD,
    ARCSEC_TO_RAD,
    DEG_PER_H_TO_RAD_PER_S,
    DEG_TO_RAD,
    G0_MPS2,
    NMI_TO_M,
    S_PER_H,
    UG_TO_MPS2,
)

FT_TO_M = 0.3048

#: dimension -> its SI unit, as written in reports
SI_UNIT: dict[str, str] = {
    "angle": "rad",
    "angular_rate": "rad/s",
    "acceleration": "m/s2",
    "length": "m",
    "speed": "m/s",
    "time": "s",
}

#: unit spelling -> (dimension, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    # angle
    "rad": ("angle", 1.0),
    "mrad": ("angle", 1e-3),
    "urad": ("angle", 1e-6),
    "µrad": ("angle", 1e-6),
    "deg": ("angle", DEG_TO_RAD),
    "°": ("angle", DEG_TO_RAD),
    "arcmin": ("angle", ARCMIN_TO_RAD),
    "arcsec": ("angle", ARCSEC_TO_RAD),
    # angular rate
    "rad/s": ("angular_rate", 1.0),
    "deg/s": ("angular_rate", DEG_TO_RAD),
    "deg/h": ("angular_rate", DEG_PER_H_TO_RAD_PER_S),
    "°/h": ("angular_rate", DEG_PER_H_TO_RAD_PER_S),
    "°/s": ("angular_rate", DEG_TO_RAD),
    # acceleration
    "m/s2": ("acceleration", 1.0),
    "m/s^2": ("acceleration", 1.0),
    "m/s²": ("acceleration", 1.0),
    "ug": ("acceleration", UG_TO_MPS2),
    "µg": ("acceleration", UG_TO_MPS2),
    "mg": ("acceleration", 1e3 * UG_TO_MPS2),
    "g": ("acceleration", G0_MPS2),
    # length
    "m": ("length", 1.0),
    "km": ("length", 1e3),
    "nmi": ("length", NMI_TO_M),
    "ft": ("length", FT_TO_M),
    # speed (also position-error growth rates)
    "m/s": ("speed", 1.0),
    "km/h": ("speed", 1e3 / S_PER_H),
    "nmi/h": ("speed", NMI_TO_M / S_PER_H),
    "kn": ("speed", NMI_TO_M / S_PER_H),
    "ft/s": ("speed", FT_TO_M),
    # time
    "s": ("time", 1.0),
    "min": ("time", 60.0),
    "h": ("time", S_PER_H),
}

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S+)\s*$")


class UnitError(ValueError):
    """A quantity string is malformed or names an unknown unit (the caller adds the place)."""


@dataclass(frozen=True, slots=True)
class Quantity:
    """A parsed value: ``si`` in the SI unit of ``dimension``, and how it was given."""

    si: float
    dimension: str
    given: str  # e.g. "0.01 deg/h"


def parse_quantity(text: str) -> Quantity:
    """``"0.01 deg/h"`` → Quantity(si=4.85e-8, dimension="angular_rate"). Raises UnitError."""
    m = _QUANTITY.match(text)
    if m is None:
        raise UnitError(f"{text!r} is not '<number> <unit>' (e.g. '0.01 deg/h')")
    number, unit = float(m.group(1)), m.group(2)
    if unit not in UNITS:
        raise UnitError(f"unknown unit {unit!r}; known units: {', '.join(sorted(UNITS))}")
    if not math.isfinite(number):
        raise UnitError(f"{text!r} is not a finite number")
    dimension, factor = UNITS[unit]
    return Quantity(si=number * factor, dimension=dimension, given=text.strip())


def quantity_of(value: object, dimension: str) -> Quantity:
    """A configuration value ``'<number> <unit>'`` of ``dimension``, or :class:`UnitError` with
    a message for the user (not a string, an unknown unit, another dimension)."""
    if not isinstance(value, str):
        raise UnitError(
            f"expected a string '<number> <unit>' (the unit is required), got {value!r}"
        )
    q = parse_quantity(value)
    if q.dimension != dimension:
        raise UnitError(
            f"{value!r} has dimension {q.dimension}, expected {dimension} "
            f"(SI unit {SI_UNIT[dimension]})"
        )
    return q


def to_unit(value_si: float, unit: str) -> float:
    """Convert an SI value to ``unit`` (one of :data:`UNITS`)."""
    return value_si / UNITS[unit][1]


def from_unit(value: float, unit: str) -> float:
    """Convert a value in ``unit`` to SI."""
    return value * UNITS[unit][1]
