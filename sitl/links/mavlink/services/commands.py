"""The command protocol: COMMAND_LONG and COMMAND_INT decoded alike, handed to the service that
registered the command id, answered with one COMMAND_ACK; a client's retry of a command with
effects is answered again but acted on once, a request for data is answered in full every time.

Which commands exist is up to the services (``commands`` of each, gathered by the link into
``link.command_handler``); an id nobody registered is answered UNSUPPORTED.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.links.mavlink.services.base import INT32_MAX, CommandArgs, nan_to_none

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

DUPLICATE_WINDOW_S = 3.0     # MAVSDK retries a command for about 2 s
RECENT_MAX = 1024            # remembered commands for retry detection (oldest forgotten first)
# requests for data: answered, and the data sent, every time (as PX4; MAVSDK asks for
# AUTOPILOT_VERSION twice within 0.2 s with byte-identical commands)
REQUESTS = frozenset({
    mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    mav.MAV_CMD_GET_HOME_POSITION, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION,
    mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAV_CMD_SET_MESSAGE_INTERVAL,
})
# never taken as a retry: the requests, and idempotent faults that may toggle
NEVER_DEDUPED = REQUESTS | {mav.MAV_CMD_INJECT_FAILURE}


def decode(msg: mav.MAVLink_message) -> CommandArgs:
    """The parameters of a COMMAND_LONG or COMMAND_INT (lat/lon None when not given; a
    COMMAND_LONG's position is in MAV_FRAME_GLOBAL)."""
    p = [msg.param1, msg.param2, msg.param3, msg.param4]
    if msg.get_type() == "COMMAND_INT":
        x, y = msg.x, msg.y
        lat = None if x == INT32_MAX else x * 1e-7
        lon = None if y == INT32_MAX else y * 1e-7
        return CommandArgs(msg, p, lat, lon, msg.z, msg.frame)
    return CommandArgs(msg, p, nan_to_none(msg.param5), nan_to_none(msg.param6), msg.param7,
                       mav.MAV_FRAME_GLOBAL)


class CommandService:
    """COMMAND_LONG / COMMAND_INT of one link."""

    name = "commands"
    messages = (mav.MAVLINK_MSG_ID_COMMAND_LONG, mav.MAVLINK_MSG_ID_COMMAND_INT)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self._recent: dict[tuple, tuple[float, int, tuple]] = {}

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Act on a command (unless it is a retry), ACK it, then send what it asked for."""
        key = (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_msgId(),
               bytes(msg.get_payload() or b""))
        now = time.monotonic()
        self._forget(now)
        port = self.port
        recent = self._recent.get(key)
        if recent is not None and recent[2] == (port.armed, port.mode) and \
                msg.command not in NEVER_DEDUPED:
            # a retry (same bytes, nothing changed since): answer again, act once
            self._ack(msg, recent[1])
            return
        handler = self.link.command_handler(msg.command)
        reply = handler(decode(msg)) if handler is not None else mav.MAV_RESULT_UNSUPPORTED
        result, then = (reply, None) if isinstance(reply, int) else reply
        if result != mav.MAV_RESULT_ACCEPTED:
            self.link.refused()
        self._recent.pop(key, None)
        self._recent[key] = (now, result, (port.armed, port.mode))
        self._ack(msg, result)
        if result == mav.MAV_RESULT_ACCEPTED:   # (a snapshot for every accepted command: the
            snap = port.snapshot()              # first of a sim time fixes its telemetry frame)
            if then is not None:
                then(snap)

    def _forget(self, now: float) -> None:
        """Drop remembered commands older than the retry window (or beyond RECENT_MAX)."""
        recent = self._recent
        while recent:   # oldest first (insertion order): O(1) per command under a flood
            oldest = next(iter(recent))
            if now - recent[oldest][0] <= DUPLICATE_WINDOW_S and len(recent) < RECENT_MAX:
                break
            del recent[oldest]

    def _ack(self, msg: mav.MAVLink_message, result: int) -> None:
        self.link.send(mav.MAVLink_command_ack_message(msg.command, result, 0, 0,
                                                       msg.get_srcSystem(),
                                                       msg.get_srcComponent()))
