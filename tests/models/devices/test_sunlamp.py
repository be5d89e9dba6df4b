"""SunLamp: lamp pose for achievable directions, unachievable ones flagged, zero intensity in eclipse."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.devices.sunlamp import make_sunlamp, sunlamp_outputs
from models.params import InvalidParameter
from models.rigid_body import quaternion_to_rotation, rotation_to_quaternion

P_M = np.array([3.0, 0.82, 1.0])  # the default mock-up place (lab mapping)
Q_ID = [0.0, 0.0, 0.0, 1.0]


def _lamp(s_H, shadow=0.0, quat_H_T=Q_ID, quat_L_M=Q_ID, p_m=P_M, **params):
    return sunlamp_outputs(make_sunlamp(params), s_H, shadow, quat_H_T, p_m, quat_L_M)


def _rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return rotation_to_quaternion(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


@pytest.mark.parametrize("s_H,p_lamp,D", [
    ([1.0, 0.0, 0.0], [5.5, 0.82, 1.0], 2.5),       # along the rail: the nominal distance
    ([0.0, -1.0, 0.0], [3.0, -1.68, 1.0], 2.5),     # across the rail: beyond its keep-out (y < -0.8)
    ([0.0, 1.0, 0.0], [3.0, 3.1, 1.0], 2.28),       # towards the UR10: past its keep-out, stopped by the curtain
    ([0.0, 0.0, 1.0], [3.0, 0.82, 2.8], 1.8),       # from above: the stand's top, 2.8 m
])
def test_achievable_directions_give_the_lamp_pose_and_intensity(s_H, p_lamp, D):
    out = _lamp(s_H)
    assert out["achievable"] and out["direction_error"] == 0.0
    assert np.abs(out["p_L_lamp"] - p_lamp).max() < 1e-12
    assert out["lamp_distance"] == pytest.approx(D, abs=1e-12)
    assert out["intensity"] == pytest.approx((D / 4.0) ** 2, abs=1e-12)
    z_lamp = quaternion_to_rotation(out["quat_L_lamp"])[:, 2]
    assert np.abs(z_lamp + np.asarray(s_H)).max() < 1e-12  # pointing at the mock-up, against the light direction


def test_sun_from_below_is_not_achievable_and_the_nearest_direction_is_taken():
    """Below the mock-up (1 m high) the lamp would stand under the floor; at distance >= 1.5 m and height >= 0.3 m
    the steepest admissible direction is acos(0.7 / 1.5) = 62.2 deg off the vertical (0.5 deg search steps)."""
    out = _lamp([0.0, 0.0, -1.0])
    assert not out["achievable"]
    best = math.acos(0.7 / 1.5)
    assert best <= out["direction_error"] <= best + math.radians(0.6)
    p = out["p_L_lamp"]
    assert p[2] >= 0.3 - 1e-12 and out["lamp_distance"] >= 1.5 - 1e-12
    assert not (-0.6 < p[0] < 6.6 and -0.8 < p[1] < 0.8) and not (2.4 < p[0] < 3.6 and 0.9 < p[1] < 2.1)
    assert np.linalg.norm(p - P_M) == pytest.approx(out["lamp_distance"], abs=1e-12)


def test_keep_out_and_curtain_can_make_a_direction_unachievable():
    """Steeply down towards the rail: every admissible distance lands in the rail keep-out or below 0.3 m."""
    s = np.array([0.0, -1.0, -0.7])
    out = _lamp(s / np.linalg.norm(s))
    assert not out["achievable"] and out["direction_error"] > 0.0


def test_intensity_is_zero_in_eclipse_and_scales_in_penumbra():
    assert _lamp([1.0, 0.0, 0.0], shadow=1.0)["intensity"] == 0.0
    assert _lamp([1.0, 0.0, 0.0], shadow=0.25)["intensity"] == pytest.approx(0.75 * 0.390625, abs=1e-15)
    assert _lamp([1.0, 0.0, 0.0], shadow=1.0)["achievable"]  # the geometry still holds


def test_the_direction_is_relative_to_the_target():
    """Target turned 90 deg about z_H, mock-up not (yet): the Sun along x_H comes from -y_T, so from -y_L in the lab;
    with the mock-up turned the same way it comes from x_L again."""
    out = _lamp([1.0, 0.0, 0.0], quat_H_T=_rz(math.pi / 2))
    assert np.abs(out["s_L"] - [0.0, -1.0, 0.0]).max() < 1e-12
    assert np.abs(out["p_L_lamp"] - [3.0, -1.68, 1.0]).max() < 1e-12
    out = _lamp([1.0, 0.0, 0.0], quat_H_T=_rz(math.pi / 2), quat_L_M=_rz(math.pi / 2))
    assert np.abs(out["s_L"] - [1.0, 0.0, 0.0]).max() < 1e-12


@pytest.mark.parametrize("params,name", [({"distance_min": 5.0}, "distance_nominal"),
                                         ({"height_max": 0.1}, "height_max"),
                                         ({"rail_keepout": [1.0, 0.0, 0.0, 1.0]}, "rail_keepout")])
def test_bad_parameters_are_refused(params, name):
    with pytest.raises(InvalidParameter) as e:
        make_sunlamp(params)
    assert e.value.parameter == name
