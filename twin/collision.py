"""Collision model of the lab: pinocchio GeometryModel (coal shapes) from the URDF plus the static scene, pair filter, distances."""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from twin.kinematics import CONFIG_JOINTS, LabKinematics, build_kinematics
from twin.shapes import capsule_between, shape_from_coal

# Pair groups, for the clearance plot and the report.
GROUPS = ("robot-robot", "robot-lab", "self", "contact-only")
# Clearances larger than this are not computed exactly (reported as >= the horizon).
CLEARANCE_HORIZON_M = 0.5  # m; assumed: beyond half a metre the exact clearance does not matter to a preview
CHUNK = 2048  # configurations per vectorised block; bounds memory (about CHUNK x pairs x 8 bytes per array)


@dataclass(frozen=True)
class Geom:
    """One collision shape: its body (link or scene object), robot, pinocchio joint and placement on that joint."""

    index: int
    name: str
    body: str
    robot: str            # "ur5e", "ur10" or "lab" (static)
    joint: int
    R: np.ndarray         # placement on the joint
    p: np.ndarray
    kind: str
    dims: tuple
    radius: float         # bounding sphere about p
    half: np.ndarray      # half extents of the oriented box about (R, p)
    geometry: object      # coal geometry

    @property
    def static(self) -> bool:
        return self.joint == 0


@dataclass(eq=False)
class CollisionModel:
    kin: LabKinematics
    geometry_model: pin.GeometryModel
    geoms: list
    pair_a: np.ndarray          # geometry indices of each checked pair
    pair_b: np.ndarray
    pair_group: np.ndarray      # index into GROUPS
    pair_contact_only: np.ndarray  # bool: margin does not apply, only contact counts
    allowed: list               # (body a, body b, reason) not checked
    motion_coeff: np.ndarray    # (G, 13): bound on any point's displacement per unit change of each config value
    moving: np.ndarray          # indices of moving geometries

    # ------------------------------------------------------------------------------------------------------------
    def pair_bodies(self, k: int) -> tuple[str, str]:
        return self.geoms[self.pair_a[k]].body, self.geoms[self.pair_b[k]].body

    def placements(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World placement of every geometry: R (N, G, 3, 3), p (N, G, 3)."""
        Rj, pj = self.kin.joint_placements(configs)
        G = len(self.geoms)
        N = Rj.shape[0]
        R = np.empty((N, G, 3, 3))
        p = np.empty((N, G, 3))
        for g in self.geoms:
            R[:, g.index] = Rj[:, g.joint] @ g.R
            p[:, g.index] = pj[:, g.joint] + Rj[:, g.joint] @ g.p
        return R, p

    def max_displacement(self, dconfig: np.ndarray) -> np.ndarray:
        """Upper bound on how far any point of any link moves for configuration steps dconfig (..., 13)."""
        return (np.abs(dconfig) @ self.motion_coeff.T).max(axis=-1)

    def lower_bounds(self, R: np.ndarray, p: np.ndarray, pairs: np.ndarray | None = None) -> np.ndarray:
        """Cheap lower bounds on the pairs' signed distances (N, len(pairs)): bounding spheres, or a sphere against a
        static shape's oriented box. A bound is informative only while positive (separated bounding volumes say
        nothing about penetration depth), so overlapping bounding volumes give -inf."""
        pairs = np.arange(len(self.pair_a)) if pairs is None else np.asarray(pairs)
        a, b = self.pair_a[pairs], self.pair_b[pairs]
        st = self._b_static[pairs]
        ra = self._radius[a]
        lb = np.empty((p.shape[0], len(pairs)))
        mv = ~st
        if mv.any():
            d = p[:, a[mv]] - p[:, b[mv]]
            lb[:, mv] = np.sqrt(np.einsum("nkj,nkj->nk", d, d)) - ra[mv] - self._radius[b[mv]]
        if st.any():
            bs = b[st]
            d = p[:, a[st]] - self._static_p[bs][None]                     # (N, S, 3) in L
            local = np.abs(np.einsum("nsj,sji->nsi", d, self._static_R[bs]))  # into the (constant) box frame
            out = np.maximum(local - self._half[bs][None], 0.0)
            lb[:, st] = np.sqrt(np.einsum("nsj,nsj->ns", out, out)) - ra[st]
        return np.where(lb > 0.0, lb, -np.inf)

    def reachable_pairs(self, rail_range: tuple[float, float], horizon: float) -> np.ndarray:
        """Indices of the pairs that can come within `horizon` of each other anywhere in the workspace that the rail
        range and any joint angles allow (others can be skipped for this trajectory).

        The region of a moving shape is a capsule: its topmost revolute joint's origin swept over the rail range,
        with radius the reach bound from that joint (motion_coeff); for shapes on the carriage, their centre swept."""
        regions = {}
        s0, s1 = rail_range
        ends_c = np.zeros((2, 13))
        ends_c[:, 0] = (s0, s1)
        Rj, pj = self.kin.joint_placements(ends_c)
        for g in self.geoms:
            if g.static:
                continue
            top, j = None, g.joint
            while j != 0:
                if self.kin.joint_kind[j][0] == "R":
                    top = j
                j = self.kin.model.parents[j]
            if top is None:
                ends = [pj[i, g.joint] + Rj[i, g.joint] @ g.p for i in (0, 1)]
            else:
                ends = [pj[0, top], pj[1, top]]
            radius = g.radius if top is None else self.motion_coeff[g.index, CONFIG_JOINTS.index(
                self.kin.model.names[top])]
            regions[g.index] = (ends[0], ends[1], radius)
        keep = []
        req = coal.DistanceRequest()
        for k in range(len(self.pair_a)):
            ga, gb = self.geoms[self.pair_a[k]], self.geoms[self.pair_b[k]]
            if ga.robot == gb.robot and not gb.static:
                keep.append(k)  # same arm: the regions share a base, no pruning
                continue
            shapes = []
            for g in (ga, gb):
                if g.static:
                    shapes.append((coal.Box(*(2 * g.half)), coal.Transform3s(g.R, g.p)))
                else:
                    e0, e1, r = regions[g.index]
                    cap = capsule_between(e0, e1 + (1e-9 if np.allclose(e0, e1) else 0.0), r)
                    shapes.append((cap.coal_geometry(), coal.Transform3s(cap.origin[:3, :3], cap.origin[:3, 3])))
            d = coal.distance(shapes[0][0], shapes[0][1], shapes[1][0], shapes[1][1], req, coal.DistanceResult())
            if d < horizon:
                keep.append(k)
        return np.array(keep, np.int64)

    def distance(self, k: int, R: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Exact signed distance of pair k at one configuration's placements (R (G,3,3), p (G,3)) by coal;
        negative is the penetration depth. Returns (distance, nearest point on a, nearest point on b) in L."""
        ga, gb = self.geoms[self.pair_a[k]], self.geoms[self.pair_b[k]]
        ta = coal.Transform3s(R[ga.index], p[ga.index])
        tb = coal.Transform3s(R[gb.index], p[gb.index])
        res = coal.DistanceResult()
        d = coal.distance(ga.geometry, ta, gb.geometry, tb, self._req, res)
        return float(d), np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())

    def distances_at(self, config: np.ndarray) -> list[tuple[str, str, float]]:
        """Every checked pair's exact distance at one configuration, smallest first (for tests and reports)."""
        R, p = self.placements(np.atleast_2d(config))
        out = [(*self.pair_bodies(k), self.distance(k, R[0], p[0])[0]) for k in range(len(self.pair_a))]
        return sorted(out, key=lambda x: x[2])

    def pinocchio_distances(self, config: np.ndarray) -> np.ndarray:
        """The same pairs through pinocchio's computeDistances (a cross-check of the placements)."""
        gm = self.geometry_model
        gd = gm.createData()
        data = self.kin.model.createData()
        pin.computeDistances(self.kin.model, data, gm, gd, self.kin.q(config))
        return np.array([r.min_distance for r in gd.distanceResults])

    def __post_init__(self):
        self._radius = np.array([g.radius for g in self.geoms])
        self._half = np.array([g.half for g in self.geoms])
        self._b_static = np.array([self.geoms[b].static for b in self.pair_b], bool)
        self._static_R = np.array([g.R for g in self.geoms])   # placements; constant for the static shapes
        self._static_p = np.array([g.p for g in self.geoms])
        self._req = coal.DistanceRequest()


# --------------------------------------------------------------------------------------------------------------------
def _fuse_capsules(gm: pin.GeometryModel, model: pin.Model) -> list[tuple[str, int, int, pin.SE3, object]]:
    """Pinocchio's URDF parser gives a capsule as a cylinder and two end spheres (URDF has no capsule); fuse each such
    triple (same frame, same radius, spheres at the cylinder's axis ends) into one coal.Capsule: the same point set."""
    objs = list(gm.geometryObjects)
    used = set()
    out = []
    for i, o in enumerate(objs):
        if i in used or not isinstance(o.geometry, coal.Cylinder):
            continue
        r, h = o.geometry.radius, o.geometry.halfLength
        ends = [o.placement.act(np.array([0.0, 0.0, s * h])) for s in (1.0, -1.0)]
        found = []
        for e in ends:
            for j, s in enumerate(objs):
                if j in used or j in found or not isinstance(s.geometry, coal.Sphere) or s.parentFrame != o.parentFrame:
                    continue
                if abs(s.geometry.radius - r) < 1e-12 and np.linalg.norm(s.placement.translation - e) < 1e-9:
                    found.append(j)
                    break
        if len(found) == 2:
            used.update(found)
            used.add(i)
            out.append((o.name, o.parentJoint, o.parentFrame, o.placement, coal.Capsule(r, 2.0 * h)))
    for i, o in enumerate(objs):
        if i not in used:
            out.append((o.name, o.parentJoint, o.parentFrame, o.placement, o.geometry))
    return out


def _geom_info(index, name, body, robot, joint, M: pin.SE3, geometry) -> Geom:
    kind, dims = shape_from_coal(geometry)
    if kind == "box":
        half = 0.5 * np.asarray(dims)
    elif kind == "sphere":
        half = np.full(3, dims[0])
    else:
        half = np.array([dims[0], dims[0], 0.5 * dims[1] + (dims[0] if kind == "capsule" else 0.0)])
    radius = {"sphere": dims[0], "capsule": 0.5 * dims[1] + dims[0]}.get(kind, float(np.linalg.norm(half)))
    return Geom(index, name, body, robot, joint, M.rotation.copy(), M.translation.copy(), kind, dims, float(radius),
                half, geometry)


def _robot_of(body: str) -> str:
    if body.startswith("ur5e") or body in ("carriage",):
        return "ur5e"
    if body.startswith("ur10") or body.startswith("mockup"):
        return "ur10"
    return "lab"


def build_collision_model(kin: LabKinematics | None = None, extra_allowed=(), extra_contact_only=()) -> CollisionModel:
    """Geometry of the URDF (capsules fused) plus the static scene objects that are not URDF links, and the pairs to
    check: every pair on different rigid bodies, minus adjacent links, minus the allowed-collision list."""
    kin = kin or build_kinematics()
    model = kin.model
    parsed = pin.buildGeomFromUrdfString(model, kin.urdf, pin.GeometryType.COLLISION)
    entries = _fuse_capsules(parsed, model)
    gm = pin.GeometryModel()
    geoms = []
    link_names = {lk.name for lk in kin.robot.links}
    for name, joint, frame, M, geometry in entries:
        body = model.frames[frame].name
        go = pin.GeometryObject(name, joint, frame, M, geometry)
        gm.addGeometryObject(go)
        geoms.append(_geom_info(len(geoms), name, body, _robot_of(body), joint, M, geometry))
    for obj in kin.scene.objects:
        if obj.name in link_names:
            continue  # the rail beam and the pedestal are URDF links already
        T = obj.shape.origin
        M = pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())
        geometry = obj.shape.coal_geometry()
        go = pin.GeometryObject(obj.name, 0, 0, M, geometry)
        gm.addGeometryObject(go)
        geoms.append(_geom_info(len(geoms), obj.name, obj.name, "lab", 0, M, geometry))

    # adjacency: the URDF parent link of each moving joint
    parent_link = {j.name: j.parent for j in kin.robot.joints if j.kind != "fixed"}
    jparent_link = {model.getJointId(n): lk for n, lk in parent_link.items()}
    g = kin.scene.geometry
    allowed_pairs = {frozenset((a, b)): why for a, b, why in list(g.get("allowed_collisions", [])) + list(extra_allowed)}
    contact_only = {frozenset((a, b)) for a, b, *_ in list(g.get("contact_only", [])) + list(extra_contact_only)}
    bodies = {x.body for x in geoms}
    for pair in list(allowed_pairs) + list(contact_only):
        for b in pair:
            if b not in bodies:
                raise ValueError(f"allowed/contact-only pair names an unknown body {b!r}")

    def adjacent(ga: Geom, gb: Geom) -> bool:
        for x, y in ((ga, gb), (gb, ga)):
            if x.joint != 0 and model.parents[x.joint] == y.joint:
                if y.joint != 0 or y.body == jparent_link[x.joint]:
                    return True
        return False

    pa, pb, grp, co = [], [], [], []
    allowed_out = {}
    for ga, gb in itertools.combinations(geoms, 2):
        if ga.joint == gb.joint:
            continue  # same rigid body (all static objects share the universe)
        if ga.static and not gb.static:
            ga, gb = gb, ga  # the static one second
        key = frozenset((ga.body, gb.body))
        if adjacent(ga, gb):
            allowed_out[key] = "adjacent links"
            continue
        if key in allowed_pairs:
            allowed_out[key] = allowed_pairs[key]
            continue
        c = key in contact_only
        if c:
            group = 3
        elif gb.static:
            group = 1
        elif ga.robot != gb.robot:
            group = 0
        else:
            group = 2
        pa.append(ga.index)
        pb.append(gb.index)
        grp.append(group)
        co.append(c)
        gm.addCollisionPair(pin.CollisionPair(ga.index, gb.index))
    allowed_list = sorted((tuple(sorted(k)) + (v,) for k, v in allowed_out.items()))
    coeff = _motion_coefficients(kin, geoms)
    moving = np.array([x.index for x in geoms if not x.static])
    return CollisionModel(kin, gm, geoms, np.array(pa), np.array(pb), np.array(grp), np.array(co, bool),
                          allowed_list, coeff, moving)


def _motion_coefficients(kin: LabKinematics, geoms: list) -> np.ndarray:
    """C[g, k]: a bound on the displacement of any point of geometry g per unit change of config value k.

    A prismatic joint moves every point of its subtree by |ds|; a revolute joint moves a point at distance r from its
    origin by at most r |dq| (chord <= arc). r is bounded config-independently by the sum of the joint-placement
    translations from joint k down to g's joint, plus g's placement offset and bounding radius."""
    m = kin.model
    cfg_of_joint = {m.getJointId(n): i for i, n in enumerate(CONFIG_JOINTS)}
    C = np.zeros((len(geoms), len(CONFIG_JOINTS)))
    for g in geoms:
        if g.static:
            continue
        reach = float(np.linalg.norm(g.p)) + g.radius
        j = g.joint
        while j != 0:
            k = cfg_of_joint[j]
            kind = kin.joint_kind[j]
            if kind[0] == "P":
                anc = m.parents[j]
                while anc != 0:
                    if kin.joint_kind[anc][0] == "R":
                        raise ValueError("a prismatic joint below a revolute joint is not supported by the motion bound")
                    anc = m.parents[anc]
                C[g.index, k] = 1.0
            else:
                C[g.index, k] = reach
            reach += float(np.linalg.norm(m.jointPlacements[j].translation))
            j = m.parents[j]
    return C
