"""Target FMU adapter: maps the Target ports to models.target (tumbling 3U CubeSat); no physics here.

Parameters: mass, I_T, w0_T, quat0_H_T, p0_H_T, v0_H_T, fixture, dt_internal. Inputs: n_orbit, wrench_T.
Outputs: p_H_T, quat_H_T, v_T_H, w_T, p_H_G, quat_H_G, v_G_H, h_ang_T_H. State: the 13-vector x and the time.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from fmus.adapter import ModelAdapter, Values
from interfaces.target import TARGET
from models.target import initial_state, make_target, propagate_target, target_outputs_into


class TargetAdapter(ModelAdapter):
    component = TARGET

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        p = {port.name: params.get(port.name, port.start) for port in TARGET.parameters}
        self.model = make_target(p)
        self.x = initial_state(self.model)
        self.t = 0.0

    def _write(self, u: Values, y: Values) -> None:
        target_outputs_into(self.model, self.x, float(u["n_orbit"][0]), y)

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.t = float(t0)
        self.x = initial_state(self.model)
        self._write(u, y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        self.x = propagate_target(self.model, self.x, float(t), float(h), float(u["n_orbit"][0]), u["wrench_T"])
        self.t = float(t) + float(h)
        self._write(u, y)

    def get_state(self) -> Any:
        return {"t": self.t, "x": self.x.tolist()}

    def set_state(self, state: Any) -> None:
        self.t = float(state["t"])
        self.x = np.array(state["x"], dtype=float)
