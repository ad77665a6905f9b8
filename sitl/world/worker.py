"""A `sitl run` process as a worker of a world: it joins (gets its vehicle ids and the world
clock), then steps its Simulation when the coordinator says so and reports when done.

Step requests are parsed by sitl.world.protocol (t_us = (seq + 1) x the world's step, a
whole number of control periods) and, in a lockstep world once the worker runs, must lie
within MAX_LEAD_US of the last one (the coordinator asks one step at a time): anything else
is refused and counted (`counters`, in the vehicles' channel report), never obeyed.
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Callable

import zenoh

from sitl.config.untrusted import Refused
from sitl.links.channels import ChannelCounters
from sitl.links.zenoh import keys
from sitl.links.zenoh.callbacks import guarded
from sitl.engine.clock_control import ClockControl
from sitl.engine.loop import Engine
from sitl.engine.simulation import Simulation
from sitl.world import protocol as pr
from sitl.world.protocol import Joined

JOIN_TIMEOUT_S = 5.0
MAX_LEAD_US = 1_000_000   # a step request this far beyond the last one is not the world's

__all__ = ["Joined", "WorkerClock", "join"]


def join(session: zenoh.Session, world: str, count: int,
         timeout_s: float = JOIN_TIMEOUT_S, worker: str | None = None) -> Joined:
    """Ask the coordinator for count vehicle ids (as worker, default a random id);
    ValueError when no coordinator answers."""
    wid = worker or uuid.uuid4().hex[:12]
    for reply in session.get(f"{keys.world(world, pr.JOIN)}?count={count};worker={wid}",
                             timeout=timeout_s):
        if reply.ok is not None:
            try:
                return pr.parse_joined(reply.ok.payload.to_bytes())
            except Refused as exc:
                raise ValueError(f"world {world!r} refused to join: {exc}") from None
    raise ValueError(f"no coordinator of world {world!r} answered within {timeout_s:g} s "
                     "(is `sitl world` running, and --connect its --listen endpoint?)")


class WorkerClock:
    """Lockstep on the world clock: the coordinator's step requests drive our ClockControl;
    the tick hook reports each reached step.  Handles the start time on the simulation thread
    (a joining worker starts at the world time of its first step)."""

    def __init__(self, session: zenoh.Session, world: str, joined: Joined,
                 clock: ClockControl, engine: Engine,
                 say: Callable[[str], None] | None = None) -> None:
        sim = engine.sim
        if sim.control_dt_us != joined.control_dt_us:
            raise ValueError(f"world control period is {joined.control_dt_us} us, this "
                             f"vehicle's is {sim.control_dt_us} us (set [run] control_rate)")
        self.world, self.worker = world, joined.worker
        self.clock, self.engine, self.sim, self.inbox = clock, engine, sim, engine.inbox
        self.control_dt_us = joined.control_dt_us
        self.step_us = joined.step_us
        self._started = False
        self._base = (0, 0)          # (world t_us, physics steps) when we started
        self._target_us = -1
        self._reported_us = -1
        self._seq = -1
        self.counters = ChannelCounters("world-steps")
        self._lockstep = joined.mode == "lockstep"   # each step at most a period ahead
        self._done = session.declare_publisher(pr.done_key(world, joined.worker),
                                               express=True)
        self._sub = session.declare_subscriber(keys.world(world, pr.STEP),
                                               guarded(self.counters, "world clock",
                                                       self._on_step))
        self._say = say
        self._events = None if say is None else session.declare_subscriber(
            keys.world(world, pr.EVENT), guarded(self.counters, "world events", self._on_event))
        # declared last: once the coordinator sees us, we already hear its steps
        self._token = session.liveliness().declare_token(keys.worker_alive(world,
                                                                           joined.worker))

    # --------------------------------------------------------------------- Zenoh thread
    def _on_step(self, sample: zenoh.Sample) -> None:
        self.counters.count("rx")
        try:
            step = pr.parse_step(sample.payload.to_bytes(), self.step_us)
            if self._lockstep and self._started and step.t_us > self._target_us + MAX_LEAD_US:
                raise Refused(f"step to {step.t_us} us: beyond {MAX_LEAD_US} us ahead")
        except Refused as exc:
            self.counters.refused(exc)
            return
        seq, t_us = step.seq, step.t_us
        if not self._started:   # the start time is set on the simulation thread
            self.inbox.put((self, (seq, t_us)))
            return
        self._seq = max(self._seq, seq)
        if t_us <= self._reported_us:   # a repeated request for a step we finished
            self._report(self._reported_us)
        elif t_us > self._target_us:
            self._target_us = t_us
            self.clock.allow_steps(self._steps_at(t_us))   # wakes the simulation thread

    def _on_event(self, sample: zenoh.Sample) -> None:
        """A world warning (a worker left) becomes a STATUSTEXT on our vehicles."""
        try:
            event = pr.parse_event(sample.payload.to_bytes())
        except Refused as exc:
            self.counters.refused(exc)
            return
        if event.severity == "WARNING" and self._say is not None:
            self._say(f"World: {event.text}")

    # ---------------------------------------------------------------- simulation thread
    name = "world clock"

    def handle(self, msg: tuple[int, int]) -> None:
        """The first step request: join at the world time that step starts from."""
        seq, t_us = msg
        sim = self.sim
        if not self._started:
            self.engine.start_at(max(0, t_us - self.step_us))
            self.clock.start(sim.t_us, sim.physics_steps)
            self._base = (sim.t_us, sim.physics_steps)
            self._started = True
        self._seq = max(self._seq, seq)
        if t_us > self._target_us:
            self._target_us = t_us
            self.clock.allow_steps(self._steps_at(t_us))

    def _steps_at(self, t_us: int) -> int:
        """The physics-step count at which this process reaches world time t_us."""
        t0, steps0 = self._base
        return steps0 + -(-(t_us - t0) // self.sim.physics_dt_us)

    def on_tick(self, sim: Simulation) -> None:
        """Tick hook (after the state publisher): report the step we were asked for."""
        if sim.t_us >= self._target_us > self._reported_us:
            self._report(sim.t_us)

    def _report(self, t_us: int) -> None:
        self._reported_us = t_us
        self._done.put(json.dumps({"seq": self._seq, "t_us": t_us}))

    def close(self) -> None:
        if self._events is not None:
            self._events.undeclare()
        self._token.undeclare()
        self._sub.undeclare()
        self._done.undeclare()
