"""UR analytic inverse kinematics and closed-form forward kinematics against models.ur_dh (the twin's kinematics)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.params import InvalidParameter
from models.ur_dh import dh_forward_kinematics
from models.ur_ik import (as_arm_params, lab_arm, nearest_solution, point_kinematics, rpy_to_rotation,
                          singularity_measures, ur_fk, ur_ik, ur_kinematics, unwrap_near)

ARMS = ("ur5e", "ur10")


def _angle_diff(a, b) -> float:
    d = np.asarray(a) - np.asarray(b)
    return float(np.max(np.abs(np.arctan2(np.sin(d), np.cos(d)))))


@pytest.mark.parametrize("arm", ARMS)
def test_closed_form_fk_equals_dh_product(arm):
    k = lab_arm(arm)
    ap = as_arm_params(k)
    rng = np.random.default_rng(1)
    worst = max(np.abs(ur_fk(k, q) - dh_forward_kinematics(ap, q)).max()
                for q in rng.uniform(-2 * np.pi, 2 * np.pi, (300, 6)))
    assert worst < 1e-14


@pytest.mark.parametrize("arm", ARMS)
def test_every_branch_reproduces_the_pose_and_one_is_q(arm):
    """Random q: each of the 8 branches that exists gives the same flange pose to 1e-9 (dh_forward_kinematics);
    the original q is among them; for most poses all 8 exist (the rest: one shoulder side out of reach)."""
    k = lab_arm(arm)
    ap = as_arm_params(k)
    rng = np.random.default_rng(2)
    n, all8, worst_pose, worst_q = 400, 0, 0.0, 0.0
    for q in rng.uniform(-np.pi, np.pi, (n, 6)):
        T = dh_forward_kinematics(ap, q)
        sols = ur_ik(k, T)
        found = [s for s in sols if s is not None]
        assert len(found) >= 1
        all8 += len(found) == 8
        for s in found:
            worst_pose = max(worst_pose, float(np.abs(dh_forward_kinematics(ap, np.array(s)) - T).max()))
        worst_q = max(worst_q, min(_angle_diff(s, q) for s in found))
        if len(found) == 8:
            # 8 distinct configurations
            assert min(_angle_diff(a, b) for i, a in enumerate(found) for b in found[i + 1:]) > 1e-6
    assert worst_pose < 1e-9
    assert worst_q < 1e-9
    assert all8 >= 0.7 * n


@pytest.mark.parametrize("arm", ARMS)
def test_branch_signs_are_the_documented_ones(arm):
    """Branch 4 i1 + 2 i5 + i3: i5 = 0 has theta5 >= 0, i3 = 0 has theta3 >= 0."""
    k = lab_arm(arm)
    T = ur_fk(k, [0.3, -1.2, 1.4, -1.0, 1.1, 0.4])
    sols = ur_ik(k, T)
    for b, s in enumerate(sols):
        assert s is not None
        assert (s[4] >= 0) == ((b >> 1) & 1 == 0)
        assert (s[2] >= 0) == (b & 1 == 0)


def test_wrist_singularity_takes_the_given_q6():
    k = lab_arm("ur5e")
    q = [0.4, -1.0, 1.2, -0.5, 0.0, 0.9]  # theta5 = 0: axes 4 and 6 aligned, only q4 + q6 is determined
    T = ur_fk(k, q)
    sols = [s for s in ur_ik(k, T, q6_singular=0.9) if s is not None]
    assert sols
    for s in sols:
        assert np.abs(ur_fk(k, s) - T).max() < 1e-9
    assert min(_angle_diff(s, q) for s in sols) < 1e-9


def test_unreachable_pose_has_no_branch():
    k = lab_arm("ur5e")
    T = np.eye(4)
    T[:3, 3] = [1.5, 0.0, 0.3]  # beyond |a2| + |a3| + wrist = 1.05 m
    assert ur_ik(k, T) == [None] * 8


def test_nearest_solution_and_unwrapping_respect_the_range():
    k = lab_arm("ur5e")
    q = np.array([0.3, -1.2, 1.4, -1.0, 1.1, 0.4])
    shift = 2 * np.pi * np.array([0, 1, 0, 0, 0, -1])
    best, _ = nearest_solution(ur_ik(k, ur_fk(k, q)), q + shift + 0.01, k.q_min, k.q_max)
    assert np.allclose(best, q + shift, atol=1e-9)
    # a reference beyond +-2 pi: the angle stays inside the range (0.3 + 2 pi would exceed 2 pi)
    u = unwrap_near(q, q + 2 * np.pi * np.array([1, 0, 0, 0, 0, 0]), k.q_min, k.q_max)
    assert np.allclose(u, q, atol=1e-15)
    assert unwrap_near([3.0] * 6, [6.2] * 6, [-1.0] * 6, [1.0] * 6) is None


def test_point_kinematics_matches_finite_differences():
    """Velocity and acceleration of a flange-fixed point and the flange's angular rate, against central
    differences of the closed-form FK along q(t) = q0 + dq t + ddq t^2 / 2."""
    k = lab_arm("ur10")
    q0 = np.array([0.2, -1.1, 1.3, -1.7, -1.4, 0.3])
    dq = np.array([0.5, -0.3, 0.4, 0.7, -0.6, 0.9])
    ddq = np.array([1.0, 0.5, -0.8, 0.3, 0.6, -1.2])
    pF = np.array([0.01, -0.02, 0.34])
    p, v, a, w, dw = point_kinematics(k, q0, dq, ddq, pF)

    def frame(t):
        T = ur_fk(k, q0 + dq * t + 0.5 * ddq * t * t)
        return T[:3, 3] + T[:3, :3] @ pF, T[:3, :3]

    e = 1e-4
    (pm, Rm), (p0, R0), (pp, Rp) = frame(-e), frame(0.0), frame(e)
    assert np.abs(p - p0).max() < 1e-15
    assert np.abs(v - (pp - pm) / (2 * e)).max() < 1e-7
    assert np.abs(a - (pp - 2 * p0 + pm) / e ** 2).max() < 1e-4
    W = (Rp - Rm) / (2 * e) @ R0.T
    assert np.abs(w - np.array([W[2, 1], W[0, 2], W[1, 0]])).max() < 1e-7


def test_singularity_measures_vanish_at_the_singularities():
    k = lab_arm("ur5e")
    assert abs(singularity_measures(k, [0.1, -1.0, 0.0, -1.0, 1.0, 0.0])[1]) < 1e-15   # elbow stretched
    assert abs(singularity_measures(k, [0.1, -1.0, 1.0, -1.0, 0.0, 0.0])[2]) < 1e-15   # wrist
    # shoulder: the wrist point o5 on the cylinder r = d4 about the base axis merges the two theta1 branches
    T = ur_fk(k, [0.1, -1.0, 1.0, -1.0, 1.0, 0.0])
    sols = ur_ik(k, T)
    sh = [singularity_measures(k, s)[0] for s in sols if s is not None]
    assert min(sh) > 0


def test_rpy_is_rz_ry_rx():
    r, p, y = 0.3, -0.4, 1.1
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    assert np.abs(rpy_to_rotation([r, p, y]) - Rz @ Ry @ Rx).max() < 1e-15


def test_non_ur_structure_is_refused():
    k = lab_arm("ur5e")
    with pytest.raises(InvalidParameter) as e:
        ur_kinematics("x", k.d, k.a, [0.0] * 6)
    assert e.value.parameter == "alpha"
    with pytest.raises(InvalidParameter) as e:
        ur_kinematics("x", k.d, [0.1] + list(k.a[1:]), prefix="ur5e_")
    assert e.value.parameter == "ur5e_d"
