"""Shared helpers for frozen parameter dataclasses: parameter sets with unit and source, and value checks."""
from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

DATA_DIR = Path(__file__).resolve().parent / "data"


class InvalidParameter(ValueError):
    """A parameter value a model refuses; names the parameter (fmus.adapter.ParameterError is this class)."""

    def __init__(self, parameter: str, message: str):
        super().__init__(f"parameter {parameter}: {message}")
        self.parameter = parameter
        self.message = message


def load_parameter_set(path: str | Path) -> dict[str, Any]:
    """Read a JSON parameter set whose entries are {"value", "unit", "source"} (other keys are kept as they are)."""
    path = Path(path)
    if not path.is_absolute():
        path = DATA_DIR / path
    return json.loads(path.read_text())


def values(parameter_set: Mapping[str, Any]) -> dict[str, Any]:
    """The plain values of a parameter set: {"mass": {"value": 1.5, ...}} -> {"mass": 1.5}."""
    return {k: v["value"] for k, v in parameter_set.items() if isinstance(v, dict) and "value" in v}


def from_mapping(cls: type, mapping: Mapping[str, Any], **overrides: Any):
    """Build a (frozen) dataclass from the mapping's keys that are fields of cls; other keys are ignored."""
    names = {f.name for f in fields(cls)}
    kwargs = {k: v for k, v in mapping.items() if k in names}
    kwargs.update(overrides)
    return cls(**kwargs)


def real_vector(name: str, value: Any, size: int) -> np.ndarray:
    """A finite float64 vector of the given size, or InvalidParameter naming `name`."""
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise InvalidParameter(name, f"not a real vector: {value!r}") from e
    if a.size != size:
        raise InvalidParameter(name, f"expected {size} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise InvalidParameter(name, f"values must be finite, got {a.tolist()}")
    return a


def positive(name: str, value: Any) -> float:
    """A finite float > 0, or InvalidParameter naming `name`."""
    x = float(np.asarray(value, dtype=float).reshape(-1)[0]) if np.ndim(value) else float(value)
    if not np.isfinite(x) or x <= 0.0:
        raise InvalidParameter(name, f"must be a finite number > 0, got {x}")
    return x


def unit_quaternion(name: str, value: Any, min_norm: float = 1e-6) -> np.ndarray:
    """Normalise a scalar-last quaternion [x, y, z, w]; InvalidParameter if its norm is ~0 or not finite."""
    q = real_vector(name, value, 4)
    nq = float(np.linalg.norm(q))
    if nq < min_norm:
        raise InvalidParameter(name, f"quaternion {q.tolist()} has norm {nq:g}, cannot be normalised")
    return q / nq
