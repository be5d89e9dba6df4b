"""The capture with the lab in the loop (hybrid HIL): the simulation's motion replayed by the UR5e on its rail and the
UR10 holding the 3U mock-up, the lab's measured motion and contact wrench fed back.

The experiment plan, top to bottom:
1. The space segment is the capture scenario's (master/scripts/capture.py): Orbit -> Target, Chaser, Controller,
   the same initial condition.
2. LabMapping (500 Hz) turns the simulated TCP and target fixture, relative to the chaser base, into rail, UR5e and
   UR10 joint targets; the UR5e (500 Hz RTDE) on the Rail and the UR10 (125 Hz) follow them under servoJ, with their
   latency, limits and protective stops.
3. The contact happens in the lab: Contact takes the UR5e TCP and the mock-up fixture poses in L; the RG2 on the
   UR5e closes on the lab bar; the Hex-E (500 Hz) reads the wrench at the flange (noise, bias, gravity compensation,
   saturation); LabMapping sends the compensated wrench back as the contact wrench on the chaser TCP and, opposite,
   on the target.
4. The Controller acts on what the lab measured: the fixture pose it tracks is LabMapping's p_H_G_meas (simulated
   TCP + measured TCP -> fixture), the contact wrench is the Hex-E's. Cameras (D415, ZED) and the sun lamp run
   beside, recorded for the twin.

Run with `hils run master/scripts/capture_hil.py`; latency per arm with `--set ur5e.latency_s=0.008 --set
ur10.latency_s=0.008` (the predictor follows it through the arms' command_delay); the raw loop with `--set
lab.predictor=false --set lab.passivity=false`.
"""
from fmus.build import build
from master.scripts import capture as space
from master.system import System

STOP_S = 80.0
STEP_S = 1e-3          # s: simulation, contact and gripper at 1 kHz
LAB_MULTIPLE = 2       # LabMapping, UR5e, rail, Hex-E, cameras at 500 Hz (the UR5e's RTDE rate)
UR10_MULTIPLE = 8      # UR10 at 125 Hz
LAMP_MULTIPLE = 10     # sun lamp at 100 Hz
DECIMATION = 10        # record at 100 Hz
STOP_WHEN = space.STOP_WHEN
# the experiment's mapping: the capture's fixture, the delay compensation on (predictor and passivity controller;
# `--set lab.predictor=false --set lab.passivity=false` runs the raw loop)
LAB = {"fixture": space.TARGET["fixture"], "predictor": True, "passivity": True}
# The lab's contact: the grasp interface of the HIL set-up is compliant ("real compliance": compliant finger pads and
# a compliant mock-up mount, assumed), so that the contact's natural frequency against the light simulated target
# (0.27 kg effective at the fixture) stays within what the arms replay and the passivity controller can damp:
# sqrt(k / m) = 33 rad/s. Measured with the compensation on: 1000 N/m captures at 2/8 ms latency but loses the grasp
# at 8/8 ms, 2500 N/m fails at 2/8 ms, contact.json's 5000 N/m rings up to the Hex-E limit; 300 N/m keeps a factor
# of 3. The simulation-only capture keeps contact.json's stiff figures.
LAB_CONTACT = {"k_pen": 300.0, "d_pen": 8.0, "k_lin": 300.0, "d_lin": 8.0, "k_rot": 0.3, "d_rot": 0.02}
# The controller in the loop: a slower stow (the compliant grasp must carry the target's inertia) and a done rate
# tolerance above the held mock-up's jitter (the Hex-E noise reaches the simulation through the grasp, ~0.3 deg/s)
CONTROLLER = {"stow_speed": 0.1, "done_rate_tol": 0.02}
# servoJ tuned for the loop: gain 1000 and lookahead 0.05 s (LAB.md ranges [100, 2000], [0.03, 0.2] s) give
# omega_n = 31.6 rad/s, zeta = 0.79, well above the grasp's 19 rad/s (UR's default 300 / 0.1 s: 17.3 rad/s)
ARM = {"gain": 1000.0, "lookahead_time": 0.05}


def system() -> System:
    s = System("capture_hil", start=0.0, stop=STOP_S, step=STEP_S,
               description="capture with the lab in the loop: LabMapping -> UR5e + Rail, UR10; Contact in the lab; "
                           "Hex-E -> LabMapping -> Chaser, Target; Controller on the lab-measured fixture pose")
    s.add("orbit", build("Orbit"), step_multiple=space.ORBIT_MULTIPLE)
    s.add("target", build("Target"), parameters=dict(space.TARGET))
    s.add("chaser", build("Chaser"), parameters=dict(space.CHASER))
    s.add("controller", build("Controller"), parameters=dict(CONTROLLER), step_multiple=space.CONTROL_MULTIPLE)
    s.add("rg2", build("RG2"))
    s.add("contact", build("Contact"), parameters=dict(LAB_CONTACT))
    s.add("lab", build("LabMapping"), parameters=dict(LAB), step_multiple=LAB_MULTIPLE)
    s.add("ur5e", build("UR5e"), parameters=dict(ARM), step_multiple=LAB_MULTIPLE)
    s.add("rail", build("Rail"), step_multiple=LAB_MULTIPLE)
    s.add("ur10", build("UR10"), parameters=dict(ARM), step_multiple=UR10_MULTIPLE)
    s.add("hexe", build("HexE"), step_multiple=LAB_MULTIPLE)
    s.add("d415", build("D415"), step_multiple=LAB_MULTIPLE)
    s.add("zed", build("ZED"), step_multiple=LAB_MULTIPLE)
    s.add("sunlamp", build("SunLamp"), step_multiple=LAMP_MULTIPLE)
    c = s.connect
    # space segment
    c("orbit.n_orbit", "target.n_orbit")
    for port in ("p_H_B", "quat_H_B", "v_B_H", "q_arm", "dq_arm", "w_rw", "p_H_E", "quat_H_E", "v_E_H", "p_H_com"):
        c(f"chaser.{port}", f"controller.{port}")
    for port in ("p_H_T", "quat_H_T", "v_T_H", "w_T", "v_G_H"):
        c(f"target.{port}", f"controller.{port}")
    c("lab.p_H_G_meas", "controller.p_H_G")        # the controller tracks the fixture the lab measured
    c("lab.quat_H_G_meas", "controller.quat_H_G")
    c("controller.tau_arm", "chaser.tau_arm")
    c("controller.tau_rw", "chaser.tau_rw")
    c("controller.gripper_cmd", "rg2.close")
    c("rg2.grasp_detected", "controller.grasp_detected")
    # sim -> lab
    for port in ("p_B_E", "quat_B_E", "p_H_B", "quat_H_B"):
        c(f"chaser.{port}", f"lab.{port}")
    c("target.p_H_G", "lab.p_H_G")
    c("target.quat_H_G", "lab.quat_H_G")
    c("lab.q_ur5e_cmd", "ur5e.q_cmd")
    c("lab.q_ur10_cmd", "ur10.q_cmd")
    c("lab.rail_s_cmd", "rail.s_cmd")
    c("rail.s", "ur5e.rail_s")
    c("rail.ds", "ur5e.rail_ds")
    c("rail.dds", "ur5e.rail_dds")
    # the contact in the lab (frame L)
    c("ur5e.p_L_tcp", "contact.p_H_E")
    c("ur5e.quat_L_tcp", "contact.quat_H_E")
    c("ur5e.v_L_tcp", "contact.v_E_H")
    c("ur10.p_L_fixture", "contact.p_H_G")
    c("ur10.quat_L_fixture", "contact.quat_H_G")
    c("ur10.v_L_fixture", "contact.v_G_H")
    c("rg2.width", "contact.width")
    c("rg2.grip_force", "contact.grip_force")
    c("rg2.grasp_detected", "contact.grasped")
    c("rg2.grasp_detected", "lab.grasp_detected")
    c("ur5e.command_delay", "lab.ur5e_command_delay")   # the predictor leads each arm by its own delay
    c("ur10.command_delay", "lab.ur10_command_delay")
    # a lab device that clamps or stops aborts the capture (the lab no longer replays the simulation)
    c("ur5e.protective_stop", "lab.ur5e_protective_stop")
    c("ur10.protective_stop", "lab.ur10_protective_stop")
    c("hexe.overload", "lab.hexe_overload")
    c("lab.lab_fault", "controller.lab_fault")
    c("contact.object_width", "rg2.object_width")
    c("contact.wrench_E", "hexe.wrench_contact_L")
    for port in ("quat_L_flange", "v_L_flange", "a_L_flange"):
        c(f"ur5e.{port}", f"hexe.{port}")
    # lab -> sim
    c("ur5e.q", "lab.q_ur5e_meas")
    c("ur10.q", "lab.q_ur10_meas")
    c("rail.s_encoder", "lab.rail_s_meas")
    c("hexe.wrench_tcp_comp", "lab.wrench_tcp_comp")
    c("lab.wrench_E_meas", "chaser.wrench_E")
    c("lab.wrench_E_meas", "controller.wrench_E")
    c("lab.wrench_T_meas", "target.wrench_T")
    # cameras and the sun lamp, for the record and the twin
    c("ur5e.p_L_flange", "d415.p_L_flange")
    c("ur5e.quat_L_flange", "d415.quat_L_flange")
    for port in ("p_L_mockup", "quat_L_mockup"):
        c(f"ur10.{port}", f"d415.{port}")
        c(f"ur10.{port}", f"sunlamp.{port}")
    for port in ("p_L_mockup", "quat_L_mockup", "v_L_mockup", "a_L_mockup"):
        c(f"ur10.{port}", f"zed.{port}")
    c("orbit.s_H", "sunlamp.s_H")
    c("orbit.shadow", "sunlamp.shadow")
    c("target.quat_H_T", "sunlamp.quat_H_T")
    return s


def cor_per_impact(impacts, cor) -> list:
    """The coefficient of restitution of each impact, from the recorded counter and last value (one per new count)."""
    import numpy as np

    k = np.flatnonzero(np.diff(np.concatenate(([0], impacts.astype(int)))) > 0)
    return [float(cor[i]) for i in k]


def summarize(run_dir, result) -> dict:
    """The capture figures (as capture.py) plus the lab's: relative pose error, tracking, rail travel, violations."""
    import numpy as np
    import pyarrow.parquet as pq

    import json

    from interfaces.ur_arm import UR10, UR5E

    out = space.summarize(run_dir, result)
    used = json.loads((run_dir / "summary.json").read_text()).get("parameters", {})  # as configured for this run
    t = pq.read_table(run_dir / "signals.parquet")
    col = (lambda n: t.column(n).to_numpy())
    vec = (lambda n, k: np.stack([col(f"{n}[{i}]") for i in range(1, k + 1)], axis=1))
    d = np.linalg.norm(vec("chaser.p_H_E", 3) - vec("target.p_H_G", 3), axis=1)
    near = d < 0.1  # "in contact range": the TCP within 10 cm of the fixture
    e_p, e_r = col("lab.rel_pos_error")[1:], col("lab.rel_rot_error")[1:]
    near = near[1:]
    rms = (lambda x: float(np.sqrt(np.mean(x * x))) if x.size else None)
    s = col("rail.s")
    out.update({
        "rel_pose_err_mm_rms": rms(e_p[near]) * 1e3 if near.any() else None,
        "rel_pose_err_deg_rms": float(np.degrees(rms(e_r[near]))) if near.any() else None,
        "ur5e_track_mm_rms": rms(np.linalg.norm(vec("lab.p_L_tcp_cmd", 3) - vec("ur5e.p_L_tcp", 3), axis=1)) * 1e3,
        "ur10_track_mm_rms": rms(np.linalg.norm(vec("lab.p_L_mockup_cmd", 3) - vec("ur10.p_L_mockup", 3), axis=1))
        * 1e3,
        "rail_travel_m": float(np.abs(np.diff(s)).sum()),
        "workspace_violations": int(np.count_nonzero(np.diff((col("lab.workspace_violation") != 0).astype(int)) == 1)
                                    + int(col("lab.workspace_violation")[0] != 0)),
        "protective_stops": int(col("ur5e.protective_stop").any()) + int(col("ur10.protective_stop").any()),
        "hexe_overload": bool(col("hexe.overload").any()),
        "latency_ms": {arm: 1e3 * float(used.get(arm, {}).get("latency_s", comp.port("latency_s").starts()[0]))
                       for arm, comp in (("ur5e", UR5E), ("ur10", UR10))},
        "energy_injected_J": float(col("lab.energy_injected")[-1]),
        "energy_lab_in_J": float(col("lab.energy_lab_in")[-1]),
        "energy_sim_out_J": float(col("lab.energy_sim_out")[-1]),
        "energy_pc_J": float(col("lab.energy_pc")[-1]),
        "cor": cor_per_impact(col("lab.impacts"), col("lab.cor")),
    })
    return out
