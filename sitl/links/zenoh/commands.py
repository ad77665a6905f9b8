"""JSON commands on `sitl/<world>/vehicle/<id>/cmd`, carried out on the simulation thread
through the same path as MAVLink commands (sitl.engine.commands.execute), acked on `.../cmd/ack`.

    {"cmd": "arm"} {"cmd": "disarm", "force": true} {"cmd": "takeoff", "altitude": 5}
    {"cmd": "land"} {"cmd": "rtl"} {"cmd": "mode", "mode": "AUTO.LOITER"}
    {"cmd": "setpoint", "pos": [n, e, d], "vel": [...], "yaw": rad}   (local NED, offboard)

An optional "id" is echoed in the ack: {"id", "cmd", "accepted", "result", "reason", "t_us"}.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from sitl.autopilot import commands as c
from sitl.autopilot.modes import CommandResult, FlightMode, Refusal
from sitl.autopilot.setpoint import SetpointKind, setpoint_row
from sitl.engine.port import VehiclePort

MODES = {m.value: m for m in FlightMode} | {m.name: m for m in FlightMode}
SETPOINT_FIELDS = {"pos": 3, "vel": 3, "acc": 3, "yaw": 0, "yaw_rate": 0}


class BadCommand(ValueError):
    """A command that cannot be understood (answered with a refusal, never raised further)."""


def _number(body: dict, key: str) -> float | None:
    v = body.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise BadCommand(f"Command denied: {key} must be a finite number")
    return float(v)


def parse(body: Any) -> c.Command | np.ndarray:
    """A typed command, or a setpoint row for {"cmd": "setpoint"}; raises BadCommand."""
    if not isinstance(body, dict) or not isinstance(body.get("cmd"), str):
        raise BadCommand('Command denied: need a JSON object with "cmd"')
    name = body["cmd"]
    force = bool(body.get("force", False))
    if name == "arm":
        return c.Arm(force)
    if name == "disarm":
        return c.Disarm(force)
    if name == "takeoff":
        return c.Takeoff(_number(body, "altitude"))
    if name == "land":
        return c.Land()
    if name == "rtl":
        return c.ReturnToLaunch()
    if name == "mode":
        mode = MODES.get(str(body.get("mode")))
        if mode is None:
            raise BadCommand(f"Set mode denied: unknown mode {body.get('mode')!r}; modes: "
                             + ", ".join(m.value for m in FlightMode))
        return c.SetMode(mode)
    if name == "setpoint":
        fields: dict[str, Any] = {}
        for key, size in SETPOINT_FIELDS.items():
            v = body.get(key)
            if v is None:
                continue
            vals = [v] if size == 0 else v
            if not isinstance(vals, list) or len(vals) != max(size, 1) or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    for x in vals):
                raise BadCommand(f"Offboard setpoint ignored: {key} needs "
                                 f"{'a finite number' if size == 0 else f'{size} finite numbers'}")
            fields[key] = float(vals[0]) if size == 0 else [float(x) for x in vals]
        if not any(k in fields for k in ("pos", "vel", "acc")):
            raise BadCommand("Offboard setpoint ignored: no position, velocity or acceleration set")
        return setpoint_row(SetpointKind.TRAJECTORY, **fields)
    raise BadCommand(f"Command denied: unknown command {name!r}; commands: arm, disarm, "
                     "takeoff, land, rtl, mode, setpoint")


class CommandHandler:
    """Inbox handler of the Zenoh command key: `handle((k, payload))` on the simulation
    thread, through vehicle k's port (the same path as MAVLink)."""

    name = "zenoh commands"

    def __init__(self, ports: Sequence[VehiclePort], ack: Callable[[int, dict], None]) -> None:
        self.ports = ports
        self._ack = ack
        self.stats = {"rx": 0, "rx_bad": 0, "sp_clamped": 0, "handler_errors": 0}

    def handle(self, msg: tuple[int, bytes]) -> None:
        k, payload = msg
        port = self.ports[k]
        self.stats["rx"] += 1
        try:
            body = json.loads(payload)
        except (ValueError, UnicodeDecodeError, RecursionError):
            body = None
        req_id = body.get("id") if isinstance(body, dict) else None
        name = body.get("cmd") if isinstance(body, dict) else None
        try:
            cmd = parse(body)
        except BadCommand as exc:
            self.stats["rx_bad"] += 1
            res = port.refuse(CommandResult.refuse(Refusal.DENIED, str(exc)))
        else:
            if isinstance(cmd, np.ndarray):
                if port.offboard(cmd, "zenoh"):   # the vehicle's limits, as over MAVLink
                    self.stats["sp_clamped"] += 1
                return   # setpoints stream: no ack for each
            res = port.command(cmd)
        self._ack(k, {"id": req_id, "cmd": name, "accepted": res.accepted,
                      "result": "accepted" if res.accepted else res.refusal.value,
                      "reason": res.reason, "t_us": port.t_us})
