"""Capture of a tumbling 3U CubeSat by the chaser's UR5: reach with the two-layer MPC, close, hold, stow.

The experiment plan, top to bottom:
1. Orbit (SGP4, 1 Hz) gives the orbit rate to the Target (1 kHz): the 3U tumbles at 3 deg/s about its x axis,
   its bottom fixture (id 3, normal -z_T) facing the chaser, its centre 0.45 m ahead (x_H) and 1.3 m above the base
   (z_H) - inside the stowed arm's workspace (fixture ~0.6 m from the UR5 shoulder).
2. The Controller (50 Hz) reaches: the arm MPC tracks the fixture's predicted pre-grasp pose (8 cm out along its
   normal), then the final approach; the base MPC holds the base attitude with the wheels (rotation-floating chaser).
3. Inside the capture envelope the Controller commands the RG2 (1 kHz) to close; Contact (1 kHz) turns the
   fingers' penalty contact into a friction-limited grasp coupling once the RG2 reports the grasp.
4. Impedance hold until the target no longer turns relative to the base, then the PD stow to the initial joints
   with the base attitude restored. The run ends 1 s after the phase is 'done' (or 'abort').

Run with `hils run master/scripts/capture.py`; change any parameter with --set, e.g. `--set target.w0_T[3]=0.05`
or `--set orbit.n_orbit...`; momentum tests set `--set target.n_orbit=0` and leave the orbit unconnected.
"""
from fmus.build import build
from master.system import System

STOP_S = 80.0        # s: the longest capture allowed; the run normally ends at phase 'done'
STEP_S = 1e-3        # s: dynamics, contact and gripper at 1 kHz (ARCHITECTURE.md)
CONTROL_MULTIPLE = 20  # controller at 50 Hz (its control_period parameter is 0.02 s)
ORBIT_MULTIPLE = 1000  # orbit at 1 Hz
DECIMATION = 10      # record at 100 Hz
STOP_WHEN = ("controller.phase", (5, 6), 1.0)  # phase done or abort, held 1 s

TARGET = {"fixture": 3, "p0_H_T": [0.45, 0.0, 1.3], "w0_T": [0.05236, 0.0, 0.0], "quat0_H_T": [0.0, 0.0, 0.0, 1.0],
          "v0_H_T": [0.0, 0.0, 0.0]}  # assumed initial condition (see the docstring); 3 deg/s = 0.05236 rad/s
CHASER = {"mode": 1}  # rotation-floating: the wheels hold the base attitude (facility paper)


def system(orbit: bool = True) -> System:
    s = System("capture", start=0.0, stop=STOP_S, step=STEP_S,
               description="Orbit -> Target; Controller (MPC reach, close, impedance hold, PD stow) -> Chaser, RG2; "
                           "Contact between the fingers and the fixture")
    if orbit:
        s.add("orbit", build("Orbit"), step_multiple=ORBIT_MULTIPLE)
    s.add("target", build("Target"), parameters=dict(TARGET))
    s.add("chaser", build("Chaser"), parameters=dict(CHASER))
    s.add("controller", build("Controller"), step_multiple=CONTROL_MULTIPLE)
    s.add("rg2", build("RG2"))
    s.add("contact", build("Contact"))
    if orbit:
        s.connect("orbit.n_orbit", "target.n_orbit")
    else:
        s.set("target.n_orbit", 0.0)
    for port in ("p_H_B", "quat_H_B", "v_B_H", "q_arm", "dq_arm", "w_rw", "p_H_E", "quat_H_E", "v_E_H", "p_H_com"):
        s.connect(f"chaser.{port}", f"controller.{port}")
    for port in ("p_H_T", "quat_H_T", "v_T_H", "w_T", "p_H_G", "quat_H_G", "v_G_H"):
        s.connect(f"target.{port}", f"controller.{port}")
    s.connect("controller.tau_arm", "chaser.tau_arm")
    s.connect("controller.tau_rw", "chaser.tau_rw")
    s.connect("controller.gripper_cmd", "rg2.close")
    s.connect("rg2.grasp_detected", "controller.grasp_detected")
    for port in ("p_H_E", "quat_H_E", "v_E_H"):
        s.connect(f"chaser.{port}", f"contact.{port}")
    for port in ("p_H_G", "quat_H_G", "v_G_H"):
        s.connect(f"target.{port}", f"contact.{port}")
    s.connect("rg2.width", "contact.width")
    s.connect("rg2.grip_force", "contact.grip_force")
    s.connect("rg2.grasp_detected", "contact.grasped")
    s.connect("contact.object_width", "rg2.object_width")
    s.connect("contact.wrench_E", "chaser.wrench_E")
    s.connect("contact.wrench_E", "controller.wrench_E")
    s.connect("contact.wrench_G", "target.wrench_T")
    return s


def summarize(run_dir, result) -> dict:
    """The capture figures a reader checks first (issue 4's list), from the recorded signals."""
    import numpy as np
    import pyarrow.parquet as pq

    from interfaces.controller import ABORT_REASONS, PHASES

    t = pq.read_table(run_dir / "signals.parquet")
    col = (lambda n: t.column(n).to_numpy())
    vec = (lambda n, idx: np.stack([col(f"{n}[{i}]") for i in idx], axis=1))
    time, phase = col("time"), col("controller.phase").astype(int)
    HOLD, STOW, DONE, ABORT = (PHASES.index(x) for x in ("hold", "stow", "done", "abort"))
    held = np.flatnonzero(phase == HOLD)
    closing = np.flatnonzero(phase == PHASES.index("close"))
    final = int(phase[-1])
    engaged = col("contact.engaged").astype(bool)
    captured = bool(held.size and final in (STOW, DONE) and engaged[-1])
    q = vec("chaser.quat_H_B", (1, 2, 3, 4))
    cos_half = np.clip(np.abs(q @ q[0]) / (np.linalg.norm(q, axis=1) * np.linalg.norm(q[0])), 0.0, 1.0)
    rel = vec("target.v_T_H", (4, 5, 6)) - vec("chaser.v_B_H", (4, 5, 6))
    tail = time >= time[-1] - 0.5
    status = col("controller.mpc_status").astype(int)
    solve = col("controller.mpc_solve_s")[status >= 0]
    reason = int(col("controller.abort_reason")[-1])
    return {
        "captured": captured,
        "phase_final": PHASES[final],
        "abort_reason": ABORT_REASONS[reason] if final == ABORT else "",
        "t_capture_s": float(time[held[0]]) if held.size else None,
        "grasp_pos_err_mm": float(col("controller.grasp_pos_err")[closing[0]] * 1e3) if closing.size else None,
        "grasp_att_err_deg": float(np.degrees(col("controller.grasp_att_err")[closing[0]])) if closing.size else None,
        "peak_force_N": float(col("contact.peak_force")[-1]),
        "peak_torque_Nm": float(col("contact.peak_torque")[-1]),
        "base_att_excursion_deg": float(np.degrees(2.0 * np.arccos(cos_half)).max()),
        "residual_rate_deg_s": float(np.degrees(np.linalg.norm(rel[tail], axis=1)).max()),
        "mpc_solve_ms_p50": float(np.percentile(solve, 50) * 1e3) if solve.size else None,
        "mpc_solve_ms_p99": float(np.percentile(solve, 99) * 1e3) if solve.size else None,
        "mpc_calls_recorded": int(solve.size),
        "mpc_failures": int(np.count_nonzero(status > 0)),
        "mpc_max_violation": float(col("controller.mpc_violation").max()),
    }
