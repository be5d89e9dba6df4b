"""Adapters of the lab device FMUs and LabMapping: ports mapped to models.devices and models.hybrid, no physics.

UR5e, UR10 (models.devices.ur_arm), Rail (models.devices.rail), HexE (models.devices.hexe), D415
(models.devices.d415), ZED (models.devices.zed), SunLamp (models.devices.sunlamp), LabMapping (models.hybrid).
Every parameter port is passed to the model's make_* function by name; the state (servo axes with their command
queue, filters, the random generator's state, the last commands) round-trips through JSON.
"""
from __future__ import annotations

from typing import Any, ClassVar

from fmus.adapter import ModelAdapter, Values
from interfaces.d415 import D415
from interfaces.hexe import HEXE
from interfaces.lab_mapping import LAB_MAPPING
from interfaces.ports import Component
from interfaces.rail import RAIL
from interfaces.sunlamp import SUNLAMP
from interfaces.ur_arm import UR5E, UR10
from interfaces.zed import ZED
from models.devices import d415 as d415_model
from models.devices import hexe as hexe_model
from models.devices import rail as rail_model
from models.devices import sunlamp as sunlamp_model
from models.devices import ur_arm as arm_model
from models.devices import zed as zed_model
from models.devices.servo import StreamedServoState
from models.hybrid import LabMappingState, lab_fault, lab_to_sim, make_lab_mapping, sim_to_lab
from models.rigid_body import rotation_to_quaternion


def _overrides(component: Component, params: dict[str, Any]) -> dict[str, Any]:
    return {p.name: params[p.name] for p in component.parameters if p.name in params}


def _write(y: Values, out: dict[str, Any]) -> None:
    for name, value in out.items():
        y[name][:] = value


def _write_pairs(y: Values, pairs) -> None:
    """_write for (port name, value) pairs (the models' float paths)."""
    for name, value in pairs:
        y[name][:] = value


def _scalar(u: Values, name: str) -> float:
    return float(u[name][0])


# ------------------------------------------------------------------------------------------------ arms

class _ArmAdapter(ModelAdapter):
    arm: ClassVar[str]

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.model = arm_model.make_arm(self.arm, _overrides(self.component, params))
        self.state = arm_model.initial_state(self.model)

    def _rail(self, u: Values) -> tuple[float, float, float]:
        if not self.model.on_rail:
            return 0.0, 0.0, 0.0
        return _scalar(u, "rail_s"), _scalar(u, "rail_ds"), _scalar(u, "rail_dds")

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.state = arm_model.initial_state(self.model, float(t0))
        _write_pairs(y, arm_model.arm_values(self.model, self.state, *self._rail(u)))
        y["command_delay"][0] = self.model.latency_s + 1.0 / self.model.servo.rate_hz

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        arm_model.advance_arm(self.model, self.state, float(t), float(h), u["q_cmd"], bool(u["unlock"][0]))
        _write_pairs(y, arm_model.arm_values(self.model, self.state, *self._rail(u)))

    def get_state(self) -> Any:
        return self.state.to_json()

    def set_state(self, state: Any) -> None:
        self.state = StreamedServoState.from_json(state)


class UR5eAdapter(_ArmAdapter):
    component = UR5E
    arm = "ur5e"


class UR10Adapter(_ArmAdapter):
    component = UR10
    arm = "ur10"


# ------------------------------------------------------------------------------------------------ rail

class RailAdapter(ModelAdapter):
    component = RAIL

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.model = rail_model.make_rail(_overrides(RAIL, params))
        self.state = rail_model.initial_state(self.model)

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.state = rail_model.initial_state(self.model, float(t0))
        _write_pairs(y, rail_model.rail_values(self.model, self.state))

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        rail_model.advance_rail(self.model, self.state, float(t), float(h), _scalar(u, "s_cmd"))
        _write_pairs(y, rail_model.rail_values(self.model, self.state))

    def get_state(self) -> Any:
        return self.state.to_json()

    def set_state(self, state: Any) -> None:
        self.state = StreamedServoState.from_json(state)


# ------------------------------------------------------------------------------------------------ sensors

class HexEAdapter(ModelAdapter):
    component = HEXE

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.model = hexe_model.make_hexe(_overrides(HEXE, params))
        self.state = hexe_model.initial_state(self.model)

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.state = hexe_model.initial_state(self.model, float(t0))
        _write_pairs(y, hexe_model.hexe_values(self.model, self.state))

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        hexe_model.advance_hexe(self.model, self.state, float(t), float(h), u["wrench_contact_L"], u["quat_L_flange"],
                                u["v_L_flange"], u["a_L_flange"])
        _write_pairs(y, hexe_model.hexe_values(self.model, self.state))

    def get_state(self) -> Any:
        return self.state.to_json()

    def set_state(self, state: Any) -> None:
        self.state.load_json(state)


class D415Adapter(ModelAdapter):
    component = D415

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.model = d415_model.make_d415(_overrides(D415, params))
        self.state = d415_model.initial_state(self.model)
        self.t = 0.0

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.t = float(t0)
        self.state = d415_model.initial_state(self.model, self.t)
        _write_pairs(y, d415_model.d415_values(self.model, self.state, self.t))

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        d415_model.advance_d415(self.model, self.state, float(t), float(h), u["p_L_flange"], u["quat_L_flange"],
                                u["p_L_mockup"], u["quat_L_mockup"])
        self.t = float(t) + float(h)
        _write_pairs(y, d415_model.d415_values(self.model, self.state, self.t))

    def get_state(self) -> Any:
        return {"t": self.t, "s": self.state.to_json()}

    def set_state(self, state: Any) -> None:
        self.t = float(state["t"])
        self.state.load_json(state["s"])


class ZEDAdapter(ModelAdapter):
    component = ZED

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.model = zed_model.make_zed(_overrides(ZED, params))
        self.state = zed_model.initial_state(self.model)
        self.t = 0.0

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.t = float(t0)
        self.state = zed_model.initial_state(self.model, self.t)
        _write_pairs(y, zed_model.zed_values(self.model, self.state, self.t))

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        zed_model.advance_zed(self.model, self.state, float(t), float(h), u["p_L_mockup"], u["quat_L_mockup"],
                              u["v_L_mockup"], u["a_L_mockup"])
        self.t = float(t) + float(h)
        _write_pairs(y, zed_model.zed_values(self.model, self.state, self.t))

    def get_state(self) -> Any:
        return {"t": self.t, "s": self.state.to_json()}

    def set_state(self, state: Any) -> None:
        self.t = float(state["t"])
        self.state.load_json(state["s"])


class SunLampAdapter(ModelAdapter):
    component = SUNLAMP

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.model = sunlamp_model.make_sunlamp(_overrides(SUNLAMP, params))

    def _compute(self, u: Values, y: Values) -> None:
        _write_pairs(y, sunlamp_model.sunlamp_values(self.model, u["s_H"], _scalar(u, "shadow"), u["quat_H_T"],
                                                     u["p_L_mockup"], u["quat_L_mockup"]))

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self._compute(u, y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        self._compute(u, y)


# ------------------------------------------------------------------------------------------------ lab mapping

class LabMappingAdapter(ModelAdapter):
    component = LAB_MAPPING

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.model = make_lab_mapping(_overrides(LAB_MAPPING, params))
        self.state = LabMappingState()

    def _map(self, h: float, u: Values, y: Values) -> None:
        r = sim_to_lab(self.model, self.state, h, u["p_B_E"], u["quat_B_E"], u["p_H_B"], u["quat_H_B"], u["p_H_G"],
                       u["quat_H_G"], _scalar(u, "rail_s_meas"),
                       (_scalar(u, "ur5e_command_delay"), _scalar(u, "ur10_command_delay")))
        m = lab_to_sim(self.model, self.state, u["q_ur5e_meas"], u["q_ur10_meas"], _scalar(u, "rail_s_meas"),
                       u["wrench_tcp_comp"], u["p_B_E"], u["quat_B_E"], u["p_H_B"], u["quat_H_B"], u["p_H_G"],
                       u["quat_H_G"], h, bool(u["grasp_detected"][0]))
        y["rail_s_cmd"][0] = r.rail_s_cmd
        y["q_ur5e_cmd"][:] = r.q_ur5e_cmd
        y["q_ur10_cmd"][:] = r.q_ur10_cmd
        y["workspace_violation"][0] = r.workspace_violation
        y["violation_mask"][0] = r.violation_mask
        y["lab_fault"][0] = lab_fault(bool(u["ur5e_protective_stop"][0]), bool(u["ur10_protective_stop"][0]),
                                      r.workspace_violation, bool(u["hexe_overload"][0]))
        for p, q, T in (("p_L_B", "quat_L_B", r.T_L_B), ("p_L_tcp_cmd", "quat_L_tcp_cmd", r.T_L_E),
                        ("p_L_mockup_cmd", "quat_L_mockup_cmd", r.T_L_T)):
            y[p][:] = T[:3, 3]
            y[q][:] = rotation_to_quaternion(T[:3, :3])
        _write(y, m)

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        # the shell re-initializes whenever an input changes in initialization mode, so the start search that
        # counts is the one on the real initial poses
        self.state = LabMappingState()
        self._map(self.component.default_step, u, y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        self._map(float(h), u, y)

    def get_state(self) -> Any:
        return self.state.to_json()

    def set_state(self, state: Any) -> None:
        self.state = LabMappingState.from_json(state)
