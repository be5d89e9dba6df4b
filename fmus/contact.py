"""Contact FMU adapter: maps the Contact ports to models.contact; no physics here. State: the ContactState."""
from __future__ import annotations

from typing import Any

import numpy as np

from fmus.adapter import ModelAdapter, ParameterError, Values
from interfaces.contact import CONTACT
from models.contact import ContactState, contact_step, inputs_from_ports, load_contact
from models.params import InvalidParameter


class ContactAdapter(ModelAdapter):
    component = CONTACT

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        try:
            self.p = load_contact({p.name: params[p.name] for p in CONTACT.parameters if p.name in params})
        except InvalidParameter as e:
            raise ParameterError(e.parameter, e.message) from e
        self.s = ContactState()
        self.peak = (0.0, 0.0)

    def _update(self, h: float, u: Values, y: Values) -> None:
        x = inputs_from_ports(u)
        wrench_G, wrench_E, width = contact_step(self.p, self.s, x, h)
        y["wrench_G"][:], y["wrench_E"][:] = wrench_G, wrench_E
        y["object_width"][0] = width
        y["in_contact"][0] = bool(np.any(wrench_G[0:3]))
        y["engaged"][0], y["slipping"][0] = self.s.engaged, self.s.slipping
        y["energy_dissipated"][0], y["energy_stored"][0] = self.s.dissipated, self.s.stored
        self.peak = (max(self.peak[0], float(np.linalg.norm(wrench_E[0:3]))),
                     max(self.peak[1], float(np.linalg.norm(wrench_E[3:6]))))
        y["peak_force"][0], y["peak_torque"][0] = self.peak

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.s = ContactState()
        self.peak = (0.0, 0.0)
        self._update(0.0, u, y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        self._update(float(h), u, y)

    def get_state(self) -> Any:
        s = self.s
        return {"peak": list(self.peak), "engaged": s.engaged, "rest_p": s.rest_p_E_G.tolist(), "rest_R": s.rest_R_E_G.tolist(),
                "dissipated": s.dissipated, "stored": s.stored, "slipping": s.slipping}

    def set_state(self, state: Any) -> None:
        self.peak = tuple(state["peak"])
        self.s = ContactState(bool(state["engaged"]), np.array(state["rest_p"]), np.array(state["rest_R"]),
                              float(state["dissipated"]), float(state["stored"]), bool(state["slipping"]))
