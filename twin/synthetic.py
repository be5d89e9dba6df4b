"""Synthetic lab runs (approach and grasp of the mock-up) for tests, the benchmark and trying the twin without a lab."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pyarrow as pa
import pyarrow.parquet as pq

from twin.analysis import HOME_CONFIG
from twin.kinematics import LabKinematics, build_kinematics
from twin.shapes import pose
from twin.urdf import fixture_poses

# The synthetic scenario (all assumed, for demonstration only): the UR10 holds the mock-up 0.75 m in front of
# its base, long axis along the rail, fixture 1 facing the rail; the UR5e rides to it, approaches and grasps fixture 1.
MOCKUP_CENTRE_L = (3.0, 0.75, 1.15)  # m
PREGRASP_BACKOFF = 0.10              # m back along the tool axis before the final approach
SERVO_TAU = 0.02                     # s; first-order servo lag of the "followed" signals (assumed)
SERVO_DELAY = 0.008                  # s; transport delay of the followed signals (assumed, RTDE at 125-500 Hz)
IK_DAMPING = 1e-3                    # damped least squares factor (rad, m)
TUMBLE_AMPLITUDE = 0.12              # rad of wrist motion the UR10 gives the mock-up (slow tumble)
IMPACT_FORCE = 15.0                  # N peak of the synthetic contact force at grasp
IMPACT_DECAY_S = 0.05                # s, decay time of that force (assumed)


def ik(kin: LabKinematics, arm: str, T_goal: np.ndarray, config0: np.ndarray, iters: int = 300,
       frame: str | None = None) -> np.ndarray:
    """Damped least-squares IK of one arm's TCP (or `frame`) to T_goal (4x4 in L); the rail and the other arm stay."""
    model, data = kin.model, kin.model.createData()
    fid = kin.frame_id(frame or f"{arm}_tcp")
    cols = [model.idx_vs[model.getJointId(f"{arm}_joint{i}")] for i in range(1, 7)]
    sl = slice(1, 7) if arm == "ur5e" else slice(7, 13)
    goal = pin.SE3(T_goal[:3, :3].copy(), T_goal[:3, 3].copy())
    c = np.array(config0, float)
    for _ in range(iters):
        q = kin.q(c)
        pin.framesForwardKinematics(model, data, q)
        err = pin.log6(data.oMf[fid].actInv(goal)).vector
        if np.linalg.norm(err) < 1e-10:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)[:, cols]
        dq = J.T @ np.linalg.solve(J @ J.T + IK_DAMPING ** 2 * np.eye(6), err)
        c[sl] = np.mod(c[sl] + np.clip(dq, -0.5, 0.5) + np.pi, 2 * np.pi) - np.pi
    return c, float(np.linalg.norm(err))


SEEDS = [[q1, q2, q3, -np.pi / 2, -np.pi / 2, 0.0] for q1 in (np.pi / 2, np.pi, 0.0, -np.pi / 2)
         for q2, q3 in ((-np.pi / 2, np.pi / 2), (-np.pi / 3, np.pi / 3), (-2.0, 2.0), (-1.0, -1.5))]


def ik_clear(kin: LabKinematics, cm, arm: str, T_goal: np.ndarray, config0: np.ndarray, seeds=None,
             frame: str | None = None) -> np.ndarray:
    """IK from several seeds; the converged solution with the largest clearance (contact-only pairs excepted)."""
    sl = slice(1, 7) if arm == "ur5e" else slice(7, 13)
    best, best_d = None, -np.inf
    for seed in (seeds or SEEDS):
        c0 = np.array(config0, float)
        c0[sl] = seed
        c, err = ik(kin, arm, T_goal, c0, frame=frame)
        if err > 1e-8:
            continue
        R, p = cm.placements(c[None])
        d = min(cm.distance(k, R[0], p[0])[0] for k in range(len(cm.pair_a)) if not cm.pair_contact_only[k]
                and (cm.geoms[cm.pair_a[k]].robot == arm or cm.geoms[cm.pair_b[k]].robot == arm))
        if d > best_d:
            best, best_d = c, d
    if best is None:
        raise RuntimeError(f"no IK solution for the {arm} TCP at {T_goal[:3, 3]}")
    return best


def _servo(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Followed signal: delayed and first-order lagged copy of the command."""
    xd = np.empty_like(x)
    for j in range(x.shape[1]):
        xd[:, j] = np.interp(t - SERVO_DELAY, t, x[:, j])
    y = np.empty_like(x)
    y[0] = xd[0]
    dt = np.diff(t, prepend=t[0])
    for k in range(1, len(t)):
        a = dt[k] / (SERVO_TAU + dt[k])
        y[k] = y[k - 1] + a * (xd[k] - y[k - 1])
    return y


def _near(q_ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """q_ref shifted by whole turns to lie within pi of q (so that interpolation takes the short way)."""
    return q_ref + 2 * np.pi * np.round((q - q_ref) / (2 * np.pi))


def _smooth(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def scenario_configs(kin: LabKinematics) -> dict:
    """Key configurations: home, UR10 holding pose, UR5e pre-grasp and grasp (found by IK, seeds tried in turn)."""
    g = kin.scene.geometry
    fx = fixture_poses(g)
    R_L_T = np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]]).astype(float)  # x_T = -y_L, z_T = +x_L
    T_L_T = np.eye(4)
    T_L_T[:3, :3], T_L_T[:3, 3] = R_L_T, MOCKUP_CENTRE_L
    T_tcp_G = pose((0, 0, 0), g["mockup"]["grasp_rpy_tcp_G"])
    from twin.collision import build_collision_model

    cm = build_collision_model(kin)
    home = HOME_CONFIG.copy()
    c10 = ik_clear(kin, cm, "ur10", T_L_T, home, frame="mockup")
    fid = int(g["mockup"]["grasped_fixture"])
    T_L_grasp = T_L_T @ fx[fid] @ T_tcp_G
    T_L_pre = T_L_grasp @ pose((0, 0, -PREGRASP_BACKOFF))
    start = c10.copy()
    start[0] = T_L_grasp[0, 3]
    pre = ik_clear(kin, cm, "ur5e", T_L_pre, start)
    grasp, _ = ik(kin, "ur5e", T_L_grasp, pre)
    home[1:7] = _near(home[1:7], pre[1:7])
    return {"home": home, "hold": c10, "pre": pre, "grasp": grasp, "T_L_T": T_L_T}


def synthetic_commands(kin: LabKinematics, duration: float = 20.0, rate: float = 500.0) -> tuple[np.ndarray, np.ndarray]:
    """Commanded lab configurations: reach the pre-grasp pose while the UR10 tumbles the mock-up (0-40 %), approach
    (40-55 %), hold (55-75 %), back to the pre-grasp pose (75-83 %) and home (83-100 %)."""
    k = scenario_configs(kin)
    t = np.arange(int(round(duration * rate)) + 1) / rate
    u = t / duration
    home = k["home"].copy()
    home[7:] = k["hold"][7:]
    c = np.empty((len(t), 13))
    a = _smooth(u / 0.4)[:, None]
    b = _smooth((u - 0.4) / 0.15)[:, None]
    r1 = _smooth((u - 0.75) / 0.08)[:, None]
    r2 = _smooth((u - 0.83) / 0.17)[:, None]
    c[:] = home + a * (k["pre"] - home)
    c[:] = c + b * (k["grasp"] - k["pre"])
    c[:] = c + r1 * (k["pre"] - k["grasp"]) + r2 * (home - k["pre"])
    tumble = TUMBLE_AMPLITUDE * np.sin(2 * np.pi * t / max(duration / 3, 1e-3))[:, None] * np.array([0, 0, 0, 1, 0.6, 1])
    c[:, 7:] = k["hold"][7:] + tumble * (1 - _smooth((u - 0.3) / 0.1))[:, None]
    return t, c


def write_synthetic_run(directory: Path | str, duration: float = 20.0, rate: float = 500.0,
                        kin: LabKinematics | None = None, with_space: bool = True) -> Path:
    """A run directory with signals.parquet (lab commands and followed values, contact wrench, phases, space signals
    named as the lab's FMUs will record them) and summary.json."""
    kin = kin or build_kinematics()
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    t, cmd = synthetic_commands(kin, duration, rate)
    meas = _servo(t, cmd)
    cols = {"time": t, "mapping.rail_s_cmd": cmd[:, 0], "rail.s": meas[:, 0]}
    for i in range(6):
        cols[f"mapping.q_ur5e_cmd[{i + 1}]"] = cmd[:, 1 + i]
        cols[f"mapping.q_ur10_cmd[{i + 1}]"] = cmd[:, 7 + i]
        cols[f"ur5e.q[{i + 1}]"] = meas[:, 1 + i]
        cols[f"ur10.q[{i + 1}]"] = meas[:, 7 + i]
    _, p = kin.frame_placements(meas, ["ur5e_tcp", "ur10_tcp"])
    for i in range(3):
        cols[f"ur5e.p_L_tcp[{i + 1}]"] = p[:, 0, i]
        cols[f"ur10.p_L_tcp[{i + 1}]"] = p[:, 1, i]
    u = t / duration
    phase = np.select([u < 0.4, u < 0.55, u < 0.57, u < 0.75], [0, 1, 2, 3], 4).astype(float)
    t_grasp = 0.55 * duration
    f = np.where(t >= t_grasp, IMPACT_FORCE * np.exp(-(t - t_grasp) / IMPACT_DECAY_S), 0.0)
    rng = np.random.default_rng(6)
    for i, w in enumerate((0.2, 1.0, 0.1, 0.01, 0.005, 0.002)):
        cols[f"contact.wrench_E[{i + 1}]"] = f * w + 0.02 * rng.standard_normal(len(t)) * (i < 3)
    cols["controller.phase"] = phase
    if with_space:
        w = np.array([0.05, -0.03, 0.1])
        ang = np.linalg.norm(w) * t
        axis = w / np.linalg.norm(w)
        quat = np.column_stack([np.sin(ang / 2)[:, None] * axis, np.cos(ang / 2)])
        gap = 2.0 - 1.8 * _smooth(u / 0.55)
        for i in range(3):
            cols[f"chaser.p_H_B[{i + 1}]"] = np.zeros(len(t))
            cols[f"target.p_H_T[{i + 1}]"] = np.array([0.0, 2.0, 0.0])[i] * np.ones(len(t))
            cols[f"target.p_H_G[{i + 1}]"] = np.array([0.07, 2.0, 0.0])[i] * np.ones(len(t))
            cols[f"chaser.p_H_E[{i + 1}]"] = np.array([0.07, 2.0, 0.0])[i] - (i == 1) * gap
            cols[f"orbit.s_H[{i + 1}]"] = np.array([np.cos(0.001 * t), np.sin(0.001 * t), 0 * t])[i]
        for i in range(4):
            cols[f"chaser.quat_H_B[{i + 1}]"] = np.array([0, 0, 0, 1.0])[i] * np.ones(len(t))
            cols[f"target.quat_H_T[{i + 1}]"] = quat[:, i]
        for i in range(6):
            cols[f"chaser.q_arm[{i + 1}]"] = np.array([0.0, -2.5, 2.3, -1.37, -1.5708, 0.0])[i] + 0 * t
        cols["orbit.shadow"] = np.zeros(len(t))
    pq.write_table(pa.table(cols), d / "signals.parquet")
    (d / "summary.json").write_text(json.dumps({"script": "twin/synthetic.py", "system": "synthetic_lab_grasp",
                                                "sim_time_s": float(t[-1]), "completed": True}, indent=2) + "\n")
    return d
