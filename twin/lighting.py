"""Lighting of the 3U mock-up: lit faces (Sun or lamp), the UR5e's shadow by ray casting, lamp glare into the D415."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.scene import Light

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")      # body frame T; +z is the top face with the solar panel
FACE_NORMALS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
LIT_COS_MIN = 1e-9    # 1; a face is lit when the light arrives from its outer side (cos > 0; 1e-9 absorbs round-off)
SHADOW_GRID = 5       # points per face edge for the shadow rays (25 per face); assumed: 4 % steps of shadowed area
RAY_EPS = 1e-6        # m; rays start this far off the face so that the face itself is not hit


def face_points(envelope, n: int = SHADOW_GRID) -> tuple[np.ndarray, np.ndarray]:
    """Sample points on each face of the box (T frame, centred): (6, n*n, 3), and the face normals (6, 3).
    Points are the centres of an n x n grid of equal cells, so a fraction of points is a fraction of area."""
    e = np.asarray(envelope, float) / 2.0
    g = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    u, v = np.meshgrid(g, g, indexing="ij")
    u, v = u.ravel(), v.ravel()
    pts = np.empty((6, n * n, 3))
    for f, nrm in enumerate(FACE_NORMALS):
        a = int(np.argmax(np.abs(nrm)))
        b, c = [k for k in range(3) if k != a]
        pts[f, :, a] = nrm[a] * e[a]
        pts[f, :, b] = u * e[b]
        pts[f, :, c] = v * e[c]
    return pts, FACE_NORMALS.copy()


def face_cosines_directional(R_X_T: np.ndarray, s_X: np.ndarray) -> np.ndarray:
    """cos of the incidence angle on each face for a light from direction s (unit, towards the light) given in the same
    frame X as the body attitude R_X_T: (N, 6). E.g. the Sun of the Orbit FMU, s_H, and the target attitude R_H_T."""
    s_T = np.einsum("nji,nj->ni", np.atleast_3d(R_X_T).reshape(-1, 3, 3), np.atleast_2d(s_X))
    s_T /= np.linalg.norm(s_T, axis=1, keepdims=True)
    return s_T @ FACE_NORMALS.T


def face_cosines_point(R_L_T: np.ndarray, p_L_T: np.ndarray, envelope, light: Light) -> tuple[np.ndarray, np.ndarray]:
    """For a point light (the lamp) in L: cos of incidence at each face centre (N, 6), and whether the face centre lies
    inside the lamp's beam cone (N, 6)."""
    R = R_L_T.reshape(-1, 3, 3)
    p = p_L_T.reshape(-1, 3)
    e = np.asarray(envelope, float) / 2.0
    centres_T = FACE_NORMALS * e[None, :]                           # (6, 3)
    centres = p[:, None, :] + np.einsum("nij,fj->nfi", R, centres_T)
    normals = np.einsum("nij,fj->nfi", R, FACE_NORMALS)
    to_light = light.position[None, None, :] - centres
    dist = np.linalg.norm(to_light, axis=-1)
    cos = np.einsum("nfi,nfi->nf", normals, to_light) / dist
    in_beam = (-to_light / dist[..., None]) @ light.direction > np.cos(light.half_angle)
    return cos, in_beam


def ray_hits(origins: np.ndarray, targets: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """For each ray segment origin -> target (R, 3), whether it crosses any triangle (T, 3, 3): Moller-Trumbore."""
    if len(triangles) == 0 or len(origins) == 0:
        return np.zeros(len(origins), bool)
    d = targets - origins                                            # (R, 3), segment parameter t in (0, 1)
    v0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    h = np.cross(d[:, None, :], e2[None, :, :])                      # (R, T, 3)
    a = np.einsum("tk,rtk->rt", e1, h)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = 1.0 / a
        s = origins[:, None, :] - v0[None, :, :]
        u = f * np.einsum("rtk,rtk->rt", s, h)
        qv = np.cross(s, e1[None, :, :])
        v = f * np.einsum("rk,rtk->rt", d, qv)
        t = f * np.einsum("tk,rtk->rt", e2, qv)
    hit = (np.abs(a) > 1e-15) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9) & (t < 1 - 1e-9)
    return hit.any(axis=1)


@dataclass(frozen=True)
class Occluder:
    """A mesh that can cast a shadow: triangles (T, 3, 3) in its own frame, and its bounding sphere there."""

    name: str
    triangles: np.ndarray
    centre: np.ndarray
    radius: float

    @classmethod
    def from_mesh(cls, name: str, mesh) -> "Occluder":
        tri = np.asarray(mesh.triangles, float)
        c = 0.5 * (mesh.vertices.min(0) + mesh.vertices.max(0))
        r = float(np.linalg.norm(mesh.vertices - c, axis=1).max())
        return cls(name, tri, c, r)


def shadow_fractions(R_L_T: np.ndarray, p_L_T: np.ndarray, envelope, light_pos: np.ndarray, occluders: list,
                     poses: list, lit: np.ndarray, n: int = SHADOW_GRID) -> np.ndarray:
    """Fraction of each lit face's area (one configuration) whose straight line to the lamp crosses an occluder mesh.

    occluders[i] is placed at poses[i] = (R, p) in L. Unlit faces get 0. A ray is tested against an occluder's
    triangles only when it passes within the occluder's bounding sphere."""
    pts_T, _ = face_points(envelope, n)
    out = np.zeros(6)
    faces = np.where(lit)[0]
    if faces.size == 0:
        return out
    pts = p_L_T + (pts_T[faces].reshape(-1, 3) @ R_L_T.T)
    nrm = (FACE_NORMALS[faces] @ R_L_T.T).repeat(n * n, axis=0)
    origins = pts + RAY_EPS * nrm
    targets = np.broadcast_to(light_pos, origins.shape)
    blocked = np.zeros(len(origins), bool)
    d = targets - origins
    L2 = np.einsum("ij,ij->i", d, d)
    for occ, (R, p) in zip(occluders, poses):
        c = p + R @ occ.centre
        tpar = np.clip(np.einsum("ij,ij->i", c - origins, d) / L2, 0.0, 1.0)
        near = np.linalg.norm(origins + tpar[:, None] * d - c, axis=1) < occ.radius
        near &= ~blocked
        if not near.any():
            continue
        tri = occ.triangles @ R.T + p
        blocked[near] = ray_hits(origins[near], targets[near], tri)
    out[faces] = blocked.reshape(len(faces), n * n).mean(axis=1)
    return out


def glare(R_L_C: np.ndarray, p_L_C: np.ndarray, fov_deg, light: Light) -> tuple[np.ndarray, np.ndarray]:
    """Whether the lamp shines into a camera: the lamp inside the camera's field of view (optical axis z, image x and
    y, fov = (horizontal, vertical) full angles) and the camera inside the lamp's beam cone. Returns (glare (N,),
    angle between the optical axis and the lamp, rad (N,))."""
    R = R_L_C.reshape(-1, 3, 3)
    p = p_L_C.reshape(-1, 3)
    v = np.einsum("nji,nj->ni", R, light.position[None, :] - p)      # lamp in the camera frame
    hx, hy = np.radians(fov_deg[0]) / 2, np.radians(fov_deg[1]) / 2
    front = v[:, 2] > 0
    in_fov = front & (np.abs(np.arctan2(v[:, 0], v[:, 2])) < hx) & (np.abs(np.arctan2(v[:, 1], v[:, 2])) < hy)
    to_cam = p - light.position[None, :]
    in_beam = (to_cam / np.linalg.norm(to_cam, axis=1, keepdims=True)) @ light.direction > np.cos(light.half_angle)
    angle = np.arccos(np.clip(v[:, 2] / np.linalg.norm(v, axis=1), -1.0, 1.0))
    return in_fov & in_beam, angle


# --- over a run ---------------------------------------------------------------------------------------------------
LIGHTING_RATE_HZ = 10.0  # Hz; assumed: light and shadow change on the time scale of arm motion (0.1 s)
SHADOW_LINKS_PREFIX = ("carriage", "ur5e_")  # the UR5e (with its carriage and tools) is the shadow caster


@dataclass
class LabLighting:
    """Lighting of the mock-up in the lab at the lighting rate: (N, 6) per face unless noted."""

    time: np.ndarray
    cos: np.ndarray          # incidence cosine of the lamp at the face centre
    lit: np.ndarray          # cos > LIT_COS_MIN and inside the lamp's beam
    shadow: np.ndarray       # fraction of the face area in the UR5e's shadow (0 for unlit faces)
    glare: np.ndarray        # (N,) the lamp inside the D415's field of view and the D415 inside the beam
    glare_angle: np.ndarray  # (N,) rad between the D415 optical axis and the lamp


def occluders_of(kin) -> tuple[list, list]:
    """Occluder meshes of the UR5e links (visual meshes, link frames) and the link names."""
    occ, names = [], []
    for lk in kin.robot.links:
        if lk.name.startswith(SHADOW_LINKS_PREFIX):
            m = lk.mesh()
            if m is not None:
                occ.append(Occluder.from_mesh(lk.name, m))
                names.append(lk.name)
    return occ, names


def lab_lighting(kin, times: np.ndarray, configs: np.ndarray, lamps: list) -> LabLighting:
    """Lit faces, UR5e shadow and D415 glare for lab configurations; lamps[k] is the Light at times[k] (None: off)."""
    env = kin.scene.geometry["mockup"]["envelope"]
    fov = kin.scene.geometry["d415"]["fov_deg"]
    occ, names = occluders_of(kin)
    Rm, pm = kin.frame_placements(configs, ["mockup", "ur5e_d415"] + names)
    N = len(times)
    cos = np.zeros((N, 6))
    lit = np.zeros((N, 6), bool)
    shadow = np.zeros((N, 6))
    gl = np.zeros(N, bool)
    ang = np.zeros(N)
    for k in range(N):
        if lamps[k] is None:  # lamp off (eclipse): nothing lit, no shadow, no glare
            cos[k] = np.nan
            continue
        c, beam = face_cosines_point(Rm[k, 0], pm[k, 0], env, lamps[k])
        cos[k], lit[k] = c[0], (c[0] > LIT_COS_MIN) & beam[0]
        poses = [(Rm[k, 2 + i], pm[k, 2 + i]) for i in range(len(occ))]
        shadow[k] = shadow_fractions(Rm[k, 0], pm[k, 0], env, lamps[k].position, occ, poses, lit[k])
        g, a = glare(Rm[k, 1], pm[k, 1], fov, lamps[k])
        gl[k], ang[k] = g[0], a[0]
    return LabLighting(times, cos, lit, shadow, gl, ang)


def space_lighting(quat_H_T: np.ndarray, s_H: np.ndarray, shadow: np.ndarray | None = None):
    """Sunlit faces of the simulated target: cos (N, 6) of the Sun on each face and the visible Sun fraction (N,)
    (1 - the Orbit FMU's Earth-shadow fraction); a face is lit when cos > LIT_COS_MIN and the Sun is visible."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_quat(quat_H_T).as_matrix()
    cos = face_cosines_directional(R, s_H)
    sun = np.ones(len(cos)) if shadow is None else 1.0 - np.clip(shadow, 0.0, 1.0)
    return cos, sun, (cos > LIT_COS_MIN) & (sun[:, None] > 0.0)
