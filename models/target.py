"""Tumbling 3U CubeSat target: torque-free-plus-contact rigid-body rotation and CW translation in the Hill frame."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from models.cw import clohessy_wiltshire_acceleration
from models.params import InvalidParameter, load_parameter_set, positive, real_vector, unit_quaternion, values
from models.rigid_body import (cross, rotational_kinetic_energy, euler_rigid_body_rates, quaternion_kinematics, quaternion_multiply,
                               quaternion_to_rotation)

PARAMETER_FILE = "target_3u.json"

# State x (13,): p_H_T (m), v_H_T (m/s, d/dt of p_H_T in H), quat_H_T [x,y,z,w], w_T (rad/s, inertial rate in T).
P, V, Q, W = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)


@dataclass(frozen=True, eq=False)
class GraspFixture:
    """A grasp fixture G on the target: pose in the body frame T."""

    id: int
    name: str
    p_T_G: np.ndarray  # m, fixture origin in T
    quat_T_G: np.ndarray  # 1, [x, y, z, w]; z_G is the face's outward normal
    source: str


@dataclass(frozen=True, eq=False)
class TargetModel:
    """Constant target parameters. Body frame T: origin at the centre of mass, principal axes."""

    mass: float  # kg
    I_T: np.ndarray  # kg m^2, principal moments of inertia about the centre of mass
    w0_T: np.ndarray  # rad/s, initial inertial angular velocity in T
    quat0_H_T: np.ndarray  # 1, initial attitude relative to the Hill frame
    p0_H_T: np.ndarray  # m, initial position relative to the chaser, in H
    v0_H_T: np.ndarray  # m/s, initial velocity relative to the chaser, in H
    fixture: GraspFixture  # the active grasp fixture
    dt_internal: float  # s, RK4 step
    # the constants of the float-form equations (p_T_G, quat_T_G, mass, I_T as plain floats), set at construction
    floats: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "floats", (tuple(np.asarray(self.fixture.p_T_G, float).tolist()),
                                            tuple(np.asarray(self.fixture.quat_T_G, float).tolist()),
                                            float(self.mass), tuple(np.asarray(self.I_T, float).tolist())))


def box_principal_inertia(mass: float, dims: np.ndarray) -> np.ndarray:
    """Principal inertias of a uniform solid box a x b x c about its centre: m/12 (b^2+c^2, a^2+c^2, a^2+b^2)."""
    a2, b2, c2 = np.asarray(dims, dtype=float) ** 2
    return mass / 12.0 * np.array([b2 + c2, a2 + c2, a2 + b2])


def check_principal_inertia(name: str, I: Any) -> np.ndarray:
    """Principal inertias that a physical body can have: all > 0 and each <= the sum of the other two."""
    I = real_vector(name, I, 3)
    if np.any(I <= 0.0):
        raise InvalidParameter(name, f"principal inertias must be > 0, got {I.tolist()}")
    tol = 1e-12 * float(I.sum())
    for i in range(3):
        if I[i] > I[(i + 1) % 3] + I[(i + 2) % 3] + tol:
            raise InvalidParameter(name, f"triangle inequality violated: I[{i + 1}] = {I[i]} > sum of the others "
                                         f"({I.tolist()})")
    return I


def load_fixtures(parameter_set: Mapping[str, Any]) -> dict[int, GraspFixture]:
    """The grasp fixtures of a parameter set, by id."""
    out = {}
    for f in parameter_set["fixtures"]:
        out[int(f["id"])] = GraspFixture(int(f["id"]), f["name"], np.array(f["p_T_G"]["value"], dtype=float),
                                         unit_quaternion(f"fixture {f['id']} quat_T_G", f["quat_T_G"]["value"]),
                                         f["source"])
    return out


def fixture_by_id(fixtures: Mapping[int, GraspFixture], value: Any) -> GraspFixture:
    """The fixture a `fixture` parameter names (an integer id), or InvalidParameter naming the known ids."""
    try:
        fid = int(np.asarray(value).reshape(-1)[0])
    except (TypeError, ValueError) as e:
        raise InvalidParameter("fixture", f"not an integer: {value!r}") from e
    if fid not in fixtures:
        raise InvalidParameter("fixture", f"no grasp fixture {fid}; known: {sorted(fixtures)}")
    return fixtures[fid]


def default_target_parameters() -> dict[str, Any]:
    """Parameter name -> default value, from models/data/target_3u.json."""
    return values(load_parameter_set(PARAMETER_FILE))


def make_target(params: Mapping[str, Any] | None = None) -> TargetModel:
    """Check parameters (defaults from target_3u.json for those not given) and build the TargetModel."""
    pset = load_parameter_set(PARAMETER_FILE)
    p = values(pset)
    p.update(params or {})
    fx = fixture_by_id(load_fixtures(pset), p["fixture"])
    return TargetModel(
        mass=positive("mass", p["mass"]),
        I_T=check_principal_inertia("I_T", p["I_T"]),
        w0_T=real_vector("w0_T", p["w0_T"], 3),
        quat0_H_T=unit_quaternion("quat0_H_T", p["quat0_H_T"]),
        p0_H_T=real_vector("p0_H_T", p["p0_H_T"], 3),
        v0_H_T=real_vector("v0_H_T", p["v0_H_T"], 3),
        fixture=fx,
        dt_internal=positive("dt_internal", p["dt_internal"]),
    )


def initial_state(model: TargetModel) -> np.ndarray:
    """The state x (13,) at t0 from the initial-condition parameters."""
    return np.concatenate((model.p0_H_T, model.v0_H_T, model.quat0_H_T, model.w0_T))


def wrench_about_com(wrench_G_H: np.ndarray, r_T_G_H: np.ndarray) -> np.ndarray:
    """Move a wrench [f, tau about G] (in H) to the centre of mass: tau_T = tau_G + r_TG x f, r_TG = p_G - p_T."""
    f = wrench_G_H[:3]
    return np.concatenate((f, wrench_G_H[3:] + cross(r_T_G_H, f)))


def target_state_derivative(model: TargetModel, x: np.ndarray, n: float, wrench_G_H: np.ndarray) -> np.ndarray:
    """dx/dt: CW translation with force/mass, Euler's equations with the contact torque, quaternion kinematics.

    The attitude is relative to H, which turns at [0, 0, n] (in H) relative to inertial space, so
    d/dt quat_H_T = 1/2 quat_H_T (x) [w_T - R_H_T^T [0, 0, n], 0].
    """
    q, w = x[Q], x[W]
    R_H_T = quaternion_to_rotation(q)
    wrench_T_H = wrench_about_com(wrench_G_H, R_H_T @ model.fixture.p_T_G)
    tau_T = R_H_T.T @ wrench_T_H[3:]
    dx = np.empty(13)
    dx[P] = x[V]
    dx[V] = clohessy_wiltshire_acceleration(n, x[P], x[V], wrench_T_H[:3] / model.mass)
    dx[Q] = quaternion_kinematics(q, w - n * R_H_T[2])  # R_H_T^T [0, 0, n] = n * (row 3 of R_H_T)
    dx[W] = euler_rigid_body_rates(model.I_T, w, tau_T)
    return dx


def _derivative_floats(x: list, n: float, f: tuple, t_G: tuple, r_TG: tuple, m: float, I: tuple) -> list:
    """target_state_derivative on plain floats (13-lists): the same equations, ~5x faster than on small arrays."""
    px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz = x
    r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)
    r10, r11, r12 = 2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)
    r20, r21, r22 = 2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)
    gx, gy, gz = (r00 * r_TG[0] + r01 * r_TG[1] + r02 * r_TG[2], r10 * r_TG[0] + r11 * r_TG[1] + r12 * r_TG[2],
                  r20 * r_TG[0] + r21 * r_TG[1] + r22 * r_TG[2])
    fx, fy, fz = f
    tx, ty, tz = t_G[0] + gy * fz - gz * fy, t_G[1] + gz * fx - gx * fz, t_G[2] + gx * fy - gy * fx
    bx, by, bz = r00 * tx + r10 * ty + r20 * tz, r01 * tx + r11 * ty + r21 * tz, r02 * tx + r12 * ty + r22 * tz
    ux, uy, uz = wx - n * r20, wy - n * r21, wz - n * r22
    Ix, Iy, Iz = I
    return [vx, vy, vz,
            3.0 * n * n * px + 2.0 * n * vy + fx / m, -2.0 * n * vx + fy / m, -n * n * pz + fz / m,
            0.5 * (qw * ux + qy * uz - qz * uy), 0.5 * (qw * uy + qz * ux - qx * uz),
            0.5 * (qw * uz + qx * uy - qy * ux), 0.5 * (-qx * ux - qy * uy - qz * uz),
            (bx - (wy * Iz * wz - wz * Iy * wy)) / Ix, (by - (wz * Ix * wx - wx * Iz * wz)) / Iy,
            (bz - (wx * Iy * wy - wy * Ix * wx)) / Iz]


def rk4_step(model: TargetModel, x: np.ndarray, dt: float, n: float, wrench_G_H: np.ndarray) -> np.ndarray:
    """One classical Runge-Kutta step of target_state_derivative (float form), inputs held, quaternion renormalised."""
    w = np.asarray(wrench_G_H, float).reshape(-1).tolist()
    return np.array(_rk4_floats(model, np.asarray(x, float).reshape(-1).tolist(), dt, n, tuple(w[0:3]), tuple(w[3:6])))


def _rk4_floats(model: TargetModel, x0: list, dt: float, n: float, f: tuple, t_G: tuple) -> list:
    """rk4_step on plain floats: the state as a 13-list, the wrench as (force, torque about G) tuples."""
    r_TG, _, m, I = model.floats
    h2 = 0.5 * dt
    k1 = _derivative_floats(x0, n, f, t_G, r_TG, m, I)
    k2 = _derivative_floats([a + h2 * b for a, b in zip(x0, k1)], n, f, t_G, r_TG, m, I)
    k3 = _derivative_floats([a + h2 * b for a, b in zip(x0, k2)], n, f, t_G, r_TG, m, I)
    k4 = _derivative_floats([a + dt * b for a, b in zip(x0, k3)], n, f, t_G, r_TG, m, I)
    s = dt / 6.0
    out = [a + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x0, k1, k2, k3, k4)]
    qx, qy, qz, qw = out[6:10]
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    out[6:10] = (qx / norm, qy / norm, qz / norm, qw / norm) if norm != 0.0 else (math.nan,) * 4  # 0/0: NaN, as numpy
    return out


@functools.lru_cache(maxsize=64)
def _native(model: TargetModel):
    """The compiled RK4 step for this target (None without a compiler): made once per model."""
    from models.target_native import compiled_rk4

    return compiled_rk4(model)


def propagate_target(model: TargetModel, x: np.ndarray, t: float, h: float, n: float,
                     wrench_G_H: np.ndarray) -> np.ndarray:
    """The state at t + h: ceil(h/dt_internal) equal RK4 steps, n and wrench held; RuntimeError if not finite."""
    steps = max(1, math.ceil(h / model.dt_internal - 1e-9))
    dt = h / steps
    w = np.asarray(wrench_G_H, float).reshape(-1).tolist()
    f, t_G = tuple(w[0:3]), tuple(w[3:6])
    xs = np.asarray(x, float).reshape(-1).tolist()
    isfinite = math.isfinite
    native = _native(model)
    for k in range(steps):
        # the compiled form of _rk4_floats (models.target_native: the same operations, the same numbers bit for bit)
        xs = native.step(xs, dt, n, f, t_G) if native is not None else _rk4_floats(model, xs, dt, n, f, t_G)
        if not all(map(isfinite, xs)):
            raise RuntimeError(f"Target: state not finite at t = {t + (k + 1) * dt:.9g} s "
                               f"(n_orbit = {n}, wrench_T = {np.asarray(wrench_G_H).tolist()})")
    return np.array(xs)


_OUTPUT_SIZES = {"p_H_T": 3, "quat_H_T": 4, "v_T_H": 6, "w_T": 3, "p_H_G": 3, "quat_H_G": 4, "v_G_H": 6, "h_ang_T_H": 3,
                 "kinetic_energy": 1}


def target_outputs(model: TargetModel, x: np.ndarray, n: float) -> dict[str, np.ndarray]:
    """Every Target output from the state: poses of T and G in H, their twists relative to H, body rates, momentum.

    Twists v_T_H, v_G_H are [linear, angular] of the frame relative to H, in H; angular = R_H_T w_T - [0, 0, n].
    h_ang_T_H is the inertial angular momentum about the centre of mass, R_H_T I w_T; kinetic_energy uses the
    velocity relative to H (inertial when n = 0) and the inertial rates. Float form (target_outputs_into); the
    array form is _target_outputs_arrays.
    """
    y = {name: np.empty(size) for name, size in _OUTPUT_SIZES.items()}
    target_outputs_into(model, x, n, y)
    return y


def target_outputs_into(model: TargetModel, x, n: float, y: Mapping[str, np.ndarray]) -> None:
    """target_outputs on plain floats, written into y[name] (arrays of the outputs' sizes: an FMU's output ports)."""
    px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz = np.asarray(x, float).reshape(-1).tolist()
    (gx, gy, gz), (ax, ay, az, aw), m, (Ix, Iy, Iz) = model.floats
    r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)
    r10, r11, r12 = 2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)
    r20, r21, r22 = 2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)
    ux, uy, uz = r00 * wx + r01 * wy + r02 * wz, r10 * wx + r11 * wy + r12 * wz, r20 * wx + r21 * wy + r22 * wz - n
    rx, ry, rz = r00 * gx + r01 * gy + r02 * gz, r10 * gx + r11 * gy + r12 * gz, r20 * gx + r21 * gy + r22 * gz
    hx, hy, hz = Ix * wx, Iy * wy, Iz * wz
    y["p_H_T"][:] = px, py, pz
    y["quat_H_T"][:] = qx, qy, qz, qw
    y["v_T_H"][:] = vx, vy, vz, ux, uy, uz
    y["w_T"][:] = wx, wy, wz
    y["p_H_G"][:] = px + rx, py + ry, pz + rz
    y["quat_H_G"][:] = (qw * ax + qx * aw + qy * az - qz * ay, qw * ay + qy * aw + qz * ax - qx * az,
                        qw * az + qz * aw + qx * ay - qy * ax, qw * aw - qx * ax - qy * ay - qz * az)
    y["v_G_H"][:] = vx + (uy * rz - uz * ry), vy + (uz * rx - ux * rz), vz + (ux * ry - uy * rx), ux, uy, uz
    y["h_ang_T_H"][:] = r00 * hx + r01 * hy + r02 * hz, r10 * hx + r11 * hy + r12 * hz, r20 * hx + r21 * hy + r22 * hz
    y["kinetic_energy"][0] = 0.5 * m * (vx * vx + vy * vy + vz * vz) + 0.5 * (wx * hx + wy * hy + wz * hz)


def _target_outputs_arrays(model: TargetModel, x: np.ndarray, n: float) -> dict[str, np.ndarray]:
    """target_outputs in array form, the reference for the float form (tests check they agree to round-off)."""
    q, w = x[Q], x[W]
    R_H_T = quaternion_to_rotation(q)
    w_rel_H = R_H_T @ w - np.array([0.0, 0.0, n])
    r_T_G_H = R_H_T @ model.fixture.p_T_G
    return {
        "p_H_T": x[P].copy(),
        "quat_H_T": q.copy(),
        "v_T_H": np.concatenate((x[V], w_rel_H)),
        "w_T": w.copy(),
        "p_H_G": x[P] + r_T_G_H,
        "quat_H_G": quaternion_multiply(q, model.fixture.quat_T_G),
        "v_G_H": np.concatenate((x[V] + cross(w_rel_H, r_T_G_H), w_rel_H)),
        "h_ang_T_H": R_H_T @ (model.I_T * w),
        "kinetic_energy": np.array([0.5 * model.mass * float(x[V] @ x[V]) + rotational_kinetic_energy(model.I_T, w)]),
    }
