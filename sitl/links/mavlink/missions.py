"""The mission protocol (INT messages) for one link: upload, download, clear, set current.

PX4's side of the micro-service: the vehicle requests items one by one with
MISSION_REQUEST_INT, re-requests after 250 ms of silence, gives up after 5 s, and answers
MISSION_ACK; an invalid item aborts the upload with the matching error and keeps the old plan.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import mission as ms
from sitl.autopilot.modes import Notice, Severity
from sitl.autopilot.notices import MISSION_CHANGED

if TYPE_CHECKING:
    from sitl.autopilot.autopilot import Autopilot

RETRY_S = 0.25
TIMEOUT_S = 5.0
ACK_ERRORS = {
    "UNSUPPORTED_FRAME": mav.MAV_MISSION_UNSUPPORTED_FRAME,
    "INVALID_PARAM1": mav.MAV_MISSION_INVALID_PARAM1,
    "INVALID_PARAM2": mav.MAV_MISSION_INVALID_PARAM2,
    "INVALID_PARAM5_X": mav.MAV_MISSION_INVALID_PARAM5_X,
    "INVALID_PARAM6_Y": mav.MAV_MISSION_INVALID_PARAM6_Y,
    "INVALID_PARAM7": mav.MAV_MISSION_INVALID_PARAM7,
    "INVALID": mav.MAV_MISSION_INVALID,
}


@dataclass
class _Upload:
    peer: tuple[int, int]
    mission_type: int
    items: list[ms.MissionItem]
    count: int
    last_rx: float
    last_request: float


def item_from_msg(msg: mav.MAVLink_message) -> ms.MissionItem:
    """A stored item from MISSION_ITEM_INT (or the float MISSION_ITEM, converted to degE7)."""
    if msg.get_type() == "MISSION_ITEM":
        # degrees as float: out of range (NaN, Inf, huge) becomes INT32_MAX, refused later
        x, y = (int(round(v * 1e7)) if math.isfinite(v) and abs(v) <= 360 else 2**31 - 1
                for v in (msg.x, msg.y))
    else:
        x, y = msg.x, msg.y
    return ms.MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
                          msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z,
                          getattr(msg, "mission_type", 0))


def msg_from_item(it: ms.MissionItem, target: tuple[int, int]) -> mav.MAVLink_message:
    return mav.MAVLink_mission_item_int_message(
        target[0], target[1], it.seq, it.frame, it.command, it.current, it.autocontinue,
        it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, it.mission_type)


class MissionService:
    """Mission transfers of one link; acts on the vehicle's autopilot (simulation thread)."""

    def __init__(self, send: Callable[[mav.MAVLink_message], None]) -> None:
        self.send = send
        self.on_refused: Callable[[], None] = lambda: None   # the link's counter
        self.upload: _Upload | None = None
        self.done: tuple[tuple[int, int], int, int] | None = None   # last upload: peer, type, n

    def _ack(self, peer: tuple[int, int], mission_type: int, result: int) -> None:
        self.send(mav.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type))

    def _request(self, up: _Upload) -> None:
        up.last_request = time.monotonic()
        self.send(mav.MAVLink_mission_request_int_message(up.peer[0], up.peer[1], len(up.items),
                                                          up.mission_type))

    def handle(self, msg: mav.MAVLink_message, ap: "Autopilot") -> None:
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in (0, 1, 2):
            self.on_refused()
            self._ack(peer, mtype, mav.MAV_MISSION_UNSUPPORTED)
            return
        if kind == "MISSION_COUNT":
            self.done = None
            if msg.count > ms.MAX_ITEMS:
                self.on_refused()
                self._ack(peer, mtype, mav.MAV_MISSION_NO_SPACE)
                ap.outbox.post(Notice(Severity.WARNING,
                                        f"Mission denied: {msg.count} items > {ms.MAX_ITEMS}"))
                return
            if msg.count == 0:
                ap.set_plan(mtype, [])
                self._ack(peer, mtype, mav.MAV_MISSION_ACCEPTED)
                return
            now = time.monotonic()
            self.upload = _Upload(peer, mtype, [], msg.count, now, now)
            self._request(self.upload)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self.upload
            if up is None and self.done == (peer, mtype, msg.seq + 1):
                # its last item again: the ground station missed the ACK (PX4 answers again)
                self._ack(peer, mtype, mav.MAV_MISSION_ACCEPTED)
                return
            if up is None or peer != up.peer or mtype != up.mission_type:
                return
            up.last_rx = time.monotonic()
            if msg.seq != len(up.items):  # a repeat or out of order: ask again for the one due
                self._request(up)
                return
            item = item_from_msg(msg)
            problem = ms.validate_item(item) if mtype == 0 else None
            if problem is not None:
                self.on_refused()
                self.upload = None
                self._ack(peer, mtype, ACK_ERRORS[problem])
                ap.outbox.post(Notice(Severity.WARNING,   # (<= 50 characters: one STATUSTEXT)
                                        f"Mission item {msg.seq}: {problem}; old plan kept"))
                return
            up.items.append(item)
            if len(up.items) < up.count:
                self._request(up)
                return
            self.upload = None
            self.done = (peer, mtype, up.count)
            ap.set_plan(mtype, up.items)
            self._ack(peer, mtype, mav.MAV_MISSION_ACCEPTED)
            if mtype == 0:
                ap.outbox.post(Notice(Severity.INFO, f"Mission uploaded: {up.count} items"))
        elif kind == "MISSION_REQUEST_LIST":
            items = ap.plan.items[mtype]
            self.send(mav.MAVLink_mission_count_message(peer[0], peer[1], len(items), mtype))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = ap.plan.items[mtype]
            if 0 <= msg.seq < len(items):
                self.send(msg_from_item(items[msg.seq], peer))
            else:
                self._ack(peer, mtype, mav.MAV_MISSION_INVALID_SEQUENCE)
        elif kind == "MISSION_CLEAR_ALL":
            ap.set_plan(mtype, [])
            self._ack(peer, mtype, mav.MAV_MISSION_ACCEPTED)
        elif kind == "MISSION_SET_CURRENT":
            ap.set_mission_current(msg.seq)
            ap.outbox.post(MISSION_CHANGED)  # MISSION_CURRENT answers, with the seq now current

    @property
    def busy(self) -> bool:
        """Is an upload in progress (tick() has work)?"""
        return self.upload is not None

    def tick(self) -> None:
        """Re-request a silent upload item; abandon the upload after TIMEOUT_S."""
        up = self.upload
        if up is None:
            return
        now = time.monotonic()
        if now - up.last_rx > TIMEOUT_S:
            self.upload = None
            self._ack(up.peer, up.mission_type, mav.MAV_MISSION_OPERATION_CANCELLED)
        elif now - up.last_request > RETRY_S:
            self._request(up)
