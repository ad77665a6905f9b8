"""Read TOML files into validated configs; every failure becomes one ConfigError."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from sitl.config.errors import ConfigError
from sitl.config.schema import ScenarioConfig, VehicleConfig

M = TypeVar("M", bound=BaseModel)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario with its resolved vehicle."""

    path: Path
    config: ScenarioConfig
    vehicle: VehicleConfig
    vehicle_path: Path


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """The keys allowed at loc's parent, walking the model's fields."""
    current: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", None)
        if not fields or part not in fields:
            return None
        current = _model_of(fields[part].annotation)
        if current is None:
            return None
    fields = getattr(current, "model_fields", None)
    return sorted(fields) if fields else None


def _model_of(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _model_of(arg)
        if found is not None:
            return found
    return None


def _dotted(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif not str(part).startswith(("function-", "list[", "union[")) and part not in (
                "int", "float", "str", "bool"):
            out += ("." if out else "") + str(part)
    return out


def _describe(model: type[BaseModel], err: dict[str, Any]) -> tuple[str | None, str]:
    loc = tuple(err["loc"])
    key = _dotted(loc) or None
    kind = err["type"]
    got = err.get("input")
    if kind == "missing":
        return key, "missing required key"
    if kind == "extra_forbidden":
        allowed = _allowed_keys(model, loc)
        hint = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        return key, f"unknown key{hint}"
    if kind in ("too_short", "too_long"):
        ctx = err.get("ctx", {})
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        n = len(got) if hasattr(got, "__len__") else "?"
        want = f"exactly {lo}" if lo == hi and lo is not None else (
            f"at least {lo}" if kind == "too_short" else f"at most {hi}")
        return key, f"needs {want} values, got {n}"
    msg = str(err["msg"]).replace("Input should be", "must be").replace("Value error, ", "")
    if kind.startswith("value_error") or got is None or isinstance(got, dict):
        return key, msg
    return key, f"{msg} (got {got!r})"


def _validate(model: type[M], data: dict[str, Any], path: Path) -> M:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        key, problem = _describe(model, exc.errors()[0])
        raise ConfigError(str(path), key, problem) from None


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(str(path), None, "file not found") from None
    except OSError as exc:
        raise ConfigError(str(path), None, f"cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), None, f"not valid TOML: {exc}") from None


def load_vehicle(path: str | Path) -> VehicleConfig:
    """Load and validate a vehicle file."""
    p = Path(path)
    return _validate(VehicleConfig, _read_toml(p), p)


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file and the vehicle file it names (relative to it)."""
    p = Path(path)
    cfg = _validate(ScenarioConfig, _read_toml(p), p)
    vehicle_path = (p.parent / cfg.vehicle).resolve() if not Path(cfg.vehicle).is_absolute() \
        else Path(cfg.vehicle)
    if not vehicle_path.exists():
        raise ConfigError(str(p), "vehicle", f"vehicle file not found: {vehicle_path}")
    vehicle = load_vehicle(vehicle_path)
    n_rotors = len(vehicle.rotors.custom) if vehicle.rotors.custom else 4
    if cfg.input is not None and len(cfg.input.rotor_speeds) != n_rotors:
        raise ConfigError(str(p), "input.rotor_speeds",
                          f"needs exactly {n_rotors} values (one per rotor of "
                          f"{vehicle_path.name}), got {len(cfg.input.rotor_speeds)}")
    for i, sp in enumerate(cfg.setpoints):
        if sp.rotor_speeds is not None and len(sp.rotor_speeds) != n_rotors:
            raise ConfigError(str(p), f"setpoints[{i}].rotor_speeds",
                              f"needs exactly {n_rotors} values, got {len(sp.rotor_speeds)}")
    return Scenario(path=p, config=cfg, vehicle=vehicle, vehicle_path=vehicle_path)
