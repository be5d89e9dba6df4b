"""Orbit environment from a TLE: SGP4 state in TEME, Hill frame, orbit rate, Sun direction and Earth shadow."""
from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from sgp4.api import SGP4_ERRORS, Satrec, jday

from models.params import DATA_DIR, InvalidParameter
from models.rigid_body import rotation_to_quaternion
from models.sun import shadow_fraction, sun_direction_teme, sun_position_teme

SECONDS_PER_DAY = 86400.0


def read_tle_file(path: str | Path = DATA_DIR / "default_tle.txt") -> tuple[str, str]:
    """The first two non-comment lines of a TLE file (lines starting with '#' are comments)."""
    lines = [ln.rstrip() for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    return lines[0], lines[1]


def tle_checksum(line: str) -> int:
    """TLE modulo-10 checksum of columns 1-68: digits count their value, '-' counts 1."""
    return sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line[:68]) % 10


def parse_tle(line1: str, line2: str) -> Satrec:
    """A Satrec from two TLE lines, checked: 69 columns, line numbers, same catalogue number, checksums, SGP4 init."""
    for name, line, num in (("tle_line1", line1, "1"), ("tle_line2", line2, "2")):
        if not isinstance(line, str) or len(line.rstrip()) != 69:
            raise InvalidParameter(name, f"a TLE line has 69 columns, got {len(str(line).rstrip())}: {line!r}")
        if line[0] != num or line[1] != " ":
            raise InvalidParameter(name, f"must start with '{num} ', got {line[:2]!r}")
        if not line[68].isdigit() or int(line[68]) != tle_checksum(line):
            raise InvalidParameter(name, f"checksum {line[68]!r} wrong, columns 1-68 give {tle_checksum(line)}")
    if line1[2:7] != line2[2:7]:
        raise InvalidParameter("tle_line2", f"catalogue number {line2[2:7]!r} differs from line 1 {line1[2:7]!r}")
    try:
        sat = Satrec.twoline2rv(line1.rstrip(), line2.rstrip())
    except Exception as e:  # the Python fallback raises ValueError on malformed fields
        raise InvalidParameter("tle_line1", f"SGP4 cannot read the TLE: {e}") from e
    if sat.error != 0:
        raise InvalidParameter("tle_line2", f"SGP4 initialisation error {sat.error}: {SGP4_ERRORS.get(sat.error)}")
    if not (sat.no_kozai > 0.0):
        raise InvalidParameter("tle_line2", f"mean motion must be > 0, got {sat.no_kozai} rad/min")
    return sat


def parse_epoch_utc(text: str) -> tuple[float, float]:
    """Julian date (jd, fr) of an ISO 8601 UTC time such as 2026-06-21T12:00:00Z (no offset means UTC)."""
    try:
        t = datetime.fromisoformat(text.strip())
    except (TypeError, ValueError, AttributeError) as e:
        raise InvalidParameter("epoch_utc", f"not an ISO 8601 date-time: {text!r}") from e
    if t.tzinfo is not None:
        t = t.astimezone(timezone.utc)
    sec = t.second + t.microsecond * 1e-6
    return jday(t.year, t.month, t.day, t.hour, t.minute, sec)


def sgp4_state_teme(sat: Satrec, jd: float, fr: float) -> tuple[np.ndarray, np.ndarray]:
    """SGP4 position (m) and velocity (m/s) in TEME at Julian date jd + fr; RuntimeError on an SGP4 error code."""
    err, r, v = sat.sgp4(jd, fr)
    if err != 0:
        raise RuntimeError(f"Orbit: SGP4 error {err} ({SGP4_ERRORS.get(err)}) at JD {jd} + {fr}")
    return np.array(r) * 1e3, np.array(v) * 1e3


def hill_frame_rotation(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R_TEME_H, columns x = r/|r| (radial), z = (r x v)/|r x v| (orbit normal), y = z x x (along-track)."""
    x = r / np.linalg.norm(r)
    h = np.cross(r, v)
    z = h / np.linalg.norm(h)
    return np.column_stack((x, np.cross(z, x), z))


def hill_frame_rate(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angular velocity of H relative to TEME in H, Keplerian part: [0, 0, |r x v|/|r|^2] (rad/s).

    The small rate of the orbit plane itself (J2, drag, order 1e-6 of n) is left out.
    """
    return np.array([0.0, 0.0, np.linalg.norm(np.cross(r, v)) / (r @ r)])


def mean_motion(sat: Satrec) -> float:
    """Brouwer (un-Kozai'd) SGP4 mean motion no_kozai in rad/s.

    Chosen over |r x v|/|r|^2 for n_orbit because Clohessy-Wiltshire assumes a constant-rate circular reference:
    the mean motion is constant, while the osculating rate varies by about 2e (eccentricity) plus J2 short-period
    terms over an orbit. The instantaneous Hill frame rate is the separate output omega_H.
    """
    return sat.no_kozai / 60.0


@dataclass(frozen=True, eq=False)
class OrbitModel:
    """Constant orbit data: the parsed TLE and the Julian date (jd0 + fr0) of epoch_utc, which is simulation time t0."""

    tle_line1: str
    tle_line2: str
    epoch_utc: str
    sat: Satrec = field(repr=False)
    jd0: float
    fr0: float


def make_orbit(tle_line1: str, tle_line2: str, epoch_utc: str) -> OrbitModel:
    """Check the parameters and build the OrbitModel (InvalidParameter naming the bad one)."""
    sat = parse_tle(tle_line1, tle_line2)
    jd0, fr0 = parse_epoch_utc(epoch_utc)
    return OrbitModel(tle_line1, tle_line2, epoch_utc, sat, jd0, fr0)


def orbit_environment(model: OrbitModel, t: float) -> dict[str, np.ndarray]:
    """Every Orbit output at t seconds after epoch_utc: SGP4 state, Hill frame, rates, Sun, shadow, Julian date."""
    fr = model.fr0 + t / SECONDS_PER_DAY
    try:
        r, v = sgp4_state_teme(model.sat, model.jd0, fr)
    except RuntimeError as e:
        raise RuntimeError(f"{e}, t = {t} s after epoch_utc {model.epoch_utc}") from e
    R_TEME_H = hill_frame_rotation(r, v)
    r_sun = sun_position_teme(model.jd0, fr)
    s_TEME = sun_direction_teme(r_sun, r)
    return {
        "r_TEME": r,
        "v_TEME": v,
        "n_orbit": np.array([mean_motion(model.sat)]),
        "quat_TEME_H": rotation_to_quaternion(R_TEME_H),
        "omega_H": hill_frame_rate(r, v),
        "s_TEME": s_TEME,
        "s_H": R_TEME_H.T @ s_TEME,
        "shadow": np.array([shadow_fraction(r, r_sun)]),
        "t_utc_jd": np.array([model.jd0 + fr]),
    }
