"""Universal Robots kinematics: closed-form forward and analytic inverse kinematics (8 branches), pose helpers."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from models.params import InvalidParameter, load_parameter_set, real_vector
from models.ur_dh import URArmParams

# Standard DH (models.ur_dh.dh_transform: Rz(theta) Tz(d) Tx(a) Rx(alpha)); the flange is DH frame 6 in the arm
# base frame (DH frame 0). The analytic inverse needs the UR structure: alpha = (pi/2, 0, 0, pi/2, -pi/2, 0),
# a1 = a4 = a5 = a6 = 0, d2 = d3 = 0; joints 2, 3, 4 then have parallel axes and the closed form of Hawkins
# ("Analytic inverse kinematics for the Universal Robots UR-5/UR-10 arms", 2013) holds. Derivation in the
# docstring of ur_ik.
UR_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
TWO_PI = 2.0 * math.pi
LAB_ARMS_FILE = "lab_arms.json"


@dataclass(frozen=True)
class URKinematics:
    """A UR arm's DH table (m, rad) and joint limits (rad, rad/s, rad/s^2); checked by ur_kinematics()."""

    name: str
    d: tuple[float, ...]
    a: tuple[float, ...]
    alpha: tuple[float, ...]
    q_min: tuple[float, ...] = (-TWO_PI,) * 6
    q_max: tuple[float, ...] = (TWO_PI,) * 6
    dq_max: tuple[float, ...] = (math.pi,) * 6
    ddq_max: tuple[float, ...] = (10.0,) * 6


def ur_kinematics(name: str, d: Any, a: Any, alpha: Any = UR_ALPHA, q_min: Any = (-TWO_PI,) * 6,
                  q_max: Any = (TWO_PI,) * 6, dq_max: Any = (math.pi,) * 6, ddq_max: Any = (10.0,) * 6,
                  prefix: str = "") -> URKinematics:
    """Check a DH table for the UR structure and limits for consistency; InvalidParameter names `prefix`+field."""
    d_ = real_vector(prefix + "d", d, 6)
    a_ = real_vector(prefix + "a", a, 6)
    al = real_vector(prefix + "alpha", alpha, 6)
    if np.max(np.abs(al - np.array(UR_ALPHA))) > 1e-9:
        raise InvalidParameter(prefix + "alpha", f"the analytic UR inverse needs alpha = (pi/2, 0, 0, pi/2, -pi/2, 0), "
                                                 f"got {al.tolist()}")
    if abs(a_[0]) + abs(a_[3]) + abs(a_[4]) + abs(a_[5]) > 0.0 or abs(d_[1]) + abs(d_[2]) > 0.0:
        raise InvalidParameter(prefix + "d", "the UR structure needs a1 = a4 = a5 = a6 = 0 and d2 = d3 = 0")
    if a_[1] == 0.0 or a_[2] == 0.0:
        raise InvalidParameter(prefix + "a", f"a2 and a3 must be non-zero, got {a_.tolist()}")
    if d_[5] == 0.0 or d_[3] <= 0.0:
        raise InvalidParameter(prefix + "d", f"d4 must be > 0 and d6 non-zero, got {d_.tolist()}")
    lo = real_vector(prefix + "q_min", q_min, 6)
    hi = real_vector(prefix + "q_max", q_max, 6)
    if np.any(lo >= hi):
        raise InvalidParameter(prefix + "q_max", f"q_max must exceed q_min joint by joint: {lo.tolist()} / {hi.tolist()}")
    v = real_vector(prefix + "dq_max", dq_max, 6)
    acc = real_vector(prefix + "ddq_max", ddq_max, 6)
    if np.any(v <= 0.0):
        raise InvalidParameter(prefix + "dq_max", f"joint speed limits must be > 0, got {v.tolist()}")
    if np.any(acc <= 0.0):
        raise InvalidParameter(prefix + "ddq_max", f"joint acceleration limits must be > 0, got {acc.tolist()}")
    t = lambda x: tuple(float(e) for e in x)  # noqa: E731
    return URKinematics(name, t(d_), t(a_), t(al), t(lo), t(hi), t(v), t(acc))


def lab_arm(name: str) -> URKinematics:
    """The lab's 'ur5e' or 'ur10' from models/data/lab_arms.json (DH and limits)."""
    s = load_parameter_set(LAB_ARMS_FILE)[name]
    return ur_kinematics(name, s["d"]["value"], s["a"]["value"], s["alpha"]["value"], s["q_min"]["value"],
                         s["q_max"]["value"], s["dq_max"]["value"], s["ddq_max"]["value"])


def as_arm_params(kin: URKinematics) -> URArmParams:
    """The same DH table as models.ur_dh.URArmParams (zero inertia), for dh_forward_kinematics."""
    z = (0.0, 0.0, 0.0)
    return URArmParams(kin.d, kin.a, kin.alpha, (0.0,) * 6, (z,) * 6, (z,) * 6)


# ---------------------------------------------------------------------------------------------------- forward

def ur_frames(kin: URKinematics, q: Sequence[float]) -> tuple[list, list, list]:
    """Origins o_0..o_6 and axes (x_i, z_i) of the DH frames 0..6 in the base frame, closed form (tuples).

    Frame 1: x1 = (c1, s1, 0), y1 = (0, 0, 1), z1 = (s1, -c1, 0), o1 = (0, 0, d1). Joints 2-4 turn about z1:
    x4 = c234 x1 + s234 y1, z4 = s234 x1 - c234 y1, y4 = z1; o3 = o1 + a2 (c2 x1 + s2 y1) + a3 (c23 x1 + s23 y1),
    o4 = o3 + d4 z1, o5 = o4 + d5 z4; x5 = c5 x4 + s5 z1, y5 = -z4, z5 = -s5 x4 + c5 z1; o6 = o5 + d6 z5;
    x6 = c6 x5 + s6 y5, y6 = -s6 x5 + c6 y5, z6 = z5.
    """
    d1, _, _, d4, d5, d6 = kin.d
    a2, a3 = kin.a[1], kin.a[2]
    q1, q2, q3, q4, q5, q6 = q
    c1, s1 = math.cos(q1), math.sin(q1)
    c2, s2 = math.cos(q2), math.sin(q2)
    q23 = q2 + q3
    c23, s23 = math.cos(q23), math.sin(q23)
    q234 = q23 + q4
    c234, s234 = math.cos(q234), math.sin(q234)
    c5, s5 = math.cos(q5), math.sin(q5)
    c6, s6 = math.cos(q6), math.sin(q6)
    x1 = (c1, s1, 0.0)
    z1 = (s1, -c1, 0.0)
    o1 = (0.0, 0.0, d1)
    u2 = a2 * c2
    o2 = (u2 * c1, u2 * s1, d1 + a2 * s2)
    u3 = u2 + a3 * c23
    o3 = (u3 * c1, u3 * s1, d1 + a2 * s2 + a3 * s23)
    o4 = (o3[0] + d4 * z1[0], o3[1] + d4 * z1[1], o3[2])
    x4 = (c234 * c1, c234 * s1, s234)
    z4 = (s234 * c1, s234 * s1, -c234)
    o5 = (o4[0] + d5 * z4[0], o4[1] + d5 * z4[1], o4[2] + d5 * z4[2])
    x5 = (c5 * x4[0] + s5 * z1[0], c5 * x4[1] + s5 * z1[1], c5 * x4[2])
    y5 = (-z4[0], -z4[1], -z4[2])
    z5 = (-s5 * x4[0] + c5 * z1[0], -s5 * x4[1] + c5 * z1[1], -s5 * x4[2])
    o6 = (o5[0] + d6 * z5[0], o5[1] + d6 * z5[1], o5[2] + d6 * z5[2])
    x6 = (c6 * x5[0] + s6 * y5[0], c6 * x5[1] + s6 * y5[1], c6 * x5[2] + s6 * y5[2])
    z0 = (0.0, 0.0, 1.0)
    x2 = (c2 * c1, c2 * s1, s2)
    x3 = (c23 * c1, c23 * s1, s23)
    origins = [(0.0, 0.0, 0.0), o1, o2, o3, o4, o5, o6]
    xs = [(1.0, 0.0, 0.0), x1, x2, x3, x4, x5, x6]
    zs = [z0, z1, z1, z1, z4, z5, z5]
    return origins, xs, zs


def wrist_point_xy(kin: URKinematics, q: Sequence[float]) -> tuple[float, float]:
    """(x, y) of the wrist point o5 in the base frame: ur_frames(kin, q)[0][5][:2] by the same expressions,
    without the other frames (for the lab mapping's shoulder-singularity cost)."""
    d4, d5 = kin.d[3], kin.d[4]
    a2, a3 = kin.a[1], kin.a[2]
    q1, q2, q3, q4 = q[0], q[1], q[2], q[3]
    c1, s1 = math.cos(q1), math.sin(q1)
    c2 = math.cos(q2)
    q23 = q2 + q3
    c23 = math.cos(q23)
    s234 = math.sin(q23 + q4)
    u3 = a2 * c2 + a3 * c23
    o4x, o4y = u3 * c1 + d4 * s1, u3 * s1 + d4 * -c1
    return o4x + d5 * (s234 * c1), o4y + d5 * (s234 * s1)


def ur_fk(kin: URKinematics, q: Sequence[float]) -> np.ndarray:
    """Flange pose (DH frame 6) in the arm base frame, 4x4; equals ur_dh.dh_forward_kinematics (tested, 1e-15)."""
    o, x, z = ur_frames(kin, q)
    x6, z6, o6 = x[6], z[6], o[6]
    y6 = (z6[1] * x6[2] - z6[2] * x6[1], z6[2] * x6[0] - z6[0] * x6[2], z6[0] * x6[1] - z6[1] * x6[0])
    return np.array([[x6[0], y6[0], z6[0], o6[0]],
                     [x6[1], y6[1], z6[1], o6[1]],
                     [x6[2], y6[2], z6[2], o6[2]],
                     [0.0, 0.0, 0.0, 1.0]])


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def flange_kinematics(kin: URKinematics, q: Sequence[float], dq: Sequence[float],
                      ddq: Sequence[float]) -> tuple[tuple, tuple, tuple, tuple, tuple]:
    """(frames, v, a, w, dw): the DH frames (ur_frames) and the flange origin's velocity and acceleration with the
    flange's angular velocity and acceleration, in the base frame (fixed base). Forward recursion over the links:
    w_i = w_{i-1} + dq_i z_{i-1}, dw_i = dw_{i-1} + ddq_i z_{i-1} + dq_i w_{i-1} x z_{i-1},
    v_{o_i} = v_{o_{i-1}} + w_i x r, a_{o_i} = a_{o_{i-1}} + dw_i x r + w_i x (w_i x r), r = o_i - o_{i-1}."""
    frames = ur_frames(kin, q)
    o, _, zs = frames
    # the recursion with the cross products written out (the same expressions as _cross, in the same order)
    w0 = w1 = w2 = dw0 = dw1 = dw2 = v0 = v1 = v2 = a0 = a1 = a2 = 0.0
    for i in range(6):
        z0, z1, z2 = zs[i]
        qd, qdd = dq[i], ddq[i]
        dw0, dw1, dw2 = (dw0 + qdd * z0 + qd * (w1 * z2 - w2 * z1), dw1 + qdd * z1 + qd * (w2 * z0 - w0 * z2),
                         dw2 + qdd * z2 + qd * (w0 * z1 - w1 * z0))
        w0, w1, w2 = w0 + qd * z0, w1 + qd * z1, w2 + qd * z2
        oa, ob = o[i], o[i + 1]
        r0, r1, r2 = ob[0] - oa[0], ob[1] - oa[1], ob[2] - oa[2]
        wr0, wr1, wr2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
        v0, v1, v2 = v0 + wr0, v1 + wr1, v2 + wr2
        a0, a1, a2 = (a0 + (dw1 * r2 - dw2 * r1) + (w1 * wr2 - w2 * wr1),
                      a1 + (dw2 * r0 - dw0 * r2) + (w2 * wr0 - w0 * wr2),
                      a2 + (dw0 * r1 - dw1 * r0) + (w0 * wr1 - w1 * wr0))
    return frames, (v0, v1, v2), (a0, a1, a2), (w0, w1, w2), (dw0, dw1, dw2)


def _flange_kinematics_reference(kin: URKinematics, q: Sequence[float], dq: Sequence[float],
                                 ddq: Sequence[float]) -> tuple[tuple, tuple, tuple, tuple, tuple]:
    """flange_kinematics as first written (with _cross); the written-out form is tested against it bit for bit."""
    frames = ur_frames(kin, q)
    o, _, zs = frames
    w = dw = v = a = (0.0, 0.0, 0.0)
    for i in range(6):
        z = zs[i]
        wz = _cross(w, z)
        dw = (dw[0] + ddq[i] * z[0] + dq[i] * wz[0], dw[1] + ddq[i] * z[1] + dq[i] * wz[1],
              dw[2] + ddq[i] * z[2] + dq[i] * wz[2])
        w = (w[0] + dq[i] * z[0], w[1] + dq[i] * z[1], w[2] + dq[i] * z[2])
        r = (o[i + 1][0] - o[i][0], o[i + 1][1] - o[i][1], o[i + 1][2] - o[i][2])
        wr = _cross(w, r)
        v = (v[0] + wr[0], v[1] + wr[1], v[2] + wr[2])
        c1, c2 = _cross(dw, r), _cross(w, wr)
        a = (a[0] + c1[0] + c2[0], a[1] + c1[1] + c2[1], a[2] + c1[2] + c2[2])
    return frames, v, a, w, dw


def rigid_point(v, a, w, dw, r) -> tuple[tuple, tuple]:
    """Velocity and acceleration of the point r away from a point with (v, a) on a body turning at (w, dw)."""
    wr = _cross(w, r)
    c1, c2 = _cross(dw, r), _cross(w, wr)
    return ((v[0] + wr[0], v[1] + wr[1], v[2] + wr[2]),
            (a[0] + c1[0] + c2[0], a[1] + c1[1] + c2[1], a[2] + c1[2] + c2[2]))


def point_kinematics(kin: URKinematics, q: Sequence[float], dq: Sequence[float], ddq: Sequence[float],
                     p_F: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                    np.ndarray]:
    """Position, velocity, acceleration of a point fixed on the flange (p_F in flange axes), with the flange's
    angular velocity and acceleration, all in the base frame (fixed base); see flange_kinematics."""
    (o, xs, zs), v, a, w, dw = flange_kinematics(kin, q, dq, ddq)
    x6, z6 = xs[6], zs[6]
    y6 = _cross(z6, x6)
    r = tuple(x6[k] * p_F[0] + y6[k] * p_F[1] + z6[k] * p_F[2] for k in range(3))
    vp, ap = rigid_point(v, a, w, dw, r)
    return (np.array([o[6][k] + r[k] for k in range(3)]), np.array(vp), np.array(ap), np.array(w), np.array(dw))


# ---------------------------------------------------------------------------------------------------- inverse

def _acos(x: float) -> float | None:
    """acos of x, tolerating round-off just beyond +-1; None when x is truly out of range."""
    if x > 1.0:
        return 0.0 if x < 1.0 + 1e-10 else None
    if x < -1.0:
        return math.pi if x > -1.0 - 1e-10 else None
    return math.acos(x)


def ur_ik(kin: URKinematics, T: Any, q6_singular: float = 0.0) -> list[tuple[float, ...] | None]:
    """All 8 inverse-kinematics branches of a flange pose T (4x4, in the arm base frame); None where a branch
    does not reach. Branch b = 4 i1 + 2 i5 + i3 picks the sign of the acos in theta1 (shoulder), theta5 (wrist)
    and theta3 (elbow): theta1 = phi + pi/2 +- acos(d4 / r) from z1 . o5 = d4 (o5 = p - d6 z6, r = |o5_xy|);
    cos theta5 = (z1 . p - d4) / d6; theta6 from z1 . x6 = c6 s5, z1 . y6 = -s6 s5 (theta6 = q6_singular when
    s5 ~ 0, the wrist singularity); then frame 4 from x5 = c6 n - s6 o, y5 = s6 n + c6 o, x4 = c5 x5 - s5 z6,
    o4 = o5 + d5 y5, seen in frame 1 as (X, Y): cos theta3 = (X^2 + Y^2 - a2^2 - a3^2) / (2 a2 a3),
    theta2 = atan2(Y, X) - atan2(a3 s3, a2 + a3 c3), theta4 = atan2(x4 . y1, x4 . x1) - theta2 - theta3.
    Angles are wrapped to (-pi, pi]."""
    if isinstance(T, np.ndarray):
        T = T.tolist()
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz) = T[0], T[1], T[2]
    d1, _, _, d4, d5, d6 = kin.d
    a2, a3 = kin.a[1], kin.a[2]
    out: list[tuple[float, ...] | None] = [None] * 8
    p5x, p5y, p5z = px - d6 * ax, py - d6 * ay, pz - d6 * az
    r2 = p5x * p5x + p5y * p5y
    if r2 < d4 * d4 * (1.0 - 1e-12) or r2 == 0.0:
        return out
    phi = math.atan2(p5y, p5x)
    g = _acos(d4 / math.sqrt(r2))
    if g is None:
        return out
    for i1, sgn1 in ((0, 1.0), (1, -1.0)):
        t1 = phi + 0.5 * math.pi + sgn1 * g
        c1, s1 = math.cos(t1), math.sin(t1)
        w1 = _wrap(t1)
        h5 = _acos((px * s1 - py * c1 - d4) / d6)
        if h5 is None:
            continue
        zn = nx * s1 - ny * c1
        zo = ox * s1 - oy * c1
        for i5, sgn5 in ((0, 1.0), (1, -1.0)):
            t5 = sgn5 * h5
            c5, s5 = math.cos(t5), math.sin(t5)
            if abs(s5) < 1e-10:
                t6 = q6_singular
            else:
                t6 = math.atan2(-zo / s5, zn / s5)
            c6, s6 = math.cos(t6), math.sin(t6)
            x5 = (c6 * nx - s6 * ox, c6 * ny - s6 * oy, c6 * nz - s6 * oz)
            y5 = (s6 * nx + c6 * ox, s6 * ny + c6 * oy, s6 * nz + c6 * oz)
            x4 = (c5 * x5[0] - s5 * ax, c5 * x5[1] - s5 * ay, c5 * x5[2] - s5 * az)
            o4x, o4y, o4z = p5x + d5 * y5[0], p5y + d5 * y5[1], p5z + d5 * y5[2]
            X = c1 * o4x + s1 * o4y
            Y = o4z - d1
            h3 = _acos((X * X + Y * Y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3))
            if h3 is None:
                continue
            t234 = math.atan2(x4[2], c1 * x4[0] + s1 * x4[1])
            for i3, sgn3 in ((0, 1.0), (1, -1.0)):
                t3 = sgn3 * h3
                t2 = math.atan2(Y, X) - math.atan2(a3 * math.sin(t3), a2 + a3 * math.cos(t3))
                t4 = t234 - t2 - t3
                # t3, t5 (acos) and t6 (atan2) lie in [-pi, pi] already
                out[4 * i1 + 2 * i5 + i3] = (w1, _wrap(t2), t3, _wrap(t4), t5, t6)
    return out


def _wrap(x: float) -> float:
    """x wrapped to (-pi, pi]."""
    if -math.pi < x <= math.pi:
        return x
    y = math.fmod(x + math.pi, TWO_PI)
    if y <= 0.0:
        y += TWO_PI
    return y - math.pi


def unwrap_near(sol: Sequence[float], q_ref: Sequence[float], q_min: Sequence[float],
                q_max: Sequence[float]) -> tuple[float, ...] | None:
    """Each angle shifted by a multiple of 2 pi to lie nearest q_ref within [q_min, q_max]; None if one cannot."""
    out = []
    for x, r, lo, hi in zip(sol, q_ref, q_min, q_max):
        y = x + TWO_PI * round((r - x) / TWO_PI)
        if y > hi:
            y -= TWO_PI
        if y < lo:
            y += TWO_PI
        if y > hi or y < lo:
            return None
        out.append(y)
    return tuple(out)


def nearest_solution(solutions: Sequence[tuple[float, ...] | None], q_ref: Sequence[float],
                     q_min: Sequence[float], q_max: Sequence[float],
                     weights: Sequence[float] = (1.0,) * 6) -> tuple[tuple[float, ...] | None, int]:
    """The branch (unwrapped within the joint range) nearest q_ref in the weighted squared distance, and its index;
    (None, -1) when no branch reaches within the range."""
    best, best_i, best_d = None, -1, math.inf
    for i, sol in enumerate(solutions):
        if sol is None:
            continue
        u = []
        dist = 0.0
        for x, r, lo, hi, w in zip(sol, q_ref, q_min, q_max, weights):
            y = x + TWO_PI * round((r - x) / TWO_PI)
            if y > hi:
                y -= TWO_PI
            if y < lo:
                y += TWO_PI
            if y > hi or y < lo:
                dist = math.inf
                break
            dist += w * (y - r) * (y - r)
            if dist >= best_d:
                break
            u.append(y)
        if dist < best_d:
            best, best_i, best_d = tuple(u), i, dist
    return best, best_i


def _unwrap_one(x: float, r: float, lo: float, hi: float) -> float | None:
    """One angle of unwrap_near / nearest_solution: shifted by 2 pi multiples nearest r within [lo, hi], or None."""
    y = x + TWO_PI * round((r - x) / TWO_PI)
    if y > hi:
        y -= TWO_PI
    if y < lo:
        y += TWO_PI
    if y > hi or y < lo:
        return None
    return y


def ur_ik_nearest(kin: URKinematics, T: Any, q_ref: Sequence[float], q_min: Sequence[float],
                  q_max: Sequence[float], weights: Sequence[float] = (1.0,) * 6,
                  q6_singular: float = 0.0) -> tuple[tuple[float, ...] | None, int]:
    """nearest_solution(ur_ik(kin, T, q6_singular), q_ref, q_min, q_max, weights), the same floats and branch index,
    without solving the branches that cannot be the nearest.

    The branches form a tree: theta1 (i1), then theta5 and theta6 (i5), then theta3 (i3), then theta2 and theta4.
    Every quantity is computed with ur_ik's expressions. The weighted distance of a branch adds one non-negative term
    per joint; the sum over the joints known so far, added in joint order, is a lower bound of the branch's distance
    as nearest_solution adds it (rounding is monotonic), so a subtree whose bound exceeds the best distance found is
    skipped. Children are visited nearest first; the best is kept by (distance, branch index), as nearest_solution
    keeps the first of equal distances."""
    if isinstance(T, np.ndarray):
        T = T.tolist()
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz) = T[0], T[1], T[2]
    d1, _, _, d4, d5, d6 = kin.d
    a2, a3 = kin.a[1], kin.a[2]
    r1, r2_, r3, r4, r5, r6 = q_ref
    w1_, w2_, w3_, w4_, w5_, w6_ = weights
    best, best_i, best_d = None, -1, math.inf
    p5x, p5y, p5z = px - d6 * ax, py - d6 * ay, pz - d6 * az
    rr = p5x * p5x + p5y * p5y
    if rr < d4 * d4 * (1.0 - 1e-12) or rr == 0.0:
        return best, best_i
    phi = math.atan2(p5y, p5x)
    g = _acos(d4 / math.sqrt(rr))
    if g is None:
        return best, best_i
    level1 = []
    for i1, sgn1 in ((0, 1.0), (1, -1.0)):
        t1 = phi + 0.5 * math.pi + sgn1 * g
        y1 = _unwrap_one(_wrap(t1), r1, q_min[0], q_max[0])
        if y1 is not None:
            level1.append((w1_ * (y1 - r1) * (y1 - r1), i1, t1, y1))
    level1.sort()
    for e1, i1, t1, y1 in level1:
        if e1 > best_d:
            continue
        c1, s1 = math.cos(t1), math.sin(t1)
        h5 = _acos((px * s1 - py * c1 - d4) / d6)
        if h5 is None:
            continue
        zn = nx * s1 - ny * c1
        zo = ox * s1 - oy * c1
        level2 = []
        for i5, sgn5 in ((0, 1.0), (1, -1.0)):
            t5 = sgn5 * h5
            y5 = _unwrap_one(t5, r5, q_min[4], q_max[4])
            if y5 is not None:
                e5 = w5_ * (y5 - r5) * (y5 - r5)
                level2.append((e1 + e5, i5, t5, y5, e5))
        level2.sort()
        for lb2, i5, t5, y5, e5 in level2:
            if lb2 > best_d:
                continue
            c5, s5 = math.cos(t5), math.sin(t5)
            if abs(s5) < 1e-10:
                t6 = q6_singular
            else:
                t6 = math.atan2(-zo / s5, zn / s5)
            y6 = _unwrap_one(t6, r6, q_min[5], q_max[5])
            if y6 is None:
                continue
            e6 = w6_ * (y6 - r6) * (y6 - r6)
            if lb2 + e6 > best_d:
                continue
            c6, s6 = math.cos(t6), math.sin(t6)
            x5 = (c6 * nx - s6 * ox, c6 * ny - s6 * oy, c6 * nz - s6 * oz)
            y5v = (s6 * nx + c6 * ox, s6 * ny + c6 * oy, s6 * nz + c6 * oz)
            x4 = (c5 * x5[0] - s5 * ax, c5 * x5[1] - s5 * ay, c5 * x5[2] - s5 * az)
            o4x, o4y, o4z = p5x + d5 * y5v[0], p5y + d5 * y5v[1], p5z + d5 * y5v[2]
            X = c1 * o4x + s1 * o4y
            Y = o4z - d1
            h3 = _acos((X * X + Y * Y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3))
            if h3 is None:
                continue
            t234 = math.atan2(x4[2], c1 * x4[0] + s1 * x4[1])
            level3 = []
            for i3, sgn3 in ((0, 1.0), (1, -1.0)):
                t3 = sgn3 * h3
                y3 = _unwrap_one(t3, r3, q_min[2], q_max[2])
                if y3 is not None:
                    e3 = w3_ * (y3 - r3) * (y3 - r3)
                    level3.append((e1 + e3 + e5 + e6, i3, t3, y3, e3))
            level3.sort()
            for lb3, i3, t3, y3, e3 in level3:
                if lb3 > best_d:
                    continue
                t2 = math.atan2(Y, X) - math.atan2(a3 * math.sin(t3), a2 + a3 * math.cos(t3))
                t4 = t234 - t2 - t3
                y2 = _unwrap_one(_wrap(t2), r2_, q_min[1], q_max[1])
                if y2 is None:
                    continue
                y4 = _unwrap_one(_wrap(t4), r4, q_min[3], q_max[3])
                if y4 is None:
                    continue
                d = e1 + w2_ * (y2 - r2_) * (y2 - r2_) + e3 + w4_ * (y4 - r4) * (y4 - r4) + e5 + e6
                i = 4 * i1 + 2 * i5 + i3
                if d < best_d or (d == best_d and i < best_i):
                    best, best_i, best_d = (y1, y2, y3, y4, y5, y6), i, d
    return best, best_i


def singularity_measures(kin: URKinematics, q: Sequence[float]) -> tuple[float, float, float]:
    """(shoulder, elbow, wrist), each 0 at its singularity: shoulder (r^2 - d4^2) / (|a2| + |a3|)^2 with r the
    distance of the wrist point o5 from the base z axis (both theta1 branches merge at r = d4); elbow sin theta3
    (arm stretched or folded); wrist sin theta5 (axes 4 and 6 aligned)."""
    o, _, _ = ur_frames(kin, q)
    o5 = o[5]
    reach = abs(kin.a[1]) + abs(kin.a[2])
    shoulder = (o5[0] * o5[0] + o5[1] * o5[1] - kin.d[3] ** 2) / (reach * reach)
    return shoulder, math.sin(q[2]), math.sin(q[4])


# ---------------------------------------------------------------------------------------------------- poses

def rpy_to_rotation(rpy: Sequence[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (fixed axes x, y, z: the URDF convention used by lab_layout.json)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def pose(R: Any, p: Any) -> np.ndarray:
    """4x4 homogeneous transform from a rotation and a translation."""
    T = np.zeros((4, 4))  # np.eye(4) costs several times more
    T[:3, :3] = R
    T[:3, 3] = p
    T[3, 3] = 1.0
    return T


def pose_from_xyzrpy(v: Sequence[float]) -> np.ndarray:
    """4x4 transform of [x, y, z, roll, pitch, yaw] (lab_layout.json placements)."""
    return pose(rpy_to_rotation(v[3:6]), v[0:3])


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    R = T[:3, :3]
    out = np.zeros((4, 4))
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    out[3, 3] = 1.0
    return out


def translation_z(dz: float) -> np.ndarray:
    """Tz(dz), 4x4."""
    T = np.zeros((4, 4))
    T[0, 0] = T[1, 1] = T[2, 2] = T[3, 3] = 1.0
    T[2, 3] = dz
    return T

