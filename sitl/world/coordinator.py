"""The world coordinator (`sitl world`): an embedded Zenoh router, the world clock and the
membership of workers (from liveliness, so a killed worker is dropped when its session dies).

Lockstep: the clock advances one step (sync_periods control periods) only when every live
worker reported that step done; within a step each worker runs on its own.  Real time: the
clock is paced at speed_factor x wall time and nobody is waited for.
Every message from the bus is parsed by sitl.world.protocol first; refusals are answered (a
join) or dropped (a done report), counted, and reported as a world event at most every
REPORT_PERIOD_S ("Link world: rx ... bad ... ref ...").  The clock loop never dies: a step
that raised is counted, told once, and tried again.
"""

from __future__ import annotations

import json
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence

import zenoh

from sitl.config.untrusted import Refused
from sitl.engine.clock_control import ClockControl
from sitl.links.channels import REPORT_PERIOD_S, ChannelCounters
from sitl.links.zenoh import keys
from sitl.links.zenoh.callbacks import guarded
from sitl.links.zenoh.session import open_session
from sitl.world import DEFAULT_SYNC_PERIODS
from sitl.world import protocol as pr
from sitl.world.ids import VehicleIds

REPEAT_S = 0.5         # re-send a step request nobody answered (a worker joining right then)
WAIT_S = 0.05


class Coordinator:
    """Clock and membership of one world; `run()` blocks until `stop()`."""

    def __init__(self, world: str, listen: Sequence[str], *, lockstep: bool = True,
                 speed_factor: float = 1.0, control_dt_us: int = 4000,
                 sync_periods: int = DEFAULT_SYNC_PERIODS, connect: Sequence[str] = (),
                 say: Callable[[str], None] = print, wait_for: int = 1,
                 clock: ClockControl | None = None) -> None:
        self.world = keys.check_world_name(world)
        self.lockstep = lockstep
        self.speed_factor = speed_factor
        self.control_dt_us = control_dt_us
        if not 1 <= sync_periods <= pr.MAX_STEP_US // control_dt_us:
            raise ValueError(f"sync periods must be 1..{pr.MAX_STEP_US // control_dt_us} "
                             f"(a step of at most {pr.MAX_STEP_US} us), got {sync_periods}")
        self.step_us = sync_periods * control_dt_us
        self.say = say
        self.wait_for = wait_for   # workers to wait for before the first step
        # a sharded run's clock (free run, real time, or lockstep on its control channel):
        # each world step waits for every worker, then for the clock
        self.clock = clock
        self.t_us = 0
        self.seq = 0
        self.steps = 0   # control periods the world advanced
        self.members: dict[str, int] = {}        # worker -> world time it joined
        self.reached: dict[str, int] = {}        # worker -> last reported t_us
        self.ids = VehicleIds()                  # worker -> its vehicle instances
        self.counters = ChannelCounters("world")
        self._auto_worker = 0
        self._told = (0,) * 4
        self._last_report_s = 0.0
        self._loop_error_told = False
        self._joins = 0                          # bumped per join: re-send the pending step
        self._cv = threading.Condition()
        self._stop = threading.Event()
        self._stop_asked = False   # by a signal handler (stop_from_signal)
        self.session = open_session("router", listen, connect)
        s, w = self.session, self.world
        self._step_pub = s.declare_publisher(keys.world(w, pr.STEP), express=True)
        self._event_pub = s.declare_publisher(keys.world(w, pr.EVENT))
        c = self.counters
        self._decl = [
            s.declare_queryable(keys.world(w, pr.JOIN), guarded(c, "world join", self._on_join)),
            s.declare_queryable(keys.world(w, pr.INFO), guarded(c, "world info", self._on_info)),
            s.declare_subscriber(pr.done_key(w, "*"), guarded(c, "world done", self._on_done)),
            s.liveliness().declare_subscriber(keys.worker_alive(w, "*"),
                                              guarded(c, "world members", self._on_alive),
                                              history=True),
        ]

    def assign(self, worker: str, first: int, count: int) -> None:
        """Set aside instances first.. for a worker that will join under this id (Refused
        when they are not free)."""
        with self._cv:
            self.ids.assign(pr.worker_id(worker), first, count)

    # --------------------------------------------------------------------- Zenoh threads
    def _on_join(self, query: zenoh.Query) -> None:
        self.counters.count("rx")
        params = query.parameters
        try:
            req = pr.parse_join(params.get("count"), params.get("worker"))
            with self._cv:
                wid = req.worker
                if wid is None:
                    wid, self._auto_worker = f"w{self._auto_worker}", self._auto_worker + 1
                first = self.ids.assigned(wid, req.count)   # set aside by assign()
                if first is None:
                    first = self.ids.reserve(wid, req.count)   # never reused once flown
                t_us = self.t_us
        except Refused as exc:
            self.counters.refused(exc)
            query.reply(query.key_expr, json.dumps({"error": str(exc)}))
            return
        query.reply(query.key_expr, json.dumps({
            "worker": wid, "instance": first, "t_us": t_us, "control_dt_us": self.control_dt_us,
            "step_us": self.step_us, "mode": "lockstep" if self.lockstep else "real_time"}))

    def _on_info(self, query: zenoh.Query) -> None:
        self.counters.count("rx")
        with self._cv:
            body = {"world": self.world, "t_us": self.t_us, "steps": self.steps,
                    "mode": "lockstep" if self.lockstep else "real_time",
                    "control_dt_us": self.control_dt_us, "step_us": self.step_us,
                    "workers": {w: {"vehicles": list(self.ids.of(w) or (0, 0)),
                                    "t_us": self.reached.get(w)} for w in self.members},
                    "inputs": {self.counters.name: self.counters.snapshot()}}
        query.reply(query.key_expr, json.dumps(body))

    def _on_done(self, sample: zenoh.Sample) -> None:
        """A worker reached a step: heard only from a member, and never beyond the step asked
        for (a worker ahead of it is done with it, no more)."""
        self.counters.count("rx")
        wid = str(sample.key_expr).rsplit("/", 1)[-1]
        try:
            t_us = pr.parse_done(sample.payload.to_bytes(), self.control_dt_us).t_us
            with self._cv:
                if wid not in self.members:
                    raise Refused(f"{wid[:32]!r} is not a worker of this world")
                t_us = min(t_us, self.t_us + self.step_us)
                self.reached[wid] = max(t_us, self.reached.get(wid, -1))
                self._cv.notify_all()
        except Refused as exc:
            self.counters.refused(exc)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        wid = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._cv:
            if sample.kind == zenoh.SampleKind.PUT:
                self.ids.confirm(wid)
            first, n = self.ids.of(wid) or (0, 0)
            ids = f"vehicles {first}..{first + n - 1}" if n else "no vehicles"
            if sample.kind == zenoh.SampleKind.PUT:
                self.members[wid] = self.t_us
                self._joins += 1
                text, severity = f"worker {wid} joined ({ids})", "INFO"
            else:
                self.members.pop(wid, None)
                self.reached.pop(wid, None)
                text, severity = f"worker {wid} left ({ids}); the world goes on with " \
                                 f"{len(self.members)} worker(s)", "WARNING"
            t_us = self.t_us
            self._cv.notify_all()
        self.event(text, severity, t_us)

    def event(self, text: str, severity: str = "INFO", t_us: int | None = None) -> None:
        """Tell the world (and our stdout) something: the STATUSTEXT of the bus."""
        t = self.t_us if t_us is None else t_us
        self._event_pub.put(json.dumps({"t_us": t, "severity": severity, "text": text}))
        self.say(f"sitl world {self.world}: [{t * 1e-6:9.3f} s] {text}")

    # ----------------------------------------------------------------------- the clock
    def _publish_step(self, target_us: int) -> None:
        self._step_pub.put(json.dumps({"seq": self.seq, "t_us": target_us}))

    def run(self, duration_s: float | None = None) -> None:
        """Advance the world clock until stop() (or duration_s of world time)."""
        end_us = None if duration_s is None else int(round(duration_s * 1e6))
        with self._cv:   # (a sharded run's workers all fly from t = 0)
            while len(self.members) < self.wait_for and not self._stopping():
                self._cv.wait(WAIT_S)
        wall0, t0 = time.perf_counter(), self.t_us
        if self.clock is not None:
            self.clock.start(self.t_us, self.t_us // self.clock.physics_dt_us)
        while not self._stopping() and (end_us is None or self.t_us < end_us):
            try:
                self._advance(wall0, t0)
                self._report_counters()
            except Exception as exc:  # noqa: BLE001 - the world clock must go on
                self.counters.count("err")
                if not self._loop_error_told:
                    self._loop_error_told = True
                    print("sitl world: internal error in the clock loop (counted; the "
                          "clock goes on):", file=sys.stderr)
                    traceback.print_exception(exc, file=sys.stderr)
                self._stop.wait(WAIT_S)

    def _advance(self, wall0: float, t0: int) -> None:
        """One world step: wait for the workers (lockstep) or the wall clock (real time)."""
        target = self.t_us + self.step_us
        clock = self.clock
        # a clock's lockstep asks physics steps: a whole world step is taken for any of them,
        # so a request ends on the next step boundary
        if clock is not None and clock.allowance() == 0:
            clock.idle()
            return
        if clock is not None or self.lockstep:
            if not self._lockstep_step(target):
                return
        else:
            wait = wall0 + (target - t0) * 1e-6 / self.speed_factor - time.perf_counter()
            if wait > 0:
                self._stop.wait(wait)
            self._publish_step(target)
        with self._cv:
            self.t_us = target
            self.seq += 1
            self.steps += self.step_us // self.control_dt_us
        if clock is not None:   # (paces a real-time clock; answers the channel's waiters)
            clock.advanced(target, target // clock.physics_dt_us)

    def _report_counters(self) -> None:
        """A world event with the input counters when they changed (rate-limited)."""
        now = time.monotonic()
        if now - self._last_report_s < REPORT_PERIOD_S:
            return
        self._last_report_s = now
        c = self.counters.snapshot()
        refused = (c["bad"], c["ref"], c["drop"], c["err"])
        if refused != self._told:
            self._told = refused
            self.event(self.counters.line(), "NOTICE")

    def _lockstep_step(self, target: int) -> bool:
        """One lockstep step: True once every live worker is at target (False: no workers)."""
        with self._cv:
            if not self.members:
                self._cv.wait(WAIT_S)
                return False
        self._publish_step(target)
        sent = time.monotonic()
        with self._cv:
            joins = self._joins
            while not self._stopping():
                if not self.members:
                    return False
                if all(self.reached.get(w, -1) >= target for w in self.members):
                    return True
                self._cv.wait(WAIT_S)
                if time.monotonic() - sent > REPEAT_S or joins != self._joins:
                    joins = self._joins
                    self._cv.release()
                    try:
                        self._publish_step(target)
                    finally:
                        self._cv.acquire()
                    sent = time.monotonic()
        return False

    def _stopping(self) -> bool:
        return self._stop_asked or self._stop.is_set()

    def stop_from_signal(self, *_: object) -> None:
        """A SIGINT/SIGTERM handler: stop without taking a lock (a handler may run inside
        the ``_stop.set()`` of an earlier signal, on this thread: taking that lock again would
        wait forever); the clock's loops see the flag within WAIT_S."""
        self._stop_asked = True

    def stop(self) -> None:
        self._stop.set()
        with self._cv:
            self._cv.notify_all()

    def close(self) -> None:
        for d in self._decl:
            d.undeclare()
        self.session.close()
