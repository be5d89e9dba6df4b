"""Primitive shapes of the twin (box, cylinder, sphere, capsule): URDF elements, coal geometry, trimesh meshes, bounds."""
from __future__ import annotations

from dataclasses import dataclass, field

import coal
import numpy as np
import trimesh

# Mesh resolution of the visual meshes (trimesh); these only shape the pictures and the shadow rays.
MESH_SECTIONS = 16  # segments around a cylinder or capsule; assumed: 22.5 deg facets, enough for a lab picture
CAPSULE_CAP_RINGS = 4  # latitude rings per capsule cap; assumed, as above


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of rpy_matrix (URDF convention), pitch in [-pi/2, pi/2]."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(abs(R[2, 0]) - 1.0) < 1e-12:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    else:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return roll, pitch, yaw


def pose(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 homogeneous transform from a translation and URDF roll-pitch-yaw."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(*rpy)
    T[:3, 3] = xyz
    return T


def pose6(v) -> np.ndarray:
    """4x4 from [x, y, z, roll, pitch, yaw] (m, rad), the layout files' placement format."""
    v = [float(x) for x in v]
    return pose(v[:3], v[3:6])


def urdf_origin(T: np.ndarray) -> str:
    """The <origin> element of a 4x4 transform (rpy in the URDF convention)."""
    r, p, y = matrix_rpy(T[:3, :3])
    x = T[:3, 3]
    return f'<origin xyz="{x[0]:.12g} {x[1]:.12g} {x[2]:.12g}" rpy="{r:.17g} {p:.17g} {y:.17g}"/>'


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking z to the unit vector `direction` (the smallest rotation)."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ d)
    if c > 1.0 - 1e-15:
        return np.eye(3)
    if c < -1.0 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, d)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


@dataclass(frozen=True)
class Shape:
    """One primitive in a link (or scene) frame: kind, dimensions (m), placement `origin` (4x4), colour (RGBA 0-255).

    box: dims = (x, y, z) edge lengths; cylinder: (radius, length) along z; sphere: (radius,);
    capsule: (radius, length) of the segment along z (total length = length + 2 radius). Every shape is centred
    on its own origin.
    """

    kind: str
    dims: tuple
    origin: np.ndarray = field(default_factory=lambda: np.eye(4), compare=False)
    color: tuple = (180, 180, 180, 255)

    def __post_init__(self):
        if self.kind not in ("box", "cylinder", "sphere", "capsule"):
            raise ValueError(f"unknown shape kind {self.kind!r}")
        if any((not np.isfinite(d)) or d <= 0.0 for d in self.dims):
            raise ValueError(f"{self.kind} dimensions must be finite and > 0, got {self.dims}")

    # --- bounds -------------------------------------------------------------------------------
    def half_extents(self) -> np.ndarray:
        """Half extents of the shape's box in its own frame (an oriented bounding box, exact for a box)."""
        if self.kind == "box":
            return 0.5 * np.asarray(self.dims, float)
        if self.kind == "sphere":
            return np.full(3, self.dims[0])
        r, length = self.dims
        hz = 0.5 * length + (r if self.kind == "capsule" else 0.0)
        return np.array([r, r, hz])

    def bounding_radius(self) -> float:
        """Radius of a sphere about the shape's centre that contains it."""
        if self.kind == "sphere":
            return float(self.dims[0])
        if self.kind == "capsule":
            return 0.5 * self.dims[1] + self.dims[0]
        return float(np.linalg.norm(self.half_extents()))

    # --- coal and URDF -----------------------------------------------------------------------
    def coal_geometry(self):
        if self.kind == "box":
            return coal.Box(*map(float, self.dims))
        if self.kind == "cylinder":
            return coal.Cylinder(float(self.dims[0]), float(self.dims[1]))
        if self.kind == "sphere":
            return coal.Sphere(float(self.dims[0]))
        return coal.Capsule(float(self.dims[0]), float(self.dims[1]))

    def urdf_collisions(self) -> list[str]:
        """<collision> elements; a capsule (not in the URDF standard) is written as its cylinder and two end spheres,
        which is the same point set; the twin fuses them back into one capsule when it loads the URDF."""
        if self.kind == "capsule":
            r, length = self.dims
            out = [Shape("cylinder", (r, length), self.origin).urdf_collisions()[0]]
            for sgn in (1.0, -1.0):
                end = self.origin @ pose((0.0, 0.0, sgn * 0.5 * length))
                out.append(Shape("sphere", (r,), end).urdf_collisions()[0])
            return out
        return [f"<collision>{urdf_origin(self.origin)}<geometry>{self._urdf_geometry()}</geometry></collision>"]

    def urdf_visual(self, name: str) -> str:
        """A <visual> element with the primitive and a material of the shape's colour."""
        c = np.asarray(self.color, float) / 255.0
        geom = self._urdf_geometry() if self.kind != "capsule" else \
            f'<cylinder radius="{self.dims[0]:.12g}" length="{self.dims[1] + 2 * self.dims[0]:.12g}"/>'
        return (f'<visual name="{name}">{urdf_origin(self.origin)}<geometry>{geom}</geometry>'
                f'<material name="{name}_mat"><color rgba="{c[0]:.4g} {c[1]:.4g} {c[2]:.4g} {c[3]:.4g}"/></material>'
                f'</visual>')

    def _urdf_geometry(self) -> str:
        if self.kind == "box":
            return '<box size="{:.12g} {:.12g} {:.12g}"/>'.format(*self.dims)
        if self.kind == "cylinder":
            return f'<cylinder radius="{self.dims[0]:.12g}" length="{self.dims[1]:.12g}"/>'
        return f'<sphere radius="{self.dims[0]:.12g}"/>'

    # --- meshes ------------------------------------------------------------------------------
    def mesh(self) -> trimesh.Trimesh:
        """A visual mesh of the shape in the parent (link) frame, vertex colours set."""
        if self.kind == "box":
            m = trimesh.creation.box(extents=self.dims)
        elif self.kind == "cylinder":
            m = trimesh.creation.cylinder(radius=self.dims[0], height=self.dims[1], sections=MESH_SECTIONS)
        elif self.kind == "sphere":
            m = trimesh.creation.icosphere(subdivisions=1, radius=self.dims[0])
        else:
            m = trimesh.creation.capsule(height=self.dims[1], radius=self.dims[0],
                                         count=[MESH_SECTIONS, CAPSULE_CAP_RINGS * 2])
        m.apply_transform(self.origin)
        m.visual.vertex_colors = np.tile(np.asarray(self.color, np.uint8), (len(m.vertices), 1))
        return m


def capsule_between(p0, p1, radius: float, color=(180, 180, 180, 255)) -> Shape:
    """A capsule whose segment runs from p0 to p1 (link frame, m)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    T = np.eye(4)
    T[:3, :3] = _z_to(d)
    T[:3, 3] = 0.5 * (p0 + p1)
    return Shape("capsule", (float(radius), float(np.linalg.norm(d))), T, color)


def box_at(size, center=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), color=(180, 180, 180, 255)) -> Shape:
    return Shape("box", tuple(float(s) for s in size), pose(center, rpy), color)


def cylinder_between(p0, p1, radius: float, color=(180, 180, 180, 255)) -> Shape:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    T = np.eye(4)
    T[:3, :3] = _z_to(d)
    T[:3, 3] = 0.5 * (p0 + p1)
    return Shape("cylinder", (float(radius), float(np.linalg.norm(d))), T, color)


def shape_from_coal(geometry) -> tuple[str, tuple]:
    """(kind, dims) of a coal primitive, for the shapes the twin builds."""
    if isinstance(geometry, coal.Box):
        return "box", tuple(2.0 * np.asarray(geometry.halfSide, float))
    if isinstance(geometry, coal.Capsule):
        return "capsule", (float(geometry.radius), 2.0 * float(geometry.halfLength))
    if isinstance(geometry, coal.Cylinder):
        return "cylinder", (float(geometry.radius), 2.0 * float(geometry.halfLength))
    if isinstance(geometry, coal.Sphere):
        return "sphere", (float(geometry.radius),)
    raise TypeError(f"unsupported collision geometry {type(geometry).__name__}")
