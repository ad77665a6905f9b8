"""Offboard stream liveness, PX4's rule for every transport: a setpoint stream is alive while its
last setpoint is younger than COM_OF_LOSS_T, and fit to start Offboard while it streams at
>= 2 Hz."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

WINDOW_S = 1.0
MIN_RATE_HZ = 2.0


class OffboardWatch:
    """When one source's setpoints arrived, on that source's clock: alive and fit-to-start
    tests.  Network clients stream on their wall clock (judged with time.monotonic, so a
    speed factor does not trip the loss failsafe); in-process sources on sim time."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._times: deque[float] = deque(maxlen=64)
        self._clock = clock

    def seen(self) -> None:
        self._times.append(self._clock())

    @property
    def active(self) -> bool:
        """Has this link ever carried an offboard setpoint?"""
        return bool(self._times)

    def state(self, loss_timeout_s: float) -> tuple[bool, bool]:
        """(alive: last setpoint younger than loss_timeout_s, start_ok: alive and streaming at
        >= 2 Hz).  A stream just begun (one fresh setpoint) counts as >= 2 Hz: MAVSDK's
        offboard.start() follows its first set_*() at once, and PX4 accepts that."""
        if not self._times:
            return False, False
        now = self._clock()
        age = now - self._times[-1]
        alive = age <= max(loss_timeout_s, 0.05)
        period = 1.0 / MIN_RATE_HZ
        recent = [t for t in self._times if now - t <= WINDOW_S]
        if len(recent) >= 2:
            fast_enough = (recent[-1] - recent[0]) / (len(recent) - 1) <= period
        else:
            fast_enough = len(self._times) == 1 and age <= period
        return alive, alive and fast_enough and age <= period
