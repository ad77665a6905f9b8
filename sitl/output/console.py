"""`sitl run -v`: what the vehicles say, as lines on the console, each with its sim time.

Like PX4's ``pxh>`` console: every STATUSTEXT (arming, mode changes, refusals, failsafes,
crashes, injected failures, ...) and the mission's progress, one line each::

    [t=12.345 s] vehicle 1: Armed
    [t=12.349 s] vehicle 1: Mode: AUTO.TAKEOFF
    [t=30.120 s] vehicle 1: [warning] Failure injected: motor 1 off
    [t=31.004 s] vehicle 1: [mission] item 1 of 3 reached

Informational notices are printed as they are; others carry their severity in brackets, and
mission progress is tagged ``[mission]``.  ``parse_line`` reads such a line back.  The time is
the simulated time of the control period in which the event was seen (a control period, 4 ms
at the default 250 Hz, after the event at most).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO

from sitl.autopilot.modes import Notice, Severity
from sitl.autopilot.notices import MissionChanged, MissionReached, Reader

if TYPE_CHECKING:
    from sitl.engine.port import VehiclePort
    from sitl.engine.simulation import Simulation

MISSION_TAG = "mission"
_STATES = {0: "unknown", 1: "no mission", 2: "not started", 3: "active", 4: "paused",
           5: "complete"}
_LINE = re.compile(r"^\[t=(-?\d+\.\d+) s\] vehicle (\d+): (?:\[([a-z]+)\] )?(.*)$")
_TAGS = {MISSION_TAG} | {s.name.lower() for s in Severity if s is not Severity.INFO}


@dataclass(frozen=True)
class ConsoleLine:
    """One console line read back: sim time, MAVLink system id, tag ("" for an informational
    notice, a severity name such as "warning", or "mission") and the text."""

    t_s: float
    sysid: int
    tag: str
    text: str

    @property
    def is_statustext(self) -> bool:
        return self.tag != MISSION_TAG


def parse_line(line: str) -> ConsoleLine | None:
    """The console line as data, or None for any other line (ready and stop lines, ...)."""
    m = _LINE.match(line.rstrip("\r\n"))
    if m is None:
        return None
    tag, text = m.group(3) or "", m.group(4)
    if tag and tag not in _TAGS:   # a notice that itself starts with "[word] "
        tag, text = "", f"[{m.group(3)}] {text}"
    return ConsoleLine(float(m.group(1)), int(m.group(2)), tag, text)


class Console:
    """Prints the events of each vehicle's outbox reader; `on_tick` is a per-control-period
    hook of the runtime (it receives the Simulation)."""

    def __init__(self, readers: Sequence[tuple[int, int, Reader]],
                 out: TextIO | None = None) -> None:
        self._readers = list(readers)      # (vehicle index, sysid, reader)
        self._out = out if out is not None else sys.stdout
        self._broken = False
        self._shown: dict[int, tuple] = {}  # vehicle index -> last mission state printed

    @classmethod
    def of_ports(cls, ports: Sequence["VehiclePort"], sysids: Sequence[int],
                 out: TextIO | None = None) -> "Console":
        """A console reading every vehicle's notices (vehicle k has system id sysids[k])."""
        return cls([(k, sysids[k], port.notices()) for k, port in enumerate(ports)], out)

    def on_tick(self, sim: "Simulation") -> None:
        if self._broken:
            return
        lines: list[str] = []
        t_s = sim.t_us * 1e-6
        for k, sysid, reader in self._readers:
            if reader.waiting:
                lines += self._lines(sim, k, f"[t={t_s:.3f} s] vehicle {sysid}: ",
                                     reader.take())
        if lines:
            try:
                self._out.write("".join(lines))
                self._out.flush()
            except (OSError, ValueError):   # closed or broken stdout: the flight goes on
                self._broken = True

    def _lines(self, sim: "Simulation", k: int, prefix: str, events: list) -> list[str]:
        out = []
        changed = False
        total = None
        for e in events:
            if isinstance(e, Notice):
                tag = "" if e.severity is Severity.INFO else f"[{e.severity.name.lower()}] "
                out.append(f"{prefix}{tag}{e.text}\n")
            elif isinstance(e, MissionReached):
                if total is None:
                    total = sim.snapshot(k).mission_total
                out.append(f"{prefix}[{MISSION_TAG}] item {e.seq + 1} of {total} reached "
                           f"(seq {e.seq})\n")
            elif isinstance(e, MissionChanged):
                changed = True
        if changed:
            out += self._mission_state(sim, k, prefix)
        return out

    def _mission_state(self, sim: "Simulation", k: int, prefix: str) -> list[str]:
        """The current item and mission state, when they differ from what was last shown
        (nothing for a vehicle that never had a mission)."""
        s = sim.snapshot(k)
        seq = min(s.mission_seq, max(0, s.mission_total - 1))
        now = (seq, s.mission_total, int(s.mission_state))
        if now == self._shown.get(k, (0, 0, now[2] if not s.mission_total else -1)):
            return []
        self._shown[k] = now
        if not s.mission_total:
            return [f"{prefix}[{MISSION_TAG}] no mission\n"]
        state = _STATES.get(now[2], str(now[2]))
        return [f"{prefix}[{MISSION_TAG}] current item {seq + 1} of {s.mission_total} "
                f"(seq {seq}), {state}\n"]
