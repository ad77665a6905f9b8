"""Vehicle instances of a world: reserved by a join, confirmed when the worker's liveliness
token appears, never handed out again once confirmed.

Anyone on the bus can ask to join, so reservations are bounded: at most MAX_PENDING wait for
their worker at once, and a newer join drops the oldest waiting one (also when the waiting
ones hold every free id) and its instances go back to be handed out again (nobody flew
them).  Instances stay below MAX_INSTANCES (vehicle ids fit the state layout's 16 bits).
"""

from __future__ import annotations

from collections import OrderedDict

from sitl.config.untrusted import Refused

MAX_INSTANCES = 65535    # vehicle id = instance + 1 <= 65535
MAX_PENDING = 32


class VehicleIds:
    """Instance ranges by worker id (a range: first instance, count)."""

    def __init__(self, max_instances: int = MAX_INSTANCES,
                 max_pending: int = MAX_PENDING) -> None:
        self.max_instances = max_instances
        self.max_pending = max_pending
        self._next = 0                                   # never handed out from here on
        self._free: list[tuple[int, int]] = []           # returned ranges, sorted
        self._pending: OrderedDict[str, tuple[int, int]] = OrderedDict()
        self._confirmed: dict[str, tuple[int, int]] = {}

    def reserve(self, worker: str, count: int) -> int:
        """The first instance of count new ones for worker; Refused when it cannot be."""
        if worker in self._pending or worker in self._confirmed:
            raise Refused(f"worker id {worker!r} is already in this world")
        while len(self._pending) >= self.max_pending:
            self._drop_oldest()
        while True:
            try:
                first = self._take(count)
                break
            except Refused:   # the ids are all waiting for workers: the oldest wait goes
                if not self._pending:
                    raise
                self._drop_oldest()
        self._pending[worker] = (first, count)
        return first

    def _drop_oldest(self) -> None:
        """Forget the oldest join still waiting for its worker; its ids are free again."""
        _, dropped = self._pending.popitem(last=False)
        self._release(dropped)

    def assign(self, worker: str, first: int, count: int) -> None:
        """Set aside instances first..first+count-1 for a worker that joins later under this
        id (a sharded `sitl run` places its own workers); they are taken from the free ones."""
        if worker in self._pending or worker in self._confirmed:
            raise Refused(f"worker id {worker!r} is already in this world")
        if first < self._next or first + count > self.max_instances:
            raise Refused(f"vehicle ids {first + 1}..{first + count} are not free")
        if first > self._next:
            self._release((self._next, first - self._next))
        self._next = first + count
        self._pending[worker] = (first, count)

    def assigned(self, worker: str, count: int) -> int | None:
        """The first instance set aside for worker, if it was, for count vehicles."""
        rng = self._pending.get(worker)
        return rng[0] if rng is not None and rng[1] == count else None

    def _take(self, count: int) -> int:
        for k, (start, n) in enumerate(self._free):
            if n >= count:
                if n == count:
                    del self._free[k]
                else:
                    self._free[k] = (start + count, n - count)
                return start
        if self._next + count > self.max_instances:
            raise Refused(f"no {count} vehicle ids left in this world")
        first, self._next = self._next, self._next + count
        return first

    def _release(self, rng: tuple[int, int]) -> None:
        merged: list[tuple[int, int]] = []
        for start, n in sorted([*self._free, rng]):
            if merged and merged[-1][0] + merged[-1][1] == start:
                merged[-1] = (merged[-1][0], merged[-1][1] + n)
            else:
                merged.append((start, n))
        if merged and merged[-1][0] + merged[-1][1] == self._next:
            self._next = merged.pop()[0]
        self._free = merged

    def confirm(self, worker: str) -> None:
        """The worker came alive: its instances are its for good."""
        rng = self._pending.pop(worker, None)
        if rng is not None:
            self._confirmed[worker] = rng

    def of(self, worker: str) -> tuple[int, int] | None:
        """(first vehicle id, count) of a worker, or None."""
        rng = self._confirmed.get(worker) or self._pending.get(worker)
        return None if rng is None else (rng[0] + 1, rng[1])

    @property
    def pending(self) -> int:
        return len(self._pending)
