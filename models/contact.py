"""Gripper-fixture contact: penalty contact of the RG2 fingers and palm with the grasp bar, then a friction-limited grasp.

Frames: the TCP E sits at the finger-tip centre, z_E is the approach direction (out of the gripper), the fingers close
along y_E and their pads span z_E in [-finger_depth, 0]. The bar lies along x_G through the fixture point G.
Wrenches are [force, torque] in H; the wrench on the fixture is taken about G, the one on the gripper about E, and the
two are equal and opposite (same force line), so the contact creates no momentum.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
import pinocchio as pin

from models.params import from_mapping, load_parameter_set, positive, values
from models.rigid_body import cross, quaternion_to_rotation


@dataclass(frozen=True)
class ContactParams:
    bar_radius: float         # m
    bar_half_length: float    # m
    finger_depth: float       # m
    finger_half_width: float  # m
    finger_thickness: float   # m
    grasp_depth: float        # m
    k_pen: float              # N/m
    d_pen: float              # N s/m
    k_lin: float              # N/m
    d_lin: float              # N s/m
    k_rot: float              # N m/rad
    d_rot: float              # N m s/rad
    mu: float                 # 1
    friction_radius: float    # m


def load_contact(overrides: Mapping[str, Any] | None = None) -> ContactParams:
    """Contact parameters from models/data/contact.json with overrides, all checked positive."""
    v = values(load_parameter_set("contact.json"))
    v.update({k: float(x) for k, x in (overrides or {}).items()})
    p = from_mapping(ContactParams, v)
    for name in ContactParams.__dataclass_fields__:
        positive(name, getattr(p, name))
    return p


def grasp_pose_G_E(p: ContactParams) -> tuple[np.ndarray, np.ndarray]:
    """The TCP pose in the fixture frame when grasped: z_E = -z_G (approach against the outward normal), x_E = x_G,
    the bar at depth grasp_depth between the pads. Returns (p_G_E, R_G_E)."""
    R = np.diag([1.0, -1.0, -1.0])
    return R @ np.array([0.0, 0.0, p.grasp_depth]), R


@dataclass
class ContactState:
    engaged: bool = False
    rest_p_E_G: np.ndarray = field(default_factory=lambda: np.zeros(3))   # coupling rest pose of G in E (E axes)
    rest_R_E_G: np.ndarray = field(default_factory=lambda: np.eye(3))
    dissipated: float = 0.0   # J, damping and slip since t0 (work_in - stored)
    stored: float = 0.0       # J, potential energy in the springs now
    work_in: float = 0.0      # J, work done on the contact by the relative motion since t0
    slipping: bool = False


@dataclass(frozen=True)
class ContactInputs:
    p_H_E: np.ndarray
    R_H_E: np.ndarray
    v_E_H: np.ndarray  # TCP point velocity, angular velocity, in H
    p_H_G: np.ndarray
    R_H_G: np.ndarray
    v_G_H: np.ndarray  # fixture point velocity, angular velocity, in H
    width: float       # m, finger opening
    grip_force: float  # N
    grasped: bool      # the gripper's grasp-detected flag


def inputs_from_ports(u: Mapping[str, np.ndarray]) -> ContactInputs:
    return ContactInputs(u["p_H_E"], quaternion_to_rotation(u["quat_H_E"] / np.linalg.norm(u["quat_H_E"])), u["v_E_H"],
                         u["p_H_G"], quaternion_to_rotation(u["quat_H_G"] / np.linalg.norm(u["quat_H_G"])), u["v_G_H"],
                         float(u["width"][0]), float(u["grip_force"][0]), bool(u["grasped"][0]))


def relative_motion(x: ContactInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """G relative to E in E axes: position r, rotation R_E_G, velocity of G seen from E, relative angular velocity."""
    RT = x.R_H_E.T
    d = x.p_H_G - x.p_H_E
    w_E = x.v_E_H[3:6]
    r = RT @ d
    vr = RT @ (x.v_G_H[0:3] - x.v_E_H[0:3] - cross(w_E, d))
    wr = RT @ (x.v_G_H[3:6] - w_E)
    return r, RT @ x.R_H_G, vr, wr


def object_width(p: ContactParams, r: np.ndarray, R_E_G: np.ndarray, width: float) -> float:
    """The width the closing fingers stop at: the bar diameter when the bar lies between the pads, else 0 (nothing)."""
    bar_axis = R_E_G[:, 0]
    inside_depth = -p.finger_depth + p.bar_radius <= r[2] <= 0.0
    across = abs(bar_axis[1]) < 0.5  # the bar crosses the closing direction (not pointing between the fingers)
    along = abs(r[0]) <= p.finger_half_width + p.bar_half_length
    between = abs(r[1]) < 0.5 * width
    return 2.0 * p.bar_radius if (inside_depth and across and along and between) else 0.0


def _penalty(p: ContactParams, r, vr, width) -> tuple[np.ndarray, float, float]:
    """Force on the bar (E axes) from the two fingers and the palm; its spring energy and damping power."""
    f, energy, power = _penalty_floats(p, r, vr, width)
    return np.array(f), energy, power


def _penalty_floats(p: ContactParams, r, vr, width) -> tuple[list, float, float]:
    """_penalty with the force as a 3-list of floats (r, vr: any 3-sequences)."""
    f = [0.0, 0.0, 0.0]
    energy = power = 0.0
    if abs(r[0]) > p.finger_half_width + p.bar_half_length:
        return f, 0.0, 0.0
    if -p.finger_depth <= r[2] + p.bar_radius and r[2] - p.bar_radius <= 0.0:  # bar at the pads' depth
        for side in (1.0, -1.0):  # finger at y = side * width / 2 pushes the bar towards the centre
            delta = side * r[1] + p.bar_radius - 0.5 * width
            if 0.0 < delta < p.finger_thickness + 2.0 * p.bar_radius:  # the bar overlaps this finger's pad
                rate = side * vr[1]
                fn = max(p.k_pen * delta + p.d_pen * rate, 0.0)
                f[1] -= side * fn
                energy += 0.5 * p.k_pen * delta * delta
                power += p.d_pen * rate * rate if fn > 0.0 else 0.0
    delta = -p.finger_depth - (r[2] - p.bar_radius)  # palm
    if 0.0 < delta < p.finger_thickness + 2.0 * p.bar_radius and abs(r[1]) < 0.5 * width:
        fn = max(p.k_pen * delta - p.d_pen * vr[2], 0.0)
        f[2] += fn
        energy += 0.5 * p.k_pen * delta * delta
        power += p.d_pen * vr[2] * vr[2] if fn > 0.0 else 0.0
    return f, energy, power


def contact_step(p: ContactParams, s: ContactState, x: ContactInputs, h: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Wrenches (on the fixture about G, on the gripper about E, both in H) and the object width between the fingers
    (see object_width) for the poses x; updates s over h.

    The grasp engages when the gripper reports a grasp and the bar is between the pads; the coupling's rest pose is the
    relative pose at that moment. Its spring-damper wrench is capped by friction: force by mu * 2 * grip force, torque
    by mu * 2 * grip force * friction_radius; beyond a cap the rest pose slides (slip) and the spring energy released
    is lost. `s.work_in` integrates the power the relative motion feeds into the contact (applied wrench times relative
    twist, one value per step), `s.stored` is the spring energy now and `s.dissipated` = work_in - stored.
    """
    r, R_E_G, vr, wr = relative_motion(x)
    width = object_width(p, r, R_E_G, x.width)
    if x.grasped and not s.engaged and width > 0.0:
        s.engaged, s.rest_p_E_G, s.rest_R_E_G = True, r.copy(), R_E_G.copy()
    if s.engaged and not x.grasped:
        s.engaged = False
    if s.engaged:
        e_p = r - s.rest_p_E_G
        e_R = pin.log3(s.rest_R_E_G.T @ R_E_G)          # in G-rest axes ~ E axes for small errors
        e_R = s.rest_R_E_G @ e_R                          # to E axes
        f_s, t_s = -p.k_lin * e_p, -p.k_rot * e_R
        f_d, t_d = -p.d_lin * vr, -p.d_rot * wr
        f_cap = p.mu * 2.0 * x.grip_force
        t_cap = f_cap * p.friction_radius
        s.slipping = False
        f, t = f_s + f_d, t_s + t_d
        nf, nt = np.linalg.norm(f), np.linalg.norm(t)
        if nf > f_cap:  # slide the rest pose until the spring alone is at the cap along the current force
            s.slipping = True
            f = f * (f_cap / nf)
            e_new = -f / p.k_lin
            s.rest_p_E_G = r - e_new
            e_p = e_new
        if nt > t_cap:
            s.slipping = True
            t = t * (t_cap / nt)
            e_new = -t / p.k_rot
            s.rest_R_E_G = pin.exp3(-e_new) @ R_E_G
            e_R = e_new
        s.stored = 0.5 * p.k_lin * (e_p @ e_p) + 0.5 * p.k_rot * (e_R @ e_R)
        f_E_axes, t_E_axes = f, t
    else:
        s.slipping = False
        f_E_axes, s.stored, _ = _penalty(p, r, vr, x.width)
        t_E_axes = np.zeros(3)
    # energy bookkeeping from the wrench actually applied: the relative motion does work -(f . vr + t . wr) on the
    # contact; what it does not store, it dissipates (damping and slip)
    s.work_in += -h * float(f_E_axes @ vr + t_E_axes @ wr)
    s.dissipated = s.work_in - s.stored
    F = x.R_H_E @ f_E_axes
    T_G = x.R_H_E @ t_E_axes
    wrench_G = np.concatenate([F, T_G])
    d = x.p_H_G - x.p_H_E
    wrench_E = np.concatenate([-F, -(T_G + cross(d, F))])
    return wrench_G, wrench_E, width


@dataclass
class PortLedger:
    """Energy the bodies actually exchanged with the contact: the wrench in force over each step times the relative
    motion over that step (the passivity-observer view). It differs from the contact's own ledger (wrench and relative
    twist at the sample times) by the energy the sample-and-hold and the delay of the loop inject."""

    work_in: float = 0.0                 # J, work the relative motion did against the applied wrench since t0
    last_p: np.ndarray | None = None     # relative position of G in E (H axes) at the previous call
    last_R: np.ndarray | None = None     # R_H_G R_H_E^T ... relative attitude at the previous call (H axes)


def port_work_step(ledger: PortLedger, x: ContactInputs, applied_wrench_G: np.ndarray | None) -> None:
    """Add the work of the wrench on the fixture that was in force since the previous call over the relative motion
    since then: -(F . d(p_G - p_E)_rel + tau_G . dtheta_rel), relative motion seen from E, in H axes."""
    d = x.R_H_E.T @ (x.p_H_G - x.p_H_E)         # G in E, E axes
    R_rel = x.R_H_E.T @ x.R_H_G
    if ledger.last_p is not None and applied_wrench_G is not None:
        dp = x.R_H_E @ (d - ledger.last_p)        # relative displacement, H axes
        dth = x.R_H_E @ pin.log3(R_rel @ ledger.last_R.T)
        ledger.work_in += -float(applied_wrench_G[0:3] @ dp + applied_wrench_G[3:6] @ dth)
    ledger.last_p, ledger.last_R = d, R_rel


# ------------------------------------------------------------------------------------------------------ float form
# The FMU's 1 kHz step on plain floats (several times faster than the same equations on 3-vectors): inputs straight
# from the ports, rotation matrices as row-major 9-tuples. The functions above are the reference form; the tests
# check that the two agree step by step (penalty, grasp, slip, release). models.contact_native runs this float form as
# compiled C (the FMU's step where gcc is there); this one stays its reference and fallback.


class RelativeMotion(NamedTuple):
    """inputs_from_ports and relative_motion in float form: the inputs and G relative to E (E axes)."""

    R_H_E: tuple        # 9, row-major
    d: tuple            # p_H_G - p_H_E, H axes
    r: tuple            # G in E
    R_E_G: tuple        # 9, row-major
    R_E_G_array: np.ndarray  # the same, 3 x 3 (for log3 and the ledgers)
    vr: tuple           # velocity of G seen from E
    wr: tuple           # relative angular velocity
    width: float
    grip_force: float
    grasped: bool


def _rotation_floats(q: Sequence[float]) -> tuple:
    """quaternion_to_rotation(q / |q|) as a row-major 9-tuple (NaN for a zero quaternion, as numpy gives)."""
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0:
        x = y = z = w = math.nan
    else:
        x, y, z, w = x / n, y / n, z / n, w / n
    return (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y))


def relative_motion_floats(u: Mapping[str, np.ndarray]) -> RelativeMotion:
    """relative_motion(inputs_from_ports(u)) on plain floats, with the inputs it came from."""
    R = _rotation_floats(u["quat_H_E"].tolist())
    G = _rotation_floats(u["quat_H_G"].tolist())
    ex, ey, ez = u["p_H_E"].tolist()
    gx, gy, gz = u["p_H_G"].tolist()
    vex, vey, vez, wex, wey, wez = u["v_E_H"].tolist()
    vgx, vgy, vgz, wgx, wgy, wgz = u["v_G_H"].tolist()
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    dx, dy, dz = gx - ex, gy - ey, gz - ez
    ax, ay, az = (vgx - vex - (wey * dz - wez * dy), vgy - vey - (wez * dx - wex * dz),
                  vgz - vez - (wex * dy - wey * dx))  # v_G - v_E - w_E x d
    bx, by, bz = wgx - wex, wgy - wey, wgz - wez
    g00, g01, g02, g10, g11, g12, g20, g21, g22 = G
    R_E_G = (r00 * g00 + r10 * g10 + r20 * g20, r00 * g01 + r10 * g11 + r20 * g21, r00 * g02 + r10 * g12 + r20 * g22,
             r01 * g00 + r11 * g10 + r21 * g20, r01 * g01 + r11 * g11 + r21 * g21, r01 * g02 + r11 * g12 + r21 * g22,
             r02 * g00 + r12 * g10 + r22 * g20, r02 * g01 + r12 * g11 + r22 * g21, r02 * g02 + r12 * g12 + r22 * g22)
    return RelativeMotion(
        R, (dx, dy, dz),
        (r00 * dx + r10 * dy + r20 * dz, r01 * dx + r11 * dy + r21 * dz, r02 * dx + r12 * dy + r22 * dz),
        R_E_G, np.array(R_E_G).reshape(3, 3),
        (r00 * ax + r10 * ay + r20 * az, r01 * ax + r11 * ay + r21 * az, r02 * ax + r12 * ay + r22 * az),
        (r00 * bx + r10 * by + r20 * bz, r01 * bx + r11 * by + r21 * bz, r02 * bx + r12 * by + r22 * bz),
        float(u["width"][0]), float(u["grip_force"][0]), bool(u["grasped"][0]))


def _rotate(R: Sequence[float], x: Sequence[float]) -> tuple:
    """R x for a row-major 9-sequence R."""
    return (R[0] * x[0] + R[1] * x[1] + R[2] * x[2], R[3] * x[0] + R[4] * x[1] + R[5] * x[2],
            R[6] * x[0] + R[7] * x[1] + R[8] * x[2])


def contact_step_floats(p: ContactParams, s: ContactState, x: RelativeMotion, h: float) -> tuple[list, list, float]:
    """contact_step on plain floats: (wrench_G, wrench_E) as 6-lists and the object width; updates s the same way."""
    r, vr, wr = x.r, x.vr, x.wr
    across = abs(x.R_E_G[3]) < 0.5  # object_width: the bar axis (column 0 of R_E_G) crosses the closing direction
    inside_depth = -p.finger_depth + p.bar_radius <= r[2] <= 0.0
    along = abs(r[0]) <= p.finger_half_width + p.bar_half_length
    between = abs(r[1]) < 0.5 * x.width
    width = 2.0 * p.bar_radius if (inside_depth and across and along and between) else 0.0
    if x.grasped and not s.engaged and width > 0.0:
        s.engaged, s.rest_p_E_G, s.rest_R_E_G = True, np.array(r), x.R_E_G_array.copy()
    if s.engaged and not x.grasped:
        s.engaged = False
    if s.engaged:
        rest_R = s.rest_R_E_G
        pr = s.rest_p_E_G.tolist()
        e_p = [r[0] - pr[0], r[1] - pr[1], r[2] - pr[2]]
        e_R = (rest_R @ pin.log3(rest_R.T @ x.R_E_G_array)).tolist()  # in G-rest axes, then to E axes
        k_lin, k_rot, d_lin, d_rot = p.k_lin, p.k_rot, p.d_lin, p.d_rot
        f = [-k_lin * e_p[i] + -d_lin * vr[i] for i in range(3)]
        t = [-k_rot * e_R[i] + -d_rot * wr[i] for i in range(3)]
        f_cap = p.mu * 2.0 * x.grip_force
        t_cap = f_cap * p.friction_radius
        s.slipping = False
        nf = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        nt = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        if nf > f_cap:  # slide the rest pose until the spring alone is at the cap along the current force
            s.slipping = True
            c = f_cap / nf
            f = [c * f[0], c * f[1], c * f[2]]
            e_p = [-f[0] / k_lin, -f[1] / k_lin, -f[2] / k_lin]
            s.rest_p_E_G = np.array([r[0] - e_p[0], r[1] - e_p[1], r[2] - e_p[2]])
        if nt > t_cap:
            s.slipping = True
            c = t_cap / nt
            t = [c * t[0], c * t[1], c * t[2]]
            e_R = [-t[0] / k_rot, -t[1] / k_rot, -t[2] / k_rot]
            s.rest_R_E_G = pin.exp3(-np.array(e_R)) @ x.R_E_G_array
        s.stored = (0.5 * k_lin * (e_p[0] * e_p[0] + e_p[1] * e_p[1] + e_p[2] * e_p[2])
                    + 0.5 * k_rot * (e_R[0] * e_R[0] + e_R[1] * e_R[1] + e_R[2] * e_R[2]))
    else:
        s.slipping = False
        f, s.stored, _ = _penalty_floats(p, r, vr, x.width)
        t = [0.0, 0.0, 0.0]
    s.work_in += -h * float(f[0] * vr[0] + f[1] * vr[1] + f[2] * vr[2] + (t[0] * wr[0] + t[1] * wr[1] + t[2] * wr[2]))
    s.dissipated = s.work_in - s.stored
    F = _rotate(x.R_H_E, f)
    T = _rotate(x.R_H_E, t)
    dx, dy, dz = x.d
    wrench_G = [F[0], F[1], F[2], T[0], T[1], T[2]]
    wrench_E = [-F[0], -F[1], -F[2],
                -(T[0] + (dy * F[2] - dz * F[1])), -(T[1] + (dz * F[0] - dx * F[2])), -(T[2] + (dx * F[1] - dy * F[0]))]
    return wrench_G, wrench_E, width


def port_work_step_floats(ledger: PortLedger, x: RelativeMotion, applied_wrench_G: Sequence[float] | None) -> None:
    """port_work_step on plain floats (the ledger keeps its arrays)."""
    if ledger.last_p is not None and applied_wrench_G is not None:
        r, lp = x.r, ledger.last_p.tolist()
        dp = _rotate(x.R_H_E, (r[0] - lp[0], r[1] - lp[1], r[2] - lp[2]))
        dth = _rotate(x.R_H_E, pin.log3(x.R_E_G_array @ ledger.last_R.T).tolist())
        fx, fy, fz, tx, ty, tz = applied_wrench_G
        ledger.work_in += -float(fx * dp[0] + fy * dp[1] + fz * dp[2] + (tx * dth[0] + ty * dth[1] + tz * dth[2]))
    ledger.last_p, ledger.last_R = np.array(x.r), x.R_E_G_array
