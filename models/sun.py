"""Low-precision solar ephemeris in TEME, Sun direction with parallax, and conical Earth-shadow fraction."""
from __future__ import annotations

import numpy as np

AU = 149_597_870_700.0  # m, astronomical unit (IAU 2012 Resolution B2, exact)
R_SUN = 695_700_000.0  # m, nominal solar radius (IAU 2015 Resolution B3)
R_EARTH = 6_378_137.0  # m, Earth equatorial radius (WGS-84); the shadow model takes the Earth as a sphere of it
JD_J2000 = 2451545.0  # d, Julian date of J2000.0


def sun_position_teme(jd: float, fr: float = 0.0) -> np.ndarray:
    """Geocentric Sun position in TEME (m) at Julian date jd + fr, Astronomical Almanac low-precision formulae.

    Source: Vallado, Fundamentals of Astrodynamics and Applications, 4th ed., Algorithm 29 (SUN), from the
    Astronomical Almanac; apparent ecliptic longitude (aberration included) good to about 0.01 deg in 1950-2050.
    Its mean-of-date result is moved to TEME (true equator, mean equinox) with the leading 18.6-year nutation
    term (IAU 1980 series, Omega argument): lambda += dpsi, eps += deps gives true of date, then a rotation
    about z by the equation of the equinoxes dpsi cos(eps) gives TEME. The time argument is UTC taken for
    TDB (the 69 s difference moves the Sun by under 0.001 deg).
    """
    T = ((jd - JD_J2000) + fr) / 36525.0
    lam_m = np.radians(280.460 + 36000.771 * T)
    M = np.radians(357.5291092 + 35999.05034 * T)
    lam = lam_m + np.radians(1.914666471 * np.sin(M) + 0.019994643 * np.sin(2 * M))
    r = (1.000140612 - 0.016708617 * np.cos(M) - 0.000139589 * np.cos(2 * M)) * AU
    eps_mean = np.radians(23.439291 - 0.0130042 * T)
    omega = np.radians(125.04452 - 1934.136261 * T)  # longitude of the Moon's ascending node
    dpsi = np.radians(-17.20 / 3600.0) * np.sin(omega)
    deps = np.radians(9.20 / 3600.0) * np.cos(omega)
    lam_t, eps_t = lam + dpsi, eps_mean + deps
    r_tod = r * np.array([np.cos(lam_t), np.cos(eps_t) * np.sin(lam_t), np.sin(eps_t) * np.sin(lam_t)])
    eqe = dpsi * np.cos(eps_mean)  # equation of the equinoxes: right ascension in TEME = in TOD - eqe
    c, s = np.cos(eqe), np.sin(eqe)
    return np.array([c * r_tod[0] + s * r_tod[1], -s * r_tod[0] + c * r_tod[1], r_tod[2]])


def sun_direction_teme(r_sun_TEME: np.ndarray, r_TEME: np.ndarray) -> np.ndarray:
    """Unit vector from the spacecraft at r_TEME to the Sun (parallax included): (r_sun - r)/|r_sun - r|."""
    d = r_sun_TEME - r_TEME
    return d / np.linalg.norm(d)


def shadow_fraction(r_TEME: np.ndarray, r_sun_TEME: np.ndarray, R_sun: float = R_SUN,
                    R_earth: float = R_EARTH) -> float:
    """Fraction of the solar disc hidden by the Earth seen from r: 0 full sun, 1 umbra, between in penumbra.

    Conical (apparent-disc) model of Montenbruck and Gill, Satellite Orbits, sec. 3.4.2: apparent radii
    a = asin(R_sun/|s - r|), b = asin(R_earth/|r|), separation c = angle(-r, s - r); the hidden fraction
    is the overlap area of two discs over pi a^2. Spherical Earth, no atmospheric refraction.
    """
    d = r_sun_TEME - r_TEME
    nd, nr = np.linalg.norm(d), np.linalg.norm(r_TEME)
    a = np.arcsin(R_sun / nd)
    b = np.arcsin(min(1.0, R_earth / nr))
    c = np.arccos(np.clip(-(r_TEME @ d) / (nr * nd), -1.0, 1.0))
    if c >= a + b:
        return 0.0
    if c <= b - a:
        return 1.0
    if c <= a - b:  # annular: Earth disc fully inside the Sun's (not reachable in LEO)
        return float(b * b / (a * a))
    x = (c * c + a * a - b * b) / (2.0 * c)
    y = np.sqrt(max(a * a - x * x, 0.0))
    area = a * a * np.arccos(np.clip(x / a, -1.0, 1.0)) + b * b * np.arccos(np.clip((c - x) / b, -1.0, 1.0)) - c * y
    return float(np.clip(area / (np.pi * a * a), 0.0, 1.0))
