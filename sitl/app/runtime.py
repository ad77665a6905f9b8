"""Run an Engine with live links: the engine on one thread, the network on another.

The network thread only parses and queues (and keeps a 1 Hz wall-clock heartbeat floor); the
simulation thread drains the queue at every control period, acts, and sends the due streams.
Neither ever waits for the other.  The clock (real time, free run, lockstep) decides how far
the engine may advance at any moment; the engine decides the order of everything inside.
"""

from __future__ import annotations

import selectors
import threading
import time

from sitl.autopilot.notices import Reader
from sitl.engine.clock_control import UNLIMITED, ClockControl
from sitl.engine.loop import Engine, HookOrder, TickHook
from sitl.engine.simulation import Simulation, StepHook
from sitl.links.channels import Announcer, ChannelReport
from sitl.links.mavlink.tick_payloads import SimulationColumns
from sitl.links.mavlink.link import MavlinkLink
from sitl.links.mavlink.stream_table import StreamTable, table_eligible
from sitl.links.supervisor import Supervisor

SELECT_TIMEOUT_S = 0.05
# free run (and lockstep, within the steps it was allowed): a link's pending packets go out
# once the oldest is this old (wall time), so at 100x one datagram carries ~25 control
# periods' telemetry instead of one (each sendto costs the sender ~3-19 us on loopback); on a
# paced clock they go every control period, and all of them whenever the clock waits.  A swarm
# holds longer, HOLD_PER_LINK_S per link (up to MAX_HOLD_S): its flush round of one sendto
# per link is what it shortens (100 vehicles: 4 ms, 1.3-1.5x the simulation rate of 1 ms)
HOLD_S = 0.001
HOLD_PER_LINK_S = 0.00002
MAX_HOLD_S = 0.01


def _once(sim: Simulation, i: int):
    """A function returning vehicle i's snapshot, taken on the first call."""
    cache: list = []

    def snapshot():
        if not cache:
            cache.append(sim.snapshot(i))
        return cache[0]
    return snapshot


class Runtime:
    """Owns the threads around one Engine and its MAVLink links."""

    def __init__(self, engine: Engine, links: list[MavlinkLink], clock: ClockControl, *,
                 instances: list[int], end_us: int | None = None) -> None:
        self.engine = engine
        self.sim = engine.sim
        self.links = links
        self.clock = clock
        self.inbox = engine.inbox
        self.instances = instances
        self.end_us = end_us
        self.stop_event = threading.Event()
        self._stop_asked = False   # by a signal handler (see stop_from_signal)
        self.world = None   # other vehicles' states (a Zenoh world), when there is one
        self.logs: list = []   # flight logs closed with the links (anything with close())
        self._by_vehicle: dict[int, list[tuple[MavlinkLink, Reader]]] = {}
        for link in links:   # each link reads its vehicle's notices for itself
            self._by_vehicle.setdefault(link.vehicle, []).append(
                (link, engine.ports[link.vehicle].notices()))
        # a swarm's high-rate payloads, every vehicle's at once (one context per vehicle)
        self._columns = SimulationColumns(self.sim, {link.vehicle: link.ctx for link in links})
        if links:
            self._columns.warm_up()
        # the batched streams of the links that allow it: one kernel call per tick for all
        fast = [link for link in links if table_eligible(link)]
        self._table = StreamTable(fast, self._columns, self.sim.snapshot) if fast else None
        self._tabled = frozenset(link.vehicle for link in fast)
        self._hold_s = min(MAX_HOLD_S, max(HOLD_S, len(links) * HOLD_PER_LINK_S))
        engine.add_tick_hook(self._publish, HookOrder.LINKS)
        # server threads (network, control port) are supervised: one that dies is restarted
        # and says so on every vehicle; every other input channel reports its counters
        self.announcer = Announcer(self.inbox, engine.ports)
        self.supervisor = Supervisor(self.announcer.say)
        self.channels = ChannelReport(engine.ports)
        engine.add_tick_hook(self.channels, HookOrder.LINKS)

    def heard(self, k: int) -> bool:
        """Has any client spoken to vehicle k over one of its links yet?"""
        return any(link.ctx.rx_total for link, _ in self._by_vehicle.get(k, ()))

    def add_step_hook(self, hook: StepHook) -> None:
        self.engine.add_step_hook(hook)

    def add_tick_hook(self, hook: TickHook, order: HookOrder) -> None:
        self.engine.add_tick_hook(hook, order)

    # --------------------------------------------------------------------- network thread
    def _network_loop(self) -> None:
        sel = selectors.DefaultSelector()
        try:
            for link in self.links:
                for sock in link.endpoint.sockets():
                    if sock.fileno() >= 0:
                        sel.register(sock, selectors.EVENT_READ, link)
            self._serve_network(sel)
        finally:
            sel.close()

    def _serve_network(self, sel: selectors.BaseSelector) -> None:
        while not self.stop_event.is_set():
            try:
                events = sel.select(SELECT_TIMEOUT_S)
            except OSError:
                events = []
            for key, _ in events:
                link: MavlinkLink = key.data
                try:
                    for data, peer in link.endpoint.read(key.fileobj):
                        link.receive(data, peer)
                except Exception:  # never let a peer kill the network thread
                    link.stats["rx_bad"] += 1
                new = getattr(link.endpoint, "new_sockets", None)
                while new:
                    sock = new.pop()
                    sel.register(sock, selectors.EVENT_READ, link)
            for sock in list(sel.get_map().values()):
                if sock.fileobj.fileno() < 0:
                    sel.unregister(sock.fileobj)
            for link in self.links:
                link.heartbeat_floor()

    # ------------------------------------------------------------------ simulation thread
    def _publish(self, sim: Simulation) -> None:
        """Tick hook: every link sends what is due, runs its services' timers and tells the
        vehicle's new notices and mission events."""
        t_us = sim.t_us
        tick = self._columns.tick()
        tabled = self._tabled
        if self._table is not None:
            self._table.emit(t_us, tick)
        for i, links in self._by_vehicle.items():
            snapshot = None   # the vehicle's snapshot of this tick, taken once if needed
            built: dict = {}   # this tick's messages, shared by the vehicle's links
            # (the table sends the batched streams: a change of what the HEARTBEAT tells is
            # looked for every tick, once per vehicle)
            state = tick.state(i) if i in tabled else None   # (shared with send_due)
            for link, reader in links:
                due = link.due(t_us, state)
                if due or link.tick_hooks or reader.waiting:
                    if snapshot is None:
                        snapshot = _once(sim, i)
                    if due:
                        link.on_tick(t_us, snapshot, built, tick)
                    for hook in link.tick_hooks:
                        hook(t_us, snapshot)
                    if reader.waiting:
                        link.notify(reader.take(), snapshot)
        self._flush(self.clock.unpaced)

    def _flush(self, hold: bool = False) -> None:
        """Send every link's pending packets; with `hold`, only those pending for the
        runtime's hold time (free run: HOLD_S, longer for a swarm)."""
        now = time.monotonic() if hold else 0.0
        hold_s = self._hold_s
        for link in self.links:
            if link.pending and (not hold or now - link.pending_since_s >= hold_s):
                link.flush()

    def run(self) -> None:
        """Run until stop() or end_us (blocks the calling thread, which becomes the simulation
        thread)."""
        engine, sim, clock = self.engine, self.sim, self.clock
        self.supervisor.spawn("network", self._network_loop, self.stop_event)
        for link in self.links:  # heartbeats and streams from the first moment
            link.on_tick(sim.t_us, lambda i=link.vehicle: sim.snapshot(i))
            if link.last_snapshot is not None:
                link.send_heartbeat(link.last_snapshot)
        if self._table is not None:
            self._table.emit(sim.t_us, self._columns.tick())
        clock.start(sim.t_us, sim.physics_steps)
        while not self.stop_event.is_set():
            if self._stop_asked:
                self.stop_event.set()
                break
            engine.drain_inbox()  # also while paused: commands are answered, links stay alive
            allowed = clock.allowance()
            if allowed == 0:
                self._flush()   # nothing waits in a buffer while the clock stands still
                clock.idle()
                continue
            limit = None if allowed == UNLIMITED else allowed
            if self.end_us is not None:
                left = -(-(self.end_us - sim.t_us) // sim.physics_dt_us)
                limit = left if limit is None else min(limit, left)
            engine.advance(limit)
            clock.advanced(sim.t_us, sim.physics_steps)
            if self.end_us is not None and sim.t_us >= self.end_us:
                self.stop_event.set()
        self._flush()
        deadline = time.monotonic() + 1.0
        while self.supervisor.alive("network") and time.monotonic() < deadline:
            time.sleep(0.01)
        self.supervisor.close()

    def stop(self) -> None:
        self.stop_event.set()

    def stop_from_signal(self, *_: object) -> None:
        """A SIGINT/SIGTERM handler: stop without taking a lock.  A handler runs on the main
        thread (the simulation thread) between two bytecodes, possibly inside
        ``stop_event.set()`` of an earlier signal; taking that lock again would wait forever
        (a sharded run's worker gets SIGTERM once per thread of its dying parent).  The run
        loop sees the flag within a control period or an idle wait."""
        self._stop_asked = True

    def close(self) -> None:
        for link in self.links:
            link.endpoint.close()
            if link.tlog is not None:
                link.tlog.close()
        for log in self.logs:
            log.close()
