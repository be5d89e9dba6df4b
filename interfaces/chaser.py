"""Ports of the Chaser component: floating-base satellite with three reaction wheels and a UR5 arm (pinocchio)."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, real

PARAMETER_FILE = Path(__file__).resolve().parent.parent / "models" / "data" / "chaser.json"
_SET = json.loads(PARAMETER_FILE.read_text())


def _param(name: str, size: int, frame: str = "", description: str = "", variability: str = "") -> Port:
    """A Real parameter port whose default, unit and source come from chaser.json."""
    e = _SET[name]
    return real(name, "parameter", size, e["unit"], frame, e["value"], description, e["source"], variability)


_Q0 = [0.0, 0.0, 0.0, 1.0]

CHASER = Component(
    name="Chaser",
    description="Chaser satellite dynamics: free-flyer bus, 3 orthogonal reaction wheels, UR5 (CB3) with Hex-E and "
                "RG2; modes 0 free-floating (wheels held), 1 rotation-floating (wheel torques), 2 free-flying "
                "(base wrench too); Lie-group RK4 over pinocchio ABA; frame H treated as inertial, no gravity",
    default_step=1e-3,
    ports=(
        # parameters: initial state
        _param("p0_H_B", 3, "H", "initial base position", "fixed"),
        _param("quat0_H_B", 4, "H", "initial base attitude [x,y,z,w] (normalised)", "fixed"),
        _param("v0_B_H", 6, "H", "initial base twist: origin velocity, angular velocity, in H", "fixed"),
        _param("q0_arm", 6, "", "initial arm joint angles (UR joint order, DH zero)", "fixed"),
        _param("dq0_arm", 6, "", "initial arm joint rates", "fixed"),
        _param("w0_rw", 3, "B", "initial wheel speeds relative to the base (axes x_B, y_B, z_B)", "fixed"),
        Port("mode", "parameter", "Integer", start=_SET["mode"]["value"], variability="fixed",
             description="0 free-floating (wheels held at w0_rw), 1 rotation-floating (tau_rw drives the wheels), "
                         "2 free-flying (wrench_base_B acts too)", source=_SET["mode"]["source"]),
        real("dt_internal", "parameter", 1, "s", "", _SET["dt_internal"]["value"], "internal RK4 step (at most)",
             _SET["dt_internal"]["source"], variability="fixed"),
        # parameters: tunable figures
        _param("base_mass", 1, "", "bus mass", "fixed"),
        _param("base_inertia", 3, "B", "bus principal moments about its COM, B axes", "fixed"),
        _param("rw_mass", 1, "", "mass of each wheel", "fixed"),
        _param("rw_inertia_spin", 1, "", "wheel inertia about its spin axis", "fixed"),
        _param("rw_inertia_transverse", 1, "", "wheel inertia about a transverse axis through its centre", "fixed"),
        _param("rw_tau_max", 1, "", "wheel motor torque limit (inputs are clipped)"),
        _param("rw_speed_max", 1, "", "wheel speed limit: torque that would drive a wheel faster is cut"),
        _param("arm_tau_max", 6, "", "arm joint torque limits (inputs are clipped)"),
        _param("tcp_offset", 1, "", "TCP E along the flange z axis", "fixed"),
        # inputs
        real("tau_arm", "input", 6, "N m", description="arm joint torques, joints 1..6"),
        real("tau_rw", "input", 3, "N m", "B", description="wheel motor torques (on the wheels; the base gets minus), modes 1, 2"),
        real("wrench_base_B", "input", 6, "N, N m", "B",
             description="thruster wrench on the base [force, torque about the origin of B], in B; mode 2 only"),
        real("wrench_E", "input", 6, "N, N m", "H",
             description="external wrench on the gripper [force, torque about the TCP point E], in H"),
        # outputs
        real("p_H_B", "output", 3, "m", "H", description="base position"),
        real("quat_H_B", "output", 4, "1", "H", start=_Q0, description="base attitude [x,y,z,w]"),
        real("v_B_H", "output", 6, "m/s, rad/s", "H", description="base twist: origin velocity, angular velocity, in H"),
        real("q_arm", "output", 6, "rad", description="arm joint angles"),
        real("dq_arm", "output", 6, "rad/s", description="arm joint rates"),
        real("w_rw", "output", 3, "rad/s", "B", description="wheel speeds relative to the base"),
        real("p_H_E", "output", 3, "m", "H", description="TCP position"),
        real("quat_H_E", "output", 4, "1", "H", start=_Q0, description="gripper attitude [x,y,z,w], w >= 0"),
        real("v_E_H", "output", 6, "m/s, rad/s", "H", description="TCP twist: point velocity, angular velocity, in H"),
        real("p_B_E", "output", 3, "m", "B", description="TCP position relative to the base"),
        real("quat_B_E", "output", 4, "1", "B", start=_Q0, description="gripper attitude relative to the base, w >= 0"),
        real("p_H_com", "output", 3, "m", "H", description="system centre of mass"),
        real("h_lin_H", "output", 3, "N s", "H", description="system linear momentum"),
        real("h_ang_H", "output", 3, "N m s", "H", description="system angular momentum about the system COM"),
        real("gjm", "output", 36, "m/rad, 1", "H",
             description="generalized Jacobian, row-major 6x6: arm rates -> TCP twist in H [linear; angular] at zero "
                         "system momentum, wheels at rest relative to the base"),
        real("kinetic_energy", "output", 1, "J", description="kinetic energy of the whole chaser, 1/2 v^T M v"),
        real("actuator_work", "output", 1, "J",
             description="work done by the arm and wheel motors (and thrusters in mode 2) since t0"),
    ),
)
