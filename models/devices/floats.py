"""Small rotation and vector helpers on Python floats for the device models' per-step paths (numpy costs ~1 us a call)."""
from __future__ import annotations

import math
from typing import Sequence

from models.params import unit_quaternion

# Rotations are row tuples ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)); vectors are 3-tuples. Each function
# computes what its numpy counterpart in models.rigid_body / models.params does, equal to round-off (numpy may sum
# a product in another order or with fused multiply-adds; the values agree to a few 1e-16).

Rot = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
Vec = tuple[float, float, float]


def unit_quat(name: str, q: Sequence[float], min_norm: float = 1e-6) -> tuple[float, float, float, float]:
    """models.params.unit_quaternion on floats: q normalised; a bad one goes through the original for its error."""
    if len(q) == 4:
        x, y, z, w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if n >= min_norm and n < math.inf:  # NaN fails both
            return x / n, y / n, z / n, w / n
    return tuple(unit_quaternion(name, q, min_norm).tolist())  # raises InvalidParameter naming `name`


def quat_to_rot(q: Sequence[float]) -> Rot:
    """models.rigid_body.quaternion_to_rotation: R_A_B of a unit quaternion quat_A_B [x, y, z, w]."""
    x, y, z, w = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def rot_to_quat(R: Rot) -> tuple[float, float, float, float]:
    """models.rigid_body.rotation_to_quaternion: Shepperd's method, w >= 0, normalised (the same branch choice:
    the first largest of R00, R11, R22, trace)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    tr = r00 + r11 + r22
    i, m = 0, r00
    if r11 > m:
        i, m = 1, r11
    if r22 > m:
        i, m = 2, r22
    if tr > m:
        i = 3
    if i == 3:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s]
    else:
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i][i] - R[j][j] - R[k][k])
        q = [0.0, 0.0, 0.0, (R[k][j] - R[j][k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j][i] + R[i][j]) / s
        q[k] = (R[k][i] + R[i][k]) / s
    if q[3] < 0:
        q = [-q[0], -q[1], -q[2], -q[3]]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q[0] / n, q[1] / n, q[2] / n, q[3] / n


def rot_mul(A: Rot, B: Rot) -> Rot:
    """A B."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return ((a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21, a00 * b02 + a01 * b12 + a02 * b22),
            (a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21, a10 * b02 + a11 * b12 + a12 * b22),
            (a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21, a20 * b02 + a21 * b12 + a22 * b22))


def rot_vec(R: Rot, v: Sequence[float]) -> Vec:
    """R v."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    x, y, z = v
    return r00 * x + r01 * y + r02 * z, r10 * x + r11 * y + r12 * z, r20 * x + r21 * y + r22 * z


def rot_t_vec(R: Rot, v: Sequence[float]) -> Vec:
    """R^T v."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    x, y, z = v
    return r00 * x + r10 * y + r20 * z, r01 * x + r11 * y + r21 * z, r02 * x + r12 * y + r22 * z


def rot_t(R: Rot) -> Rot:
    """R^T."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    return (r00, r10, r20), (r01, r11, r21), (r02, r12, r22)


def cross(a: Sequence[float], b: Sequence[float]) -> Vec:
    """a x b."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def add(a: Sequence[float], b: Sequence[float]) -> Vec:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


def as_rot(M) -> Rot:
    """The upper-left 3x3 of a numpy matrix (or nested rows) as row tuples."""
    return tuple(tuple(float(M[i][j]) for j in range(3)) for i in range(3))


def as_vec(v) -> Vec:
    return float(v[0]), float(v[1]), float(v[2])


def all_finite(*vectors: Sequence[float]) -> bool:
    """Every value finite: a sum of finite values minus itself is 0 (NaN for NaN and inf); a sum that overflows
    is checked value by value."""
    t = 0.0
    for v in vectors:
        t += sum(v)
    if t - t == 0.0:
        return True
    return all(math.isfinite(x) for v in vectors for x in v)
