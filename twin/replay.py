"""Rerun recording of a run: lab meshes and animated robots, the space scene, time series, markers and a blueprint."""
from __future__ import annotations

import time as _time
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from scipy.spatial.transform import Rotation

from models.chaser_model import load_params as load_chaser_params
from twin.analysis import RunAnalysis, analyse_run, _decimate
from twin.collision import GROUPS
from twin.kinematics import UR5E, UR10
from twin.lighting import FACE_NORMALS, FACES
from twin.shapes import capsule_between, pose
from twin.urdf import dh_offset

APP_ID = "space_hils_twin"
TIMELINE = "time"
REPLAY_3D_RATE_HZ = 100.0  # Hz; assumed: smooth 3D playback; the time series keep every recorded sample
CHASER_LINK_RADIUS = 0.045  # m; assumed: drawing radius of the simulated UR5's links (space view only)
LAMP_ARROW_M = 0.8          # m; length of the drawn lamp beam axis
COLORS = {"cmd": (230, 120, 30), "followed": (40, 120, 220), "x": (220, 60, 60), "y": (60, 170, 60),
          "z": (60, 90, 220)}


def _mesh(rec, path: str, mesh) -> None:
    colors = np.asarray(mesh.visual.vertex_colors)[:, :4]
    rec.log(path, rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, np.float32),
                            triangle_indices=np.asarray(mesh.faces, np.uint32),
                            vertex_normals=np.asarray(mesh.vertex_normals, np.float32), vertex_colors=colors),
            static=True)


def _transforms(rec, path: str, t: np.ndarray, R: np.ndarray, p: np.ndarray) -> None:
    quat = Rotation.from_matrix(R).as_quat()  # [x, y, z, w]
    rr.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                    columns=rr.Transform3D.columns(translation=p, quaternion=quat), recording=rec)


def _series(rec, path: str, t: np.ndarray, y: np.ndarray, name: str, color) -> None:
    rec.log(path, rr.SeriesLines(names=name, colors=[color]), static=True)
    rr.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                    columns=rr.Scalars.columns(scalars=np.asarray(y, float)), recording=rec)


def _blueprint(a: RunAnalysis) -> rrb.Blueprint:
    spatial, series = [], []
    if a.lab is not None:
        spatial.append(rrb.Spatial3DView(name="lab (frame L)", origin="/lab"))
        series += [rrb.TimeSeriesView(name="UR5e TCP: commanded vs followed", origin="/series/tcp/ur5e"),
                   rrb.TimeSeriesView(name="UR10 TCP: commanded vs followed", origin="/series/tcp/ur10"),
                   rrb.TimeSeriesView(name="joint angles", origin="/series/joints")]
    if a.space is not None:
        spatial.append(rrb.Spatial3DView(name="space (Hill frame H)", origin="/space"))
        series.append(rrb.TimeSeriesView(name="chaser TCP E and fixture G (H)", origin="/series/space"))
    if a.wrench is not None:
        series.append(rrb.TimeSeriesView(name="contact wrench (N, N m, H)", origin="/series/wrench"))
    if a.phase is not None:
        series.append(rrb.TimeSeriesView(name="controller phase", origin="/series/phase"))
    if a.preview is not None:
        series.append(rrb.TimeSeriesView(name="collision preview: clearance (m)", origin="/series/clearance"))
    if a.lab_light is not None or a.space_light is not None:
        series.append(rrb.TimeSeriesView(name="lighting", origin="/series/lighting"))
    left = rrb.Vertical(*spatial, rrb.TextLogView(name="markers", origin="/markers"),
                        row_shares=[3] * len(spatial) + [1])
    right = rrb.Tabs(*series) if series else rrb.TextLogView(origin="/markers")
    return rrb.Blueprint(rrb.Horizontal(left, right, column_shares=[3, 2]), collapse_panels=False)


def _lab(rec, a: RunAnalysis) -> None:
    kin = a.kin
    rec.log("lab", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    links = {lk.name for lk in kin.robot.links}
    for obj in kin.scene.objects:
        if obj.name not in links:
            _mesh(rec, f"lab/static/{obj.name}", obj.shape.mesh())
    idx = _decimate(a.time, REPLAY_3D_RATE_HZ)
    t3 = a.time[idx]
    named = [lk for lk in kin.robot.links if lk.mesh() is not None]
    R, p = kin.frame_placements(a.lab.config_anim[idx], [lk.name for lk in named])
    for k, lk in enumerate(named):
        path = f"lab/robots/{lk.name}"
        _mesh(rec, path, lk.mesh())
        if np.ptp(p[:, k], axis=0).max() == 0.0 and np.ptp(R[:, k], axis=0).max() == 0.0:
            rec.log(path, rr.Transform3D(translation=p[0, k], mat3x3=R[0, k]), static=True)
        else:
            _transforms(rec, path, t3, R[:, k], p[:, k])
    for arm in ("ur5e", "ur10"):
        if arm in a.lab.tcp_cmd:
            pc = a.lab.tcp_cmd[arm]
            rec.log(f"lab/paths/{arm}_cmd", rr.LineStrips3D([pc[idx]], colors=[COLORS["cmd"]], radii=0.002), static=True)
            rr.send_columns(f"lab/tcp/{arm}_cmd", indexes=[rr.TimeColumn(TIMELINE, duration=t3)],
                            columns=rr.Points3D.columns(positions=pc[idx]), recording=rec)
            rec.log(f"lab/tcp/{arm}_cmd", rr.Points3D.from_fields(colors=[COLORS["cmd"]], radii=0.012), static=True)
        if arm in a.lab.tcp_followed:
            pf = a.lab.tcp_followed[arm]
            rec.log(f"lab/paths/{arm}_followed", rr.LineStrips3D([pf[idx]], colors=[COLORS["followed"]], radii=0.002),
                    static=True)
    if a.lamps:  # the lamp (scene file, or the SunLamp FMU's recorded pose) at the lighting rate; off: no arrow
        pos = np.array([lp.position if lp is not None else kin.scene.lamp.position for lp in a.lamps])
        vec = np.array([lp.direction * LAMP_ARROW_M if lp is not None else np.zeros(3) for lp in a.lamps])
        rec.log("lab/lamp_beam", rr.Arrows3D.from_fields(colors=[(255, 220, 90)]), static=True)
        rr.send_columns("lab/lamp_beam", indexes=[rr.TimeColumn(TIMELINE, duration=a.lab_light.time)],
                        columns=rr.Arrows3D.columns(origins=pos, vectors=vec), recording=rec)
    if a.lab_light is not None:  # face colours of the mock-up: lit (yellow), shadowed part (violet), dark (grey)
        L = a.lab_light
        env = np.asarray(kin.scene.geometry["mockup"]["envelope"])
        centres = FACE_NORMALS * (env / 2 + 0.004)[None, :]
        col = np.where(L.lit[..., None], np.array([255, 210, 40]), np.array([70, 70, 80]))
        col = np.where((L.shadow > 0)[..., None], (col * (1 - L.shadow[..., None]) +
                                                   np.array([150, 60, 200]) * L.shadow[..., None]), col)
        n = len(L.time)
        rec.log("lab/robots/mockup/faces", rr.Points3D.from_fields(radii=0.012), static=True)
        rr.send_columns("lab/robots/mockup/faces", indexes=[rr.TimeColumn(TIMELINE, duration=L.time)],
                        columns=rr.Points3D.columns(positions=np.tile(centres, (n, 1)),
                                                    colors=col.reshape(-1, 3).astype(np.uint8)).partition([6] * n),
                        recording=rec)


def _chaser_links(q_arm: np.ndarray):
    """Poses of the simulated UR5's DH frames 1..6 in the chaser base B (N, 6, 4, 4), and the link segments."""
    cp = load_chaser_params()
    T = np.tile(pose(cp.arm_mount_p_B, cp.arm_mount_rpy_B), (len(q_arm), 1, 1))
    frames, segs = [], []
    for i in range(6):
        c, s = np.cos(q_arm[:, i]), np.sin(q_arm[:, i])
        Rz = np.zeros((len(q_arm), 4, 4))
        Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1] = c, -s, s, c
        Rz[:, 2, 2] = Rz[:, 3, 3] = 1.0
        L = dh_offset(cp.arm_d[i], cp.arm_a[i], cp.arm_alpha[i])
        T = T @ Rz @ L
        frames.append(T.copy())
        back = np.linalg.inv(L)[:3, 3]  # the previous joint's origin seen from DH frame i (independent of q)
        segs.append(back)
    return np.stack(frames, axis=1), segs


def _space(rec, a: RunAnalysis) -> None:
    sp, t = a.space, a.time
    rec.log("space", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    idx = _decimate(t, REPLAY_3D_RATE_HZ)
    t3 = t[idx]
    cp = load_chaser_params()
    if sp.get("p_H_B") is not None and sp.get("quat_H_B") is not None:
        rr.send_columns("space/chaser", indexes=[rr.TimeColumn(TIMELINE, duration=t3)],
                        columns=rr.Transform3D.columns(translation=sp.get("p_H_B")[idx],
                                                       quaternion=sp.get("quat_H_B")[idx]), recording=rec)
        rec.log("space/chaser/bus", rr.Boxes3D(half_sizes=[np.asarray(cp.base_size) / 2], colors=[(200, 170, 80)],
                                               fill_mode="solid"), static=True)
        if sp.get("q_arm") is not None:
            frames, segs = _chaser_links(sp.get("q_arm")[idx])
            for i in range(6):
                path = f"space/chaser/arm/link{i + 1}"
                m = capsule_between(segs[i], (0, 0, 0), CHASER_LINK_RADIUS, (190, 194, 198, 255)).mesh() \
                    if np.linalg.norm(segs[i]) > 1e-9 else None
                if m is not None:
                    _mesh(rec, path, m)
                _transforms(rec, path, t3, frames[:, i, :3, :3], frames[:, i, :3, 3])
    if sp.get("p_H_T") is not None and sp.get("quat_H_T") is not None:
        env = np.asarray(a.kin.scene.geometry["mockup"]["envelope"])
        rr.send_columns("space/target", indexes=[rr.TimeColumn(TIMELINE, duration=t3)],
                        columns=rr.Transform3D.columns(translation=sp.get("p_H_T")[idx],
                                                       quaternion=sp.get("quat_H_T")[idx]), recording=rec)
        rec.log("space/target/body", rr.Boxes3D(half_sizes=[env / 2], colors=[(215, 225, 230)], fill_mode="solid"),
                static=True)
        rec.log("space/target/panel", rr.Boxes3D(half_sizes=[[env[0] / 2, env[1] / 2, 0.002]],
                                                 centers=[[0, 0, env[2] / 2]], colors=[(25, 45, 120)],
                                                 fill_mode="solid"), static=True)
    for port, color in (("p_H_E", COLORS["cmd"]), ("p_H_G", COLORS["followed"])):
        if sp.get(port) is not None:
            x = sp.get(port)
            rec.log(f"space/paths/{port}", rr.LineStrips3D([x[idx]], colors=[color], radii=0.004), static=True)
            rec.log(f"space/points/{port}", rr.Points3D.from_fields(colors=[color], radii=0.02), static=True)
            rr.send_columns(f"space/points/{port}", indexes=[rr.TimeColumn(TIMELINE, duration=t3)],
                            columns=rr.Points3D.columns(positions=x[idx]), recording=rec)
    if sp.get("s_H") is not None and sp.get("p_H_T") is not None:
        s = sp.get("s_H")[idx]
        s = s / np.linalg.norm(s, axis=1, keepdims=True)
        rec.log("space/sun", rr.Arrows3D.from_fields(colors=[(255, 220, 90)]), static=True)
        rr.send_columns("space/sun", indexes=[rr.TimeColumn(TIMELINE, duration=t3)],
                        columns=rr.Arrows3D.columns(origins=sp.get("p_H_T")[idx], vectors=0.5 * s), recording=rec)


def _time_series(rec, a: RunAnalysis) -> None:
    t = a.time
    if a.lab is not None:
        for arm in ("ur5e", "ur10"):
            for src, data in (("cmd", a.lab.tcp_cmd), ("followed", a.lab.tcp_followed)):
                if arm in data:
                    for i, ax in enumerate("xyz"):
                        _series(rec, f"series/tcp/{arm}/{ax}/{src}", t, data[arm][:, i], f"{arm} {ax} {src}",
                                COLORS[src] if src == "cmd" else COLORS[ax])
        for label, c in (("cmd", a.lab.config_cmd), ("meas", a.lab.config_meas)):
            if c is None:
                continue
            _series(rec, f"series/joints/rail/s/{label}", t, c[:, 0], f"rail s {label} (m)", COLORS["cmd" if label ==
                                                                                                    "cmd" else "followed"])
            for arm, sl in (("ur5e", UR5E), ("ur10", UR10)):
                for i in range(6):
                    _series(rec, f"series/joints/{arm}/q{i + 1}/{label}", t, c[:, sl][:, i], f"{arm} q{i + 1} {label}",
                            COLORS["cmd" if label == "cmd" else "followed"])
    if a.space is not None:
        for port in ("p_H_E", "p_H_G"):
            x = a.space.get(port)
            if x is not None:
                for i, ax in enumerate("xyz"):
                    _series(rec, f"series/space/{port}/{ax}", t, x[:, i], f"{port} {ax}", COLORS[ax])
        if a.space.get("p_H_E") is not None and a.space.get("p_H_G") is not None:
            _series(rec, "series/space/distance_E_G", t, np.linalg.norm(a.space.get("p_H_E") - a.space.get("p_H_G"),
                                                                        axis=1), "|p_H_G - p_H_E|", (0, 0, 0))
    if a.wrench is not None:
        for i, n in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz")):
            _series(rec, f"series/wrench/{n}", t, a.wrench[:, i], n, list(COLORS.values())[2 + i % 3])
    if a.phase is not None:
        _series(rec, "series/phase", t, a.phase, "phase", (120, 60, 160))
    if a.preview is not None:
        p = a.preview
        for g, name in enumerate(GROUPS):
            _series(rec, f"series/clearance/{name}", p.time, p.clearance[:, g], name, list(COLORS.values())[g % 5])
        _series(rec, "series/clearance/margin", p.time, np.full(len(p.time), p.margin), "margin", (255, 140, 0))
    if a.lab_light is not None:
        L = a.lab_light
        _series(rec, "series/lighting/lab/lit_faces", L.time, L.lit.sum(axis=1), "lab: lit faces", (230, 180, 30))
        _series(rec, "series/lighting/lab/shadow_fraction", L.time, L.shadow.max(axis=1),
                "lab: largest shadowed fraction of a lit face", (150, 60, 200))
        _series(rec, "series/lighting/lab/glare", L.time, L.glare.astype(float), "lab: lamp glare in D415", (220, 40, 40))
    if a.space_light is not None:
        ts, cos, sun, lit = a.space_light
        _series(rec, "series/lighting/space/sunlit_faces", ts, lit.sum(axis=1), "space: sunlit faces", (250, 200, 0))
        _series(rec, "series/lighting/space/panel_cos", ts, np.maximum(cos[:, 4], 0.0) * sun,
                "space: Sun on the solar panel (cos x visible fraction)", (25, 45, 120))


def _markers(rec, a: RunAnalysis) -> None:
    def mark(t, text, level, point=None):
        rec.set_time(TIMELINE, duration=float(t))
        rec.log("markers", rr.TextLog(text, level=level))
        if point is not None:
            rec.log("lab/markers/contact", rr.Points3D([point], colors=[(255, 0, 0)], radii=0.02))

    mark(a.grasp_time, f"grasp moment ({a.grasp_rule})", rr.TextLogLevel.INFO)
    p = a.preview
    if p is not None:
        for e, lvl in ((p.first_violation, rr.TextLogLevel.WARN), (p.first_contact, rr.TextLogLevel.ERROR)):
            if e is not None:
                mark(e.time, f"{e.kind}: {e.body_a} / {e.body_b}, distance {e.distance:+.4f} m", lvl,
                     0.5 * (np.asarray(e.point_a) + np.asarray(e.point_b)))
        for v in p.limit_violations:
            mark(v.time, f"{v.kind}: {v.column} = {v.value:.5g} (limit {v.limit:.5g})", rr.TextLogLevel.WARN)
        if p.clear:
            mark(a.time[0], f"collision preview: clear (margin {p.margin:g} m)", rr.TextLogLevel.INFO)
    elif a.preview_note:
        mark(a.time[0], f"collision preview skipped: {a.preview_note}", rr.TextLogLevel.INFO)
    if a.lab_light is not None and a.lab_light.glare.any():
        k = int(np.argmax(a.lab_light.glare))
        mark(a.lab_light.time[k], "lamp glare into the D415 begins", rr.TextLogLevel.WARN)
    if a.lab_light is not None and a.lab_light.shadow.max() > 0:
        k = int(np.argmax(a.lab_light.shadow.max(axis=1)))
        f = FACES[int(np.argmax(a.lab_light.shadow[k]))]
        mark(a.lab_light.time[k], f"largest UR5e shadow on the mock-up: {a.lab_light.shadow[k].max():.0%} of face {f}",
             rr.TextLogLevel.INFO)


def write_replay(analysis: RunAnalysis, out: Path | str) -> Path:
    """Write the .rrd (columnar logging: one send_columns per entity)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APP_ID, recording_id=analysis.run.name)
    rec.save(out, default_blueprint=_blueprint(analysis))
    if analysis.lab is not None:
        _lab(rec, analysis)
    if analysis.space is not None:
        _space(rec, analysis)
    _time_series(rec, analysis)
    _markers(rec, analysis)
    rec.flush()
    rec.disconnect()
    return out


def replay(run_dir: Path | str, out: Path | str | None = None, scene_path=None) -> tuple[Path, RunAnalysis, float]:
    """`hils twin replay RUN [-o replay.rrd]`: the recording (default RUN/replay.rrd) and the seconds it took."""
    t0 = _time.perf_counter()
    a = analyse_run(run_dir, scene_path)
    path = write_replay(a, Path(out) if out is not None else Path(run_dir) / "replay.rrd")
    return path, a, _time.perf_counter() - t0
