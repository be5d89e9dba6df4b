"""Contact FMU adapter: maps the Contact ports to models.contact (compiled step: models.contact_native); no physics here."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from fmus.adapter import ModelAdapter, Values
from interfaces.contact import CONTACT
from models import contact_native
from models.contact import (ContactState, PortLedger, contact_step_floats, load_contact, port_work_step_floats,
                            relative_motion_floats)


class ContactAdapter(ModelAdapter):
    """The step runs compiled (models.contact_native: the float form below in one C call, its state in one flat buffer)
    where a compiler is there, else on Python floats (relative_motion_floats, port_work_step_floats,
    contact_step_floats); both keep the same JSON state."""

    component = CONTACT

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.p = load_contact({p.name: params[p.name] for p in CONTACT.parameters if p.name in params})
        self.native = contact_native.compiled_step(self.p)
        self.s = ContactState()
        self.peak = (0.0, 0.0)
        self.ledger = PortLedger()
        self.history = (None, None)

    def _update(self, h: float, u: Values, y: Values) -> None:
        if self.native is not None:
            self.native.step(u, y, h)
            return
        x = relative_motion_floats(u)
        # the bodies apply an output of ours one step after we produce it: over the step that just ended the wrench
        # in force is the one computed two calls ago
        port_work_step_floats(self.ledger, x, self.history[0])
        wrench_G, wrench_E, width = contact_step_floats(self.p, self.s, x, h)
        self.history = (self.history[1], wrench_G)
        s = self.s
        y["energy_port_dissipated"][0] = self.ledger.work_in - s.stored
        y["energy_injected"][0] = s.work_in - self.ledger.work_in
        y["wrench_G"][:], y["wrench_E"][:] = wrench_G, wrench_E
        y["object_width"][0] = width
        y["in_contact"][0] = wrench_G[0] != 0.0 or wrench_G[1] != 0.0 or wrench_G[2] != 0.0
        y["engaged"][0], y["slipping"][0] = s.engaged, s.slipping
        y["energy_dissipated"][0], y["energy_stored"][0] = s.dissipated, s.stored
        fx, fy, fz, tx, ty, tz = wrench_E
        self.peak = (max(self.peak[0], math.sqrt(fx * fx + fy * fy + fz * fz)),
                     max(self.peak[1], math.sqrt(tx * tx + ty * ty + tz * tz)))
        y["peak_force"][0], y["peak_torque"][0] = self.peak

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        if self.native is not None:
            self.native.reset()
        self.s = ContactState()
        self.peak = (0.0, 0.0)
        self.ledger = PortLedger()
        self.history = (None, None)
        self._update(0.0, u, y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        if self.native is not None:
            self.native.step(u, y, float(h))
        else:
            self._update(float(h), u, y)

    def get_state(self) -> Any:
        if self.native is not None:
            return contact_native.state_to_dict(self.native.state)
        s = self.s
        lg = self.ledger
        hist = [None if w is None else [float(v) for v in w] for w in self.history]
        return {"ledger": [lg.work_in, None if lg.last_p is None else lg.last_p.tolist(),
                           None if lg.last_R is None else lg.last_R.tolist()], "history": hist,
                "peak": list(self.peak), "engaged": s.engaged, "rest_p": s.rest_p_E_G.tolist(), "rest_R": s.rest_R_E_G.tolist(),
                "dissipated": s.dissipated, "stored": s.stored, "slipping": s.slipping, "work_in": s.work_in}

    def set_state(self, state: Any) -> None:
        if self.native is not None:
            contact_native.state_from_dict(state, self.native.state)
            return
        w, lp, lr = state["ledger"]
        self.ledger = PortLedger(w, None if lp is None else np.array(lp), None if lr is None else np.array(lr))
        self.history = tuple(None if h is None else [float(v) for v in h] for h in state["history"])
        self.peak = tuple(state["peak"])
        self.s = ContactState(engaged=bool(state["engaged"]), rest_p_E_G=np.array(state["rest_p"]),
                              rest_R_E_G=np.array(state["rest_R"]), dissipated=float(state["dissipated"]),
                              stored=float(state["stored"]), work_in=float(state["work_in"]),
                              slipping=bool(state["slipping"]))
