"""Read TOML files into validated configs; every failure becomes one ConfigError."""

from __future__ import annotations

import re
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TypeVar

import annotated_types as at
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from sitl.config.errors import ConfigError
from sitl.config.schema import ScenarioConfig, VehicleConfig

M = TypeVar("M", bound=BaseModel)
MAX_FILE_BYTES = 1 << 20   # scenario and vehicle files are a few KiB
SHOWN_CHARS = 60           # a bad value echoed in an error is cut to this


@dataclass(frozen=True)
class Scenario:
    """A validated scenario with its resolved vehicle."""

    path: Path
    config: ScenarioConfig
    vehicle: VehicleConfig
    vehicle_path: Path
    fleet: tuple[tuple[VehicleConfig, Path], ...] = ()  # one per [[vehicles]] entry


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


def _field(model: type[BaseModel], loc: tuple[Any, ...]) -> FieldInfo | None:
    """The field that loc names (its last key; list indices and pydantic's tags skipped)."""
    current: Any = model
    found: FieldInfo | None = None
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", None)
        if not fields or part not in fields:
            if found is not None and not _is_key(part):
                continue  # a pydantic tag such as 'list[...]' below the field
            return None
        found = fields[part]
        current = _model_of(found.annotation)
    return found


def _is_key(part: Any) -> bool:
    return not str(part).startswith(("function-", "list[", "union[")) and part not in (
        "int", "float", "str", "bool")


def _constraints(field: FieldInfo) -> list[Any]:
    """The field's own constraints, also those inside an Optional[Annotated[...]]."""
    out = list(field.metadata)

    def walk(ann: Any) -> None:
        if typing.get_origin(ann) is typing.Annotated:
            for meta in ann.__metadata__:
                out.extend(meta.metadata if isinstance(meta, FieldInfo) else [meta])
            walk(typing.get_args(ann)[0])
        elif typing.get_origin(ann) in (typing.Union, types.UnionType):
            for arg in typing.get_args(ann):
                walk(arg)

    walk(field.annotation)
    return out


def _length_bounds(field: FieldInfo | None) -> tuple[int | None, int | None]:
    lo = hi = None
    for c in _constraints(field) if field is not None else ():
        if isinstance(c, at.MinLen):
            lo = c.min_length
        elif isinstance(c, at.MaxLen):
            hi = c.max_length
    return lo, hi


def _bounds_text(constraints: list[Any]) -> str:
    parts = []
    for c in constraints:
        for cls, attr, op in ((at.Gt, "gt", ">"), (at.Ge, "ge", ">="), (at.Lt, "lt", "<"),
                              (at.Le, "le", "<=")):
            if isinstance(c, cls):
                parts.append(f"{op} {getattr(c, attr):g}")
    return " " + " and ".join(parts) if parts else ""


def _expected(field: FieldInfo | None) -> str | None:
    """What a field accepts, in words ('a number > 0', 'a list of exactly 3 values', ...)."""
    if field is None:
        return None
    ann: Any = field.annotation
    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
    else:
        args = [ann]
    ann = args[0] if len(args) == 1 else ann
    if typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    if _model_of(ann) is not None and typing.get_origin(ann) is not list:
        return "a table"
    if typing.get_origin(ann) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(ann))
    if ann is float:
        return "a number" + _bounds_text(_constraints(field))
    if ann is int:
        return "an integer" + _bounds_text(_constraints(field))
    if ann is bool:
        return "true or false"
    if ann is str:
        return "a string"
    if typing.get_origin(ann) is list:
        lo, hi = _length_bounds(field)
        count = f"exactly {lo} " if lo is not None and lo == hi else (
            f"at least {lo} " if lo is not None else "")
        return f"a list of {count}values"
    return None


def _dotted(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif _is_key(part):
            out += ("." if out else "") + str(part)
    return out


def _describe(model: type[BaseModel], err: dict[str, Any]) -> tuple[str | None, str]:
    loc = tuple(err["loc"])
    key = _dotted(loc) or None
    kind = err["type"]
    got = err.get("input")
    if kind == "missing":
        expected = _expected(_field(model, loc))
        return key, "missing required key" + (f"; expected {expected}" if expected else "")
    if kind == "extra_forbidden":
        allowed = _allowed_keys(model, loc)
        hint = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        return key, f"unknown key{hint}"
    if kind in ("too_short", "too_long"):
        ctx = err.get("ctx", {})
        lo, hi = _length_bounds(_field(model, loc))
        lo = ctx.get("min_length", lo) if lo is None else lo
        hi = ctx.get("max_length", hi) if hi is None else hi
        n = len(got) if hasattr(got, "__len__") else "?"
        want = f"exactly {lo}" if lo == hi and lo is not None else (
            f"at least {lo}" if kind == "too_short" else f"at most {hi}")
        return key, f"needs {want} values, got {n}"
    msg = str(err["msg"]).replace("Input should be", "must be").replace("Value error, ", "")
    if kind == "value_error":
        # a table's cross-key check ("dt = 0.003 s must divide ...") names its key first
        m = re.match(r"(\w+) = ", msg)
        allowed = _allowed_keys(model, loc + ("",))
        if m and allowed and m.group(1) in allowed:
            key = f"{key}.{m.group(1)}" if key else m.group(1)
    if kind.startswith("value_error") or got is None or isinstance(got, dict):
        return key, msg[:200]
    return key, f"{msg} (got {_shown(got)})"


def _shown(value: Any) -> str:
    """A bad value as an error line may echo it: one short piece."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** 30:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value)
    return text if len(text) <= SHOWN_CHARS else text[:SHOWN_CHARS - 3] + "..."


def _validate(model: type[M], data: dict[str, Any], path: Path) -> M:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        key, problem = _describe(model, exc.errors()[0])
        raise ConfigError(str(path), key, problem) from None


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML tables of a file of at most MAX_FILE_BYTES, UTF-8; ConfigError (one line
    naming the file and, where known, the line) for anything else."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(str(path), None, "file not found") from None
    except OSError as exc:
        raise ConfigError(str(path), None, f"cannot read: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(str(path), None, f"larger than {MAX_FILE_BYTES // 1024} KiB; a "
                          "scenario or vehicle file is a few KiB")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(str(path), None, f"not UTF-8 text (line {line}, byte "
                          f"{exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(str(path), None, "not valid TOML: arrays or tables nested too "
                          "deeply") from None


def load_vehicle(path: str | Path) -> VehicleConfig:
    """Load and validate a vehicle file."""
    p = Path(path)
    return _validate(VehicleConfig, read_toml(p), p)


def _resolve_vehicle(scenario_path: Path, key: str, name: str) -> tuple[VehicleConfig, Path]:
    path = Path(name) if Path(name).is_absolute() else (scenario_path.parent / name).resolve()
    if not path.exists():
        raise ConfigError(str(scenario_path), key, f"vehicle file not found: {path}")
    return load_vehicle(path), path


def _n_rotors(vehicle: VehicleConfig) -> int:
    return len(vehicle.rotors.custom) if vehicle.rotors.custom else 4


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file and the vehicle files it names (relative to it)."""
    p = Path(path)
    cfg = _validate(ScenarioConfig, read_toml(p), p)
    fleet: list[tuple[VehicleConfig, Path]] = []
    cache: dict[str, tuple[VehicleConfig, Path]] = {}
    for k, entry in enumerate(cfg.vehicles):
        name = entry.vehicle or cfg.vehicle
        assert name is not None  # the schema checked it
        if name not in cache:
            key = f"vehicles[{k}].vehicle" if entry.vehicle else "vehicle"
            cache[name] = _resolve_vehicle(p, key, name)
        fleet.append(cache[name])
    if cfg.vehicle is not None:
        vehicle, vehicle_path = cache.get(cfg.vehicle) or _resolve_vehicle(p, "vehicle",
                                                                           cfg.vehicle)
    else:
        vehicle, vehicle_path = fleet[0]
    n_rotors = _n_rotors(vehicle)
    if cfg.input is not None and len(cfg.input.rotor_speeds) != n_rotors:
        raise ConfigError(str(p), "input.rotor_speeds",
                          f"needs exactly {n_rotors} values (one per rotor of "
                          f"{vehicle_path.name}), got {len(cfg.input.rotor_speeds)}")
    instances = [e.instance if e.instance is not None else k for k, e in enumerate(cfg.vehicles)]
    rotors_of = {inst: _n_rotors(v) for inst, (v, _) in zip(instances, fleet)} or {0: n_rotors}
    for i, sp in enumerate(cfg.setpoints):
        if sp.vehicle is not None and sp.vehicle not in rotors_of:
            raise ConfigError(str(p), f"setpoints[{i}].vehicle",
                              f"no vehicle with instance {sp.vehicle}; the scenario has "
                              f"instances {sorted(rotors_of)}")
        if sp.rotor_speeds is None:
            continue
        targets = [sp.vehicle] if sp.vehicle is not None else list(rotors_of)
        for inst in targets:
            if len(sp.rotor_speeds) != rotors_of[inst]:
                raise ConfigError(str(p), f"setpoints[{i}].rotor_speeds",
                                  f"needs exactly {rotors_of[inst]} values, got "
                                  f"{len(sp.rotor_speeds)}")
    return Scenario(path=p, config=cfg, vehicle=vehicle, vehicle_path=vehicle_path,
                    fleet=tuple(fleet))
