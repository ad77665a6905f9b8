"""Who decides how far the simulation may run: real time x speed factor, free run, or lockstep.

The simulation thread asks `allowance()` before each chunk of physics steps and reports with
`advanced()`; controllers on other threads (the UDP control channel, tests, later a Zenoh world)
call pause/resume/step/run_until/set_speed.  The same requests, as JSON objects, are checked
by `parse_request` into a typed `ClockRequest` (explicit ranges, a reason for every refusal)
and carried out by `begin()` (or `handle()`, which waits), so every transport speaks one
protocol.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sitl.config.untrusted import Fields, JsonLimits, Refused, shown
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

    @property
    def unpaced(self) -> bool:
        """Does the simulation run as fast as the CPU allows, not paced by the wall clock
        (free run, or lockstep within the steps it was allowed; not paused)?"""
        return self._kind is not ClockKind.REAL_TIME and not self._paused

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
    def begin(self, req: ClockRequest) -> int | None:
        """Carry out a typed request without waiting; step/run_until return the physics-step
        count to wait for (see `reached`).  Refusals raise ValueError with the reason."""
        if req.op == "pause":
            self.pause()
        elif req.op == "resume":
            self.resume()
        elif req.op == "step":
            return self.step(req.n)
        elif req.op == "run_until":
            assert req.t_us is not None
            return self.run_until(req.t_us)
        elif req.op == "mode":
            assert req.mode is not None
            self.set_mode(req.mode, req.speed_factor)
        return None

    def reached(self, physics_steps: int) -> bool:
        """Has the simulation done physics_steps steps?"""
        with self._cv:
            return self._steps >= physics_steps

    def handle(self, request: Any, timeout_s: float = 60.0) -> dict[str, Any]:
        """Carry out one request as a dict ({"op": ...}, checked by `parse_request`); the reply
        has "ok" (and "error" when refused) and the clock status.  Blocks until step/run_until
        got there (in-process callers; the UDP server waits without blocking)."""
        try:
            target = self.begin(parse_request(request))
            if target is not None and not self.wait_steps(target, timeout_s):
                raise TimeoutError(f"simulation did not reach step {target} in {timeout_s} s")
        except (ValueError, TimeoutError) as exc:   # Refused is a ValueError
            return {"ok": False, "error": str(exc), **self.status()}
        return {"ok": True, **self.status()}


OPS: dict[str, tuple[str, ...]] = {"status": (), "pause": (), "resume": (), "step": ("n",),
                                   "run_until": ("t_s", "t_us"),
                                   "mode": ("mode", "speed_factor")}
MAX_STEPS_PER_REQUEST = 10**9        # 11.6 days at 1 kHz physics
MAX_T_US = 2**53                     # 285 years of sim time
MIN_SPEED_FACTOR = 0.01              # slower would stall a stop request in one paced sleep
MAX_SPEED_FACTOR = 1e6
REQUEST_LIMITS = JsonLimits(max_bytes=4096, max_depth=2)


@dataclass(frozen=True)
class ClockRequest:
    """One clock request with typed, range-checked fields."""

    op: str                          # a key of OPS
    n: int = 1                       # step: physics steps
    t_us: int | None = None          # run_until: sim time
    mode: ClockKind | None = None    # mode
    speed_factor: float | None = None


def parse_request(obj: Any, transport_keys: tuple[str, ...] = ("id",)) -> ClockRequest:
    """A ClockRequest from a decoded JSON object, or Refused naming the field and its range.

    ops: status, pause, resume, step {n}, run_until {t_s | t_us}, mode {mode, speed_factor};
    transport_keys (the reply's "id") are allowed beside an op's own keys."""
    f = Fields(obj, "a request")
    op = obj.get("op")
    if not isinstance(op, str) or op not in OPS:
        raise Refused(f"unknown op {shown(op)}; ops: {', '.join(OPS)}")
    f.only(("op", *OPS[op], *transport_keys))
    if op == "step":
        return ClockRequest(op, n=f.integer("n", 0, MAX_STEPS_PER_REQUEST, default=1))
    if op == "run_until":
        if f.has("t_s") == f.has("t_us"):
            raise Refused("run_until needs t_s (number) or t_us (integer), one of them")
        t_s = f.number("t_s", 0.0, MAX_T_US * 1e-6, default=None, unit="s")
        t_us = round(t_s * 1e6) if t_s is not None else f.integer("t_us", 0, MAX_T_US)
        return ClockRequest(op, t_us=t_us)
    if op == "mode":
        names = [k.value for k in ClockKind]
        mode = f.text("mode", max_chars=16, choices=names)
        factor = f.number("speed_factor", MIN_SPEED_FACTOR, MAX_SPEED_FACTOR, default=None)
        return ClockRequest(op, mode=ClockKind(mode), speed_factor=factor)
    return ClockRequest(op)
