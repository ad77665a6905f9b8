"""Run a Simulation with live links: the simulation loop on one thread, the network on another.

The network thread only parses and queues (and keeps a 1 Hz wall-clock heartbeat floor); the
simulation thread drains the queue at every control tick, acts, and sends the due streams.
Neither ever waits for the other.
"""

from __future__ import annotations

import selectors
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from queue import Empty, SimpleQueue

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.modes import Notice
from sitl.autopilot.notices import MissionChanged, MissionReached

from sitl.config.schema import DisturbanceConfig, FaultConfig, SetpointConfig, WindConfig
from sitl.links.mavlink.link import MavlinkLink
from sitl.links.mavlink.messages import mission_current
from sitl.engine.clock_control import UNLIMITED, ClockControl
from sitl.engine.simulation import Simulation, StepHook
from sitl.engine.timeline import Timeline

SELECT_TIMEOUT_S = 0.05


class Runtime:
    """Owns the threads around one Simulation and its MAVLink links."""

    def __init__(self, sim: Simulation, links: list[MavlinkLink], clock: ClockControl,
                 inbox: SimpleQueue, *, instances: Sequence[int] | None = None,
                 timeline: Sequence[SetpointConfig] = (),
                 disturbances: Sequence[DisturbanceConfig] = (),
                 end_us: int | None = None, faults: Sequence[FaultConfig] = (),
                 wind: WindConfig | None = None, seed: int = 0) -> None:
        self.sim = sim
        self.links = links
        self.clock = clock
        self.inbox = inbox
        self.instances = list(instances) if instances is not None else list(range(sim.n))
        self.timeline = Timeline(timeline, disturbances, self.instances, faults, wind, seed)
        self.end_us = end_us
        self.step_hooks: list[StepHook] = []      # per physics step (ground-truth log)
        self.tick_hooks: list[Callable[[Simulation], None]] = []   # per control period
        self.stop_event = threading.Event()
        self.handler_errors = 0
        self._by_vehicle: dict[int, list[MavlinkLink]] = {}
        for link in links:
            self._by_vehicle.setdefault(link.vehicle, []).append(link)
        # each link reads its vehicle's notices and mission events for itself
        self._readers = {id(link): sim.outboxes[link.vehicle].reader() for link in links}
        self._net = threading.Thread(target=self._network_loop, name="sitl-network", daemon=True)

    # --------------------------------------------------------------------- network thread
    def _network_loop(self) -> None:
        sel = selectors.DefaultSelector()
        for link in self.links:
            for sock in link.endpoint.sockets():
                sel.register(sock, selectors.EVENT_READ, link)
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
        sel.close()

    # ------------------------------------------------------------------ simulation thread
    def _drain_inbox(self) -> None:
        while True:
            try:
                link, msg = self.inbox.get_nowait()
            except Empty:
                return
            try:
                link.handle(msg, self.sim)
            except Exception:  # a bad message must never stop the flight
                self.handler_errors += 1
                link.stats["handler_errors"] += 1
                if self.handler_errors <= 3:
                    traceback.print_exc(file=sys.stderr)

    def _publish(self) -> None:
        sim = self.sim
        t_us = sim.t_us
        for i, links in self._by_vehicle.items():
            ap = sim.autopilots[i]
            alive, start_ok = False, False
            for link in links:  # offboard liveness, judged on the clients' wall clock
                if link.offboard.active:
                    a, s = link.offboard.state(ap.params["COM_OF_LOSS_T"])
                    alive, start_ok = alive or a, start_ok or s
            ap.set_offboard_signal(alive, start_ok)
            cache: list = []

            def snapshot(i: int = i, cache: list = cache):
                if not cache:
                    cache.append(sim.snapshot(i))
                return cache[0]

            built: dict = {}   # this tick's messages, shared by the vehicle's links
            for link in links:
                if link.due(t_us):
                    link.on_tick(t_us, snapshot, built)
                if link.missions.busy:
                    link.missions.tick()
            for link in links:
                reader = self._readers[id(link)]
                if reader:
                    self._notify(link, reader.take(), snapshot)

    @staticmethod
    def _notify(link: MavlinkLink, events: list, snapshot: Callable) -> None:
        """STATUSTEXTs, mission items reached and one MISSION_CURRENT, to one link."""
        reached = [e.seq for e in events if isinstance(e, MissionReached)]
        for e in events:
            if isinstance(e, Notice):
                link.statustext(e)
        for seq in reached:
            link.send(mav.MAVLink_mission_item_reached_message(seq))
        if reached or any(isinstance(e, MissionChanged) for e in events):
            link.send(mission_current(snapshot(), link.ctx))

    def run(self) -> None:
        """Run until stop() or end_us (blocks the calling thread, which becomes the simulation
        thread).  The clock decides how far the simulation may advance at any moment."""
        sim, clock = self.sim, self.clock
        self._net.start()
        for link in self.links:  # heartbeats and streams from the first moment
            link.on_tick(sim.t_us, lambda i=link.vehicle: sim.snapshot(i))
            if link.last_snapshot is not None:
                link.send_heartbeat(link.last_snapshot)
        clock.start(sim.t_us, sim.physics_steps)
        hook = self._step_hook() if self.step_hooks else None
        while not self.stop_event.is_set():
            self._drain_inbox()  # also while paused: commands are answered, links stay alive
            allowed = clock.allowance()
            if allowed == 0:
                clock.idle()
                continue
            if sim.phase == 0:
                self.timeline.apply(sim)
            n = sim.control_div - sim.phase
            if self.end_us is not None:
                n = min(n, -(-(self.end_us - sim.t_us) // sim.physics_dt_us))
            if allowed != UNLIMITED:
                n = min(n, allowed)
            sim.step(n, hook)
            if sim.phase == 0:
                self._publish()
                for tick_hook in self.tick_hooks:
                    tick_hook(sim)
            clock.advanced(sim.t_us, sim.physics_steps)
            if self.end_us is not None and sim.t_us >= self.end_us:
                self.stop_event.set()
        self._net.join(timeout=1.0)

    def _step_hook(self) -> StepHook:
        hooks = tuple(self.step_hooks)

        def run_all(sim: Simulation) -> None:
            for h in hooks:
                h(sim)
        return run_all

    def stop(self) -> None:
        self.stop_event.set()

    def close(self) -> None:
        for link in self.links:
            link.endpoint.close()
            if link.tlog is not None:
                link.tlog.close()
