"""LED Sun lamp: lamp place, aim and intensity replicating the simulated Sun on the mock-up, within limits."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from models.devices import floats as fl
from models.params import InvalidParameter, load_parameter_set, positive, real_vector, unit_quaternion, values
from models.rigid_body import quaternion_to_rotation, rotation_to_quaternion

# The Sun direction relative to the target, s_T = R_H_T^T s_H (Orbit's s_H, Target's quat_H_T), is given to the
# mock-up: in the lab it must come from s_L = R_L_mockup s_T. The lamp stands on the ray p(D) = p_mockup + D s_L
# and points back along -s_L (its optical axis z_lamp = -s_L, x_lamp horizontal). Placement limits, each an
# interval of D or the complement of one: distance_min <= D <= min(distance_max, full_power_distance); lamp
# height in [height_min, height_max]; x, y inside the floor (lab_layout floor_origin_L, floor_size) less
# floor_margin; outside the rail and UR10 keep-out rectangles. The feasible D nearest distance_nominal is taken;
# the direction is achievable when one exists. Otherwise the lamp takes the admissible direction nearest s_L
# (searched on cones about s_L: 5 deg steps over 12 azimuths, then 0.5 deg over 24 azimuths), still pointing at
# the mock-up, and direction_error says by how much the light misses s_L. Intensity (fraction of full power)
# = (1 - shadow) (D / full_power_distance)^2 keeps the irradiance on the mock-up constant; zero in umbra.

DEVICES_FILE = "devices.json"
LAB_LAYOUT_FILE = "lab_layout.json"


@dataclass(frozen=True, eq=False)
class SunLampModel:
    d_nom: float
    d_min: float
    d_max: float          # min(distance_max, full_power_distance)
    d_full: float
    z_min: float
    z_max: float
    floor: tuple[float, float, float, float]   # x_min, x_max, y_min, y_max (margin applied)
    keepouts: tuple[tuple[float, float, float, float], ...]


def default_sunlamp_parameters() -> dict[str, Any]:
    p = values(load_parameter_set(DEVICES_FILE)["sunlamp"])
    layout = values(load_parameter_set(LAB_LAYOUT_FILE))
    p["floor_origin_L"] = layout["floor_origin_L"]
    p["floor_size"] = layout["floor_size"]
    return p


def _box(name: str, v: Any) -> tuple[float, float, float, float]:
    b = real_vector(name, v, 4)
    if b[0] >= b[1] or b[2] >= b[3]:
        raise InvalidParameter(name, f"needs x_min < x_max and y_min < y_max, got {b.tolist()}")
    return tuple(float(x) for x in b)


def make_sunlamp(params: Mapping[str, Any] | None = None) -> SunLampModel:
    p = default_sunlamp_parameters()
    p.update(params or {})
    d_min, d_max = positive("distance_min", p["distance_min"]), positive("distance_max", p["distance_max"])
    d_full = positive("full_power_distance", p["full_power_distance"])
    d_nom = positive("distance_nominal", p["distance_nominal"])
    if not d_min <= d_nom <= d_max:
        raise InvalidParameter("distance_nominal", f"must lie in [distance_min, distance_max] = [{d_min}, {d_max}]")
    if d_min > d_full:
        raise InvalidParameter("full_power_distance", f"must be >= distance_min ({d_min} m), got {d_full}")
    z_min, z_max = float(p["height_min"]), float(p["height_max"])
    if not (math.isfinite(z_min) and math.isfinite(z_max)) or z_min >= z_max:
        raise InvalidParameter("height_max", f"must exceed height_min ({z_min} m), got {z_max}")
    o = real_vector("floor_origin_L", p["floor_origin_L"], 3)
    size = real_vector("floor_size", p["floor_size"], 2)
    m = float(p["floor_margin"])
    floor = (o[0] + m, o[0] + size[0] - m, o[1] + m, o[1] + size[1] - m)
    if floor[0] >= floor[1] or floor[2] >= floor[3]:
        raise InvalidParameter("floor_margin", f"leaves no floor: {floor}")
    return SunLampModel(d_nom, d_min, min(d_max, d_full), d_full, z_min, z_max, tuple(float(v) for v in floor),
                        (_box("rail_keepout", p["rail_keepout"]), _box("ur10_keepout", p["ur10_keepout"])))


def _slab(p0: float, s: float, lo: float, hi: float) -> tuple[float, float]:
    """The D interval where lo <= p0 + D s <= hi (possibly empty: lo > hi)."""
    if abs(s) < 1e-15:
        return (-math.inf, math.inf) if lo <= p0 <= hi else (math.inf, -math.inf)
    a, b = (lo - p0) / s, (hi - p0) / s
    return (min(a, b), max(a, b))


def feasible_distances(model: SunLampModel, p_m: np.ndarray, s_L: np.ndarray) -> list[tuple[float, float]]:
    """The admissible lamp distances along the ray p_m + D s_L, as disjoint closed intervals."""
    lo, hi = model.d_min, model.d_max
    for (a, b) in (_slab(p_m[2], s_L[2], model.z_min, model.z_max),
                   _slab(p_m[0], s_L[0], model.floor[0], model.floor[1]),
                   _slab(p_m[1], s_L[1], model.floor[2], model.floor[3])):
        lo, hi = max(lo, a), min(hi, b)
    if lo > hi:
        return []
    intervals = [(lo, hi)]
    for (x0, x1, y0, y1) in model.keepouts:
        ax, bx = _slab(p_m[0], s_L[0], x0, x1)
        ay, by = _slab(p_m[1], s_L[1], y0, y1)
        a, b = max(ax, ay), min(bx, by)
        if a >= b:
            continue
        out = []
        for (u, v) in intervals:  # remove the open interval (a, b)
            if b <= u or a >= v:
                out.append((u, v))
                continue
            if u <= a:
                out.append((u, a))
            if b <= v:
                out.append((b, v))
        intervals = out
    return intervals


def lamp_orientation(axis_L: np.ndarray) -> np.ndarray:
    """quat_L_lamp with z_lamp = axis_L (unit) and x_lamp horizontal (x_L if the axis is vertical)."""
    z = axis_L / np.linalg.norm(axis_L)
    x = np.cross(np.array([0.0, 0.0, 1.0]), z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x = x / np.linalg.norm(x)
    return rotation_to_quaternion(np.column_stack((x, np.cross(z, x), z)))


def _lamp_quat_f(axis_L) -> tuple[float, float, float, float]:
    """lamp_orientation on floats (the same construction, equal to round-off)."""
    n = math.sqrt(axis_L[0] * axis_L[0] + axis_L[1] * axis_L[1] + axis_L[2] * axis_L[2])
    z = (axis_L[0] / n, axis_L[1] / n, axis_L[2] / n)
    x = (-z[1], z[0], 0.0)  # (0, 0, 1) x z
    nx = math.sqrt(x[0] * x[0] + x[1] * x[1])
    if nx < 1e-9:
        x = (1.0 - z[0] * z[0], -z[0] * z[1], -z[0] * z[2])
        nx = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    x = (x[0] / nx, x[1] / nx, x[2] / nx)
    y = fl.cross(z, x)
    return fl.rot_to_quat(((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2])))


def _nearest_distance(model: SunLampModel, intervals: list[tuple[float, float]]) -> float:
    return min((min(max(model.d_nom, u), v) for u, v in intervals), key=lambda d: abs(d - model.d_nom))


def nearest_admissible_direction(model: SunLampModel, p_m: np.ndarray, s_L: np.ndarray):
    """(direction, D, angle from s_L) of the admissible lamp direction nearest s_L, or None if there is none."""
    a = np.cross(s_L, [1.0, 0.0, 0.0] if abs(s_L[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(s_L, a)

    def ring(theta: float, n: int):
        best = None
        for k in range(n):
            phi = 2.0 * math.pi * k / n
            d = math.cos(theta) * s_L + math.sin(theta) * (math.cos(phi) * a + math.sin(phi) * b)
            iv = feasible_distances(model, p_m, d)
            if iv:
                D = _nearest_distance(model, iv)
                if best is None or abs(D - model.d_nom) < abs(best[1] - model.d_nom):
                    best = (d, D, theta)
        return best

    coarse = math.radians(5.0)
    for i in range(1, 37):
        if ring(i * coarse, 12) is not None:
            for j in range(1, 11):
                hit = ring((i - 1) * coarse + j * coarse / 10, 24)
                if hit is not None:
                    return hit
            return ring(i * coarse, 12)
    return None


def sunlamp_outputs(model: SunLampModel, s_H, shadow: float, quat_H_T, p_L_mockup, quat_L_mockup) -> dict[str, Any]:
    """Lamp pose, intensity and achievability for the current Sun direction, target and mock-up attitudes.
    Vectors as numpy arrays (sunlamp_values gives the same numbers as floats)."""
    return {k: (np.array(v) if isinstance(v, tuple) else v)
            for k, v in sunlamp_values(model, s_H, shadow, quat_H_T, p_L_mockup, quat_L_mockup)}


def sunlamp_values(model: SunLampModel, s_H, shadow: float, quat_H_T, p_L_mockup,
                   quat_L_mockup) -> list[tuple[str, Any]]:
    """sunlamp_outputs as (port name, floats or tuple) pairs, on floats where the direction is achievable (the
    adapter's per-step path; the search for the nearest admissible direction runs on numpy)."""
    s = np.asarray(s_H, float).tolist()
    ns = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    if not math.isfinite(ns) or ns < 1e-9:
        raise RuntimeError(f"SunLamp: s_H {s} is not a direction")
    shadow = float(shadow)
    if not math.isfinite(shadow):
        raise RuntimeError("SunLamp: shadow is not finite")
    R_H_T = fl.quat_to_rot(fl.unit_quat("quat_H_T", quat_H_T))
    R_L_M = fl.quat_to_rot(fl.unit_quat("quat_L_mockup", quat_L_mockup))
    p_m = tuple(np.asarray(p_L_mockup, float).tolist())
    s_L = fl.rot_vec(R_L_M, fl.rot_t_vec(R_H_T, (s[0] / ns, s[1] / ns, s[2] / ns)))
    intervals = feasible_distances(model, p_m, s_L)
    if intervals:
        D = _nearest_distance(model, intervals)
        p_lamp = (p_m[0] + D * s_L[0], p_m[1] + D * s_L[1], p_m[2] + D * s_L[2])
        err = 0.0
    else:
        hit = nearest_admissible_direction(model, np.array(p_m), np.array(s_L))
        if hit is None:
            raise RuntimeError(f"SunLamp: no admissible lamp place at all around the mock-up at {list(p_m)}")
        d, D, err = hit
        p_lamp = tuple((np.array(p_m) + D * d).tolist())
    lit = min(1.0, max(0.0, 1.0 - shadow))
    axis = (p_m[0] - p_lamp[0], p_m[1] - p_lamp[1], p_m[2] - p_lamp[2])
    return [("p_L_lamp", p_lamp), ("quat_L_lamp", _lamp_quat_f(axis)), ("s_L", s_L),
            ("intensity", lit * min(1.0, (D / model.d_full) ** 2)), ("achievable", bool(intervals)),
            ("direction_error", float(err)), ("lamp_distance", float(D))]
