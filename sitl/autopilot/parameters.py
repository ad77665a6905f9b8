"""Named, typed, range-checked parameters (PX4 names), readable and settable at run time."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from functools import lru_cache
from importlib import resources
from types import MappingProxyType


class ParamType(str, Enum):
    """PX4 uses only these two MAVLink parameter types."""

    INT32 = "int"
    REAL32 = "float"


@dataclass(frozen=True)
class ParamDef:
    """One parameter's definition."""

    name: str
    type: ParamType
    default: float
    min: float
    max: float
    unit: str
    description: str


class ParamError(ValueError):
    """A refused parameter read or write; the message says why."""


@lru_cache(maxsize=1)
def definitions() -> Mapping[str, ParamDef]:
    """All parameter definitions, in file order (shipped as sitl/autopilot/parameters.toml)."""
    text = resources.files("sitl.autopilot").joinpath("parameters.toml").read_text("utf-8")
    raw = tomllib.loads(text)
    return {name: ParamDef(name, ParamType(d["type"]), d["default"], d["min"], d["max"],
                           d["unit"], d["description"]) for name, d in raw.items()}


@lru_cache(maxsize=1)
def _defaults() -> Mapping[str, float]:
    """Every parameter's default value (shared by all vehicles; never written)."""
    return MappingProxyType({name: d.default for name, d in definitions().items()})


class Parameters:
    """A vehicle's parameter values; listeners hear every accepted change."""

    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self._defs = definitions()
        self._defaults = _defaults()
        self._changed: dict[str, float] = {}   # only what was set: a swarm shares the defaults
        self._listeners: list[Callable[[str, float], None]] = []
        # bumps at every accepted set: per-tick readers cache derived values against it
        # (cheaper than a listener, and nothing to unsubscribe when an autopilot is replaced)
        self.version = 0
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def __getitem__(self, name: str) -> float:
        value = self._changed.get(name)
        return self._defaults[name] if value is None else value

    def __contains__(self, name: object) -> bool:
        return name in self._defaults

    def __iter__(self) -> Iterator[str]:
        return iter(self._defaults)

    def __len__(self) -> int:
        return len(self._defaults)

    def definition(self, name: str) -> ParamDef:
        if name not in self._defs:
            raise ParamError(f"unknown parameter {name!r}")
        return self._defs[name]

    def get(self, name: str) -> float:
        """Value of a parameter (ParamError if unknown)."""
        self.definition(name)
        return self[name]

    def set(self, name: str, value: float) -> float:
        """Set a parameter after checking type and range; returns the stored value."""
        d = self.definition(name)
        v = float(value)
        if not math.isfinite(v):
            raise ParamError(f"{name}: value must be finite (got {value!r})")
        if d.type is ParamType.INT32:
            if v != int(v):
                raise ParamError(f"{name}: must be an integer (got {value!r})")
            v = int(v)
        if not d.min <= v <= d.max:
            raise ParamError(f"{name}: {value!r} is outside [{d.min:g}, {d.max:g}] {d.unit}".strip())
        self._changed[name] = v
        self.version += 1
        for listener in self._listeners:
            listener(name, v)
        return v

    def reset(self, keep: tuple[str, ...] = ()) -> None:
        """Every parameter back to its default (except those named in keep)."""
        for name, d in self._defs.items():
            if name not in keep and self[name] != d.default:
                self.set(name, d.default)

    def subscribe(self, listener: Callable[[str, float], None]) -> None:
        """Call listener(name, value) after every accepted set."""
        self._listeners.append(listener)
