"""STATUSTEXT out: the vehicle's notices (rate-limited per link) and the link's own report of
its hostile-input counters when they change."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.modes import Notice
from sitl.autopilot.notices import Event
from sitl.links.mavlink import guard
from sitl.links.mavlink.services.base import SnapshotFn

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

STATUSTEXT_PER_S = 20        # per link; a flood of refusals must not become a flood of texts
COUNTER_REPORT_S = 2.0       # at most this often, a STATUSTEXT with changed error counters
TEXT_BYTES = 50              # STATUSTEXT.text
MAX_TEXT_BYTES = 127         # a longer notice is cut here (PX4's mavlink_log text)


def _utf8_cut(data: bytes, n: int) -> int:
    """The largest cut at or before n that does not split a UTF-8 character."""
    if n >= len(data):
        return len(data)
    while n > 0 and (data[n] & 0xC0) == 0x80:   # a continuation byte
        n -= 1
    return n


def text_chunks(text: str, max_bytes: int | None = MAX_TEXT_BYTES) -> list[bytes]:
    """A text as STATUSTEXT chunks of at most TEXT_BYTES (MAVLink 2 chunking, as PX4 sends a
    long log message): whole UTF-8 characters in each, max_bytes in all (None: no cut)."""
    data = text.encode("utf-8")
    if max_bytes is not None:
        data = data[:_utf8_cut(data, max_bytes)]
    chunks = []
    while data:
        cut = _utf8_cut(data, TEXT_BYTES) or TEXT_BYTES
        chunks.append(data[:cut])
        data = data[cut:]
    if len(chunks) > 1 and len(chunks[-1]) == TEXT_BYTES:
        chunks.append(b" ")   # a full last chunk would leave the end ambiguous
    return chunks or [b""]


class StatusTextService:
    """STATUSTEXTs of one link."""

    name = "statustext"
    messages: tuple[int, ...] = ()

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self._text_window = (0.0, 0)          # (second started, texts sent in it)
        self._reported: tuple[int, ...] = ()
        self._last_report_wall_s = 0.0
        self._text_id = 0              # of the last chunked text (1..65535)

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Nothing is received by this service."""

    def statustext(self, notice: Notice) -> None:
        """One notice as a STATUSTEXT (in chunks when longer than one), unless this link already
        sent STATUSTEXT_PER_S texts in the current wall-clock second (then counted in
        tx_suppressed)."""
        now = time.monotonic()
        start, sent = self._text_window
        if now - start >= 1.0:
            start, sent = now, 0
        if sent >= STATUSTEXT_PER_S:
            self.link.stats["tx_suppressed"] += 1
            return
        self._text_window = (start, sent + 1)
        self._send(int(notice.severity), text_chunks(notice.text))

    def _send(self, severity: int, chunks: list[bytes]) -> None:
        """One text: a single STATUSTEXT (id 0), or its chunks under one id (chunk_seq 0..)."""
        if len(chunks) == 1:
            self.link.send(mav.MAVLink_statustext_message(severity, chunks[0], 0, 0))
            return
        self._text_id = self._text_id % 65535 + 1
        for seq, chunk in enumerate(chunks):
            self.link.send(mav.MAVLink_statustext_message(severity, chunk, self._text_id, seq))

    def on_events(self, events: list[Event], snapshot: SnapshotFn) -> None:
        """Every new notice of the vehicle, in order."""
        for e in events:
            if isinstance(e, Notice):
                self.statustext(e)

    def on_wall(self) -> None:
        """Network thread: the counters report, when due."""
        self.report_counters()

    def report_counters(self, force: bool = False) -> None:
        """A STATUSTEXT with the hostile-input counters when they changed (every
        COUNTER_REPORT_S at most; also in the tlog)."""
        stats = self.link.stats
        now = time.monotonic()
        if not force and now - self._last_report_wall_s < COUNTER_REPORT_S:
            return
        current = tuple(stats[key] for _, key in guard.REPORTED)
        if current == self._reported and not force:
            return
        self._reported = current
        self._last_report_wall_s = now
        self._send(mav.MAV_SEVERITY_NOTICE,
                   text_chunks(guard.counters_report(self.link.name, stats), None))
