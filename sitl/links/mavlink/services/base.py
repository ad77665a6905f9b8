"""What every MAVLink service of a link is, and the command types services share.

A service is one microservice of one link (heartbeat, streams, commands, parameters, missions,
offboard, ...), made per link by its registry entry: ``Service(link)``.  The link hands it
the messages whose ids it lists in ``messages`` (after the target system/component check),
and the command service hands it the COMMAND_LONG / COMMAND_INT ids it lists in ``commands``.
Services talk to the vehicle only through ``link.port`` (a VehiclePort) and read snapshots.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, NamedTuple, Protocol

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import commands as cmds
from sitl.autopilot.modes import CommandResult, Refusal
from sitl.engine.snapshot import VehicleSnapshot

if TYPE_CHECKING:
    from sitl.engine.port import VehiclePort

INT32_MAX = 2**31 - 1   # an int32 degE7 field's "not given" (and what does not fit one)
RESULT = {None: mav.MAV_RESULT_ACCEPTED,
          Refusal.TEMPORARILY_REJECTED: mav.MAV_RESULT_TEMPORARILY_REJECTED,
          Refusal.DENIED: mav.MAV_RESULT_DENIED, Refusal.UNSUPPORTED: mav.MAV_RESULT_UNSUPPORTED}


class Service(Protocol):
    """One microservice of one link, made by ``factory(link)`` (simulation thread unless
    said otherwise).

    Required:
        ``name``: the key in ``link.services``;
        ``messages``: the message ids handed to ``handle`` (empty: it only sends);
        ``handle(msg)``: act on one received message addressed to this vehicle.
    Optional, found by name when the link is built:
        ``commands``: {MAV_CMD id: handler}, each ``handler(args: CommandArgs) -> int | Reply``
        (a MAV_RESULT; ``Reply(result, then)`` also sends something after the ACK);
        ``on_events(events, snapshot)``: the vehicle's new notices and mission events;
        ``on_wall()``: network thread, after every select (at least 20 times a second):
        wall-clock timers.
        ``ignored``: the message and command ids it takes without any effect (told as
        "accepts and ignores it" in docs/mavlink-support.md).
    Hooks run in registry order, which is also the order of what they send.  A service that
    needs the control-period clock while it has work (a transfer's timers) asks for it with
    ``link.ticking(hook)``, ``hook(t_us, snapshot)``, and stops with
    ``link.ticking(hook, False)``.  The link binds
    the runtime's entry points to the services named "streams" (``due``, ``on_tick``),
    "heartbeat" (``send_heartbeat``) and "statustext" (``statustext``).
    """

    name: str
    messages: tuple[int, ...]

    def handle(self, msg: mav.MAVLink_message) -> None: ...


ServiceFactory = Callable[["MavlinkLink"], Service]
SnapshotFn = Callable[[], VehicleSnapshot]
TickHook = Callable[[int, SnapshotFn], None]


class CommandArgs(NamedTuple):
    """A COMMAND_LONG or COMMAND_INT, decoded alike: params 1-4, position and its frame."""

    msg: mav.MAVLink_message
    p: list[float]              # param1..param4
    lat_deg: float | None       # None: not given (NaN / INT32_MAX)
    lon_deg: float | None
    z: float                    # param7 / z: altitude in `frame`
    frame: int


class Reply(NamedTuple):
    """A command result with something to send after its ACK (only when accepted)."""

    result: int
    then: Callable[[VehicleSnapshot], None]


CommandHandler = Callable[[CommandArgs], "int | Reply"]
CommandTable = Mapping[int, CommandHandler]


def as_int(v: float, default: int = -1) -> int:
    """int() of a command parameter that may be NaN or infinite."""
    return int(v) if math.isfinite(v) else default


def nan_to_none(v: float) -> float | None:
    """None for NaN (a parameter "not given"), else the float."""
    return None if v is None or math.isnan(v) else float(v)


def run(port: "VehiclePort", cmd: cmds.Command | CommandResult) -> int:
    """Carry out a typed command (or tell a refusal made before it became one) through the
    port; the MAV_RESULT that answers it."""
    if isinstance(cmd, CommandResult):
        res = port.refuse(cmd)
    else:
        res = port.command(cmd)
    return RESULT[res.refusal] if not res.accepted else mav.MAV_RESULT_ACCEPTED
