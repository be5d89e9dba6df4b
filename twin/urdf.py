"""URDFs of the lab robots written from the DH figures: UR5e on the rail carriage (prismatic), UR10 with the 3U mock-up."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from models.params import load_parameter_set
from twin.scene import Scene, load_scene, pedestal_shape, rail_beam_shape
from twin.shapes import Shape, box_at, capsule_between, cylinder_between, pose, urdf_origin

ARMS_FILE = "lab_arms.json"
RAIL_EFFORT = 2000.0  # N; assumed: rack-and-pinion drive force bound (only written into the URDF limit tag)

UR_GREY = (190, 194, 198, 255)
UR_BLUE = (90, 160, 210, 255)
TOOL_DARK = (55, 58, 62, 255)
FINGER = (150, 150, 155, 255)
HEXE = (30, 30, 32, 255)
ACRYLIC = (215, 225, 230, 255)
PANEL = (25, 45, 120, 255)
FIXTURE = (200, 170, 60, 255)
CARRIAGE = (160, 110, 50, 255)


@dataclass
class Link:
    name: str
    shapes: list = field(default_factory=list)       # collision (and visual) primitives in the link frame
    extra_visuals: list = field(default_factory=list)  # visual-only primitives (joint caps, lenses)
    mass: float = 0.0                                 # kg; 0 = no inertial (massless frame or static part)
    _mesh: object = field(default=None, repr=False, compare=False)

    def mesh(self) -> trimesh.Trimesh | None:
        """The visual mesh (link frame): the primitives' meshes joined; built once."""
        if self._mesh is None:
            parts = [s.mesh() for s in self.shapes + self.extra_visuals]
            self._mesh = trimesh.util.concatenate(parts) if parts else False
        return None if self._mesh is False else self._mesh

    def inertial(self) -> tuple[np.ndarray, np.ndarray] | None:
        """COM and inertia about the COM (link frame) of the link mass spread uniformly over its collision shapes
        (derived; overlaps counted twice). None for a massless link."""
        if self.mass <= 0.0 or not self.shapes:
            return None
        meshes = [s.mesh() for s in self.shapes]
        vols = np.array([m.volume for m in meshes])
        coms = np.array([m.center_mass for m in meshes])
        V = vols.sum()
        com = (vols[:, None] * coms).sum(0) / V
        rho = self.mass / V
        I = np.zeros((3, 3))
        for m, v, c in zip(meshes, vols, coms):
            d = c - com
            I += rho * (m.moment_inertia + v * (d @ d * np.eye(3) - np.outer(d, d)))
        return com, I


@dataclass
class Joint:
    name: str
    kind: str            # "fixed", "revolute", "prismatic"
    parent: str
    child: str
    origin: np.ndarray   # 4x4 child frame in the parent frame at q = 0
    axis: tuple = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0


@dataclass
class Robot:
    name: str
    links: list
    joints: list

    def link(self, name: str) -> Link:
        return next(lk for lk in self.links if lk.name == name)

    def extend(self, other: "Robot") -> "Robot":
        names = {lk.name for lk in self.links}
        return Robot(self.name, self.links + [lk for lk in other.links if lk.name not in names],
                     self.joints + other.joints)


def arm_parameters(name: str) -> dict:
    """The DH table, masses and limits of one arm from lab_arms.json (plain values)."""
    s = load_parameter_set(ARMS_FILE)[name]
    return {k: v["value"] for k, v in s.items()}


def dh_offset(d: float, a: float, alpha: float) -> np.ndarray:
    """Tz(d) Tx(a) Rx(alpha): from joint i's rotating frame to DH frame i (standard DH)."""
    return pose((a, 0.0, d), (alpha, 0.0, 0.0))


def ur_arm(prefix: str, arm: dict, env: dict, parent: str, mount: np.ndarray) -> Robot:
    """A UR arm from its standard DH table: link i rides on joint i, whose frame is DH frame i-1 turned by q_i about z.

    Joint i+1 sits at Tz(d_i) Tx(a_i) Rx(alpha_i) in link i; the flange (DH frame 6) is a fixed frame on link 6, so
    the flange pose is the DH product Rz(q1) L1 ... Rz(q6) L6 exactly. Collision capsules follow the DH segments,
    offset along the parallel joint axes 2-4 as the real housings are (ur_geometry.json).
    """
    d, a, al = arm["d"], arm["a"], arm["alpha"]
    o_ua, o_fa = env["upper_arm_offset"], env["forearm_offset"]
    rw = env["wrist_radius"]
    n = [f"{prefix}_base_link", f"{prefix}_shoulder", f"{prefix}_upper_arm", f"{prefix}_forearm",
         f"{prefix}_wrist1", f"{prefix}_wrist2", f"{prefix}_wrist3"]
    base = Link(n[0], [cylinder_between((0, 0, 0), (0, 0, env["base_height"]), env["base_radius"], UR_GREY)])
    z0 = min(env["base_height"] + env["shoulder_radius"], d[0])  # the shoulder capsule starts one radius above the base
    shoulder = Link(n[1], [capsule_between((0, 0, z0), (0, 0, d[0]), env["shoulder_radius"], UR_GREY),
                           # joint-2 housing, along z1 = -y of this frame (alpha1 = pi/2), up to the upper-arm tube
                           capsule_between((0, 0, d[0]), (0, -o_ua, d[0]), env["shoulder_radius"], UR_GREY)],
                    [cylinder_between((0, -o_ua - env["shoulder_radius"] * 0.9, d[0]),
                                      (0, -o_ua - env["shoulder_radius"] * 1.0, d[0]), env["shoulder_radius"] * 0.8,
                                      UR_BLUE)], arm["mass"][0])
    upper = Link(n[2], [capsule_between((0, 0, o_ua), (a[1], 0, o_ua), env["upper_arm_radius"], UR_GREY)], [],
                 arm["mass"][1])
    fore = Link(n[3], [capsule_between((0, 0, o_ua), (0, 0, o_fa), env["elbow_radius"], UR_GREY),
                       capsule_between((0, 0, o_fa), (a[2], 0, o_fa), env["forearm_radius"], UR_GREY)],
                [cylinder_between((0, 0, o_ua + env["elbow_radius"] * 0.9), (0, 0, o_ua + env["elbow_radius"]),
                                  env["elbow_radius"] * 0.8, UR_BLUE)], arm["mass"][2])
    w1 = Link(n[4], [capsule_between((0, 0, o_fa), (0, 0, d[3]), rw, UR_GREY)],
              [cylinder_between((0, 0, d[3] + 0.9 * rw), (0, 0, d[3] + rw), 0.8 * rw, UR_BLUE)], arm["mass"][3])
    w2 = Link(n[5], [capsule_between((0, 0, 0), (0, 0, d[4]), rw, UR_GREY)],
              [cylinder_between((0, 0, -0.9 * rw), (0, 0, -rw), 0.8 * rw, UR_BLUE)], arm["mass"][4])
    w3 = Link(n[6], [capsule_between((0, 0, 0), (0, 0, d[5] - rw), rw, UR_GREY)], [], arm["mass"][5])
    flange = Link(f"{prefix}_flange")
    links = [base, shoulder, upper, fore, w1, w2, w3, flange]
    joints = [Joint(f"{prefix}_base_mount", "fixed", parent, n[0], mount)]
    for i in range(6):
        origin = np.eye(4) if i == 0 else dh_offset(d[i - 1], a[i - 1], al[i - 1])
        joints.append(Joint(f"{prefix}_joint{i + 1}", "revolute", n[i], n[i + 1], origin, (0.0, 0.0, 1.0),
                            arm["q_min"][i], arm["q_max"][i], arm["dq_max"][i], arm["tau_max"][i]))
    joints.append(Joint(f"{prefix}_flange_fixed", "fixed", n[6], flange.name, dh_offset(d[5], a[5], al[5])))
    return Robot(prefix, links, joints)


def rg2_links(prefix: str, g: dict, mass: float) -> list[Shape]:
    """RG2 body and its two fingers, fully open (the envelope of every opening), in the gripper mount frame."""
    hx, hy, hz = g["housing_size"]
    fx, fy, fz = g["finger_size"]
    tcp = g["tcp_offset"]
    tip = tcp + g["tip_beyond_tcp"]
    yf = g["stroke"] / 2 + fy / 2
    return [box_at((hx, hy, hz), (0, 0, hz / 2), color=TOOL_DARK),
            box_at((fx, fy, fz), (0, yf, tip - fz / 2), color=FINGER),
            box_at((fx, fy, fz), (0, -yf, tip - fz / 2), color=FINGER)]


def ur5e_tool(geometry: dict) -> Robot:
    """Hex-E on the UR5e flange, RG2 on the Hex-E, TCP at the finger-tip centre, D415 on a bracket."""
    hexe, rg2, cam = geometry["hexe"], geometry["rg2"], geometry["d415"]
    links = [Link("ur5e_hexe", [cylinder_between((0, 0, 0), (0, 0, hexe["height"]), hexe["radius"], HEXE)],
                  mass=hexe["mass"]),
             Link("ur5e_rg2", rg2_links("ur5e", rg2, rg2["mass"]), mass=rg2["mass"]),
             Link("ur5e_tcp"),
             Link("ur5e_d415", [box_at(cam["size"], color=TOOL_DARK)],
                  [cylinder_between((0, 0, cam["size"][2] / 2), (0, 0, cam["size"][2] / 2 + 0.002), 0.006,
                                    (10, 10, 10, 255))], mass=cam["mass"])]
    m = cam["mount_on_flange"]
    joints = [Joint("ur5e_hexe_fixed", "fixed", "ur5e_flange", "ur5e_hexe", np.eye(4)),
              Joint("ur5e_rg2_fixed", "fixed", "ur5e_hexe", "ur5e_rg2", pose((0, 0, hexe["height"]))),
              Joint("ur5e_tcp_fixed", "fixed", "ur5e_rg2", "ur5e_tcp", pose((0, 0, rg2["tcp_offset"]))),
              Joint("ur5e_d415_fixed", "fixed", "ur5e_flange", "ur5e_d415", pose(m[:3], m[3:]))]
    return Robot("ur5e_tool", links, joints)


def fixture_face_distance(p_T_G: np.ndarray, z_G_T: np.ndarray, envelope: np.ndarray) -> float:
    """Distance from a fixture's grasp point back to the face it stands on (along -z_G)."""
    return float(p_T_G @ z_G_T - 0.5 * np.abs(z_G_T) @ envelope)


def quat_matrix(q) -> np.ndarray:
    """Rotation matrix of a scalar-last quaternion [x, y, z, w]."""
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def fixture_poses(geometry: dict) -> dict[int, np.ndarray]:
    """T_T_G (4x4) of every grasp fixture of target_3u.json."""
    out = {}
    for fid, f in geometry["mockup"]["fixtures"].items():
        T = np.eye(4)
        T[:3, :3] = quat_matrix(f["quat_T_G"])
        T[:3, 3] = f["p_T_G"]
        out[fid] = T
    return out


def mockup_robot(geometry: dict, parent: str) -> Robot:
    """The 3U mock-up held by the UR10's RG2 v2 (body at ur10_grasp_F_T in the flange frame, as the device model and
    the lab mapping have it): body, solar panel on the +z face, grasp fixtures (bars on posts), the ZED."""
    mk = geometry["mockup"]
    env = np.asarray(mk["envelope"], float)
    pt = mk["panel_thickness"]
    poses = fixture_poses(geometry)
    T_F_T = pose(mk["ur10_grasp_F_T"][:3], mk["ur10_grasp_F_T"][3:])
    body = Link("mockup", [box_at((env[0], env[1], env[2] - pt), (0, 0, -pt / 2), color=ACRYLIC)], mass=mk["mass"])
    panel = Link("mockup_panel", [box_at((env[0], env[1], pt), (0, 0, env[2] / 2 - pt / 2), color=PANEL)])
    links, joints = [body, panel], [Joint("mockup_grasp", "fixed", parent, "mockup", T_F_T),
                                    Joint("mockup_panel_fixed", "fixed", "mockup", "mockup_panel", np.eye(4))]
    bl, bw, sw = mk["bar_length"], mk["bar_width"], mk["standoff_width"]
    for fid, T in poses.items():
        gap = fixture_face_distance(T[:3, 3], T[:3, 2], env)
        post_h = gap - bw / 2
        shapes = [box_at((bl, bw, bw), color=FIXTURE)]
        for sx in (-1.0, 1.0):
            shapes.append(box_at((sw, sw, post_h), (sx * (bl / 2 - sw / 2), 0, -bw / 2 - post_h / 2), color=FIXTURE))
        name = f"mockup_fixture_{fid}"
        links.append(Link(name, shapes))
        joints.append(Joint(f"{name}_fixed", "fixed", "mockup", name, T))
    zed = geometry.get("zed", {})
    if "mount_T_Z" in zed:  # the ZED on the mock-up, where the ZED device model measures (devices.json zed.mount_T_Z)
        m = zed["mount_T_Z"]
        links.append(Link("mockup_zed", [box_at(zed["size"], color=TOOL_DARK)]))
        joints.append(Joint("mockup_zed_fixed", "fixed", "mockup", "mockup_zed", pose(m[:3], m[3:])))
    return Robot("mockup", links, joints)


def ur5e_rail_robot(scene: Scene) -> Robot:
    """The rail (beam, static), the carriage on the prismatic joint rail_s, the UR5e with Hex-E, RG2 and D415."""
    lay, g = scene.layout, scene.geometry
    beam = rail_beam_shape(lay, g)
    plate = g["carriage"]["size"]
    rail = Link("rail", [beam])
    carriage = Link("carriage", [box_at(plate, (0, 0, lay.carriage_height - plate[2] / 2), color=CARRIAGE)],
                    mass=g["carriage"]["mass"])
    r = Robot("ur5e_rail", [Link("lab"), rail, carriage],
              [Joint("rail_fixed", "fixed", "lab", "rail", np.eye(4)),
               Joint("rail_s", "prismatic", "rail", "carriage", np.eye(4), (1.0, 0.0, 0.0), 0.0, lay.rail_length,
                     lay.rail_speed_max, RAIL_EFFORT)])
    r = r.extend(ur_arm("ur5e", arm_parameters("ur5e"), g["ur5e"], "carriage", lay.ur5e_mount))
    return r.extend(ur5e_tool(g))


def ur10_robot(scene: Scene) -> Robot:
    """The UR10 on its pedestal with the RG2 v2 holding the 3U mock-up."""
    lay, g = scene.layout, scene.geometry
    r = Robot("ur10", [Link("lab"), Link("ur10_pedestal", [pedestal_shape(lay)])],
              [Joint("ur10_pedestal_fixed", "fixed", "lab", "ur10_pedestal", np.eye(4))])
    r = r.extend(ur_arm("ur10", arm_parameters("ur10"), g["ur10"], "ur10_pedestal", lay.ur10_base_L))
    rg = g["rg2v2"]
    tool = Robot("ur10_tool", [Link("ur10_rg2v2", rg2_links("ur10", rg, rg["mass"]), mass=rg["mass"]),
                               Link("ur10_tcp")],
                 [Joint("ur10_rg2v2_fixed", "fixed", "ur10_flange", "ur10_rg2v2", np.eye(4)),
                  Joint("ur10_tcp_fixed", "fixed", "ur10_rg2v2", "ur10_tcp", pose((0, 0, rg["tcp_offset"])))])
    return r.extend(tool).extend(mockup_robot(g, "ur10_flange"))


def lab_robot(scene: Scene) -> Robot:
    """Both robots under the one root link `lab` (frame L): the model the twin loads into pinocchio."""
    r = ur5e_rail_robot(scene).extend(ur10_robot(scene))
    r.name = "lab"
    return r


def urdf_text(robot: Robot, mesh_dir: str | None = None) -> str:
    """URDF XML of a Robot. Visuals are the primitives, or `<mesh>` files under mesh_dir (relative paths)."""
    out = [f'<?xml version="1.0"?>', f'<robot name="{robot.name}">',
           "  <!-- written by twin/urdf.py from models/data/lab_arms.json (standard DH), lab_layout.json, "
           "urdf/ur_geometry.json; capsules are written as a cylinder and two end spheres -->"]
    for lk in robot.links:
        out.append(f'  <link name="{lk.name}">')
        inert = lk.inertial()
        if inert is not None:
            com, I = inert
            out.append(f'    <inertial><origin xyz="{com[0]:.9g} {com[1]:.9g} {com[2]:.9g}" rpy="0 0 0"/>'
                       f'<mass value="{lk.mass:.9g}"/><inertia ixx="{I[0, 0]:.9g}" ixy="{I[0, 1]:.9g}" '
                       f'ixz="{I[0, 2]:.9g}" iyy="{I[1, 1]:.9g}" iyz="{I[1, 2]:.9g}" izz="{I[2, 2]:.9g}"/></inertial>')
        if lk.shapes or lk.extra_visuals:
            if mesh_dir is not None:
                out.append(f'    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="{mesh_dir}/'
                           f'{lk.name}.stl"/></geometry></visual>')
            else:
                for k, s in enumerate(lk.shapes + lk.extra_visuals):
                    out.append("    " + s.urdf_visual(f"{lk.name}_v{k}"))
        for s in lk.shapes:
            for c in s.urdf_collisions():
                out.append("    " + c)
        out.append("  </link>")
    for j in robot.joints:
        out.append(f'  <joint name="{j.name}" type="{j.kind}"><parent link="{j.parent}"/><child link="{j.child}"/>'
                   f'{urdf_origin(j.origin)}')
        if j.kind != "fixed":
            out.append(f'    <axis xyz="{j.axis[0]:g} {j.axis[1]:g} {j.axis[2]:g}"/>'
                       f'<limit lower="{j.lower:.17g}" upper="{j.upper:.17g}" velocity="{j.velocity:.17g}" '
                       f'effort="{j.effort:.17g}"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def write_urdfs(directory: Path | str, scene: Scene | None = None) -> list[Path]:
    """Write ur5e_rail.urdf, ur10.urdf and lab.urdf with their STL visual meshes under directory/meshes/."""
    scene = scene or load_scene()
    directory = Path(directory)
    (directory / "meshes").mkdir(parents=True, exist_ok=True)
    written = []
    robots = [ur5e_rail_robot(scene), ur10_robot(scene), lab_robot(scene)]
    for r in robots:
        p = directory / f"{r.name}.urdf"
        p.write_text(urdf_text(r, mesh_dir="meshes"))
        written.append(p)
    for lk in robots[-1].links:
        m = lk.mesh()
        if m is not None:
            m.export(directory / "meshes" / f"{lk.name}.stl")
    return written

