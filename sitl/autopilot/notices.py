"""What a vehicle tells the world: notices (STATUSTEXT) and mission progress, as an outbox.

Every reader (each MAVLink link, the Zenoh bus, the Python API, a log writer, a console) takes
its own reader and sees every event once, in order; nobody clears another's view.  A reader
that joins late first gets what is still retained (the last RETAINED events), so a link made
after the vehicle still hears that a MISSION_CURRENT is due.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from sitl.autopilot.modes import Notice

RETAINED = 64          # events a late reader still gets
READER_CAPACITY = 4096  # a reader that never reads keeps only this many (oldest dropped)


@dataclass(frozen=True)
class MissionReached:
    """Mission item `seq` was reached (MISSION_ITEM_REACHED)."""

    seq: int


@dataclass(frozen=True)
class MissionChanged:
    """The current mission item or the mission state changed (MISSION_CURRENT is due)."""


MISSION_CHANGED = MissionChanged()
Event = Union[Notice, MissionReached, MissionChanged]


class Reader:
    """One reader's view of an Outbox: `take()` returns what arrived since its last call."""

    __slots__ = ("waiting", "_capacity", "dropped")

    def __init__(self, backlog: list[Event], capacity: int) -> None:
        # plain lists: a swarm holds several readers per vehicle, mostly empty or nearly so
        self._capacity = max(1, capacity)
        # the events not taken yet (read-only for others: a per-tick `if reader.waiting:`
        # costs no call)
        self.waiting: list[Event] = backlog[-self._capacity:]   # a copy
        self.dropped = 0

    def __bool__(self) -> bool:
        return bool(self.waiting)

    def take(self) -> list[Event]:
        """Every event not yet taken, oldest first."""
        out, self.waiting = self.waiting, []
        return out

    def notices(self) -> list[Notice]:
        """Like take(), keeping only the notices."""
        return [e for e in self.take() if isinstance(e, Notice)]

    def _push(self, event: Event) -> None:
        queue = self.waiting
        if len(queue) >= self._capacity:   # a reader that never reads: the oldest go
            self.dropped += 1
            del queue[0]
        queue.append(event)


class Outbox:
    """Fan-out of one vehicle's events to any number of readers."""

    __slots__ = ("_readers", "_retained")

    def __init__(self) -> None:
        self._readers: list[Reader] = []
        self._retained: list[Event] = []   # the last RETAINED events

    def post(self, event: Event) -> None:
        retained = self._retained
        if len(retained) >= RETAINED:
            del retained[0]
        retained.append(event)
        for reader in self._readers:
            reader._push(event)

    def notice(self, notice: Notice) -> None:
        self.post(notice)

    def reader(self, capacity: int = READER_CAPACITY, replay: bool = True) -> Reader:
        """A new reader; with replay it starts with the retained events."""
        r = Reader(self._retained if replay else [], capacity)
        self._readers.append(r)
        return r

    def close_reader(self, reader: Reader) -> None:
        if reader in self._readers:
            self._readers.remove(reader)
