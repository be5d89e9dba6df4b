"""Ports of the Controller component: capture supervisor, two-layer MPC, on-off gripper, impedance hold, PD stow."""
from __future__ import annotations

from interfaces.ports import Component, Port, load_set, param, real

_SET = load_set("controller.json")
_Q0 = [0.0, 0.0, 0.0, 1.0]

# the codes of the phase and abort_reason outputs (models/control/phases.py and the run summary use these)
PHASES = ("approach", "reach", "close", "hold", "stow", "done", "abort")
ABORT_REASONS = (
    "",
    "target fixture outside the arm's workspace (reach_min..reach_max from the shoulder)",
    "target tumble rate above tumble_rate_max",
    "capture envelope not reached within t_reach_max",
    "no grasp detected within t_close_max of the close command",
    "MPC solver failed (see mpc_status)",
    "contact wrench above the F/T sensor limits",
    "controller limits cannot be met (a zero torque, speed or acceleration limit)",
    "grasp lost while holding or stowing the target",
    "the lab reported a fault (protective stop, workspace violation or F/T overload: see LabMapping.lab_fault)",
)
CONTROLLER = Component(
    name="Controller",
    description="Capture controller: phases 0 approach, 1 reach (two-layer MPC: arm tracks the fixture's predicted "
                "pose, wheels hold the base attitude), 2 close (on-off gripper), 3 hold (impedance), 4 stow (PD), "
                "5 done, 6 abort (safe hold: arm braked, wheels at zero torque, reason in abort_reason)",
    default_step=_SET["control_period"]["value"],
    wall_clock_outputs=("mpc_solve_s",),
    ports=tuple(param(_SET, n) for n in _SET if not n.startswith("_")) + (
        Port("solver", "parameter", "String", start="qpoases", variability="fixed",
             description="QP solver of both MPC layers: qpoases or daqp (CasADi conic plugins)",
             source="assumed: qpOASES, an active-set solver that hot-starts from the previous call"),
        # from the chaser
        real("p_H_B", "input", 3, "m", "H", description="base position"),
        real("quat_H_B", "input", 4, "1", "H", start=_Q0, description="base attitude"),
        real("v_B_H", "input", 6, "m/s, rad/s", "H", description="base twist"),
        real("q_arm", "input", 6, "rad", start=_SET["q_home"]["value"], description="arm joints"),
        real("dq_arm", "input", 6, "rad/s", description="arm joint rates"),
        real("w_rw", "input", 3, "rad/s", "B", description="wheel speeds relative to the base"),
        real("p_H_E", "input", 3, "m", "H", description="TCP position"),
        real("quat_H_E", "input", 4, "1", "H", start=_Q0, description="gripper attitude"),
        real("v_E_H", "input", 6, "m/s, rad/s", "H", description="TCP twist"),
        real("p_H_com", "input", 3, "m", "H", description="chaser centre of mass"),
        # from the target (in the lab: from the cameras and the lab mapping)
        real("p_H_T", "input", 3, "m", "H", description="target centre of mass"),
        real("quat_H_T", "input", 4, "1", "H", start=_Q0, description="target attitude"),
        real("v_T_H", "input", 6, "m/s, rad/s", "H", description="target twist relative to H"),
        real("w_T", "input", 3, "rad/s", "T", description="target body rates"),
        real("p_H_G", "input", 3, "m", "H", description="grasp fixture position"),
        real("quat_H_G", "input", 4, "1", "H", start=_Q0, description="grasp fixture attitude"),
        real("v_G_H", "input", 6, "m/s, rad/s", "H", description="grasp fixture twist"),
        # from the gripper and the force sensor
        Port("grasp_detected", "input", "Boolean", description="RG2 grasp detected"),
        real("wrench_E", "input", 6, "N, N m", "H", description="measured contact wrench on the gripper, about E"),
        Port("lab_fault", "input", "Integer", description="HIL: the lab's fault bits (LabMapping.lab_fault); any bit "
             "aborts to a safe hold. 0 (unconnected) in the simulation-only capture"),
        # commands
        real("tau_arm", "output", 6, "N m", description="arm joint torques"),
        real("tau_rw", "output", 3, "N m", "B", description="wheel motor torques"),
        Port("gripper_cmd", "output", "Boolean", description="true: close the gripper"),
        Port("phase", "output", "Integer", description="0 approach, 1 reach, 2 close, 3 hold, 4 stow, 5 done, 6 abort"),
        Port("abort_reason", "output", "Integer",
             description="0 none, 1 out of reach, 2 tumble too fast, 3 reach timeout, 4 grasp timeout, "
                         "5 MPC failed, 6 wrench limit, 7 limits infeasible, 8 grasp lost"),
        real("mpc_solve_s", "output", 1, "s", description="solve time of both MPC layers in this call (0: not run)"),
        Port("mpc_status", "output", "Integer",
             description="-1 not run, 0 solved, 1 not converged, 2 infeasible, 3 solver error"),
        real("mpc_violation", "output", 1, "1", description="largest constraint violation of the plans (0: feasible)"),
        real("grasp_pos_err", "output", 1, "m", description="TCP distance from the grasp pose"),
        real("grasp_att_err", "output", 1, "rad", description="TCP attitude error to the grasp pose"),
        real("grasp_rel_speed", "output", 1, "m/s", description="TCP speed relative to the grasp point"),
        real("grasp_rel_rate", "output", 1, "rad/s", description="gripper angular rate relative to the fixture"),
    ),
)
