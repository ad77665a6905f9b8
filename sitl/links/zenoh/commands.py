"""JSON commands on `sitl/<world>/vehicle/<id>/cmd`, carried out on the simulation thread
through the same path as MAVLink commands (sitl.engine.commands.execute), acked on `.../cmd/ack`.

    {"cmd": "arm"} {"cmd": "disarm", "force": true} {"cmd": "takeoff", "altitude": 5}
    {"cmd": "land"} {"cmd": "rtl"} {"cmd": "mode", "mode": "AUTO.LOITER"}
    {"cmd": "setpoint", "pos": [n, e, d], "vel": [...], "yaw": rad}   (local NED, offboard)

An optional "id" (an integer or a string of at most 64 characters) is echoed in the ack:
{"id", "cmd", "accepted", "result", "reason", "t_us"}.  Payloads are parsed on the Zenoh
thread into typed commands (sitl.config.untrusted: sizes, ranges, no bool for a number, no
unknown key); whatever is refused is acked with the reason, said as a STATUSTEXT and counted.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl.autopilot import commands as c
from sitl.autopilot.modes import CommandResult, FlightMode, Refusal
from sitl.autopilot.setpoint import SetpointKind, setpoint_row
from sitl.config.untrusted import (
    FLOAT32_MAX, Fields, JsonLimits, Refused, decode, request_id, shown,
)
from sitl.engine.limits import MAX_ALTITUDE_M
from sitl.engine.port import VehiclePort
from sitl.links.channels import ChannelCounters
from sitl.links.supervisor import test_hooks_enabled

MODES = {m.value: m for m in FlightMode} | {m.name: m for m in FlightMode}
SETPOINT_FIELDS = {"pos": 3, "vel": 3, "acc": 3, "yaw": 0, "yaw_rate": 0}
KEYS = {"arm": ("force",), "disarm": ("force",), "takeoff": ("altitude",), "land": (),
        "rtl": (), "mode": ("mode",), "setpoint": tuple(SETPOINT_FIELDS)}
COMMAND_LIMITS = JsonLimits(max_bytes=4096, max_depth=2)
INBOX_MAX = 4096         # queued items on the engine's inbox; a command beyond is dropped
RAISE_ON_PURPOSE = "_raise"   # test hook (SITL_TEST_HOOKS=1): the handler raises


class BadCommand(Refused):
    """A command that cannot be understood (answered with a refusal, never raised further)."""


def _setpoint(f: Fields) -> np.ndarray:
    """A trajectory setpoint row: finite values within a float's range (the vehicle's limits
    clamp them later, as for MAVLink)."""
    fields: dict[str, Any] = {}
    for key, size in SETPOINT_FIELDS.items():
        if size == 0:
            value = f.number(key, -FLOAT32_MAX, FLOAT32_MAX, default=None)
        else:
            value = f.numbers(key, size, -FLOAT32_MAX, FLOAT32_MAX, default=None)
        if value is not None:
            fields[key] = value
    if not any(k in fields for k in ("pos", "vel", "acc")):
        raise Refused("no position, velocity or acceleration set")
    return setpoint_row(SetpointKind.TRAJECTORY, **fields)


def _mode(f: Fields) -> c.SetMode:
    name = f.text("mode", max_chars=32)
    mode = MODES.get(name)
    if mode is None:
        raise BadCommand(f"Set mode denied: unknown mode {shown(name)}; modes: "
                         + ", ".join(m.value for m in FlightMode))
    return c.SetMode(mode)


_DENIED = {"takeoff": "Takeoff denied", "mode": "Set mode denied",
           "setpoint": "Offboard setpoint ignored"}


def parse(body: Any) -> c.Command | np.ndarray:
    """A typed command, or a setpoint row for {"cmd": "setpoint"}; raises BadCommand."""
    if not isinstance(body, dict) or not isinstance(body.get("cmd"), str):
        raise BadCommand('Command denied: need a JSON object with "cmd"')
    name = body["cmd"]
    if name not in KEYS:
        raise BadCommand(f"Command denied: unknown command {shown(name)}; commands: "
                         + ", ".join(KEYS))
    try:
        f = Fields(body, name).only((*KEYS[name], "id", "cmd"))
        if name in ("arm", "disarm"):
            return (c.Arm if name == "arm" else c.Disarm)(f.flag("force"))
        if name == "takeoff":
            return c.Takeoff(f.number("altitude", 0.0, MAX_ALTITUDE_M, lo_open=True,
                                      default=None, unit="m"))
        if name == "land":
            return c.Land()
        if name == "rtl":
            return c.ReturnToLaunch()
        if name == "mode":
            return _mode(f)
        return _setpoint(f)
    except BadCommand:
        raise
    except Refused as exc:
        raise BadCommand(f"{_DENIED.get(name, 'Command denied')}: {exc}") from None


@dataclass(frozen=True)
class Parsed:
    """One command payload after parsing (on the Zenoh thread): what to do, or why not."""

    req_id: int | str | None
    name: str | None
    command: c.Command | np.ndarray | None = None
    refusal: str | None = None


def read(payload: bytes) -> tuple[Parsed, str | None]:
    """Parse one payload; never raises.  The second value is the counter kind of a refusal
    ("bad": not decodable, "ref": refused for its content), None when usable."""
    try:
        body = decode(payload, COMMAND_LIMITS)
    except Refused as exc:
        return Parsed(None, None, refusal=f"Command denied: {exc}"), "bad"
    req_id = request_id(body)
    name = body.get("cmd") if isinstance(body, dict) else None
    name = name if isinstance(name, str) and len(name) <= 32 else None
    if isinstance(body, dict) and body.get("id") is not None and req_id is None:
        return Parsed(None, name, refusal="Command denied: id must be an integer or a "
                      "string of at most 64 characters"), "ref"
    if name == RAISE_ON_PURPOSE and test_hooks_enabled():
        return Parsed(req_id, name, command=None, refusal=None), None
    try:
        return Parsed(req_id, name, command=parse(body)), None
    except BadCommand as exc:
        return Parsed(req_id, name, refusal=str(exc)), "ref"


class CommandHandler:
    """Inbox handler of the Zenoh command key: `receive(k, payload)` parses on the Zenoh
    thread and queues; `handle((k, parsed))` acts on the simulation thread through vehicle
    k's port (the same path as MAVLink)."""

    name = "zenoh commands"

    def __init__(self, ports: Sequence[VehiclePort], ack: Callable[[int, dict], None],
                 inbox: Any = None, counters: ChannelCounters | None = None) -> None:
        self.ports = ports
        self._ack = ack
        self.inbox = inbox
        self.counters = counters if counters is not None else ChannelCounters("zenoh")
        self.stats = {"rx": 0, "rx_bad": 0, "sp_clamped": 0, "handler_errors": 0}

    def receive(self, k: int, payload: bytes) -> None:
        """Zenoh thread: parse, count, queue for the simulation thread."""
        parsed, refused = read(payload)
        self.counters.count("rx")
        if refused is not None:
            self.counters.count(refused)
        if self.inbox.qsize() >= INBOX_MAX:
            self.counters.count("drop")
            return
        self.inbox.put((self, (k, parsed)))

    def handle(self, msg: tuple[int, Parsed | bytes]) -> None:
        k, parsed = msg
        if not isinstance(parsed, Parsed):   # raw bytes (queued by an in-process caller)
            parsed = read(parsed)[0]
        port = self.ports[k]
        self.stats["rx"] += 1
        if parsed.name == RAISE_ON_PURPOSE and parsed.refusal is None:
            raise OverflowError("raised on purpose (test hook)")
        if parsed.refusal is not None:
            self.stats["rx_bad"] += 1
            res = port.refuse(CommandResult.refuse(Refusal.DENIED, parsed.refusal))
        elif isinstance(parsed.command, np.ndarray):
            if port.offboard(parsed.command, "zenoh"):   # the vehicle's limits, as MAVLink
                self.stats["sp_clamped"] += 1
            return   # setpoints stream: no ack for each
        else:
            res = port.command(parsed.command)
        self._ack(k, {"id": parsed.req_id, "cmd": parsed.name, "accepted": res.accepted,
                      "result": "accepted" if res.accepted else res.refusal.value,
                      "reason": res.reason, "t_us": port.t_us})
