"""Port and component declarations: the single source of every FMU variable's name, type, unit and frame."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator

CAUSALITIES = ("input", "output", "parameter")
TYPES = ("Real", "Integer", "Boolean", "String")
VARIABILITIES = ("continuous", "discrete", "tunable", "fixed")


@dataclass(frozen=True)
class Port:
    """One named port; a vector port of size n becomes FMI 2 scalars name[1]..name[n]."""

    name: str
    causality: str
    type: str = "Real"
    size: int = 1
    unit: str = ""
    frame: str = ""
    start: Any = None
    description: str = ""
    variability: str = ""
    source: str = ""  # where a parameter's default comes from (LAB.md, paper, "assumed: why")

    def __post_init__(self) -> None:
        if self.causality not in CAUSALITIES:
            raise ValueError(f"port {self.name}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.type not in TYPES:
            raise ValueError(f"port {self.name}: type {self.type!r} not in {TYPES}")
        if self.size < 1:
            raise ValueError(f"port {self.name}: size must be >= 1")
        if self.type == "String" and self.size != 1:
            raise ValueError(f"port {self.name}: String ports are scalar")
        if self.variability and self.variability not in VARIABILITIES:
            raise ValueError(f"port {self.name}: variability {self.variability!r} not in {VARIABILITIES}")
        starts = self.starts()
        if len(starts) != self.size:
            raise ValueError(f"port {self.name}: start has {len(starts)} values, size is {self.size}")

    @property
    def fmi_variability(self) -> str:
        """The FMI 2 variability: parameters tunable, Real signals continuous, others discrete."""
        if self.variability:
            return self.variability
        if self.causality == "parameter":
            return "tunable"
        return "continuous" if self.type == "Real" else "discrete"

    def default(self) -> Any:
        """The start value used when none is given: 0, False or the empty string."""
        return {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[self.type]

    def starts(self) -> list:
        """Start values, one per scalar."""
        s = self.start
        if s is None:
            return [self.default()] * self.size
        if isinstance(s, (list, tuple)):
            return list(s)
        if hasattr(s, "tolist") and not isinstance(s, (str, bytes)):
            v = s.tolist()
            return v if isinstance(v, list) else [v]
        return [s] * self.size if self.size > 1 else [s]

    def element_units(self) -> list[str]:
        """One unit per scalar; 'N, N m' on a 6-vector means N for the first three elements, N m for the rest."""
        parts = [u.strip() for u in self.unit.split(",")] if self.unit else [""]
        if self.size % len(parts):
            raise ValueError(f"port {self.name}: {len(parts)} unit groups do not divide size {self.size}")
        n = self.size // len(parts)
        return [u for u in parts for _ in range(n)]

    def scalar_names(self) -> list[str]:
        """FMI 2 structured names, arrays indexed from 1."""
        if self.size == 1:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(1, self.size + 1)]


@dataclass(frozen=True)
class Component:
    """A component's contract: its FMU model name, a one-line purpose and its ports."""

    name: str
    description: str
    ports: tuple[Port, ...]
    default_step: float = 1e-3  # s, the communication step this component is built for
    extra: dict = field(default_factory=dict)
    wall_clock_outputs: tuple[str, ...] = ()  # outputs that measure the host's time (solver timings): not reproducible

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for p in self.ports:
            if p.name in seen:
                raise ValueError(f"component {self.name}: port {p.name} declared twice")
            seen.add(p.name)

    def port(self, name: str) -> Port:
        for p in self.ports:
            if p.name == name:
                return p
        raise KeyError(f"component {self.name} has no port {name!r}")

    def by_causality(self, causality: str) -> Iterator[Port]:
        return (p for p in self.ports if p.causality == causality)

    @property
    def inputs(self) -> tuple[Port, ...]:
        return tuple(self.by_causality("input"))

    @property
    def outputs(self) -> tuple[Port, ...]:
        return tuple(self.by_causality("output"))

    @property
    def parameters(self) -> tuple[Port, ...]:
        return tuple(self.by_causality("parameter"))

    def scalar_names(self, causality: str | None = None) -> list[str]:
        return [n for p in self.ports if causality in (None, p.causality) for n in p.scalar_names()]


def real(name: str, causality: str, size: int = 1, unit: str = "", frame: str = "", start: Any = None,
         description: str = "", source: str = "", variability: str = "") -> Port:
    """Shorthand for a Real port."""
    return Port(name, causality, "Real", size, unit, frame, start, description, variability, source)


def load_set(path) -> dict:
    """A parameter set from models/data ({"name": {"value", "unit", "source"}}), read by path (no models import)."""
    import json
    from pathlib import Path
    return json.loads((Path(__file__).resolve().parent.parent / "models" / "data" / path).read_text())


def param(entries: dict, name: str, description: str = "", frame: str = "", variability: str = "") -> Port:
    """A parameter port whose default, unit and source come from a parameter set entry; the size from the value.

    Integer-valued entries whose unit is "" and whose value is an int become Integer ports; booleans Boolean.
    """
    e = entries[name]
    v = e["value"]
    if isinstance(v, bool):
        return Port(name, "parameter", "Boolean", 1, "", frame, v, description, variability, e["source"])
    if isinstance(v, int) and e.get("unit", "") == "":
        return Port(name, "parameter", "Integer", 1, "", frame, v, description, variability, e["source"])
    size = len(v) if isinstance(v, list) else 1
    return real(name, "parameter", size, e["unit"], frame, v, description, e["source"], variability)


def entry_param(e: dict, name: str, size: int = 1, description: str = "", type_: str = "Real", frame: str = "",
                variability: str = "fixed") -> Port:
    """A parameter port from one parameter-set entry {"value", "unit", "source"} (fixed unless told otherwise)."""
    if type_ == "Real":
        return real(name, "parameter", size, e["unit"], frame, e["value"], description, e["source"], variability)
    return Port(name, "parameter", type_, start=e["value"], description=description, source=e["source"],
                variability=variability)
