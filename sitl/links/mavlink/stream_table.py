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

from sitl.links.mavlink.batch import BATCHED, DTYPES
from sitl.links.mavlink.frames import CRC_LEN, HEADER_LEN, NOT_DUE, due_types, emit
from sitl.links.mavlink.payloads import PACKERS
from sitl.links.mavlink.tick_payloads import SimulationColumns, TickPayloads

if TYPE_CHECKING:
    from sitl.engine.snapshot import VehicleSnapshot
    from sitl.links.mavlink.link import MavlinkLink

MESSAGES: tuple[int, ...] = tuple(sorted(BATCHED))
COLUMN = {mid: m for m, mid in enumerate(MESSAGES)}
# the most one link's packets of one tick take: one frame of every batched message
BLOCK_BYTES = sum(HEADER_LEN + DTYPES[mid].itemsize + CRC_LEN for mid in MESSAGES)


def table_eligible(link: "MavlinkLink") -> bool:
    """Can the table send link's batched streams (no per-packet signature or tlog)?"""
    return link.signing_key is None and link.tlog is None


class StreamTable:
    """The batched stream schedules and sequence numbers of a runtime's eligible links."""

    def __init__(self, links: Sequence["MavlinkLink"], columns: SimulationColumns,
                 snapshot: Callable[[int], "VehicleSnapshot"]) -> None:
        self.links = tuple(links)
        self._columns = columns
        self._snapshot = snapshot
        n, m = len(self.links), len(MESSAGES)
        self.vehicle = np.array([link.vehicle for link in self.links], np.int64)
        self.sysid = np.array([link.encoder.srcSystem for link in self.links], np.int64)
        self.compid = np.array([link.encoder.srcComponent for link in self.links], np.int64)
        self.seq = np.zeros(n, np.int64)
        self.interval_us = np.zeros((n, m), np.int64)   # 0: not streamed
        self.next_due_us = np.zeros((n, m), np.int64)   # 0: due at the next tick
        # each link's packets of the tick: a row of out, handed on as a memoryview of it
        out = bytearray(n * BLOCK_BYTES)
        self._out = np.frombuffer(out, np.uint8).reshape(n, BLOCK_BYTES)
        self._views = [memoryview(out)[j * BLOCK_BYTES:(j + 1) * BLOCK_BYTES] for j in range(n)]
        self._fill = np.zeros(n, np.int64)
        self._sent = np.zeros(n, np.int64)
        self._fallback = np.zeros((n, m), np.bool_)
        self._active = np.zeros(n, np.int64)
        self._due = np.zeros(m, np.bool_)
        bufs = [columns.buffers[mid] for mid in MESSAGES]
        self._rows = tuple(b[2] for b in bufs)
        self._ok = tuple(b[1] for b in bufs)
        self._msg_ids = np.array(MESSAGES, np.int64)
        self._crc_extras = np.array([PACKERS[mid][0] for mid in MESSAGES], np.int64)
        self.earliest_us = 0
        # one lock for the links' sends: the kernel advances all their sequence numbers at
        # once (reentrant: nothing that holds it can lock itself out)
        self.lock = threading.RLock()
        for j, link in enumerate(self.links):
            link.lock = self.lock
            link.encoder.bind_sequence(self.seq, j)
            link.attach_stream_table(self, j)
        # load (or compile) the kernels now: nothing is due before t = 0
        due_types(-1, self.interval_us, self.next_due_us, self._due)
        self._call(-1)

    def _call(self, t_us: int) -> tuple[int, int, int]:
        return emit(t_us, self.vehicle, self.sysid, self.compid, self.seq, self.interval_us,
                    self.next_due_us, self._rows, self._ok, self._msg_ids, self._crc_extras,
                    self._out, self._fill, self._sent, self._fallback, self._active)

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
        if not due_types(t_us, self.interval_us, self.next_due_us, self._due):
            self.earliest_us = self._next_due()
            return
        for m, due in enumerate(self._due.tolist()):
            if due:
                tick.rows(MESSAGES[m])
        links, views = self.links, self._views
        with self.lock:
            self.earliest_us, n_active, n_fallback = self._call(t_us)
            now = time.monotonic()
            fill, sent = self._fill, self._sent
            for j in self._active[:n_active].tolist():
                links[j].queue_block(views[j][:fill[j]], int(sent[j]), now)
            if n_fallback:
                self._send_fallbacks()

    def _next_due(self) -> int:
        live = self.interval_us > 0
        return int(self.next_due_us[live].min()) if live.any() else NOT_DUE

    def _send_fallbacks(self) -> None:
        """The due payloads the batch could not pack, each built from its vehicle's snapshot
        (the lock is held)."""
        for j, m in zip(*np.nonzero(self._fallback)):
            link, mid = self.links[j], MESSAGES[m]
            crc_extra, pack = PACKERS[mid]
            buf = link.encoder.frame(mid, crc_extra, pack(self._snapshot(link.vehicle), link.ctx))
            link.queue(buf)
            link.stats["tx"] += 1
        self._fallback[:] = False
