"""A still picture of the lab scene at one configuration (matplotlib, flat-shaded by the lamp), for the run report."""
from __future__ import annotations

from pathlib import Path

import numpy as np

VIEW_ELEV_DEG = 24.0    # deg; assumed: a view from above the chaser's side of the rail
VIEW_AZIM_DEG = -58.0   # deg
AMBIENT = 0.35          # 1; assumed: share of ambient light in the flat shading
FRAME_MARGIN_M = 0.4    # m around the robots' workspace in the picture
TILE_M = 0.25           # m; floor and rail beam drawn in tiles of this size (depth sorting)


def render_lab(kin, config: np.ndarray, path: Path | str, title: str = "", lamp=None,
               highlight: tuple | None = None) -> Path:
    """Draw the static scene and both robots (visual meshes) at `config`, lit by the lamp direction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    lamp = lamp or kin.scene.lamp
    tris, cols = [], []
    links = {lk.name for lk in kin.robot.links}
    named = [lk for lk in kin.robot.links if lk.mesh() is not None]
    R, p = kin.frame_placements(np.atleast_2d(config), [lk.name for lk in named])
    robot_pts = []
    for k, lk in enumerate(named):
        m = lk.mesh()
        tri = np.asarray(m.triangles) @ R[0, k].T + p[0, k]
        c = np.asarray(m.visual.face_colors)[:, :3] / 255.0
        if highlight is not None and lk.name in highlight:
            c = np.tile([0.9, 0.1, 0.1], (len(c), 1))
        if lk.name == "rail":  # draw only the part of the beam inside the picture
            continue
        tris.append(tri)
        cols.append(c)
        if lk.name != "ur10_pedestal":
            robot_pts.append(tri.reshape(-1, 3))
    pts = np.concatenate(robot_pts)
    box_lo, box_hi = pts.min(0) - FRAME_MARGIN_M, pts.max(0) + FRAME_MARGIN_M
    box_lo[2] = 0.0
    from twin.shapes import Shape, pose
    beam = kin.robot.link("rail").shapes[0]
    bx = beam.origin[:3, 3]
    x0, x1 = max(bx[0] - beam.dims[0] / 2, box_lo[0]), min(bx[0] + beam.dims[0] / 2, box_hi[0])
    tiles = []  # large faces are cut into tiles so that matplotlib's depth sorting draws them behind the robots
    for xa in np.arange(x0, x1 - 1e-9, TILE_M):
        xb = min(xa + TILE_M, x1)
        tiles.append(Shape("box", (xb - xa, beam.dims[1], beam.dims[2]), pose(((xa + xb) / 2, bx[1], bx[2])),
                           beam.color))
    for xa in np.arange(box_lo[0], box_hi[0] - 1e-9, TILE_M):
        for ya in np.arange(box_lo[1], box_hi[1] - 1e-9, TILE_M):
            xb, yb = min(xa + TILE_M, box_hi[0]), min(ya + TILE_M, box_hi[1])
            tiles.append(Shape("box", (xb - xa, yb - ya, 0.002), pose(((xa + xb) / 2, (ya + yb) / 2, -0.001)),
                               (70, 70, 76, 255) if (int(xa / TILE_M) + int(ya / TILE_M)) % 2 else (80, 80, 86, 255)))
    for t in tiles:
        m = t.mesh()
        tris.append(np.asarray(m.triangles))
        cols.append(np.asarray(m.visual.face_colors)[:, :3] / 255.0)
    for obj in kin.scene.objects:  # stands and lamp inside the picture; not the curtains (they would hide the robots)
        c = obj.shape.origin[:3, 3]
        if obj.name in links or obj.name == "floor" or obj.name.startswith("curtain"):
            continue
        if np.all(c[:2] >= box_lo[:2]) and np.all(c[:2] <= box_hi[:2]):
            m = obj.shape.mesh()
            tris.append(np.asarray(m.triangles))
            cols.append(np.asarray(m.visual.face_colors)[:, :3] / 255.0)
    tri = np.concatenate(tris)
    col = np.concatenate(cols)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    to_lamp = lamp.position[None, :] - tri.mean(axis=1)
    to_lamp /= np.linalg.norm(to_lamp, axis=1, keepdims=True)
    shade = AMBIENT + (1 - AMBIENT) * np.abs(np.einsum("ij,ij->i", n, to_lamp))
    fig = plt.figure(figsize=(10, 7), dpi=110)
    ax = fig.add_subplot(111, projection="3d")
    ax.add_collection3d(Poly3DCollection(tri, facecolors=np.clip(col * shade[:, None], 0, 1), edgecolors="none"))
    box_hi[2] = max(box_hi[2], pts[:, 2].max() + FRAME_MARGIN_M)
    ax.set_xlim(box_lo[0], box_hi[0])
    ax.set_ylim(box_lo[1], box_hi[1])
    ax.set_zlim(0.0, box_hi[2])
    ax.set_box_aspect(tuple(box_hi - box_lo))
    ax.view_init(elev=VIEW_ELEV_DEG, azim=VIEW_AZIM_DEG)
    ax.set_xlabel("x_L (m)")
    ax.set_ylabel("y_L (m)")
    ax.set_zlabel("z_L (m)")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
