"""Universal Robots arms from standard DH parameters: pinocchio joints and an independent DH forward kinematics."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class URArmParams:
    """A 6-joint UR arm: standard DH table, link masses, COMs and inertias in the DH link frames (i = 1..6)."""

    d: tuple[float, ...]          # m, offset along z_{i-1}
    a: tuple[float, ...]          # m, length along x_i
    alpha: tuple[float, ...]      # rad, twist about x_i
    mass: tuple[float, ...]       # kg, link i
    com: tuple[tuple[float, float, float], ...]       # m, COM of link i in DH frame i
    inertia: tuple[tuple[float, float, float], ...]   # kg m^2, principal moments about the COM, axes of DH frame i


def dh_transform(d: float, a: float, alpha: float, theta: float) -> np.ndarray:
    """Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha), 4x4."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def dh_forward_kinematics(arm: URArmParams, q: np.ndarray) -> np.ndarray:
    """Flange pose in the arm base frame (DH frame 0) by the plain DH product, 4x4; no pinocchio."""
    T = np.eye(4)
    for i in range(6):
        T = T @ dh_transform(arm.d[i], arm.a[i], arm.alpha[i], q[i])
    return T


def _link_offset(arm: URArmParams, i: int) -> pin.SE3:
    """Tz(d_i) Tx(a_i) Rx(alpha_i): from joint i's rotating frame to DH frame i."""
    return pin.SE3(pin.utils.rotate("x", arm.alpha[i]), np.array([arm.a[i], 0.0, arm.d[i]]))


def add_ur_arm(model: pin.Model, parent: int, mount: pin.SE3, arm: URArmParams,
               prefix: str = "arm_") -> tuple[list[int], pin.SE3]:
    """Append the 6 revolute joints (about their local z) to `model` under joint `parent`, the arm base at `mount`.

    Joint i's frame is DH frame i-1 rotated by q_i; its body (link i) carries the link inertia moved from DH frame i.
    Returns the joint ids and the flange placement (DH frame 6) relative to the last joint.
    """
    ids = []
    placement = mount
    for i in range(6):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"{prefix}joint{i + 1}")
        off = _link_offset(arm, i)
        inertia_i = pin.Inertia(arm.mass[i], np.asarray(arm.com[i], float), np.diag(arm.inertia[i]))
        model.appendBodyToJoint(jid, off.act(inertia_i), pin.SE3.Identity())
        ids.append(jid)
        parent, placement = jid, off
    return ids, placement
