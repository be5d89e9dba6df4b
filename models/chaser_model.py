"""Chaser satellite parameters and its pinocchio model: free-flyer bus, three reaction wheels, UR5 (CB3), Hex-E + RG2."""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from models.params import (InvalidParameter, from_mapping, load_parameter_set, positive, real_vector,
                           unit_quaternion, values)
from models.ur_dh import URArmParams, add_ur_arm

PARAMETER_SET = "chaser.json"
MODES = {0: "free-floating", 1: "rotation-floating", 2: "free-flying"}


@dataclass(frozen=True)
class ChaserParams:
    """Every figure of the chaser; defaults and sources in models/data/chaser.json."""

    base_mass: float
    base_size: tuple
    base_inertia: tuple
    base_com_B: tuple
    rw_mass: float
    rw_inertia_spin: float
    rw_inertia_transverse: float
    rw_tau_max: float
    rw_speed_max: float
    rw_positions_B: tuple
    arm_mount_p_B: tuple
    arm_mount_rpy_B: tuple
    arm_d: tuple
    arm_a: tuple
    arm_alpha: tuple
    arm_mass: tuple
    arm_com: tuple
    arm_inertia: tuple
    arm_tau_max: tuple
    hexe_mass: float
    hexe_height: float
    hexe_radius: float
    rg2_mass: float
    rg2_com_z: float
    rg2_inertia: tuple
    tcp_offset: float
    mode: int
    dt_internal: float
    p0_H_B: tuple
    quat0_H_B: tuple
    v0_B_H: tuple
    q0_arm: tuple
    dq0_arm: tuple
    w0_rw: tuple

    def __post_init__(self) -> None:
        check_params(self)

    @property
    def arm(self) -> URArmParams:
        return URArmParams(tuple(self.arm_d), tuple(self.arm_a), tuple(self.arm_alpha), tuple(self.arm_mass),
                           tuple(map(tuple, self.arm_com)), tuple(map(tuple, self.arm_inertia)))

    def total_mass(self) -> float:
        """Sum of the documented masses: bus, 3 wheels, 6 links, Hex-E, RG2."""
        return self.base_mass + 3 * self.rw_mass + sum(self.arm_mass) + self.hexe_mass + self.rg2_mass


def _principal_moments(name: str, value: Any) -> np.ndarray:
    I = real_vector(name, value, 3)
    if np.any(I <= 0.0):
        raise InvalidParameter(name, f"principal moments must be > 0, got {I.tolist()}")
    s = I.sum()
    if np.any(2.0 * I > s * (1.0 + 1e-12)):
        raise InvalidParameter(name, f"principal moments {I.tolist()} break the triangle inequality (non-physical body)")
    return I


def check_params(p: ChaserParams) -> None:
    """Refuse non-physical figures, naming the parameter (InvalidParameter)."""
    if int(p.mode) != p.mode or int(p.mode) not in MODES:
        raise InvalidParameter("mode", f"must be one of {sorted(MODES)} ({', '.join(MODES.values())}), got {p.mode}")
    for name in ("base_mass", "rw_mass", "rw_inertia_spin", "rw_inertia_transverse", "rw_tau_max", "rw_speed_max",
                 "hexe_mass", "rg2_mass", "dt_internal"):
        positive(name, getattr(p, name))
    _principal_moments("base_inertia", p.base_inertia)
    _principal_moments("rg2_inertia", p.rg2_inertia)
    J, Jt = p.rw_inertia_spin, p.rw_inertia_transverse
    if J > 2.0 * Jt * (1.0 + 1e-12):
        raise InvalidParameter("rw_inertia_spin", f"{J} exceeds twice the transverse inertia {Jt} (non-physical wheel)")
    for name, size in (("base_size", 3), ("base_com_B", 3), ("arm_mount_p_B", 3), ("arm_mount_rpy_B", 3),
                       ("arm_d", 6), ("arm_a", 6), ("arm_alpha", 6), ("p0_H_B", 3), ("quat0_H_B", 4), ("v0_B_H", 6),
                       ("q0_arm", 6), ("dq0_arm", 6), ("w0_rw", 3)):
        real_vector(name, getattr(p, name), size)
    real_vector("rw_positions_B", p.rw_positions_B, 9)
    m = real_vector("arm_mass", p.arm_mass, 6)
    if np.any(m <= 0.0):
        raise InvalidParameter("arm_mass", f"link masses must be > 0, got {m.tolist()}")
    real_vector("arm_com", p.arm_com, 18)
    inertia = real_vector("arm_inertia", p.arm_inertia, 18).reshape(6, 3)
    for row in inertia:
        _principal_moments("arm_inertia", row)
    if np.any(real_vector("arm_tau_max", p.arm_tau_max, 6) <= 0.0):
        raise InvalidParameter("arm_tau_max", "limits must be > 0")
    unit_quaternion("quat0_H_B", p.quat0_H_B)  # refuses a zero or non-finite quaternion; the state normalises it


def load_params(**overrides: Any) -> ChaserParams:
    """The chaser parameter set of models/data/chaser.json, with overrides by field name."""
    return from_mapping(ChaserParams, values(load_parameter_set(PARAMETER_SET)), **overrides)


def parameter_sources() -> dict[str, str]:
    """Field name -> the source string recorded in the parameter set."""
    s = load_parameter_set(PARAMETER_SET)
    return {f.name: s[f.name]["source"] for f in fields(ChaserParams)}


@dataclass(frozen=True)
class ChaserModel:
    """The constant model: pinocchio Model, parameters and the index layout of q and v."""

    pin_model: pin.Model
    params: ChaserParams
    base_joint: int
    rw_joints: tuple
    arm_joints: tuple
    frame_B: int
    frame_flange: int
    frame_E: int
    arm_tau_max: np.ndarray  # the limits as an array, for the step loop
    # index layout (pinocchio order: free flyer, wheels 1..3, arm joints 1..6)
    q_base: ClassVar[slice] = slice(0, 7)      # [x, y, z, qx, qy, qz, qw]: p_H_B, quat_H_B
    q_rw: ClassVar[slice] = slice(7, 10)
    q_arm: ClassVar[slice] = slice(10, 16)
    v_base: ClassVar[slice] = slice(0, 6)      # base twist in B (pinocchio LOCAL): linear, angular
    v_rw: ClassVar[slice] = slice(6, 9)
    v_arm: ClassVar[slice] = slice(9, 15)

    def with_params(self, **overrides: Any) -> "ChaserModel":
        return build_model(replace(self.params, **overrides))


def _payload_inertia(p: ChaserParams) -> pin.Inertia:
    """Hex-E (cylinder) + RG2 (block) about the flange origin, flange axes."""
    r, h = p.hexe_radius, p.hexe_height
    hexe = pin.Inertia(p.hexe_mass, np.array([0.0, 0.0, 0.5 * h]),
                       np.diag([p.hexe_mass * (3 * r * r + h * h) / 12] * 2 + [0.5 * p.hexe_mass * r * r]))
    rg2 = pin.Inertia(p.rg2_mass, np.array([0.0, 0.0, h + p.rg2_com_z]), np.diag(p.rg2_inertia))
    return hexe + rg2


def build_model(params: ChaserParams | None = None) -> ChaserModel:
    """Build the pinocchio model of the chaser, in orbit (no gravity: frame H is treated as inertial)."""
    p = params if params is not None else load_params()
    model = pin.Model()
    model.name = "chaser"
    model.gravity = pin.Motion.Zero()
    base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(base, pin.Inertia(p.base_mass, np.asarray(p.base_com_B, float), np.diag(p.base_inertia)),
                            pin.SE3.Identity())
    frame_B = model.addFrame(pin.Frame("B", base, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    rw = []
    J, Jt = p.rw_inertia_spin, p.rw_inertia_transverse
    pos = np.asarray(p.rw_positions_B, float).reshape(3, 3)
    for k, (joint, diag) in enumerate(((pin.JointModelRX(), (J, Jt, Jt)), (pin.JointModelRY(), (Jt, J, Jt)),
                                       (pin.JointModelRZ(), (Jt, Jt, J)))):
        jid = model.addJoint(base, joint, pin.SE3(np.eye(3), pos[k]), f"rw{k + 1}")
        model.appendBodyToJoint(jid, pin.Inertia(p.rw_mass, np.zeros(3), np.diag(diag)), pin.SE3.Identity())
        rw.append(jid)
    mount = pin.SE3(pin.rpy.rpyToMatrix(np.asarray(p.arm_mount_rpy_B, float)), np.asarray(p.arm_mount_p_B, float))
    arm, flange = add_ur_arm(model, base, mount, p.arm)
    model.appendBodyToJoint(arm[-1], flange.act(_payload_inertia(p)), pin.SE3.Identity())
    frame_flange = model.addFrame(pin.Frame("flange", arm[-1], flange, pin.FrameType.OP_FRAME))
    tcp = flange * pin.SE3(np.eye(3), np.array([0.0, 0.0, p.tcp_offset]))
    frame_E = model.addFrame(pin.Frame("E", arm[-1], tcp, pin.FrameType.OP_FRAME))
    cm = ChaserModel(model, p, base, tuple(rw), tuple(arm), frame_B, frame_flange, frame_E,
                     np.array(p.arm_tau_max, dtype=float))
    assert model.nq == 16 and model.nv == 15 and list(model.idx_vs[1:]) == [0, 6, 7, 8] + list(range(9, 15))
    return cm
