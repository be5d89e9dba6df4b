"""The system structure: components (FMUs), their parameter values and rates, and the connections between them."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from master.errors import HilsError


def split_name(qualified: str) -> tuple[str, str]:
    """'component.variable' -> (component, variable); the variable may itself contain dots."""
    comp, dot, var = qualified.partition(".")
    if not dot or not comp or not var:
        raise HilsError(f"{qualified!r} is not of the form COMPONENT.VARIABLE")
    return comp, var


@dataclass
class ComponentSpec:
    """One FMU instance in a system."""

    name: str
    source: Path
    parameters: dict[str, Any] = field(default_factory=dict)
    step_multiple: int = 1  # steps every step_multiple base steps, inputs held in between
    interface: str | None = None  # "cs" or "me"; None picks co-simulation where the FMU has it

    def __post_init__(self) -> None:
        self.source = Path(self.source)
        if "." in self.name or not self.name:
            raise HilsError(f"component name {self.name!r} must be non-empty and contain no '.'")
        if int(self.step_multiple) != self.step_multiple or self.step_multiple < 1:
            raise HilsError(f"step multiple {self.step_multiple!r} must be a positive integer", component=self.name)


@dataclass(frozen=True)
class Connection:
    """An output of one component feeding an input of another (a port name or a scalar variable name)."""

    src: str
    src_var: str
    dst: str
    dst_var: str

    def __str__(self) -> str:
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass
class System:
    """A co-simulation system; build it in Python or read it from an SSP file (master.ssp)."""

    name: str = "system"
    components: dict[str, ComponentSpec] = field(default_factory=dict)
    connections: list[Connection] = field(default_factory=list)
    start: float = 0.0
    stop: float | None = None
    step: float | None = None  # base communication step, s
    description: str = ""
    record: list[str] = field(default_factory=list)  # glob patterns over COMPONENT.VARIABLE; empty: all outputs

    def add(self, name: str, fmu: str | Path, parameters: dict[str, Any] | None = None,
            step_multiple: int = 1, interface: str | None = None) -> ComponentSpec:
        if name in self.components:
            raise HilsError(f"component {name} added twice")
        spec = ComponentSpec(name, Path(fmu), dict(parameters or {}), step_multiple, interface)
        self.components[name] = spec
        return spec

    def connect(self, src: str, dst: str) -> Connection:
        """connect('a.y', 'b.u'); a vector port name connects all its elements."""
        s, sv = split_name(src)
        d, dv = split_name(dst)
        for comp in (s, d):
            if comp not in self.components:
                from master.errors import closest

                raise HilsError(f"connection {src} -> {dst}: unknown component", component=comp,
                                hint=closest(comp, self.components))
        c = Connection(s, sv, d, dv)
        self.connections.append(c)
        return c

    def set(self, qualified: str, value: Any) -> None:
        """Set a parameter or start value: set('target.w0_T[3]', 0.05)."""
        comp, var = split_name(qualified)
        if comp not in self.components:
            from master.errors import closest

            raise HilsError(f"cannot set {qualified}: unknown component", component=comp,
                            hint=closest(comp, self.components))
        self.components[comp].parameters[var] = value
