"""Rigid-body rotation: scalar-last quaternion algebra, Euler's equations and quaternion kinematics."""
from __future__ import annotations

import numpy as np

# Quaternions are scalar-last [x, y, z, w] (ARCHITECTURE.md); quat_A_B rotates B coordinates into A:
# v_A = R_A_B v_B with R_A_B = quaternion_to_rotation(quat_A_B).


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross is several times slower on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross over the last axis (3-vectors or (N, 3) rows) by numpy's own formula (a1 b2 - a2 b1, ...): the same
    numbers without np.cross's axis handling (~15 us less a call)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def quaternion_multiply(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Hamilton product q (x) p of scalar-last quaternions: quat_A_C = quat_A_B (x) quat_B_C."""
    x1, y1, z1, w1 = q
    x2, y2, z2, w2 = p
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 + y1 * w2 + z1 * x2 - x1 * z2,
                     w1 * z2 + z1 * w2 + x1 * y2 - y1 * x2,
                     w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion: quat_B_A from quat_A_B."""
    return np.array([-q[0], -q[1], -q[2], q[3]])


def quaternion_to_rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix R_A_B of a unit quaternion quat_A_B [x, y, z, w]."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion [x, y, z, w] (w >= 0) of a rotation matrix, by Shepperd's method."""
    tr = np.trace(R)
    d = np.array([R[0, 0], R[1, 1], R[2, 2], tr])
    i = int(np.argmax(d))
    if i == 3:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    else:
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    if q[3] < 0:
        q = -q
    return q / np.linalg.norm(q)


def quaternion_kinematics(q: np.ndarray, w_rel_B: np.ndarray) -> np.ndarray:
    """d/dt quat_A_B = 1/2 quat_A_B (x) [w, 0], with w the rate of B relative to A in B coordinates."""
    return 0.5 * quaternion_multiply(q, np.array([w_rel_B[0], w_rel_B[1], w_rel_B[2], 0.0]))


def euler_rigid_body_rates(I: np.ndarray, w: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """Euler's equations about principal axes: I dw/dt = tau - w x (I w), all in the body frame (rad/s^2)."""
    return (torque - cross(w, I * w)) / I


def rotational_kinetic_energy(I: np.ndarray, w: np.ndarray) -> float:
    """T = 1/2 w^T I w about principal axes (J)."""
    return 0.5 * float(w @ (I * w))


def axisymmetric_torque_free_rates(I_transverse: float, I_axial: float, w0: np.ndarray, t: float) -> np.ndarray:
    """Closed-form body rates of a torque-free body with I1 = I2 = I_transverse, I3 = I_axial (axis 3 symmetric).

    w3 is constant, (w1, w2) rotates at lambda = (I3 - I1)/I1 * w3:
    w1 = w1_0 cos(lambda t) - w2_0 sin(lambda t), w2 = w2_0 cos(lambda t) + w1_0 sin(lambda t).
    """
    lam = (I_axial - I_transverse) / I_transverse * w0[2]
    c, s = np.cos(lam * t), np.sin(lam * t)
    return np.array([w0[0] * c - w0[1] * s, w0[1] * c + w0[0] * s, w0[2]])
