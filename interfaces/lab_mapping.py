"""Ports of the LabMapping component: the hybrid HIL mapping between the simulated and the lab poses and wrenches."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, entry_param, real

_DATA = Path(__file__).resolve().parent.parent / "models" / "data"
_ARMS = json.loads((_DATA / "lab_arms.json").read_text())
_LAYOUT = json.loads((_DATA / "lab_layout.json").read_text())
_DEV = json.loads((_DATA / "devices.json").read_text())
_SET = _DEV["lab_mapping"]
_Q0 = [0.0, 0.0, 0.0, 1.0]
_ARM_FIELDS = {"d": "DH d", "a": "DH a", "alpha": "DH alpha", "q_min": "joint range, lower",
               "q_max": "joint range, upper", "dq_max": "joint speed limits", "ddq_max": "joint acceleration limits"}


def _param(e: dict, name: str, size: int, description: str, type_: str = "Real") -> Port:
    return entry_param(e, name, size, description, type_)


def _arm_params() -> list[Port]:
    out = []
    for arm in ("ur5e", "ur10"):
        for k, what in _ARM_FIELDS.items():
            out.append(_param(_ARMS[arm][k], f"{arm}_{k}", 6, f"{arm}: {what} (as the {arm.upper()} FMU)"))
    return out


def _s(name: str, size: int, description: str, type_: str = "Real") -> Port:
    return _param(_SET[name], name, size, description, type_)


def _pose_out(p: str, q: str, frame: str, what: str) -> tuple[Port, Port]:
    return (real(p, "output", 3, "m", frame, description=f"{what}: position"),
            real(q, "output", 4, "1", frame, start=_Q0, description=f"{what}: orientation [x,y,z,w], w >= 0"))


# Standalone start inputs: the capture scenario's initial state (master/scripts/capture.py): chaser base at the Hill
# origin, arm stowed (chaser.json q0_arm), target 0.45 m ahead and 1.3 m above, axes of H, bottom fixture (id 3).
_START = "the capture scenario's initial state (chaser.json q0_arm stowed; capture.py target at [0.45, 0, 1.3] m, fixture 3)"

LAB_MAPPING = Component(
    name="LabMapping",
    description="Hybrid HIL lab mapping: simulated chaser TCP and target fixture relative to the chaser base -> rail "
                "position, UR5e and UR10 joint targets (analytic IK, rail redundancy, speed limits, workspace "
                "violation per arm); measured joints, rail and Hex-E wrench -> measured relative pose and contact "
                "wrenches in the simulation's frames",
    default_step=1.0 / _ARMS["ur5e"]["rtde_hz"]["value"],
    ports=(
        *_arm_params(),
        _param(_LAYOUT["ur5e_mount_on_carriage"], "ur5e_mount_on_carriage", 6,
               "UR5e base [x, y, z, roll, pitch, yaw] relative to the rail point (s, 0, 0)"),
        _param(_LAYOUT["ur10_base_L"], "ur10_base_L", 6, "UR10 base [x, y, z, roll, pitch, yaw] in L"),
        _param(_LAYOUT["rail_length"], "rail_length", 1, "rail travel"),
        _param(_LAYOUT["rail_speed_max"], "rail_speed_max", 1, "rail speed limit"),
        _param(_DEV["rail"]["a_max"], "rail_a_max", 1, "rail acceleration limit"),
        _param(_DEV["ur5e"]["tcp_offset"], "ur5e_tcp_offset", 1, "UR5e TCP along the flange z"),
        _param(_DEV["ur10"]["grasp_F_T"], "ur10_grasp_F_T", 6, "mock-up body in the UR10 flange [x, y, z, r, p, y]"),
        _s("rpy_L_B", 3, "virtual chaser base orientation in L [roll, pitch, yaw]"),
        _s("anchor_L", 3, "lab point where w E + (1 - w) G (per lab axis, in lab axes) is kept by moving the virtual "
                          "base"),
        _s("anchor_weight", 3, "per lab axis, the TCP's weight w in the anchored point (x 0: the rail takes the "
                               "along-rail separation)"),
        _s("fixture", 1, "target grasp fixture id (target_3u.json), as the Target FMU's", "Integer"),
        _s("force_deadband", 1, "measured contact forces below this are not passed to the simulation"),
        _s("torque_deadband", 1, "measured contact torques below this are not passed to the simulation"),
        _s("predictor", 1, "delay compensation: lead the arms' targets by their delays, solve the UR5e for the measured "
                           "carriage (models/hil_coupling.py)", "Boolean"),
        _s("lead_ur5e", 1, "predictor: how far ahead the UR5e targets go; < 0: the arm's command_delay input + one "
                           "mapping step"),
        _s("lead_ur10", 1, "predictor: how far ahead the UR10 targets go; < 0: the arm's command_delay input + one "
                           "mapping step"),
        _s("passivity", 1, "delay compensation: two-port passivity controller on the wrench sent to the simulation",
           "Boolean"),
        _s("pc_damping_max", 1, "passivity controller: largest translational damping it may add"),
        _s("pc_rot_damping_max", 1, "passivity controller: largest rotational damping it may add"),
        _s("q_ur5e_ref", 6, "UR5e configuration preferred at start (picks the branch)"),
        _s("q_ur10_ref", 6, "UR10 configuration preferred at start (picks the branch)"),
        _s("w_shoulder", 1, "redundancy cost weight: shoulder singularity"),
        _s("w_elbow", 1, "redundancy cost weight: elbow singularity"),
        _s("w_wrist", 1, "redundancy cost weight: wrist singularity"),
        _s("w_limits", 1, "redundancy cost weight: joint range"),
        _s("w_travel", 1, "redundancy cost weight: rail end stops"),
        _s("w_ref", 1, "start search weight of |q - q_ur5e_ref|^2"),
        _s("sing_eps", 1, "regularisation of the singularity terms"),
        _s("redundancy_time", 1, "time constant of the rail's move to the cost minimum"),
        _s("redundancy_step", 1, "finite-difference step of the cost along the rail"),
        _s("redundancy_reach", 1, "largest Newton step of the rail cost"),
        _s("speed_margin", 1, "fraction of every speed and acceleration limit the commands may use"),
        _s("rail_margin", 1, "commanded carriage distance from the end stops"),
        _s("rail_s0", 1, "start rail position (< 0: chosen by the start search)"),
        _s("start_grid", 1, "grid points of the start search", "Integer"),
        real("p_B_E", "input", 3, "m", "B", start=[0.3950410964370123, -0.10914881612599517, 0.8987372359775432],
             description="simulated chaser TCP (Chaser.p_B_E)", source=_START),
        real("quat_B_E", "input", 4, "1", "B",
             start=[0.0002802453569008037, -0.0002828427049322327, -0.7071067256521747, 0.7071067246180058],
             description="simulated chaser TCP orientation (Chaser.quat_B_E)", source=_START),
        real("p_H_B", "input", 3, "m", "H", description="chaser base position (Chaser.p_H_B)"),
        real("quat_H_B", "input", 4, "1", "H", start=_Q0, description="chaser base attitude (Chaser.quat_H_B)"),
        real("p_H_G", "input", 3, "m", "H", start=[0.45, 0.0, 1.10975], description="target fixture (Target.p_H_G)",
             source=_START),
        real("quat_H_G", "input", 4, "1", "H", start=[1.0, 0.0, 0.0, 0.0],
             description="target fixture orientation (Target.quat_H_G)", source=_START),
        real("q_ur5e_meas", "input", 6, "rad", description="measured UR5e joints (UR5e.q)"),
        real("q_ur10_meas", "input", 6, "rad", description="measured UR10 joints (UR10.q)"),
        real("rail_s_meas", "input", 1, "m", description="measured rail position (Rail.s_encoder)"),
        real("ur5e_command_delay", "input", 1, "s", start=0.004,
             description="UR5e.command_delay (latency + one RTDE period): the predictor's lead when lead_ur5e < 0",
             source="devices.json ur5e latency_s 2 ms + 2 ms at 500 Hz"),
        real("ur10_command_delay", "input", 1, "s", start=0.016,
             description="UR10.command_delay (latency + one RTDE period): the predictor's lead when lead_ur10 < 0",
             source="devices.json ur10 latency_s 8 ms + 8 ms at 125 Hz"),
        Port("ur5e_protective_stop", "input", "Boolean", description="UR5e.protective_stop (into lab_fault)"),
        Port("ur10_protective_stop", "input", "Boolean", description="UR10.protective_stop (into lab_fault)"),
        Port("hexe_overload", "input", "Boolean", description="HexE.overload (into lab_fault)"),
        Port("grasp_detected", "input", "Boolean", description="the lab RG2 holds the mock-up (RG2.grasp_detected): "
             "while it does, the whole measured wrench goes to the simulation (no deadband)"),
        real("wrench_tcp_comp", "input", 6, "N, N m", "E",
             description="Hex-E compensated contact wrench on the gripper, torque about the TCP, TCP axes "
                         "(HexE.wrench_tcp_comp)"),
        real("rail_s_cmd", "output", 1, "m", "L", description="rail position target"),
        real("q_ur5e_cmd", "output", 6, "rad", description="UR5e joint targets (servoJ)"),
        real("q_ur10_cmd", "output", 6, "rad", description="UR10 joint targets (servoJ)"),
        Port("workspace_violation", "output", "Integer",
             description="0 none, 1 UR5e, 2 UR10, 3 rail: the first of them whose target could not be reproduced "
                         "(no IK solution: previous target held; too fast: rate-limited)"),
        Port("violation_mask", "output", "Integer", description="bits: 1 UR5e, 2 UR10, 4 rail"),
        Port("lab_fault", "output", "Integer", description="bits: 1 UR5e protective stop, 2 UR10 protective stop, "
             "4 workspace violation, 8 Hex-E overload: the lab no longer replays the simulation (Controller.lab_fault)"),
        *_pose_out("p_L_B", "quat_L_B", "L", "virtual chaser base B in the lab"),
        *_pose_out("p_L_tcp_cmd", "quat_L_tcp_cmd", "L", "UR5e TCP target in the lab"),
        *_pose_out("p_L_mockup_cmd", "quat_L_mockup_cmd", "L", "mock-up body target in the lab"),
        *_pose_out("p_E_G_meas", "quat_E_G_meas", "E", "measured fixture relative to the TCP"),
        *_pose_out("p_B_E_meas", "quat_B_E_meas", "B", "measured TCP through the virtual base"),
        *_pose_out("p_B_G_meas", "quat_B_G_meas", "B", "measured fixture through the virtual base"),
        *_pose_out("p_H_G_meas", "quat_H_G_meas", "H", "measured fixture in H: simulated TCP + measured E -> G"),
        real("wrench_E_meas", "output", 6, "N, N m", "H",
             description="measured contact wrench on the chaser TCP [force, torque about E], in H (Chaser.wrench_E)"),
        real("wrench_T_meas", "output", 6, "N, N m", "H",
             description="the opposite wrench on the target [force, torque about G], in H (Target.wrench_T)"),
        real("rel_pos_error", "output", 1, "m", description="measured vs simulated E -> G: position difference"),
        real("rel_rot_error", "output", 1, "rad", description="measured vs simulated E -> G: rotation angle"),
        real("energy_lab_in", "output", 1, "J", description="passivity observer, lab side: work the lab's relative "
             "motion did against the measured wrench since t0 (what the contact took in)"),
        real("energy_sim_out", "output", 1, "J", description="passivity observer, simulation side: work the simulated "
             "relative motion did against the wrench sent to the simulation since t0"),
        real("energy_injected", "output", 1, "J", description="energy_lab_in - energy_sim_out: what the loop created "
             "(> 0: the simulation got energy the contact never took)"),
        real("energy_pc", "output", 1, "J", description="energy the passivity controller took out since t0 (planned)"),
        Port("impacts", "output", "Integer", description="impacts the simulation felt so far (contact, then "
             "separation, no grasp)"),
        real("cor", "output", 1, "1", start=-1.0, description="coefficient of restitution of the last impact "
             "(-v_out / v_in along the contact normal, simulated motion); -1 before the first"),
    ),
)
