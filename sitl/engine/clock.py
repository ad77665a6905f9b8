"""Clocks: simulated time is integer microseconds owned by the Simulation; pacers only decide how
fast wall time lets it advance."""

from __future__ import annotations

import time
from enum import Enum


class ClockKind(Enum):
    FREE_RUN = "free-run"     # as fast as the CPU allows
    REAL_TIME = "real-time"   # paced against the wall clock, times a speed factor
    LOCKSTEP = "lockstep"     # advances only when told (step / run_until)


class Pacer:
    """Sleep-debt pacer: keeps sim time = speed_factor x wall time since start (real time), or
    does nothing (free run)."""

    def __init__(self, kind: ClockKind, speed_factor: float = 1.0) -> None:
        if speed_factor <= 0.0:
            raise ValueError("speed factor must be > 0")
        self.kind = kind
        self.speed_factor = speed_factor
        self._wall0: float | None = None
        self._sim0_us = 0

    def start(self, sim_t_us: int) -> None:
        self._wall0 = time.perf_counter()
        self._sim0_us = sim_t_us

    def wait(self, sim_t_us: int) -> None:
        """Block until the wall clock has caught up with sim_t_us (real time only)."""
        if self.kind is ClockKind.FREE_RUN:
            return
        if self._wall0 is None:
            self.start(sim_t_us)
            return
        due = self._wall0 + (sim_t_us - self._sim0_us) * 1e-6 / self.speed_factor
        delay = due - time.perf_counter()
        if delay > 0.0:
            time.sleep(delay)

    def achieved_speed_factor(self, sim_t_us: int) -> float:
        """Simulated seconds per wall second since start."""
        if self._wall0 is None:
            return 0.0
        wall = time.perf_counter() - self._wall0
        return (sim_t_us - self._sim0_us) * 1e-6 / wall if wall > 0 else 0.0
