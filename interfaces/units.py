"""Unit strings used in port declarations, parsed to SI base-unit exponents for FMI UnitDefinitions and checks."""
from __future__ import annotations

import math
import re

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# symbol -> (exponents over BASE, factor to SI)
_DERIVED: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0),
    "kg": ({"kg": 1}, 1.0), "g": ({"kg": 1}, 1e-3),
    "m": ({"m": 1}, 1.0), "mm": ({"m": 1}, 1e-3), "cm": ({"m": 1}, 1e-2), "km": ({"m": 1}, 1e3),
    "s": ({"s": 1}, 1.0), "ms": ({"s": 1}, 1e-3), "min": ({"s": 1}, 60.0), "h": ({"s": 1}, 3600.0),
    "d": ({"s": 1}, 86400.0),
    "A": ({"A": 1}, 1.0), "K": ({"K": 1}, 1.0), "mol": ({"mol": 1}, 1.0), "cd": ({"cd": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0), "deg": ({"rad": 1}, math.pi / 180.0),
    "Hz": ({"s": -1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0),
    "lm": ({"cd": 1}, 1.0), "lx": ({"cd": 1, "m": -2}, 1.0),
}
_TOKEN = re.compile(r"^([A-Za-z]+|1)(?:\^(-?\d+))?$")


def parse(unit: str) -> tuple[dict[str, int], float]:
    """'N m s' or 'kg m^2' or 'rad/s^2' -> ({base: exponent}, factor to SI). Raises ValueError if unknown."""
    exps: dict[str, int] = {}
    factor = 1.0
    num, _, den = unit.replace("*", " ").partition("/")
    for part, sign in ((num, 1), (den, -1)):
        for tok in part.split():
            m = _TOKEN.match(tok)
            if not m or m.group(1) not in _DERIVED:
                raise ValueError(f"unknown unit {tok!r} in {unit!r}")
            e = int(m.group(2) or 1) * sign
            base, f = _DERIVED[m.group(1)]
            factor *= f ** e
            for b, x in base.items():
                exps[b] = exps.get(b, 0) + x * e
    return {b: x for b, x in exps.items() if x}, factor
