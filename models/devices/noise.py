"""Seeded random numbers for the device models, with a JSON-able state (FMU state save/restore restores the RNG)."""
from __future__ import annotations

from typing import Any

import numpy as np

from models.params import InvalidParameter


def make_rng(seed: Any, name: str = "seed") -> np.random.Generator:
    """A PCG64 generator from an integer seed in [0, 2^31) (an FMI Integer parameter)."""
    try:
        s = int(seed)
    except (TypeError, ValueError) as e:
        raise InvalidParameter(name, f"not an integer: {seed!r}") from e
    if s != seed or s < 0 or s >= 2 ** 31:
        raise InvalidParameter(name, f"must be an integer in [0, 2^31), got {seed!r}")
    return np.random.Generator(np.random.PCG64(s))


def rng_state(rng: np.random.Generator) -> dict:
    """The generator's state as plain JSON types."""
    st = rng.bit_generator.state
    return {"bit_generator": st["bit_generator"], "state": {"state": int(st["state"]["state"]),
                                                            "inc": int(st["state"]["inc"])},
            "has_uint32": int(st["has_uint32"]), "uinteger": int(st["uinteger"])}


def set_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state
