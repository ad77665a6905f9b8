"""Per-channel input counters and their rate-limited report, for every channel that is not a
MAVLink link (those count in sitl.links.mavlink.guard): the clock control port, Zenoh
commands and queries, the world protocol, and later log download, MANUAL_CONTROL (MAVLink
FTP is a link service: its refusals count in its link's report).

The rule: everything a channel receives is counted (rx); what cannot be parsed (too big, not
UTF-8, not JSON, too deep) is `bad`; what parses but is refused for its content (a field out
of range, an unknown op) is `ref`; what is dropped for want of room is `drop`; an internal
error caught at the channel's edge is `err`.  The report is one STATUSTEXT per changed
channel, at most every REPORT_PERIOD_S, e.g. "Link control: rx 20000 bad 9100 ref 7300",
in the words of the MAVLink links' "Link api: rx ... bad ..." report.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any, Protocol

from sitl.autopilot.modes import Severity
from sitl.config.untrusted import Undecodable

REPORT_PERIOD_S = 2.0
KINDS = ("rx", "bad", "ref", "drop", "err")
REPORTED = ("bad", "ref", "drop", "err")


class ChannelCounters:
    """The counters of one input channel; `count` may be called from any thread."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._lock = threading.Lock()
        self._counts = dict.fromkeys(KINDS, 0)

    def count(self, kind: str, n: int = 1) -> None:
        with self._lock:
            self._counts[kind] += n

    def refused(self, exc: Exception) -> None:
        """Count a refusal: `bad` when it could not even be decoded, else `ref`."""
        self.count("bad" if isinstance(exc, Undecodable) else "ref")

    def __getitem__(self, kind: str) -> int:
        return self._counts[kind]

    def snapshot(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    def line(self) -> str:
        """'Link control: rx 20000 bad 9100 ref 7300' (kinds that are zero left out)."""
        c = self.snapshot()
        parts = [f"{kind} {c[kind]}" for kind in REPORTED if c[kind]]
        return " ".join([f"Link {self.name}: rx {c['rx']}", *parts])


class _Port(Protocol):
    def notify(self, text: str, severity: Severity = ...) -> None: ...


class ChannelReport:
    """Tick hook (simulation thread): a notice on every vehicle's port for each channel whose
    counters of refused input changed, at most every period_s of wall time."""

    def __init__(self, ports: Sequence[_Port], period_s: float = REPORT_PERIOD_S) -> None:
        self._ports = ports
        self._period_s = period_s
        self.channels: list[ChannelCounters] = []   # (live: readers see later additions)
        self._told: dict[str, tuple[int, ...]] = {}
        self._last_wall_s = 0.0

    def add(self, counters: ChannelCounters) -> ChannelCounters:
        self.channels.append(counters)
        return counters

    def __call__(self, sim: Any = None) -> None:
        now = time.monotonic()
        if now - self._last_wall_s < self._period_s:
            return
        self._last_wall_s = now
        for ch in list(self.channels):
            c = ch.snapshot()
            refused = tuple(c[kind] for kind in REPORTED)
            if refused != self._told.get(ch.name, (0,) * len(REPORTED)):
                self._told[ch.name] = refused
                for port in self._ports:
                    port.notify(ch.line(), Severity.NOTICE)


class Announcer:
    """Inbox handler: `say(text)`, from any thread, becomes a notice (a STATUSTEXT) on every
    vehicle's port, posted on the simulation thread when it next drains its inbox."""

    name = "notices"

    def __init__(self, inbox: Any, ports: Sequence[_Port]) -> None:
        self._inbox = inbox
        self._ports = ports

    def say(self, text: str, severity: Severity = Severity.WARNING) -> None:
        self._inbox.put((self, (text, severity)))

    def handle(self, item: tuple[str, Severity]) -> None:
        text, severity = item
        for port in self._ports:
            port.notify(text, severity)
