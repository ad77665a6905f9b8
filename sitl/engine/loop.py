"""The one driver of the simulation: the order of a control period, for every way of running it.

One control period, always in this order:
    drain the inbox (typed handlers) -> apply the timeline (at the period's start) -> step
    sensors, estimator, autopilot, control and physics -> judge offboard streams -> run the
    tick hooks in their declared order (links publish, Zenoh, logs, world clock, pacing).
`sitl run` (through its clock), `sitl simulate`, the Python API, the pytest plugin's vehicles
and the world workers all advance time with `Engine.advance`; nothing else steps physics.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable, Sequence
from enum import IntEnum
from queue import SimpleQueue
from typing import Any, Protocol

from sitl.autopilot.modes import Severity
from sitl.autopilot.plan_file import PlanFile, read_plan
from sitl.config.loader import Scenario
from sitl.engine.port import VehiclePort
from sitl.engine.simulation import Simulation, StepHook
from sitl.engine.timeline import T_EPS_S, Timeline

TickHook = Callable[[Simulation], None]


class HookOrder(IntEnum):
    """When a tick hook runs within the end of a control period (lower first)."""

    LINKS = 10     # MAVLink streams, notices, mission protocol timers
    BUS = 20       # Zenoh state and status samples
    LOGS = 30      # log-failure alarms
    CONSOLE = 40   # the console's lines
    WORLD = 50     # a world worker reports the period done (after everything is published)
    PACE = 60      # pacer and progress (last: they may sleep)


class InboxHandler(Protocol):
    """Whoever queues items on the engine's inbox handles them on the simulation thread."""

    name: str

    def handle(self, item: Any) -> None: ...


class Engine:
    """A Simulation, its timeline and one VehiclePort per vehicle, advanced in one order."""

    def __init__(self, sim: Simulation, timeline: Timeline | None = None) -> None:
        self.sim = sim
        self.timeline = timeline if timeline is not None else Timeline((), (), range(sim.n))
        self.ports = [VehiclePort(self, i) for i in range(sim.n)]
        self.inbox: SimpleQueue[tuple[InboxHandler, Any]] = SimpleQueue()
        self.handler_errors: dict[str, int] = {}
        self._step_hooks: list[StepHook] = []
        self._tick_hooks: list[tuple[int, int, TickHook]] = []
        self._step_hook: StepHook | None = None

    @classmethod
    def of(cls, sim: Simulation, scenario: Scenario | None,
           instances: Sequence[int]) -> "Engine":
        """An engine flying the scenario's timeline ([[setpoints]], [[disturbances]],
        [[faults]], [wind]) on vehicles numbered by `instances`."""
        if scenario is None:
            return cls(sim, Timeline((), (), instances))
        cfg = scenario.config
        # the scenario's plan file is read whole (a bad one: ConfigError) before any is applied
        plan = read_plan(scenario.path.parent / cfg.mission) if cfg.mission else None
        engine = cls(sim, Timeline(cfg.setpoints, cfg.disturbances, instances, cfg.faults,
                                   cfg.wind, cfg.seed))
        if plan is not None:
            engine.load_plan(plan)
        return engine

    def load_plan(self, plan: PlanFile) -> None:
        """Give every vehicle the mission, geofence and rally points of a .plan file."""
        for port in self.ports:
            port.load_plan(plan)

    # ------------------------------------------------------------------------------ hooks
    def add_step_hook(self, hook: StepHook) -> None:
        """Run hook(sim) after every physics step (per-step logs)."""
        self._step_hooks.append(hook)
        hooks = tuple(self._step_hooks)
        if len(hooks) == 1:
            self._step_hook = hooks[0]
        else:
            def run_all(sim: Simulation) -> None:
                for h in hooks:
                    h(sim)
            self._step_hook = run_all

    def add_tick_hook(self, hook: TickHook, order: HookOrder) -> None:
        """Run hook(sim) at the end of every control period, in `order` (then as added)."""
        self._tick_hooks.append((int(order), len(self._tick_hooks), hook))
        self._tick_hooks.sort(key=lambda h: h[:2])

    # ------------------------------------------------------------------------------ inbox
    def drain_inbox(self) -> None:
        """Hand every queued item to its handler; a handler that raises is counted and
        reported once, and the flight goes on."""
        inbox = self.inbox
        while not inbox.empty():   # (one consumer: not empty means get_nowait has an item)
            handler, item = inbox.get_nowait()
            try:
                handler.handle(item)
            except Exception as exc:  # a bad message must never stop the flight
                self._handler_failed(handler, exc)

    def _handler_failed(self, handler: InboxHandler, exc: Exception) -> None:
        name = getattr(handler, "name", type(handler).__name__)
        count = self.handler_errors.get(name, 0) + 1
        self.handler_errors[name] = count
        stats = getattr(handler, "stats", None)
        if isinstance(stats, dict):
            stats["handler_errors"] = stats.get("handler_errors", 0) + 1
        if count == 1:   # once per handler: the counters say how often since
            print(f"sitl: internal error in {name} (message dropped, counted; the flight "
                  "goes on):", file=sys.stderr)
            traceback.print_exception(exc, file=sys.stderr)
            for port in self.ports:
                port.notify(f"Handler error: {name}: {type(exc).__name__}"[:50],
                            Severity.CRITICAL)

    # ----------------------------------------------------------------------------- time
    def start_at(self, t_us: int) -> None:
        """Set the clock before the first step (a world worker joins at the world's time)."""
        if self.sim.physics_steps:
            raise RuntimeError("start_at: the simulation has already stepped")
        self.sim.t_us = t_us

    def advance(self, limit: int | None = None) -> int:
        """Advance to the end of the current control period, or `limit` physics steps if
        fewer; returns the steps done.  The timeline applies at a period's start, the
        offboard streams are judged and the tick hooks run at its end."""
        sim = self.sim
        phase = sim.phase
        if phase == 0 and self.timeline.due_s <= sim.t_us * 1e-6 + T_EPS_S:
            self.timeline.apply(sim, self.ports)
        n = sim.control_div - phase
        if limit is not None:
            n = min(n, limit)
        if n <= 0:
            return 0
        sim.step(n, self._step_hook)
        if sim.phase == 0:
            for port in self.ports:
                if port.offboard_watches or port.manual_watches:   # (only with a stream)
                    port.judge_offboard()
            for _, _, hook in self._tick_hooks:
                hook(sim)
        return n

    def step(self, n: int) -> None:
        """Advance exactly n physics steps (inbox drained before each period's part)."""
        inbox = self.inbox
        while n > 0:
            if not inbox.empty():
                self.drain_inbox()
            n -= self.advance(n)

    def run_until(self, t_us: int) -> None:
        """Advance until sim time reaches t_us (the last step may end past it)."""
        sim, inbox = self.sim, self.inbox
        while sim.t_us < t_us:
            if not inbox.empty():   # (a free-running flight: no call per period for nothing)
                self.drain_inbox()
            self.advance(-(-(t_us - sim.t_us) // sim.physics_dt_us))
