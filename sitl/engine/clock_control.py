"""Who decides how far the simulation may run: real time x speed factor, free run, or lockstep.

The simulation thread asks `allowance()` before each chunk of physics steps and reports with
`advanced()`; controllers on other threads (the UDP control channel, tests, later a Zenoh world)
call pause/resume/step/run_until/set_speed.  The same requests, as plain dicts, go through
`handle()`, so every transport speaks one protocol.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
import time
from typing import Any

from sitl.engine.clock import ClockKind, Pacer

UNLIMITED = -1
IDLE_WAIT_S = 0.01   # how long the simulation thread sleeps when it may not advance
PARK_TIMEOUT_S = 1.0  # pause() waits at most this long for the simulation thread to stop


class ClockControl:
    """Thread-safe clock policy around one Simulation's integer-microsecond clock."""

    def __init__(self, kind: ClockKind, speed_factor: float = 1.0, physics_dt_us: int = 1000,
                 t_us: int = 0, physics_steps: int = 0) -> None:
        self._cv = threading.Condition()
        self.physics_dt_us = physics_dt_us
        self._kind = kind
        self._pacer = Pacer(ClockKind.REAL_TIME, speed_factor)
        self._paused = False
        self._parked = False                 # the simulation thread is waiting (not stepping)
        self._t_us = t_us
        self._steps = physics_steps
        self._target_steps = physics_steps   # lockstep: run until this many physics steps
        self._run_wall_s = 0.0               # wall time spent not paused (achieved factor)
        self._run_sim_us = 0
        self._seg_wall: float | None = None
        self._seg_sim_us = t_us

    # ----------------------------------------------------------------- simulation thread
    def start(self, t_us: int, physics_steps: int) -> None:
        with self._cv:
            self._t_us, self._steps = t_us, physics_steps
            self._target_steps = max(self._target_steps, physics_steps)
            self._begin_segment()

    def allowance(self) -> int:
        """Physics steps the simulation may take now: UNLIMITED, 0 (wait) or a count."""
        with self._cv:
            n = self._allowance()
            self._parked = n == 0 and self._parked
            return n

    def idle(self) -> None:
        """Called by the simulation thread when it may not advance: wait a little for work."""
        with self._cv:
            if self._allowance() == 0:
                self._parked = True   # between chunks: sim time stands still now
                self._cv.notify_all()
                self._cv.wait(IDLE_WAIT_S)

    def _allowance(self) -> int:
        if self._paused:
            return 0
        if self._kind is ClockKind.LOCKSTEP:
            return max(0, self._target_steps - self._steps)
        return UNLIMITED

    def advanced(self, t_us: int, physics_steps: int) -> None:
        """The simulation reached t_us; pace it (real time) and wake anyone waiting for it."""
        with self._cv:
            self._t_us, self._steps = t_us, physics_steps
            self._cv.notify_all()
            kind, pacer = self._kind, self._pacer
        if kind is ClockKind.REAL_TIME:
            pacer.wait(t_us)

    # ------------------------------------------------------------------------ controllers
    def _begin_segment(self) -> None:
        self._seg_wall = time.perf_counter()
        self._seg_sim_us = self._t_us
        self._pacer.start(self._t_us)

    def _end_segment(self) -> None:
        if self._seg_wall is not None:
            self._run_wall_s += time.perf_counter() - self._seg_wall
            self._run_sim_us += self._t_us - self._seg_sim_us
            self._seg_wall = None

    def pause(self) -> None:
        """Stop sim time; returns once the simulation thread has finished the chunk it was
        stepping (so the status that follows is the time it stands still at)."""
        with self._cv:
            if not self._paused:
                self._paused = True
                self._parked = False
                self._cv.wait_for(lambda: self._parked, PARK_TIMEOUT_S)
                self._end_segment()

    def resume(self) -> None:
        with self._cv:
            if self._paused:
                self._paused = False
                self._begin_segment()
                self._cv.notify_all()

    def set_mode(self, kind: ClockKind, speed_factor: float | None = None) -> None:
        if speed_factor is not None and not speed_factor > 0.0:
            raise ValueError("speed factor must be > 0")
        with self._cv:
            self._end_segment()
            self._run_wall_s, self._run_sim_us = 0.0, 0   # achieved factor: per mode
            self._kind = kind
            if kind is ClockKind.LOCKSTEP:
                self._target_steps = self._steps
            if speed_factor is not None:
                self._pacer = Pacer(ClockKind.REAL_TIME, speed_factor)
            if not self._paused:
                self._begin_segment()
            self._cv.notify_all()

    def _raise_target(self, what: str, target_of: Callable[[], int],
                      refuse_paused: bool = True) -> int:
        """Lockstep: raise the physics-step target to target_of() (evaluated under the lock,
        so a simulation in flight cannot make it overshoot); returns the target."""
        with self._cv:
            if self._kind is not ClockKind.LOCKSTEP:
                raise ValueError(f"{what} needs lockstep mode (sitl run --lockstep, or the "
                                 "request {\"op\": \"mode\", \"mode\": \"lockstep\"})")
            if refuse_paused and self._paused:
                raise ValueError("the clock is paused; resume it first")
            self._target_steps = max(self._target_steps, target_of())
            self._cv.notify_all()
            return self._target_steps

    def step(self, n: int) -> int:
        """Lockstep: allow n more physics steps; returns the physics-step count to wait for."""
        if n < 0:
            raise ValueError("step count must be >= 0")
        return self._raise_target("step", lambda: max(self._target_steps, self._steps) + n)

    def allow_steps(self, physics_steps: int) -> int:
        """Lockstep: allow running up to an absolute physics-step count (a world worker's
        clock: the coordinator's step requests are absolute)."""
        return self._raise_target("allow_steps", lambda: physics_steps, refuse_paused=False)

    def run_until(self, t_us: int) -> int:
        """Lockstep: allow physics steps until sim time reaches t_us; returns the step count."""
        return self._raise_target("run_until", lambda: self._steps + max(
            0, -(-(t_us - self._t_us) // self.physics_dt_us)))

    def wait_steps(self, physics_steps: int, timeout_s: float) -> bool:
        """Block until the simulation has done physics_steps steps (False on timeout)."""
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while self._steps < physics_steps:
                left = deadline - time.monotonic()
                if left <= 0.0:
                    return False
                self._cv.wait(left)
            return True

    def status(self) -> dict[str, Any]:
        with self._cv:
            wall = self._run_wall_s
            sim_us = self._run_sim_us
            if self._seg_wall is not None:
                wall += time.perf_counter() - self._seg_wall
                sim_us += self._t_us - self._seg_sim_us
            return {"t_us": self._t_us, "physics_steps": self._steps,
                    "mode": self._kind.value, "paused": self._paused,
                    "speed_factor": self._pacer.speed_factor,
                    "achieved_speed_factor": sim_us * 1e-6 / wall if wall > 0 else 0.0,
                    "run_wall_s": wall}

    # ---------------------------------------------------------------------- one protocol
    def handle(self, request: dict[str, Any], timeout_s: float = 60.0) -> dict[str, Any]:
        """Carry out one request ({"op": ...}); the reply has "ok" and the clock status.

        ops: status, pause, resume, step {n}, run_until {t_s | t_us}, mode {mode, speed_factor}
        step/run_until reply once the simulation got there (lockstep)."""
        op = request.get("op")
        try:
            if op == "status":
                pass
            elif op == "pause":
                self.pause()
            elif op == "resume":
                self.resume()
            elif op in ("step", "run_until"):
                if op == "step":
                    n = request.get("n", 1)
                    if not isinstance(n, int) or isinstance(n, bool):
                        raise ValueError("step needs an integer n >= 0")
                    target = self.step(n)
                else:
                    t_us = request.get("t_us")
                    if t_us is None and isinstance(request.get("t_s"), (int, float)):
                        t_us = round(float(request["t_s"]) * 1e6)
                    if not isinstance(t_us, int) or isinstance(t_us, bool):
                        raise ValueError("run_until needs t_s (number) or t_us (integer)")
                    target = self.run_until(t_us)
                if not self.wait_steps(target, timeout_s):
                    raise TimeoutError(f"simulation did not reach step {target} in {timeout_s} s")
            elif op == "mode":
                names = [k.value for k in ClockKind]
                if request.get("mode") not in names:
                    raise ValueError(f"mode must be one of {names}")
                kind = ClockKind(request["mode"])
                factor = request.get("speed_factor")
                self.set_mode(kind, None if factor is None else float(factor))
            else:
                raise ValueError(f"unknown op {op!r}; ops: status, pause, resume, step, "
                                 "run_until, mode")
        except (ValueError, TypeError, TimeoutError) as exc:
            return {"ok": False, "error": str(exc), **self.status()}
        return {"ok": True, **self.status()}
