"""Chaser FMU adapter: maps the Chaser ports to models.chaser (floating-base space robot); no physics here.

Parameters: initial state (p0_H_B, quat0_H_B, v0_B_H, q0_arm, dq0_arm, w0_rw), mode, dt_internal, base_mass,
base_inertia, rw_mass, rw_inertia_spin, rw_inertia_transverse, rw_tau_max, rw_speed_max, arm_tau_max, tcp_offset.
Inputs: tau_arm, tau_rw, wrench_base_B, wrench_E. Outputs: every field of models.chaser.ChaserOutputs, by name, and
actuator_work (accumulated from models.chaser.simulate).
State: q, v (pinocchio layout), the actuator work and the time.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from fmus.adapter import ModelAdapter, ParameterError, Values
from interfaces.chaser import CHASER
from models.chaser import (KINEMATIC_OUTPUTS, MOMENTUM_OUTPUTS, TCP_OUTPUTS, create_data, initial_state_from_params,
                           observe_kinematics_into, observe_momentum_into, observe_tcp_into, simulate)
from models.chaser_model import build_model, load_params


def _value(port, value: Any) -> Any:
    """A parameter value as the dataclass wants it: int for Integer, float for size 1, tuple otherwise."""
    a = np.asarray(value).reshape(-1)
    if port.type == "Integer":
        if a.size != 1 or not np.isfinite(a[0].astype(float)) or float(a[0]) != int(a[0]):
            raise ParameterError(port.name, f"must be one integer, got {value!r}")
        return int(a[0])
    a = a.astype(float)
    return float(a[0]) if port.size == 1 else tuple(a.tolist())


_OBSERVE = {"tcp": observe_tcp_into, "kinematics": observe_kinematics_into, "momentum": observe_momentum_into}


class ChaserAdapter(ModelAdapter):
    component = CHASER
    # in an FMU these are computed when read: the capture reads the TCP pose at 1 kHz, the rest at 50 and 100 Hz
    lazy = {"tcp": TCP_OUTPUTS, "kinematics": KINEMATIC_OUTPUTS, "momentum": MOMENTUM_OUTPUTS}

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        overrides = {port.name: _value(port, params[port.name]) for port in CHASER.parameters if port.name in params}
        try:
            self.model = build_model(load_params(**overrides))
        except ParameterError:  # a ValueError too: let the model's own message through
            raise
        except (TypeError, ValueError) as e:
            raise ParameterError("?", str(e)) from e
        self.mode = self.model.params.mode
        self.data = create_data(self.model)
        self.q, self.v = initial_state_from_params(self.model)
        self.t = 0.0
        self.work = [0.0]

    def _write(self, y: Values) -> None:
        if not self.defer_lazy:
            for group in self.lazy:
                self.update_lazy(group, y)
        y["actuator_work"][0] = self.work[0]

    def update_lazy(self, group: str, y: Values) -> None:
        _OBSERVE[group](self.model, self.data, self.q, self.v, y)

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.t = float(t0)
        self.q, self.v = initial_state_from_params(self.model)
        self.work = [0.0]
        self._write(y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        q, v = simulate(self.model, self.data, self.q, self.v, float(t), float(h), self.mode,
                        u["tau_arm"], u["tau_rw"], u["wrench_base_B"], u["wrench_E"], work=self.work)
        # q.q + v.v is finite when every element is (the exact check runs only when it is not: a huge finite state)
        if not math.isfinite(q @ q + v @ v) and not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise RuntimeError(f"{CHASER.name}: state is not finite at t = {float(t) + float(h):.6f} s "
                               f"(step from t = {float(t):.6f} s)")
        self.q, self.v = q, v
        self.t = float(t) + float(h)
        self._write(y)

    def get_state(self) -> Any:
        return {"t": self.t, "q": self.q.tolist(), "v": self.v.tolist(), "work": self.work[0]}

    def set_state(self, state: Any) -> None:
        self.t = float(state["t"])
        self.q = np.array(state["q"], dtype=float)
        self.v = np.array(state["v"], dtype=float)
        self.work = [float(state.get("work", 0.0))]
