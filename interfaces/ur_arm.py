"""Ports of the lab arms UR5e (on the rail carriage) and UR10 (holding the 3U mock-up) under servoJ streaming."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, entry_param, real

_DATA = Path(__file__).resolve().parent.parent / "models" / "data"
_ARMS = json.loads((_DATA / "lab_arms.json").read_text())
_LAYOUT = json.loads((_DATA / "lab_layout.json").read_text())
_DEVICES = json.loads((_DATA / "devices.json").read_text())
_Q0 = [0.0, 0.0, 0.0, 1.0]


def _param(e: dict, name: str, size: int, description: str, type_: str = "Real", frame: str = "") -> Port:
    """A fixed parameter port from a parameter-set entry {"value", "unit", "source"} (read at initialization)."""
    return entry_param(e, name, size, description, type_, frame)


def _frame_outputs(prefix: str, what: str) -> tuple[Port, ...]:
    return (real(f"p_L_{prefix}", "output", 3, "m", "L", description=f"{what} position"),
            real(f"quat_L_{prefix}", "output", 4, "1", "L", start=_Q0, description=f"{what} orientation [x,y,z,w], w >= 0"),
            real(f"v_L_{prefix}", "output", 6, "m/s, rad/s", "L",
                 description=f"{what} twist: velocity of its origin, angular velocity"),
            real(f"a_L_{prefix}", "output", 6, "m/s^2, rad/s^2", "L",
                 description=f"{what} acceleration: of its origin, angular"))


def ur_arm_component(arm: str) -> Component:
    """The Component of 'ur5e' or 'ur10': DH and limits from lab_arms.json, servoJ figures from devices.json."""
    a, d = _ARMS[arm], _DEVICES[arm]
    on_rail = arm == "ur5e"
    name = "UR5e" if on_rail else "UR10"
    ports = [
        _param(a["d"], "d", 6, "DH d1..d6 (standard DH, flange = DH frame 6)"),
        _param(a["a"], "a", 6, "DH a1..a6"),
        _param(a["alpha"], "alpha", 6, "DH alpha1..alpha6 (the UR structure (pi/2, 0, 0, pi/2, -pi/2, 0) is required)"),
        _param(a["q_min"], "q_min", 6, "joint range, lower"),
        _param(a["q_max"], "q_max", 6, "joint range, upper"),
        _param(a["dq_max"], "dq_max", 6, "joint speed limits"),
        _param(a["ddq_max"], "ddq_max", 6, "joint acceleration limits"),
        _param(a["rtde_hz"], "rtde_hz", 1, "RTDE rate: q_cmd is sampled at t0 + k / rtde_hz"),
        _param(d["q0"], "q0", 6, "initial joints (the arm at rest)"),
        _param(d["latency_s"], "latency_s", 1, "command latency from sampling to effect"),
        _param(d["lookahead_time"], "lookahead_time", 1,
               "servoJ lookahead time T_la in [0.03, 0.2] s: ddq = gain [(q_ref + T_la dq_ref) - (q + T_la dq)]"),
        _param(d["gain"], "gain", 1, "servoJ gain in [100, 2000]: omega_n = sqrt(gain), zeta = T_la sqrt(gain) / 2"),
        _param(d["dt_internal"], "dt_internal", 1, "longest internal step (linear sub-steps are exact)"),
        _param(d["halt_on_stop"], "halt_on_stop", 1, "true: a protective stop brakes to rest and latches until unlock; "
                                                     "false: commands are clamped and protective_stop flags each step "
                                                     "with a clamp", "Boolean"),
        _param(d["speed_tolerance"], "speed_tolerance", 1, "relative slack of the command speed check"),
        _param(d["tcp_offset"], "tcp_offset", 1, "TCP along the flange z"),
    ]
    if on_rail:
        ports.append(_param(_LAYOUT["ur5e_mount_on_carriage"], "mount_on_carriage", 6,
                            "UR5e base [x, y, z, roll, pitch, yaw] relative to the rail point (s, 0, 0) of L"))
    else:
        ports.append(_param(_LAYOUT["ur10_base_L"], "base_L", 6, "UR10 base [x, y, z, roll, pitch, yaw] in L"))
        ports.append(_param(d["grasp_F_T"], "grasp_F_T", 6,
                            "the held mock-up body T in the flange frame [x, y, z, roll, pitch, yaw]"))
        ports.append(_param(d["fixture_T_G"], "fixture_T_G", 6,
                            "the mock-up's grasp fixture G in its body frame [x, y, z, roll, pitch, yaw]"))
    ports += [
        real("q_cmd", "input", 6, "rad", start=d["q0"]["value"],
             description="servoJ joint target, streamed (start: q0, so an unconnected arm holds still)"),
        Port("unlock", "input", "Boolean", description="clears a latched protective stop once the arm is at rest"),
    ]
    if on_rail:
        ports += [real("rail_s", "input", 1, "m", description="rail carriage position (Rail.s)"),
                  real("rail_ds", "input", 1, "m/s", description="rail carriage speed (Rail.ds)"),
                  real("rail_dds", "input", 1, "m/s^2", description="rail carriage acceleration (Rail.dds)")]
    ports += [
        real("q", "output", 6, "rad", description="measured joints"),
        real("dq", "output", 6, "rad/s", description="measured joint speeds"),
        real("ddq", "output", 6, "rad/s^2", description="joint accelerations (mean over the last internal step)"),
        *_frame_outputs("flange", "flange (DH frame 6)"),
        *_frame_outputs("tcp", "TCP (flange + tcp_offset on z)"),
    ]
    if not on_rail:
        ports += list(_frame_outputs("mockup", "held mock-up body T"))
        ports += list(_frame_outputs("fixture", "mock-up grasp fixture G"))
    ports += [
        Port("protective_stop", "output", "Boolean", description="a limit was violated (see fault_code); with "
                                                                   "halt_on_stop latched until unlock"),
        Port("fault_code", "output", "Integer", description="bits: 1 command beyond the joint range (clamped), "
                                                             "2 command faster than dq_max (rate-limited), 4 joint "
                                                             "headed into its range end faster than it could stop"),
        Port("limited", "output", "Boolean", description="the tracking ran at an acceleration or speed limit this step"),
        real("command_delay", "output", 1, "s", description="how late the arm follows a command stream at constant "
             "speed: latency_s + one RTDE period (servoJ interpolates over one period); for the lab mapping's "
             "predictor"),
    ]
    return Component(
        name=name,
        description=f"{name} under servoJ at {a['rtde_hz']['value']:g} Hz: command latency, second-order tracking "
                    f"with lookahead and gain, joint range, speed and acceleration limits, protective stop; measured "
                    f"joints and flange/TCP pose in the lab frame L",
        default_step=1.0 / a["rtde_hz"]["value"],
        ports=tuple(ports))


UR5E = ur_arm_component("ur5e")
UR10 = ur_arm_component("ur10")
