"""The batched streams of a runtime's links as arrays, sent by one kernel call per tick.

A link whose packets need nothing per packet in Python (unsigned: no signature; no tlog to
write each packet to) hands the schedule of its batched messages (batch.py) to the table: the
intervals stay the link's (its stream service keeps them, and tells the table of a change),
the next due times and the sequence number live here, and ``emit`` frames every link's due
batched packets in one compiled pass (frames.py), then appends each link's block of packets to
its pending datagram.  Everything else a link sends (HEARTBEAT, the other streams, answers)
stays on its Python path and shares the sequence number, so a client sees one monotonic
sequence per link.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from sitl.links.mavlink.batch import DTYPES, OFFSETS, ORDER
from sitl.links.mavlink.frames import (
    COMPID, CRC_EXTRA, CRC_LEN, FILL, HEADER_LEN, MSG_ID, NOT_DUE, OFFSET, SENT, SEQ, SIZE,
    SYSID, VEHICLE, due_types, emit,
)
from sitl.links.mavlink.payloads import PACKERS
from sitl.links.mavlink.tick_payloads import SimulationColumns, TickPayloads

if TYPE_CHECKING:
    from sitl.engine.snapshot import VehicleSnapshot
    from sitl.links.mavlink.link import MavlinkLink

COLUMN = {mid: m for m, mid in enumerate(ORDER)}
# the most one link's packets of one tick take: one frame of every batched message
BLOCK_BYTES = sum(HEADER_LEN + DTYPES[mid].itemsize + CRC_LEN for mid in ORDER)


def table_eligible(link: "MavlinkLink") -> bool:
    """Can the table send link's batched streams (no per-packet signature or tlog)?"""
    return link.signing_key is None and link.tlog is None


class StreamTable:
    """The batched stream schedules and sequence numbers of a runtime's eligible links."""

    def __init__(self, links: Sequence["MavlinkLink"], columns: SimulationColumns,
                 snapshot: Callable[[int], "VehicleSnapshot"]) -> None:
        self.links = tuple(links)
        self._snapshot = snapshot
        n, m = len(self.links), len(ORDER)
        # per link: vehicle, ids, sequence number, this tick's bytes and packets (frames.py)
        self._cols = np.zeros((n, 6), np.int64)
        for j, link in enumerate(self.links):
            self._cols[j, [VEHICLE, SYSID, COMPID]] = (
                link.vehicle, link.encoder.srcSystem, link.encoder.srcComponent)
        # per link and message: interval (0: not streamed), next due time (0: at once)
        self._schedule = np.zeros((2, n, m), np.int64)
        self.interval_us, self.next_due_us = self._schedule
        # each link's packets of the tick: a row of out, handed on as a memoryview of it
        out = bytearray(n * BLOCK_BYTES)
        self._out = np.frombuffer(out, np.uint8).reshape(n, BLOCK_BYTES)
        self._views = [memoryview(out)[j * BLOCK_BYTES:(j + 1) * BLOCK_BYTES] for j in range(n)]
        self._fallback = np.zeros((n, m), np.bool_)
        self._active = np.zeros(n, np.int64)
        self._due = np.zeros(m, np.bool_)
        self._block = columns.block
        self._meta = np.zeros((4, m), np.int64)
        self._meta[MSG_ID] = ORDER
        self._meta[CRC_EXTRA] = [PACKERS[mid][0] for mid in ORDER]
        self._meta[OFFSET] = OFFSETS[:-1]
        self._meta[SIZE] = np.diff(OFFSETS)
        self.earliest_us = 0
        # one lock for the links' sends: the kernel advances all their sequence numbers at
        # once (reentrant: nothing that holds it can lock itself out)
        self.lock = threading.RLock()
        seqs = self._cols[:, SEQ]
        for j, link in enumerate(self.links):
            link.lock = self.lock
            link.encoder.bind_sequence(seqs, j)
            link.attach_stream_table(self, j)
        # load (or compile) the kernels now: nothing is due before t = 0
        due_types(-1, self._schedule, self._due)
        self._call(-1)

    def _call(self, t_us: int) -> tuple[int, int, int]:
        return emit(t_us, self._cols, self._schedule, self._block.payloads, self._meta,
                    self._block.flags, self._out, self._fallback, self._active)

    def set_interval(self, slot: int, msg_id: int, interval_us: int) -> None:
        """Simulation thread: link slot streams msg_id every interval_us (0: not at all),
        from the next tick on."""
        m = COLUMN[msg_id]
        self.interval_us[slot, m] = interval_us
        self.next_due_us[slot, m] = 0
        self.earliest_us = 0

    def emit(self, t_us: int, tick: TickPayloads) -> None:
        """Simulation thread: send every link's batched streams due at t_us."""
        if t_us < self.earliest_us:
            return
        if not due_types(t_us, self._schedule, self._due):
            self.earliest_us = self._next_due()
            return
        for m, due in enumerate(self._due.tolist()):
            if due:
                tick.rows(ORDER[m])
        links, views = self.links, self._views
        with self.lock:
            self.earliest_us, n_active, n_fallback = self._call(t_us)
            now = time.monotonic()
            cols = self._cols
            for j in self._active[:n_active].tolist():
                fill, sent = cols[j, FILL], cols[j, SENT]
                links[j].queue_block(views[j][:fill], int(sent), now)
            if n_fallback:
                self._send_fallbacks()

    def _next_due(self) -> int:
        live = self.interval_us > 0
        return int(self.next_due_us[live].min()) if live.any() else NOT_DUE

    def _send_fallbacks(self) -> None:
        """The due payloads the batch could not pack, each built from its vehicle's snapshot
        (the lock is held)."""
        for j, m in zip(*np.nonzero(self._fallback)):
            link, mid = self.links[j], ORDER[m]
            crc_extra, pack = PACKERS[mid]
            buf = link.encoder.frame(mid, crc_extra, pack(self._snapshot(link.vehicle), link.ctx))
            link.queue(buf)
            link.stats["tx"] += 1
        self._fallback[:] = False
