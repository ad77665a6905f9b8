"""The mission protocol (INT messages) for one link: upload, download, clear, set current,
start; and the mission events out (MISSION_ITEM_REACHED, MISSION_CURRENT).

PX4's side of the micro-service: the vehicle requests items one by one with
MISSION_REQUEST_INT, re-requests after 250 ms of silence, gives up after 5 s, and answers
MISSION_ACK; an invalid item aborts the upload with the matching error and keeps the old plan.
Missions (0), geofences (1) and rally points (2) travel alike.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import mission as ms
from sitl.autopilot.commands import SetMissionCurrent, StartMission
from sitl.autopilot.modes import Notice, Severity
from sitl.autopilot.notices import MISSION_CHANGED, Event, MissionChanged, MissionReached
from sitl.links.mavlink.messages import mission_current
from sitl.links.mavlink.services.base import INT32_MAX, CommandArgs, SnapshotFn, as_int, run

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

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
# every MISSION_* message a client sends (the vehicle's own ACK, CURRENT, ITEM_REACHED: not)
MESSAGES = tuple(sorted(mid for mid, cls in mav.mavlink_map.items()
                        if cls.msgname.startswith("MISSION_") and cls.msgname not in
                        ("MISSION_ACK", "MISSION_CURRENT", "MISSION_ITEM_REACHED")))


@dataclass
class _Upload:
    peer: tuple[int, int]
    mission_type: int
    items: list[ms.MissionItem]
    count: int
    last_rx: float
    last_request: float


def _deg_e7(deg: float) -> int:
    """Degrees as MISSION_ITEM_INT's int32 degE7; INT32_MAX for what does not fit."""
    if not math.isfinite(deg):
        return INT32_MAX
    e7 = int(round(deg * 1e7))
    return e7 if -INT32_MAX <= e7 <= INT32_MAX else INT32_MAX


def item_from_msg(msg: mav.MAVLink_message) -> ms.MissionItem:
    """A stored item from MISSION_ITEM_INT (or the float MISSION_ITEM, converted to degE7)."""
    if msg.get_type() == "MISSION_ITEM":
        # degrees as float: what MISSION_ITEM_INT's int32 cannot carry (NaN, Inf, beyond
        # +-214.7483647 deg) becomes INT32_MAX, refused later as a mission item; a fence or
        # rally item is stored unchecked and must still go back out in an int32
        x, y = (_deg_e7(v) for v in (msg.x, msg.y))
    else:
        x, y = msg.x, msg.y
    return ms.MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
                          msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z,
                          getattr(msg, "mission_type", 0))


def msg_from_item(it: ms.MissionItem, target: tuple[int, int]) -> mav.MAVLink_message:
    """The MISSION_ITEM_INT of a stored item, addressed to target (system, component)."""
    return mav.MAVLink_mission_item_int_message(
        target[0], target[1], it.seq, it.frame, it.command, it.current, it.autocontinue,
        it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, it.mission_type)


class MissionService:
    """Mission transfers of one link (simulation thread)."""

    name = "missions"
    messages = MESSAGES

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self.send = link.send
        self.upload: _Upload | None = None
        self.done: tuple[tuple[int, int], int, int] | None = None   # last upload: peer, type, n
        self.commands = {mav.MAV_CMD_MISSION_START: self._start,
                         mav.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_current_command}

    def _ack(self, peer: tuple[int, int], mission_type: int, result: int) -> None:
        self.send(mav.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type))

    def _request(self, up: _Upload) -> None:
        up.last_request = time.monotonic()
        self.send(mav.MAVLink_mission_request_int_message(up.peer[0], up.peer[1], len(up.items),
                                                          up.mission_type))

    def handle(self, msg: mav.MAVLink_message) -> None:
        """One MISSION_* message of a client."""
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in (0, 1, 2):
            self.link.refused()
            self._ack(peer, mtype, mav.MAV_MISSION_UNSUPPORTED)
            return
        if kind == "MISSION_COUNT":
            self._count(msg, peer, mtype)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._item(msg, peer, mtype)
        elif kind == "MISSION_REQUEST_LIST":
            items = self.port.plan.items[mtype]
            self.send(mav.MAVLink_mission_count_message(peer[0], peer[1], len(items), mtype))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.port.plan.items[mtype]
            if 0 <= msg.seq < len(items):
                self.send(msg_from_item(items[msg.seq], peer))
            else:
                self._ack(peer, mtype, mav.MAV_MISSION_INVALID_SEQUENCE)
        elif kind == "MISSION_CLEAR_ALL":
            self.port.set_plan(mtype, [])
            self._ack(peer, mtype, mav.MAV_MISSION_ACCEPTED)
        elif kind == "MISSION_SET_CURRENT":
            self.port.command(SetMissionCurrent(msg.seq))
            self.port.post(MISSION_CHANGED)  # MISSION_CURRENT answers, with the seq now current

    def _count(self, msg: mav.MAVLink_message, peer: tuple[int, int], mtype: int) -> None:
        """MISSION_COUNT: an upload starts (or, for 0 items, the plan is cleared)."""
        self.done = None
        if msg.count > ms.MAX_ITEMS:
            self.link.refused()
            self._ack(peer, mtype, mav.MAV_MISSION_NO_SPACE)
            self.port.post(Notice(Severity.WARNING,
                                  f"Mission denied: {msg.count} items > {ms.MAX_ITEMS}"))
            return
        if msg.count == 0:
            self.port.set_plan(mtype, [])
            self._ack(peer, mtype, mav.MAV_MISSION_ACCEPTED)
            return
        now = time.monotonic()
        self._begin(_Upload(peer, mtype, [], msg.count, now, now))

    def _item(self, msg: mav.MAVLink_message, peer: tuple[int, int], mtype: int) -> None:
        """MISSION_ITEM(_INT) of the upload in progress: checked, stored, the next asked."""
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
            self.link.refused()
            self._end()
            self._ack(peer, mtype, ACK_ERRORS[problem])
            self.port.post(Notice(Severity.WARNING,   # (<= 50 characters: one STATUSTEXT)
                                  f"Mission item {msg.seq}: {problem}; old plan kept"))
            return
        up.items.append(item)
        if len(up.items) < up.count:
            self._request(up)
            return
        self._end()
        self.done = (peer, mtype, up.count)
        self.port.set_plan(mtype, up.items)
        self._ack(peer, mtype, mav.MAV_MISSION_ACCEPTED)
        if mtype == 0:
            self.port.post(Notice(Severity.INFO, f"Mission uploaded: {up.count} items"))

    # --------------------------------------------------------------------------- commands
    def _start(self, args: CommandArgs) -> int:
        """MAV_CMD_MISSION_START: param1 the first item."""
        return run(self.port, StartMission(as_int(args.p[0], 0)))

    def _set_current_command(self, args: CommandArgs) -> int:
        """MAV_CMD_DO_SET_MISSION_CURRENT: param1 the item (denied when there is none)."""
        res = self.port.command(SetMissionCurrent(as_int(args.p[0])))
        return mav.MAV_RESULT_ACCEPTED if res.accepted else mav.MAV_RESULT_DENIED

    # ------------------------------------------------------------------------ timers, events
    def _begin(self, up: _Upload) -> None:
        """An upload starts (replacing any in progress): its timers tick from now on."""
        self.upload = up
        self.link.ticking(self.on_tick)
        self._request(up)

    def _end(self) -> None:
        self.upload = None
        self.link.ticking(self.on_tick, False)

    @property
    def busy(self) -> bool:
        """Is an upload in progress (on_tick has work)?"""
        return self.upload is not None

    def on_tick(self, t_us: int, snapshot: SnapshotFn) -> None:
        """Every control period during an upload: re-request a silent item; abandon the
        upload after TIMEOUT_S."""
        up = self.upload
        if up is None:
            return
        now = time.monotonic()
        if now - up.last_rx > TIMEOUT_S:
            self._end()
            self._ack(up.peer, up.mission_type, mav.MAV_MISSION_OPERATION_CANCELLED)
        elif now - up.last_request > RETRY_S:
            self._request(up)

    def on_events(self, events: list[Event], snapshot: SnapshotFn) -> None:
        """MISSION_ITEM_REACHED for each item reached, then one MISSION_CURRENT when the
        current item changed."""
        reached = [e.seq for e in events if isinstance(e, MissionReached)]
        for seq in reached:
            self.send(mav.MAVLink_mission_item_reached_message(seq))
        if reached or any(isinstance(e, MissionChanged) for e in events):
            self.send(mission_current(snapshot(), self.link.ctx))
