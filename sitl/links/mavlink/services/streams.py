"""Telemetry streams on sim time: per-message intervals (the link profile's defaults,
MAV_CMD_SET_MESSAGE_INTERVAL), the due messages of a tick packed into few datagrams, and the
one-off answers of MAV_CMD_REQUEST_MESSAGE / REQUEST_AUTOPILOT_CAPABILITIES.

This is the hot path of ``sitl run``: the runtime calls ``link.due`` (this ``due``) every
control period and ``link.on_tick`` (this ``send_due``) when something is due.  On a link a
stream table serves (stream_table.py), the batched messages are scheduled and sent there and
this service keeps their intervals, the other streams and the HEARTBEAT.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.modes import FlightMode
from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink.batch import BATCHED
from sitl.links.mavlink.tick_payloads import TickPayloads
from sitl.links.mavlink.messages import BUILDERS, DEFAULT_RATES_HZ, LinkProfile
from sitl.links.mavlink.payloads import PACKERS
from sitl.links.mavlink.services.base import (
    CommandArgs, CommandHandler, Reply, SnapshotFn, as_int,
)

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink
    from sitl.links.mavlink.stream_table import StreamTable

HEARTBEAT_INTERVAL_US = 1_000_000   # of sim time (the network thread adds a wall-clock floor)
# this tick's unsigned packets of one vehicle by message id, (crc_extra, packet): the vehicle's
# other unsigned links send them again with their own sequence number
Built = dict[int, tuple[int, bytes]]


@lru_cache(maxsize=None)
def _default_intervals_us(profile: LinkProfile) -> dict[int, int]:
    """A link profile's default stream intervals (us), message ids in the rate table's order."""
    return {mid: int(round(1e6 / hz)) for mid, hz in DEFAULT_RATES_HZ[profile].items() if hz > 0}


class StreamService:
    """The message streams of one link."""

    name = "streams"
    messages: tuple[int, ...] = ()

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.intervals_us: dict[int, int] = {}
        self._next_due_us: dict[int, int] = {}
        self._earliest_due_us = 0
        self.last_snapshot: VehicleSnapshot | None = None
        self._last_state: tuple[bool, FlightMode, bool, bool] | None = None
        self._next_heartbeat_us = 0
        self._table: StreamTable | None = None   # sends the batched streams, once attached
        self._slot = -1
        self._loop: tuple[int, ...] = ()         # with a table: the streams scheduled here
        self.commands = {
            mav.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_interval,
            mav.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
                self._once(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
            mav.MAV_CMD_GET_HOME_POSITION: self._once(mav.MAVLINK_MSG_ID_HOME_POSITION),
            mav.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_interval,
        }
        self.restore_default_rates()

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Streams receive no messages (their commands come through the command service)."""

    def restore_default_rates(self, msg_id: int | None = None) -> None:
        """The link profile's rate of msg_id (default: every message at the profile's
        rate, and no other)."""
        defaults = _default_intervals_us(self.link.profile)
        if msg_id is None:
            self.intervals_us = dict(defaults)   # the ints shared with every other link
            self._next_due_us.clear()
        elif msg_id in defaults:
            self.intervals_us[msg_id] = defaults[msg_id]
            self._next_due_us.pop(msg_id, None)
        else:
            self.intervals_us.pop(msg_id, None)
            self._next_due_us.pop(msg_id, None)
        self._earliest_due_us = 0
        self._to_table(msg_id)

    def attach(self, table: StreamTable, slot: int) -> None:
        """From now on table schedules and sends this link's batched streams (row slot)."""
        self._table, self._slot = table, slot
        self._to_table(None)

    def _to_table(self, msg_id: int | None) -> None:
        """Tell the table of msg_id's interval (None: of every batched message's)."""
        table = self._table
        if table is None:
            return
        for mid in BATCHED if msg_id is None else BATCHED & {msg_id}:
            table.set_interval(self._slot, mid, self.intervals_us.get(mid, 0))
            self._next_due_us.pop(mid, None)
        self._loop = tuple(mid for mid in self.intervals_us if mid not in BATCHED)

    def due(self, t_us: int, state: tuple | None = None) -> bool:
        """Is any stream (or the first snapshot) due at sim time t_us, or, with a table (the
        batched streams go there), is state (what the HEARTBEAT tells, the autopilot's
        ``link_state()``) not what the last HEARTBEAT told?"""
        return t_us >= self._earliest_due_us or self.last_snapshot is None or (
            state is not None and self._table is not None and state != self._last_state)

    def send_due(self, t_us: int, snapshot: SnapshotFn, built: Built | None = None,
                 tick: TickPayloads | None = None) -> None:
        """Send every stream that is due at sim time t_us (simulation thread); a heartbeat
        first when one second of sim time passed or arming, the mode or the status changed.
        The runtime calls it when ``due(t_us)`` (called otherwise it finds nothing to send).

        ``built`` caches this tick's messages across the vehicle's links; the due packets join
        the link's pending datagram (MAVLink allows several packets per datagram), which the
        runtime flushes.  With ``tick`` (a swarm's batched payloads) an unsigned link takes
        the high-rate payloads from it, and a snapshot only when something else needs one.
        """
        next_due = self._next_due_us
        due = []
        earliest = None   # of the streams not due now (the due ones are rescheduled below)
        for mid in self.intervals_us if self._table is None else self._loop:
            nd = next_due.get(mid, t_us)
            if nd <= t_us:
                due.append(mid)
            elif earliest is None or nd < earliest:
                earliest = nd
        beat = t_us >= self._next_heartbeat_us
        if tick is not None and self.link.signing_key is not None:
            tick = None   # signed frames are packed from messages (their own path)
        if tick is None:
            snap = snapshot() if due or beat or self.last_snapshot is None else None
            state = None if snap is None else (snap.armed, snap.mode, snap.failsafe, snap.crashed)
        else:
            state = tick.state(self.link.vehicle)
            snap = snapshot() if beat or self.last_snapshot is None or state != \
                self._last_state or not BATCHED.issuperset(due) else None
        if state is not None:
            changed = state != self._last_state
            self._last_state = state
            if snap is not None:
                self.last_snapshot = snap
            if changed or beat:   # every second of sim time (as PX4 in lockstep), and at
                # once when arming, the mode or the system status changed
                self.link.send_heartbeat(snap)
                self._next_heartbeat_us = t_us + HEARTBEAT_INTERVAL_US
        if due:
            earliest = self._send(t_us, due, snap or snapshot, built if built is not None
                                  else {}, earliest, tick)
        nxt = self._next_heartbeat_us
        self._earliest_due_us = nxt if earliest is None or nxt < earliest else earliest

    def _send(self, t_us: int, due: list[int], snap: VehicleSnapshot | SnapshotFn,
              cache: Built, earliest: int | None, tick: TickPayloads | None) -> int | None:
        """Reschedule and send the due streams; the earliest next due time.  ``snap`` is the
        tick's snapshot, or the function that takes it (when only batched payloads were due)."""
        link = self.link
        intervals, next_due = self.intervals_us, self._next_due_us
        encoder, queue, tlog, ctx = link.encoder, link.queue, link.tlog, link.ctx
        signed = link.signing_key is not None
        with link.lock:
            for mid in due:
                iv = intervals[mid]
                nxt = next_due.get(mid, t_us) + iv
                nxt = next_due[mid] = nxt if nxt > t_us else t_us + iv  # no burst after a gap
                if earliest is None or nxt < earliest:
                    earliest = nxt
                if signed:   # the signature covers the sequence number: no resequencing
                    if not isinstance(snap, tuple):
                        snap = snap()
                    buf = encoder.encode(BUILDERS[mid](snap, ctx))
                elif (entry := cache.get(mid)) is not None:   # sent on another link this
                    buf = encoder.resequence(entry[1], entry[0])   # tick: a new seq only
                else:   # the payload packed without a message object (batched, or from
                    crc_extra, pack = PACKERS[mid]   # the snapshot)
                    payload = tick.payload(mid, link.vehicle) if tick is not None \
                        and mid in BATCHED else None
                    if payload is None:
                        if not isinstance(snap, tuple):
                            snap = snap()
                        payload = pack(snap, ctx)
                    buf = encoder.frame(mid, crc_extra, payload)
                    cache[mid] = (crc_extra, buf)
                queue(buf)
                if tlog is not None:
                    tlog.write(buf)
            link.stats["tx"] += len(due)
        return earliest

    # --------------------------------------------------------------------------- commands
    def _set_interval(self, args: CommandArgs) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval (us; -1 off,
        0 the profile's default)."""
        msg_id, interval_us = as_int(args.p[0]), args.p[1]
        if msg_id not in BUILDERS or interval_us != interval_us:
            return mav.MAV_RESULT_FAILED
        if math.isinf(interval_us):
            return mav.MAV_RESULT_DENIED
        self._earliest_due_us = 0
        if interval_us < 0:
            self.intervals_us.pop(msg_id, None)
            self._next_due_us.pop(msg_id, None)
        elif interval_us == 0:
            self.restore_default_rates(msg_id)
        else:
            self.intervals_us[msg_id] = max(1, int(interval_us))
            self._next_due_us.pop(msg_id, None)
        self._to_table(msg_id)
        return mav.MAV_RESULT_ACCEPTED

    def _request_message(self, args: CommandArgs) -> int | Reply:
        """MAV_CMD_REQUEST_MESSAGE: the message of id param1, once, after the ACK."""
        msg_id = as_int(args.p[0])
        if msg_id not in BUILDERS:
            return mav.MAV_RESULT_DENIED
        return Reply(mav.MAV_RESULT_ACCEPTED,
                     lambda snap: self.link.send(BUILDERS[msg_id](snap, self.link.ctx)))

    def _once(self, msg_id: int) -> CommandHandler:
        """A command handler that sends message msg_id once after the ACK, every time."""
        build = BUILDERS[msg_id]
        return lambda args: Reply(mav.MAV_RESULT_ACCEPTED,
                                  lambda snap: self.link.send(build(snap, self.link.ctx)))

    def _get_interval(self, args: CommandArgs) -> int | Reply:
        """MAV_CMD_GET_MESSAGE_INTERVAL: MESSAGE_INTERVAL of message param1 after the ACK
        (interval -1: not streamed; 0: not a message this vehicle sends)."""
        msg_id = as_int(args.p[0])
        if not 0 <= msg_id <= 0xFFFF:
            return mav.MAV_RESULT_DENIED
        interval_us = self.intervals_us.get(msg_id, -1 if msg_id in BUILDERS else 0)
        return Reply(mav.MAV_RESULT_ACCEPTED, lambda snap: self.link.send(
            mav.MAVLink_message_interval_message(msg_id, interval_us)))
