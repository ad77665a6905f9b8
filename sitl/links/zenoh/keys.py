"""Key expressions of a world (everything under `sitl/<world>/`)."""

from __future__ import annotations

ROOT = "sitl"


def vehicle(world: str, vid: int | str, leaf: str) -> str:
    """`sitl/<world>/vehicle/<id>/<leaf>`; leaf: state, status, notice, cmd, cmd/ack,
    params, info."""
    return f"{ROOT}/{world}/vehicle/{vid}/{leaf}"


def alive(world: str, vid: int | str) -> str:
    """Liveliness token of a vehicle."""
    return f"{ROOT}/{world}/alive/vehicle/{vid}"


def worker_alive(world: str, wid: str) -> str:
    return f"{ROOT}/{world}/alive/worker/{wid}"


def world(world: str, leaf: str) -> str:
    """`sitl/<world>/<leaf>`: clock/step, clock/done/<worker>, join, event, info."""
    return f"{ROOT}/{world}/{leaf}"


def vehicle_id_of(key: str) -> int | None:
    """The id in `sitl/<world>/vehicle/<id>/...` or `.../alive/vehicle/<id>` (None if not one)."""
    parts = key.split("/")
    for k, p in enumerate(parts[:-1]):
        if p == "vehicle":
            chunk = parts[k + 1]   # plain decimal digits only ('1_0', ' 1', '²' are not ids)
            ok = 0 < len(chunk) <= 6 and chunk.isascii() and chunk.isdigit()
            return int(chunk) if ok else None
    return None


def check_world_name(name: str) -> str:
    """A world name is one key chunk: no '/', '*', '$', '?', '#' and not empty."""
    if not name or any(ch in name for ch in "/*$?# "):
        raise ValueError(f"world name {name!r}: use letters, digits, '-', '_' or '.'")
    return name
