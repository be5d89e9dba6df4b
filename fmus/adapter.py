"""The contract between an FMU shell and a model: the only calls an FMU makes into models/."""
from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from interfaces.ports import Component
from models.params import InvalidParameter

Values = dict[str, np.ndarray]
"""Port name -> value. Real/Integer/Boolean ports are 1-D numpy arrays of the port's size (a scalar port
has shape (1,)); String ports are plain str. Outputs are written in place: `y["p_H_B"][:] = ...`."""


# A parameter value the model refuses, naming the parameter; the FMU reports it at initialization. It is the models'
# own InvalidParameter, so an adapter lets a model's refusal through as it is.
ParameterError = InvalidParameter


class ModelAdapter:
    """Maps one component's ports to a model. Subclasses set `component` and implement the methods.

    Calling sequence (from the FMU shell):
      adapter = Cls(params)          # params: parameter port name -> value (a Python scalar for a size-1 port,
                                     # a 1-D numpy array for a vector port, str for String); raise ParameterError
      adapter.initialize(t0, u, y)   # compute the outputs at t0 from the initial state and inputs
      adapter.step(t, h, u, y)       # advance from t to t+h with inputs u held, write outputs at t+h
      adapter.get_state() / adapter.set_state(s)   # JSON-able snapshot of everything that evolves

    Outputs on demand: an adapter may name groups of output ports in `lazy` (group -> port names) that cost more than
    a master reads at every step. Called directly, initialize and step write every output as usual; the FMU shell
    sets `defer_lazy`, and then they leave the lazy groups alone and the shell calls `update_lazy(group, y)` when a
    master first reads one of the group's variables after a step (the same numbers, computed from the same state).
    """

    component: ClassVar[Component]
    lazy: ClassVar[dict[str, tuple[str, ...]]] = {}
    defer_lazy: bool = False

    def __init__(self, params: dict[str, Any]):
        self.params = params

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        raise NotImplementedError

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        raise NotImplementedError

    def update_lazy(self, group: str, y: Values) -> None:
        """Write the outputs of lazy group `group` for the current state (only adapters that declare `lazy`)."""
        raise NotImplementedError

    def get_state(self) -> Any:
        """A JSON-serialisable snapshot; default: no state beyond the ports."""
        return None

    def set_state(self, state: Any) -> None:
        pass
