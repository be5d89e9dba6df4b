"""One run seen by the twin: lab and space signals, collision preview, lighting and the grasp moment, for replay and report."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from master.errors import HilsError
from twin.collision import CollisionModel, build_collision_model
from twin.kinematics import CONFIG_JOINTS, LabKinematics, build_kinematics
from twin.lighting import FACES, LIGHTING_RATE_HZ, LabLighting, lab_lighting, space_lighting
from twin.preview import DEFAULT_MARGIN_M, PreviewResult, preview
from twin.run import Run, open_run
from twin.scene import Light, load_scene, use_run_fixture
from twin.trajectory import validate

# Where a run records only part of the lab, the rest stands at this configuration (rail_s m, UR5e q, UR10 q in rad).
HOME_CONFIG = np.array([3.0, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0,
                        np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
# assumed: carriage mid-rail, both arms in the usual UR "ready" pose, the UR10 turned to face the rail
GRASP_FORCE_N = 1.0  # N; assumed: a contact force above 1 N (well over the Hex-E noise floor) marks the grasp
GRASP_PHASE = 2      # assumed: controller.phase counts approach 0, MPC reach 1, close gripper 2, impedance 3, stow 4
                     # (ARCHITECTURE.md's order); used only when no contact wrench is recorded


@dataclass
class LabSignals:
    config_cmd: np.ndarray | None     # (N, 13) commanded rail and joints
    config_meas: np.ndarray | None    # (N, 13) followed (measured) rail and joints
    tcp_cmd: dict                     # arm -> (N, 3) TCP position in L of the commanded configuration (FK)
    tcp_followed: dict                # arm -> (N, 3) recorded p_L_tcp, else FK of the measured configuration
    tcp_followed_source: dict         # arm -> "recorded" | "FK of measured joints"
    notes: list
    cmd_complete: bool = False        # rail and both arms commanded (what the preview needs)

    @property
    def config_anim(self) -> np.ndarray:
        return self.config_meas if self.config_meas is not None else self.config_cmd


@dataclass
class SpaceSignals:
    v: dict  # name -> array, for what is recorded: p_H_B, quat_H_B, q_arm, p_H_E, p_H_T, quat_H_T, p_H_G, ...

    def get(self, k):
        return self.v.get(k)


@dataclass
class RunAnalysis:
    run: Run
    kin: LabKinematics
    cm: CollisionModel
    time: np.ndarray
    lab: LabSignals | None
    space: SpaceSignals | None
    wrench: np.ndarray | None
    phase: np.ndarray | None
    preview: PreviewResult | None
    preview_note: str
    lab_light: LabLighting | None
    space_light: tuple | None          # (time, cos (N, 6), sun (N,), lit (N, 6))
    lamps: list | None
    grasp_index: int
    grasp_rule: str
    notes: list = field(default_factory=list)

    @property
    def grasp_time(self) -> float:
        return float(self.time[self.grasp_index])

    def flags(self) -> dict:
        """The twin's section of summary.json."""
        out = {"grasp_time_s": self.grasp_time, "grasp_rule": self.grasp_rule, "notes": self.notes}
        if self.preview is not None:
            p = self.preview
            out["preview"] = {"clear": p.clear, "collision_clear": p.collision_clear, "limits_clear": p.limits_clear,
                              "margin_m": p.margin,
                              "first_contact": None if p.first_contact is None else
                              {"time_s": p.first_contact.time, "bodies": [p.first_contact.body_a, p.first_contact.body_b],
                               "distance_m": p.first_contact.distance},
                              "first_margin_violation": None if p.first_violation is None else
                              {"time_s": p.first_violation.time,
                               "bodies": [p.first_violation.body_a, p.first_violation.body_b],
                               "distance_m": p.first_violation.distance},
                              "min_clearance_m": None if p.min_clearance is None else p.min_clearance.distance,
                              "limit_violations": [f"{v.kind} {v.column} at t={v.time:.6g} s" for v in
                                                   p.limit_violations]}
        else:
            out["preview"] = {"skipped": self.preview_note}
        light = {}
        if self.lab_light is not None:
            L = self.lab_light
            gi = int(np.argmin(np.abs(L.time - self.grasp_time)))
            light["lab_glare"] = bool(L.glare.any())
            light["lab_glare_first_s"] = float(L.time[np.argmax(L.glare)]) if L.glare.any() else None
            light["lab_max_shadow_fraction"] = float(L.shadow.max())
            light["lab_shadow_on_mockup"] = bool(L.shadow.max() > 0.0)
            light["lab_lit_faces_at_grasp"] = [FACES[f] for f in np.where(L.lit[gi])[0]]
            light["lab_shadow_at_grasp"] = {FACES[f]: float(L.shadow[gi, f]) for f in np.where(L.lit[gi])[0]}
        if self.space_light is not None:
            ts, cos, sun, lit = self.space_light
            gi = int(np.argmin(np.abs(ts - self.grasp_time)))
            light["space_sunlit_faces_at_grasp"] = [FACES[f] for f in np.where(lit[gi])[0]]
            light["space_eclipse"] = bool((sun < 1.0).any())
            light["space_panel_lit_fraction_of_time"] = float(lit[:, 4].mean())
        out["lighting"] = light
        return out


# ----------------------------------------------------------------------------------------------------------------------
def _lab_signals(run: Run, kin: LabKinematics) -> LabSignals | None:
    """Lab commands and followed values, each part optional; None when the run has no lab signal at all."""
    notes = []
    cmd_parts = {"rail": run.vector("rail_s_cmd", 1), "ur5e": run.vector("q_ur5e_cmd", 6),
                 "ur10": run.vector("q_ur10_cmd", 6)}
    rail_meas = run.vector("rail_s", 1)
    if rail_meas is None and "rail.s" in run.columns:
        rail_meas = run.column("rail.s")
    meas_parts = {"rail": rail_meas, "ur5e": run.vector("q", 6, "ur5e"), "ur10": run.vector("q", 6, "ur10")}
    if all(v is None for v in list(cmd_parts.values()) + list(meas_parts.values())):
        return None

    def assemble(parts, label):
        if all(v is None for v in parts.values()):
            return None
        c = np.tile(HOME_CONFIG, (len(run.time), 1))
        for name, sl in (("rail", slice(0, 1)), ("ur5e", slice(1, 7)), ("ur10", slice(7, 13))):
            if parts[name] is None:
                notes.append(f"no {label} {name} signal: shown at the home configuration")
            else:
                c[:, sl] = parts[name].reshape(len(run.time), -1)
        return c

    cmd = assemble(cmd_parts, "commanded")
    meas = assemble(meas_parts, "followed")
    for c, label in ((cmd, "commanded"), (meas, "followed")):
        if c is not None:
            validate(run.signals_file, run.time, c, tuple(f"{label} {n}" for n in CONFIG_JOINTS),
                     kin.scene.layout.rail_length, "time", 1)
    tcp_cmd, tcp_f, src = {}, {}, {}
    p_cmd = kin.frame_placements(cmd, ["ur5e_tcp", "ur10_tcp"])[1] if cmd is not None else None
    p_meas = None
    for i, arm in enumerate(("ur5e", "ur10")):
        if p_cmd is not None:
            tcp_cmd[arm] = p_cmd[:, i]
        rec = run.vector("p_L_tcp", 3, arm)
        if rec is not None:
            tcp_f[arm], src[arm] = rec, "recorded p_L_tcp"
        elif meas is not None:
            if p_meas is None:
                p_meas = kin.frame_placements(meas, ["ur5e_tcp", "ur10_tcp"])[1]
            tcp_f[arm], src[arm] = p_meas[:, i], "FK of the measured joints"
    complete = all(v is not None for v in cmd_parts.values())
    return LabSignals(cmd, meas, tcp_cmd, tcp_f, src, notes, complete)


SPACE_PORTS = (("p_H_B", 3), ("quat_H_B", 4), ("q_arm", 6), ("p_H_E", 3), ("quat_H_E", 4), ("p_H_T", 3),
               ("quat_H_T", 4), ("p_H_G", 3), ("quat_H_G", 4))


def _space_signals(run: Run) -> SpaceSignals | None:
    v = {}
    for port, n in SPACE_PORTS:
        a = run.vector(port, n)
        if a is not None:
            v[port] = a
    s_inst = run.find("s_H", None, 3)
    if s_inst is not None:
        v["s_H"] = run.vector("s_H", 3, s_inst)
        if f"{s_inst}.shadow" in run.columns:
            v["shadow"] = run.column(f"{s_inst}.shadow")
    return SpaceSignals(v) if v else None


def _lamps(run: Run, scene, times_idx: np.ndarray) -> list:
    """The lamp at each lighting sample: the SunLamp FMU's recorded pose (p_L_lamp, quat_L_lamp: optical axis z
    towards the mock-up; interfaces/sunlamp.py) if recorded, else the scene file's lamp. A recorded intensity <= 0
    (eclipse) switches it off (None)."""
    inst = run.find("p_L_lamp", None, 3)
    p = run.vector("p_L_lamp", 3, inst) if inst else None
    quat = run.vector("quat_L_lamp", 4, inst) if inst else None
    inten = None
    if inst is not None and f"{inst}.intensity" in run.columns:
        inten = run.column(f"{inst}.intensity")
    lamp = scene.lamp
    out = []
    for k in times_idx:
        if inten is not None and inten[k] <= 0.0:
            out.append(None)
            continue
        pos = lamp.position if p is None else p[k]
        if quat is not None and np.linalg.norm(quat[k]) > 1e-9:
            direction = Rotation.from_quat(quat[k]).apply([0.0, 0.0, 1.0])
        elif p is not None:
            direction = lamp.position + lamp.direction - pos  # keep aiming at the scene lamp's aim point
            direction = direction / np.linalg.norm(direction)
        else:
            direction = lamp.direction
        out.append(Light(np.asarray(pos, float), np.asarray(direction, float), lamp.half_angle))
    return out


def _decimate(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of samples at most rate_hz apart (always the first and the last)."""
    if len(t) < 2:
        return np.arange(len(t))
    grid = np.arange(t[0], t[-1], 1.0 / rate_hz)
    idx = np.unique(np.concatenate([np.searchsorted(t, grid), [len(t) - 1]]))
    return idx[idx < len(t)]


def _grasp(a_time, lab, space, wrench, phase, kin) -> tuple[int, str]:
    if wrench is not None:
        f = np.linalg.norm(wrench[:, :3], axis=1)
        hit = np.where(f > GRASP_FORCE_N)[0]
        if hit.size:
            return int(hit[0]), f"first contact force above {GRASP_FORCE_N:g} N (contact wrench)"
    if phase is not None:
        hit = np.where(np.round(phase) == GRASP_PHASE)[0]
        if hit.size:
            return int(hit[0]), f"controller.phase reaches {GRASP_PHASE} (close gripper)"
    if lab is not None:
        fid = kin.scene.geometry["mockup"]["grasped_fixture"]
        R, p = kin.frame_placements(lab.config_anim, ["ur5e_tcp", f"mockup_fixture_{fid}"])
        return int(np.argmin(np.linalg.norm(p[:, 0] - p[:, 1], axis=1))), "closest approach of the UR5e TCP to the " \
                                                                            f"grasped fixture {fid} (lab)"
    if space is not None and space.get("p_H_E") is not None and space.get("p_H_G") is not None:
        d = np.linalg.norm(space.get("p_H_E") - space.get("p_H_G"), axis=1)
        return int(np.argmin(d)), "closest approach of the chaser TCP E to the grasp fixture G (space)"
    return len(a_time) - 1, "no grasp signal recorded: the last sample"


def analyse_run(path, scene_path=None, margin: float = DEFAULT_MARGIN_M, kin: LabKinematics | None = None,
                cm: CollisionModel | None = None) -> RunAnalysis:
    """Everything the replay and the report show about one run directory."""
    run = open_run(path)
    if kin is None:
        scene = load_scene(scene_path) if scene_path is not None else load_scene()
        kin = build_kinematics(use_run_fixture(scene, path))
    cm = cm or build_collision_model(kin)
    t = run.time
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t))) if not np.all(np.isfinite(t)) else int(np.argmax(np.diff(t) <= 0)) + 1
        raise HilsError(f"row {k + 1}: time is not strictly increasing and finite", file=run.signals_file,
                        variable="time")
    lab = _lab_signals(run, kin)
    space = _space_signals(run)
    wrench = run.vector("wrench_E", 6)
    phase = run.vector("phase", 1)
    notes = []
    pv, note = None, ""
    if lab is not None and lab.cmd_complete:
        traj = validate(run.signals_file, t, lab.config_cmd, tuple(f"cmd {n}" for n in CONFIG_JOINTS),
                        kin.scene.layout.rail_length, "time", 1)
        pv = preview(cm, traj, margin)
    elif lab is None:
        note = "no lab signals recorded (space segment only)"
    else:
        note = "lab commands incomplete (the preview needs *.rail_s_cmd, *.q_ur5e_cmd[1..6], *.q_ur10_cmd[1..6])" \
            if lab.config_cmd is not None else "no lab commands recorded"
    lab_light = lamps = None
    idx = _decimate(t, LIGHTING_RATE_HZ)
    if lab is not None:
        lamps = _lamps(run, kin.scene, idx)
        lab_light = lab_lighting(kin, t[idx], lab.config_anim[idx], lamps)
    space_light = None
    if space is not None and space.get("quat_H_T") is not None and space.get("s_H") is not None:
        q = space.get("quat_H_T")
        nq = np.linalg.norm(q, axis=1)
        q = np.where(nq[:, None] > 1e-9, q / np.maximum(nq, 1e-12)[:, None], [0.0, 0.0, 0.0, 1.0])
        s = space.get("s_H")
        cos, sun, lit = space_lighting(q, s / np.linalg.norm(s, axis=1, keepdims=True), space.get("shadow"))
        space_light = (t, cos, sun, lit)
    gi, rule = _grasp(t, lab, space, wrench, phase, kin)
    if lab is not None:
        notes += lab.notes
    return RunAnalysis(run, kin, cm, t, lab, space, wrench, phase, pv, note, lab_light, space_light, lamps, gi, rule,
                       notes)
