"""The static lab scene: robot placements from lab_layout.json, curtains and the lamp stand from lab_scene.json."""
from __future__ import annotations

import copy
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np

from master.errors import HilsError
from models.params import DATA_DIR
from twin.shapes import Shape, pose, pose6

LAYOUT_FILE = DATA_DIR / "lab_layout.json"
SCENE_FILE = DATA_DIR / "lab_scene.json"
GEOMETRY_FILE = DATA_DIR / "urdf" / "ur_geometry.json"

FLOOR_COLOR = (70, 70, 76, 255)
RAIL_COLOR = (120, 124, 130, 255)
PEDESTAL_COLOR = (90, 94, 100, 255)
STAND_COLOR = (60, 60, 64, 255)
LAMP_COLOR = (255, 236, 170, 255)

# The documented default layout, used when a lab has no lab_scene.json (same figures as the committed file).
DEFAULT_SCENE = {
    "_description": {"value": "default static lab of the digital twin (twin/scene.py DEFAULT_SCENE)", "unit": "",
                     "source": "LAB.md; assumed placements documented per entry"},
    "overlap_tolerance": {"value": 0.001, "unit": "m",
                          "source": "assumed: objects resting on each other touch (distance 0); more than 1 mm of "
                                    "interpenetration is a placement error"},
    "floor_thickness": {"value": 0.05, "unit": "m", "source": "assumed: the floor is a 50 mm slab below z = 0"},
    "objects": [
        {"name": "curtain_west", "shape": "box", "size": [0.02, 5.2, 2.5], "pose_L": [-1.0, 0.5, 1.25, 0, 0, 0],
         "color": [20, 20, 24, 255], "source": "assumed: black curtain (LAB.md) 1 m behind the rail start, 2.5 m high"},
        {"name": "curtain_east", "shape": "box", "size": [0.02, 5.2, 2.5], "pose_L": [7.0, 0.5, 1.25, 0, 0, 0],
         "color": [20, 20, 24, 255], "source": "assumed: 1 m past the rail end"},
        {"name": "curtain_south", "shape": "box", "size": [7.97, 0.02, 2.5], "pose_L": [3.0, -2.1, 1.25, 0, 0, 0],
         "color": [20, 20, 24, 255], "source": "assumed: 0.3 m inside the near wall of the floor"},
        {"name": "curtain_north", "shape": "box", "size": [7.97, 0.02, 2.5], "pose_L": [3.0, 3.1, 1.25, 0, 0, 0],
         "color": [20, 20, 24, 255], "source": "assumed: 0.3 m inside the far wall of the floor"},
    ],
    "lamp": {
        "position_L": {"value": [6.2, -1.5, 1.6], "unit": "m", "source": "assumed: LED lamp (LAB.md) past the rail end"},
        "aim_L": {"value": [3.0, 0.8, 1.2], "unit": "m", "source": "assumed: aimed at the mock-up's workspace"},
        "beam_half_angle": {"value": 30.0, "unit": "deg", "source": "assumed: 60 deg LED flood beam"},
        "head_size": {"value": [0.35, 0.35, 0.15], "unit": "m", "source": "assumed: LED panel head"},
        "pole_radius": {"value": 0.025, "unit": "m", "source": "assumed"},
        "base_size": {"value": [0.5, 0.5, 0.03], "unit": "m", "source": "assumed"},
        "head_clearance": {"value": 0.3, "unit": "m", "source": "assumed: pole top 0.3 m below the head centre"},
    },
}


@dataclass(frozen=True)
class Layout:
    """Robot placements in L, read from lab_layout.json (shared with the lab mapping)."""

    floor_size: np.ndarray       # m, [x, y]
    floor_origin_L: np.ndarray   # m, floor corner
    rail_length: float           # m, carriage travel s in [0, rail_length]
    rail_speed_max: float        # m/s
    carriage_height: float       # m, carriage top above the floor
    ur5e_mount: np.ndarray       # 4x4, UR5e base (DH frame 0) relative to the rail point (s, 0, 0)
    ur10_base_L: np.ndarray      # 4x4, UR10 base (DH frame 0) in L
    pedestal_size: np.ndarray    # m, [x, y, z]


@dataclass(frozen=True)
class StaticObject:
    name: str
    shape: Shape        # placed in L (shape.origin is the pose in L)
    source: str


@dataclass(frozen=True)
class Light:
    """A spot light (the LED lamp) or a camera: position, unit aim direction, cone half angle (rad)."""

    position: np.ndarray
    direction: np.ndarray
    half_angle: float


@dataclass(frozen=True)
class Scene:
    layout: Layout
    geometry: dict               # ur_geometry.json (robot, tool and mock-up envelopes)
    objects: tuple               # StaticObject: floor, rail beam, pedestal, curtains, lamp stand and head
    lamp: Light
    overlap_tolerance: float
    file: str                    # the scene file used ("<default>" when none)

    def object(self, name: str) -> StaticObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)


def _v(entry, file: str, name: str):
    if isinstance(entry, dict) and "value" in entry:
        return entry["value"]
    raise HilsError(f"parameter {name} needs a 'value'", file=file, variable=name)


def _vec(entry, n: int, file: str, name: str) -> np.ndarray:
    try:
        a = np.asarray(_v(entry, file, name), dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise HilsError(f"parameter {name} is not a list of numbers", file=file, variable=name) from e
    if a.size != n or not np.all(np.isfinite(a)):
        raise HilsError(f"parameter {name} must be {n} finite numbers, got {a.tolist()}", file=file, variable=name)
    return a


def _pos(entry, file: str, name: str) -> float:
    x = float(_vec(entry, 1, file, name)[0])
    if x <= 0.0:
        raise HilsError(f"parameter {name} must be > 0, got {x}", file=file, variable=name)
    return x


def _read_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError as e:
        raise HilsError("file not found", file=str(path)) from e
    except json.JSONDecodeError as e:
        raise HilsError(f"not valid JSON: {e.msg} at line {e.lineno}", file=str(path)) from e


def load_layout(path: Path | str = LAYOUT_FILE) -> Layout:
    """The robot placements of lab_layout.json."""
    f = str(path)
    d = _read_json(Path(path))
    try:
        lay = Layout(
            floor_size=_vec(d["floor_size"], 2, f, "floor_size"),
            floor_origin_L=_vec(d["floor_origin_L"], 3, f, "floor_origin_L"),
            rail_length=_pos(d["rail_length"], f, "rail_length"),
            rail_speed_max=_pos(d["rail_speed_max"], f, "rail_speed_max"),
            carriage_height=_pos(d["carriage_height"], f, "carriage_height"),
            ur5e_mount=pose6(_vec(d["ur5e_mount_on_carriage"], 6, f, "ur5e_mount_on_carriage")),
            ur10_base_L=pose6(_vec(d["ur10_base_L"], 6, f, "ur10_base_L")),
            pedestal_size=_vec(d["pedestal_size"], 3, f, "pedestal_size"),
        )
    except KeyError as e:
        raise HilsError(f"missing parameter {e.args[0]}", file=f, variable=e.args[0]) from e
    if np.any(lay.floor_size <= 0) or np.any(lay.pedestal_size <= 0):
        raise HilsError("floor_size and pedestal_size must be > 0", file=f)
    return lay


def load_geometry(path: Path | str = GEOMETRY_FILE) -> dict:
    """Robot, tool and mock-up envelopes (ur_geometry.json) as plain values, plus the Hex-E/TCP figures of chaser.json
    and the mock-up figures of target_3u.json (reused, not copied)."""
    d = _read_json(Path(path))
    g = {}
    for k, v in d.items():
        if k.startswith("_") or not isinstance(v, dict):
            continue
        g[k] = v["value"] if "value" in v else {kk: vv["value"] for kk, vv in v.items()
                                                 if isinstance(vv, dict) and "value" in vv}
    chaser = _read_json(DATA_DIR / "chaser.json")
    g["hexe"] = {"radius": chaser["hexe_radius"]["value"], "height": chaser["hexe_height"]["value"],
                 "mass": chaser["hexe_mass"]["value"]}
    g["rg2"]["tcp_offset"] = chaser["tcp_offset"]["value"] - chaser["hexe_height"]["value"]
    devices_file = DATA_DIR / "devices.json"  # the device models' figures, shared with the lab mapping
    if devices_file.exists():
        dev = _read_json(devices_file)
        for key, (sec, name, conv) in {("rg2v2", "tcp_offset"): ("ur10", "tcp_offset", float),
                                       ("d415", "mount_on_flange"): ("d415", "mount_F_C", list),
                                       ("mockup", "ur10_grasp_F_T"): ("ur10", "grasp_F_T", list)}.items():
            if name in dev.get(sec, {}):
                g[key[0]][key[1]] = conv(dev[sec][name]["value"])
        if "hfov" in dev.get("d415", {}) and "vfov" in dev["d415"]:
            g["d415"]["fov_deg"] = [float(np.degrees(dev["d415"]["hfov"]["value"])),
                                    float(np.degrees(dev["d415"]["vfov"]["value"]))]
    target = _read_json(DATA_DIR / "target_3u.json")
    g["mockup"]["envelope"] = target["envelope"]["value"]
    g["mockup"]["mass"] = target["mass"]["value"]
    g["mockup"]["fixtures"] = {int(fx["id"]): {"name": fx["name"], "p_T_G": fx["p_T_G"]["value"],
                                               "quat_T_G": fx["quat_T_G"]["value"]} for fx in target["fixtures"]}
    g["mockup"]["grasped_fixture"] = int(target["fixture"]["value"])
    # the ZED rides on the mock-up where its device model has it (one source: devices.json zed.mount_T_Z)
    if devices_file.exists() and "mount_T_Z" in dev.get("zed", {}):
        g.setdefault("zed", {})["mount_T_Z"] = [float(x) for x in dev["zed"]["mount_T_Z"]["value"]]
    return g


def _aimed(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """A pose at `position` whose z points to `target`, x horizontal."""
    z = target - position
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = position
    return T


def layout_objects(layout: Layout, geometry: dict, floor_thickness: float) -> list[StaticObject]:
    """Floor, rail beam and UR10 pedestal as placed by lab_layout.json (the URDFs use the same shapes)."""
    fx, fy = layout.floor_size
    o = layout.floor_origin_L
    floor = Shape("box", (fx, fy, floor_thickness), pose((o[0] + fx / 2, o[1] + fy / 2, -floor_thickness / 2)),
                  FLOOR_COLOR)
    return [StaticObject("floor", floor, "lab_layout.json: floor_size, floor_origin_L; thickness assumed"),
            StaticObject("rail", rail_beam_shape(layout, geometry), "lab_layout.json rail_length, carriage_height; "
                         "ur_geometry.json rail_beam, carriage"),
            StaticObject("ur10_pedestal", pedestal_shape(layout), "lab_layout.json ur10_base_L, pedestal_size")]


def rail_beam_shape(layout: Layout, geometry: dict) -> Shape:
    """The rail beam in L: under the carriage plate, along x over the travel plus the overhang at each end."""
    plate = geometry["carriage"]["size"][2]
    h = layout.carriage_height - plate
    over = geometry["rail_beam"]["overhang"]
    length = layout.rail_length + 2 * over
    return Shape("box", (length, geometry["rail_beam"]["width"], h), pose((layout.rail_length / 2, 0.0, h / 2)),
                 RAIL_COLOR)


def pedestal_shape(layout: Layout) -> Shape:
    """The UR10 pedestal in L: on the floor under the UR10 base, turned with its yaw."""
    T = layout.ur10_base_L
    yaw = float(np.arctan2(T[1, 0], T[0, 0]))
    sx, sy, sz = layout.pedestal_size
    return Shape("box", (sx, sy, sz), pose((T[0, 3], T[1, 3], sz / 2), (0.0, 0.0, yaw)), PEDESTAL_COLOR)


def _stand(prefix: str, d: dict, file: str, head_shape: Shape, source: str) -> list[StaticObject]:
    pos = _vec(d["position_L"], 3, file, f"{prefix}.position_L")
    base = _vec(d["base_size"], 3, file, f"{prefix}.base_size")
    r = _pos(d["pole_radius"], file, f"{prefix}.pole_radius")
    top = pos[2] - _pos(d["head_clearance"], file, f"{prefix}.head_clearance")
    if top <= base[2]:
        raise HilsError(f"{prefix} is too low for its stand (pole top {top:.3f} m under the foot plate)", file=file,
                        variable=f"{prefix}.position_L")
    return [StaticObject(f"{prefix}_base", Shape("box", tuple(base), pose((pos[0], pos[1], base[2] / 2)), STAND_COLOR),
                         source),
            StaticObject(f"{prefix}_pole", Shape("cylinder", (r, top - base[2]),
                                                 pose((pos[0], pos[1], (top + base[2]) / 2)), STAND_COLOR), source),
            StaticObject(f"{prefix}_head", head_shape, source)]


def load_scene(path: Path | str | None = SCENE_FILE, layout_path: Path | str = LAYOUT_FILE,
               geometry_path: Path | str = GEOMETRY_FILE, check: bool = True) -> Scene:
    """The lab scene. `path` None, or the default file missing, gives the documented default layout (DEFAULT_SCENE);
    an explicit path that does not exist is an error. Objects that overlap are refused (HilsError naming both)."""
    if path is None or (Path(path) == SCENE_FILE and not SCENE_FILE.exists()):
        d, f = copy.deepcopy(DEFAULT_SCENE), "<default>"
    else:
        d, f = _read_json(Path(path)), str(path)
    layout = load_layout(layout_path)
    geometry = load_geometry(geometry_path)
    try:
        tol = _pos(d["overlap_tolerance"], f, "overlap_tolerance")
        floor_t = _pos(d["floor_thickness"], f, "floor_thickness")
        lamp_d = d["lamp"]
        raw_objects = d["objects"]
    except KeyError as e:
        raise HilsError(f"missing entry {e.args[0]}", file=f, variable=e.args[0]) from e
    objects = layout_objects(layout, geometry, floor_t)
    for i, od in enumerate(raw_objects):
        objects.append(_object(od, i, f))
    lamp_pos = _vec(lamp_d["position_L"], 3, f, "lamp.position_L")
    lamp_aim = _vec(lamp_d["aim_L"], 3, f, "lamp.aim_L")
    head = Shape("box", tuple(_vec(lamp_d["head_size"], 3, f, "lamp.head_size")), _aimed(lamp_pos, lamp_aim),
                 LAMP_COLOR)
    objects += _stand("lamp", lamp_d, f, head, "lab_scene.json lamp")
    if "zed" in d:
        raise HilsError("the ZED has no stand: it rides on the mock-up at devices.json zed.mount_T_Z (the ZED FMU's "
                        "mount); remove the scene's 'zed' entry", file=f, variable="zed")
    names = [o.name for o in objects]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise HilsError(f"object name {dup[0]!r} is used twice", file=f, variable=dup[0])
    half = np.radians(_pos(lamp_d["beam_half_angle"], f, "lamp.beam_half_angle"))
    lamp = Light(lamp_pos, (lamp_aim - lamp_pos) / np.linalg.norm(lamp_aim - lamp_pos), float(half))
    _check_layout(layout, tol, str(layout_path))
    scene = Scene(layout, geometry, tuple(objects), lamp, tol, f)
    if check:
        check_overlaps(scene)
    return scene


def _object(od: dict, i: int, f: str) -> StaticObject:
    name = od.get("name") if isinstance(od, dict) else None
    if not name:
        raise HilsError(f"objects[{i}] has no name", file=f, variable=f"objects[{i}]")
    kind = od.get("shape")
    try:
        T = pose6(_vec({"value": od["pose_L"]}, 6, f, f"{name}.pose_L"))
        color = tuple(int(c) for c in od.get("color", (150, 150, 150, 255)))
        if kind == "box":
            dims = tuple(_vec({"value": od["size"]}, 3, f, f"{name}.size"))
        elif kind == "cylinder":
            dims = (float(od["radius"]), float(od["length"]))
        else:
            raise HilsError(f"object {name!r}: shape must be 'box' or 'cylinder', got {kind!r}", file=f, variable=name)
        shape = Shape(kind, dims, T, color)
    except KeyError as e:
        raise HilsError(f"object {name!r} misses {e.args[0]!r}", file=f, variable=name) from e
    except ValueError as e:
        raise HilsError(f"object {name!r}: {e}", file=f, variable=name) from e
    if "source" not in od:
        raise HilsError(f"object {name!r} has no 'source' (say where the figures come from, or 'assumed: <reason>')",
                        file=f, variable=name)
    return StaticObject(name, shape, str(od["source"]))


def _check_layout(layout: Layout, tol: float, f: str) -> None:
    """The robots must stand on what carries them: UR10 base on the pedestal top, UR5e base on the carriage top."""
    z10, top = layout.ur10_base_L[2, 3], layout.pedestal_size[2]
    if abs(z10 - top) > tol:
        raise HilsError(f"the UR10 base (z = {z10:.4f} m) is not on its pedestal top (z = {top:.4f} m)", file=f,
                        variable="ur10_base_L", hint="change ur10_base_L z or pedestal_size")
    z5 = layout.ur5e_mount[2, 3]
    if abs(z5 - layout.carriage_height) > tol:
        raise HilsError(f"the UR5e base (z = {z5:.4f} m above the rail point) is not on the carriage top "
                        f"(carriage_height {layout.carriage_height:.4f} m)", file=f, variable="ur5e_mount_on_carriage")


def signed_distance(a: Shape, b: Shape) -> float:
    """Signed distance between two placed shapes (negative: penetration depth), by coal."""
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    ta = coal.Transform3s(a.origin[:3, :3], a.origin[:3, 3])
    tb = coal.Transform3s(b.origin[:3, :3], b.origin[:3, 3])
    return float(coal.distance(a.coal_geometry(), ta, b.coal_geometry(), tb, req, res))


def check_overlaps(scene: Scene) -> None:
    """Refuse a scene where two static objects interpenetrate by more than the tolerance (names both)."""
    objs = scene.objects
    for a, b in itertools.combinations(objs, 2):
        ra, rb = a.shape.bounding_radius(), b.shape.bounding_radius()
        if np.linalg.norm(a.shape.origin[:3, 3] - b.shape.origin[:3, 3]) > ra + rb:
            continue
        d = signed_distance(a.shape, b.shape)
        if d < -scene.overlap_tolerance:
            raise HilsError(f"scene objects {a.name!r} and {b.name!r} are inside each other (penetration {-d:.4f} m, "
                            f"tolerance {scene.overlap_tolerance:g} m)", file=scene.file,
                            variable=f"{a.name}, {b.name}", hint="move one of them")


def use_run_fixture(scene: Scene, run_dir: Path | str) -> Scene:
    """Take the grasped fixture from the run's own parameters (summary.json 'parameters' -> target.fixture, written
    by `hils run`), so the gripper-fixture pair allowed to touch is the one that run grasped."""
    f = Path(run_dir) / "summary.json"
    if Path(run_dir).is_dir() and f.exists():
        try:
            fid = json.loads(f.read_text()).get("parameters", {}).get("target", {}).get("fixture")
        except (ValueError, AttributeError):
            fid = None
        if fid is not None and int(fid) in scene.geometry["mockup"]["fixtures"]:
            scene.geometry["mockup"]["grasped_fixture"] = int(fid)
    return scene
