"""RG2 FMU adapter: maps the RG2 ports to models.gripper; no physics here. State: width, grip force."""
from __future__ import annotations

from typing import Any

from fmus.adapter import ModelAdapter, Values
from interfaces.rg2 import RG2
from models.gripper import RG2State, grasp_detected, load_rg2, rg2_step


class RG2Adapter(ModelAdapter):
    component = RG2

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.p = load_rg2({p.name: params[p.name] for p in RG2.parameters if p.name in params})
        self.s = RG2State(self.p.width0, 0.0)

    def _write(self, y: Values) -> None:
        y["width"][0], y["grip_force"][0] = self.s.width, self.s.force
        y["grasp_detected"][0] = grasp_detected(self.p, self.s)

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.s = RG2State(self.p.width0, 0.0)
        self._write(y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        self.s = rg2_step(self.p, self.s, float(h), bool(u["close"][0]), float(u["object_width"][0]))
        self._write(y)

    def get_state(self) -> Any:
        return {"width": self.s.width, "force": self.s.force}

    def set_state(self, state: Any) -> None:
        self.s = RG2State(float(state["width"]), float(state["force"]))
