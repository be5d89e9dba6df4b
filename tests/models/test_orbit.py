"""Orbit model: SGP4 pass-through, Hill frame, Sun ephemeris against astropy, eclipse times against a cone check."""
from __future__ import annotations

import numpy as np
import pytest
from sgp4.api import Satrec, jday

from models.orbit import (hill_frame_rotation, make_orbit, mean_motion, orbit_environment, parse_epoch_utc,
                          parse_tle, read_tle_file, tle_checksum)
from models.params import InvalidParameter
from models.rigid_body import quaternion_to_rotation
from models.sun import R_EARTH, R_SUN, shadow_fraction, sun_position_teme

L1, L2 = read_tle_file()
EPOCH = "2026-06-21T12:00:00Z"


def _astropy_sun_teme(jd_utc: np.ndarray) -> np.ndarray:
    """Geocentric apparent Sun in TEME (m), from astropy's get_sun (GCRS) transformed to astropy's TEME."""
    import astropy.units as u
    from astropy.coordinates import TEME, get_sun
    from astropy.time import Time
    from astropy.utils import iers
    iers.conf.auto_download = False
    t = Time(jd_utc, format="jd", scale="utc")
    return get_sun(t).transform_to(TEME(obstime=t)).cartesian.xyz.to_value(u.m).T


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def test_default_tle_checksums_and_epoch():
    assert tle_checksum(L1) == int(L1[68]) and tle_checksum(L2) == int(L2[68])
    sat = parse_tle(L1, L2)
    jd, fr = parse_epoch_utc(EPOCH)
    assert sat.jdsatepoch + sat.jdsatepochF == pytest.approx(jd + fr, abs=1e-9)  # the TLE epoch is the default epoch


def test_positions_equal_direct_sgp4_call():
    m = make_orbit(L1, L2, EPOCH)
    sat = Satrec.twoline2rv(L1, L2)
    jd, fr = jday(2026, 6, 21, 12, 0, 0.0)
    worst = 0.0
    for t in np.linspace(0.0, 86400.0, 37):
        e, r, v = sat.sgp4(jd, fr + t / 86400.0)
        assert e == 0
        out = orbit_environment(m, t)
        worst = max(worst, np.max(np.abs(out["r_TEME"] - np.array(r) * 1e3)))
        np.testing.assert_allclose(out["r_TEME"], np.array(r) * 1e3, rtol=0, atol=1e-9)
        np.testing.assert_allclose(out["v_TEME"], np.array(v) * 1e3, rtol=0, atol=1e-12)
    assert worst <= 1e-9


def test_hill_frame_and_rates():
    m = make_orbit(L1, L2, EPOCH)
    for t in (0.0, 1234.5, 5000.0):
        out = orbit_environment(m, t)
        r, v = out["r_TEME"], out["v_TEME"]
        R = quaternion_to_rotation(out["quat_TEME_H"])
        np.testing.assert_allclose(R, hill_frame_rotation(r, v), atol=1e-14)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(R[:, 0], r / np.linalg.norm(r), atol=1e-15)
        assert R[:, 1] @ v > 0  # y along-track
        np.testing.assert_allclose(out["s_H"], R.T @ out["s_TEME"], atol=1e-15)
        assert np.linalg.norm(out["s_TEME"]) == pytest.approx(1.0, abs=1e-15)
        # Brouwer mean motion and the osculating Hill rate agree to the eccentricity/J2 level (1e-3)
        assert out["n_orbit"][0] == mean_motion(m.sat) == m.sat.no_kozai / 60.0
        assert out["omega_H"][2] == pytest.approx(out["n_orbit"][0], rel=3e-3)
        assert out["t_utc_jd"][0] == pytest.approx(2461213.0 + t / 86400.0, abs=1e-9)


def test_sun_direction_agrees_with_astropy_over_a_year():
    """50 epochs over 2026: geocentric direction within 0.05 deg of astropy (measured max about 0.0095 deg)."""
    jd0, fr0 = parse_epoch_utc("2026-01-01T00:00:00Z")
    days = np.linspace(0.0, 365.0, 50) + 0.37  # odd hour of day
    ref = _astropy_sun_teme(jd0 + fr0 + days)
    errs = [_angle_deg(sun_position_teme(jd0, fr0 + d), rr) for d, rr in zip(days, ref)]
    assert max(errs) < 0.05
    assert max(errs) < 0.015  # what the Almanac series gives: keep it from degrading unnoticed
    dist = [np.linalg.norm(sun_position_teme(jd0, fr0 + d)) / np.linalg.norm(rr) - 1 for d, rr in zip(days, ref)]
    assert max(np.abs(dist)) < 1e-4


def test_sun_direction_from_spacecraft_includes_parallax():
    m = make_orbit(L1, L2, EPOCH)
    ts = np.linspace(0.0, 5600.0, 8)
    outs = [orbit_environment(m, t) for t in ts]
    ref = _astropy_sun_teme(np.array([o["t_utc_jd"][0] for o in outs]))
    for o, rs in zip(outs, ref):
        assert _angle_deg(o["s_TEME"], rs - o["r_TEME"]) < 0.05
        # parallax is resolved: s differs from the geocentric direction by asin(|r| sin(angle)/|rs - r|) ~ 2.6e-3 deg
        geo = sun_position_teme(m.jd0, m.fr0 + (o["t_utc_jd"][0] - m.jd0 - m.fr0))
        expected = np.degrees(np.linalg.norm(np.cross(o["r_TEME"], geo / np.linalg.norm(geo))) / np.linalg.norm(geo))
        assert _angle_deg(o["s_TEME"], geo) == pytest.approx(expected, rel=1e-3)


def _vallado_shadow(r: np.ndarray, r_sun: np.ndarray) -> int:
    """Independent conical check, Vallado Algorithm 34 (SHADOW): 0 sunlit, 1 penumbra, 2 umbra."""
    d_sun = np.linalg.norm(r_sun)
    a_umb = np.arcsin((R_SUN - R_EARTH) / d_sun)
    a_pen = np.arcsin((R_SUN + R_EARTH) / d_sun)
    if r @ r_sun >= 0.0:
        return 0
    ang = np.arccos(np.clip(-r @ r_sun / (np.linalg.norm(r) * d_sun), -1, 1))
    horiz, vert = np.linalg.norm(r) * np.cos(ang), np.linalg.norm(r) * np.sin(ang)
    pen_vert = np.tan(a_pen) * (R_EARTH / np.sin(a_pen) + horiz)
    if vert > pen_vert:
        return 0
    umb_vert = np.tan(a_umb) * (R_EARTH / np.sin(a_umb) - horiz)
    return 2 if vert <= umb_vert else 1


def _events(level, t0: float, t1: float, step: float) -> list[tuple[float, int, int]]:
    """Times where the integer level(t) changes, found on a `step` grid and bisected to 1e-4 s."""
    ts = np.arange(t0, t1, step)
    ls = [level(t) for t in ts]
    out = []
    for k in range(len(ts) - 1):
        if ls[k] != ls[k + 1]:
            a, b, la = ts[k], ts[k + 1], ls[k]
            while b - a > 1e-4:
                c = 0.5 * (a + b)
                a, b = (c, b) if level(c) == la else (a, c)
            out.append((0.5 * (a + b), ls[k], ls[k + 1]))
    return out


@pytest.mark.parametrize("epoch", ["2026-06-21T12:00:00Z", "2026-06-24T03:10:00Z"])
def test_eclipse_entry_and_exit_times_agree_with_cone_check(epoch):
    """Penumbra and umbra entry/exit over two orbits within 1 s of Vallado's cone check with astropy's Sun."""
    m = make_orbit(L1, L2, epoch)
    horizon = 2 * 5600.0
    grid = np.arange(0.0, horizon + 121.0, 60.0)
    sun_grid = _astropy_sun_teme(m.jd0 + m.fr0 + grid / 86400.0)

    def sun_ref(t):
        return np.array([np.interp(t, grid, sun_grid[:, i]) for i in range(3)])

    def level_model(t):
        s = orbit_environment(m, t)["shadow"][0]
        return 0 if s <= 0.0 else (2 if s >= 1.0 else 1)

    def level_ref(t):
        return _vallado_shadow(orbit_environment(m, t)["r_TEME"], sun_ref(t))

    ev_m = _events(level_model, 0.0, horizon, 5.0)
    ev_r = _events(level_ref, 0.0, horizon, 5.0)
    assert len(ev_m) >= 4 and [e[1:] for e in ev_m] == [e[1:] for e in ev_r]
    diffs = [abs(a[0] - b[0]) for a, b in zip(ev_m, ev_r)]
    assert max(diffs) < 1.0  # requirement
    assert max(diffs) < 0.2  # measured 0.016-0.036 s: keep it from degrading unnoticed
    # penumbra crossing lasts seconds, and the shadow fraction rises monotonically through it
    entry = next(e[0] for e in ev_m if e[1:] == (0, 1))
    umbra = next(e[0] for e in ev_m if e[1:] == (1, 2) and e[0] > entry)
    assert 3.0 < umbra - entry < 30.0
    f = [orbit_environment(m, t)["shadow"][0] for t in np.linspace(entry + 0.01, umbra - 0.01, 20)]
    assert np.all(np.diff(f) > 0)


def test_shadow_fraction_limits():
    r_sun = np.array([1.496e11, 0.0, 0.0])
    assert shadow_fraction(np.array([7e6, 0.0, 0.0]), r_sun) == 0.0
    assert shadow_fraction(np.array([-7e6, 0.0, 0.0]), r_sun) == 1.0
    assert shadow_fraction(np.array([0.0, 7e6, 0.0]), r_sun) == 0.0


def test_bad_parameters_name_the_parameter():
    with pytest.raises(InvalidParameter) as e:
        make_orbit(L1[:-1] + str((int(L1[-1]) + 1) % 10), L2, EPOCH)
    assert e.value.parameter == "tle_line1"
    with pytest.raises(InvalidParameter) as e:
        make_orbit(L1, "2 garbage", EPOCH)
    assert e.value.parameter == "tle_line2"
    for bad in ("yesterday", "2026-13-01T00:00:00Z", "", "21/06/2026 12:00"):
        with pytest.raises(InvalidParameter) as e:
            make_orbit(L1, L2, bad)
        assert e.value.parameter == "epoch_utc"


def test_sgp4_error_raises_runtime_error_with_time():
    m = make_orbit(L1, L2, EPOCH)
    with pytest.raises(RuntimeError, match=r"SGP4 error 6 .*t = 259200000.0 s"):
        orbit_environment(m, 3000 * 86400.0)
