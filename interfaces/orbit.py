"""Ports of the Orbit component: SGP4 orbit from a TLE, Hill frame, orbit rate, Sun direction and Earth shadow."""
from __future__ import annotations

from pathlib import Path

from interfaces.ports import Component, Port, real

DEFAULT_TLE_FILE = Path(__file__).resolve().parent.parent / "models" / "data" / "default_tle.txt"


def _default_tle() -> tuple[str, str]:
    lines = [ln.rstrip() for ln in DEFAULT_TLE_FILE.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    return lines[0], lines[1]


_TLE1, _TLE2 = _default_tle()
_TLE_SOURCE = "assumed: synthetic ISS-like TLE (51.64 deg, 15.50 rev/day), models/data/default_tle.txt"

ORBIT = Component(
    name="Orbit",
    description="SGP4 orbit of the chaser from a TLE: TEME state, Hill frame, mean motion, Sun direction, eclipse",
    default_step=1.0,  # s; ARCHITECTURE.md: orbit at 1 Hz
    ports=(
        Port("tle_line1", "parameter", "String", start=_TLE1, variability="fixed",
             description="TLE line 1 (69 columns, valid checksum)", source=_TLE_SOURCE),
        Port("tle_line2", "parameter", "String", start=_TLE2, variability="fixed",
             description="TLE line 2 (69 columns, valid checksum)", source=_TLE_SOURCE),
        Port("epoch_utc", "parameter", "String", start="2026-06-21T12:00:00Z", variability="fixed",
             description="UTC at the simulation start time t0, ISO 8601",
             source="assumed: June solstice 2026, the default TLE's epoch"),
        real("r_TEME", "output", 3, "m", "TEME", description="chaser position from SGP4"),
        real("v_TEME", "output", 3, "m/s", "TEME", description="chaser velocity from SGP4"),
        real("n_orbit", "output", 1, "rad/s", description="SGP4 Brouwer mean motion (no_kozai), the CW orbit rate"),
        real("quat_TEME_H", "output", 4, "1", "TEME", start=[0.0, 0.0, 0.0, 1.0],
             description="Hill frame orientation [x,y,z,w]: x radial, y along-track, z orbit normal"),
        real("omega_H", "output", 3, "rad/s", "H",
             description="Hill frame angular velocity relative to TEME, Keplerian [0, 0, |r x v|/|r|^2]"),
        real("s_TEME", "output", 3, "1", "TEME", start=[1.0, 0.0, 0.0],
             description="unit vector from the spacecraft to the Sun (parallax included)"),
        real("s_H", "output", 3, "1", "H", start=[1.0, 0.0, 0.0],
             description="unit vector from the spacecraft to the Sun, in the Hill frame"),
        real("shadow", "output", 1, "1",
             description="fraction of the solar disc hidden by the Earth: 0 sun, 1 umbra (conical model)"),
        real("t_utc_jd", "output", 1, "d", description="Julian date (UTC) of the current time"),
    ),
)
