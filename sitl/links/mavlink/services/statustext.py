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


class StatusTextService:
    """STATUSTEXTs of one link."""

    name = "statustext"
    messages: tuple[int, ...] = ()

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self._text_window = (0.0, 0)          # (second started, texts sent in it)
        self._reported: tuple[int, ...] = ()
        self._last_report_wall_s = 0.0
        self._report_id = 0

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Nothing is received by this service."""

    def statustext(self, notice: Notice) -> None:
        """One notice as a STATUSTEXT, unless this link already sent STATUSTEXT_PER_S texts in
        the current wall-clock second (then counted in tx_suppressed)."""
        now = time.monotonic()
        start, sent = self._text_window
        if now - start >= 1.0:
            start, sent = now, 0
        if sent >= STATUSTEXT_PER_S:
            self.link.stats["tx_suppressed"] += 1
            return
        self._text_window = (start, sent + 1)
        text = notice.text.encode("utf-8")[:TEXT_BYTES]
        self.link.send(mav.MAVLink_statustext_message(int(notice.severity), text, 0, 0))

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
        text = guard.counters_report(self.link.name, stats).encode()
        if len(text) > TEXT_BYTES and len(text) % TEXT_BYTES == 0:
            text += b" "   # a full last chunk would leave the end ambiguous
        chunks = [text[k:k + TEXT_BYTES] for k in range(0, len(text), TEXT_BYTES)]
        self._report_id = self._report_id % 65535 + 1
        for seq, chunk in enumerate(chunks):   # MAVLink 2 STATUSTEXT chunks (id, chunk_seq)
            self.link.send(mav.MAVLink_statustext_message(
                mav.MAV_SEVERITY_NOTICE, chunk, self._report_id if len(chunks) > 1 else 0, seq))
