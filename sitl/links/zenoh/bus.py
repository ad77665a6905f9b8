"""A process's vehicles on the Zenoh world bus: state and status out, commands in, `get`
answers for params and info, and a view of every other vehicle's state in the world.

Every callback runs on a Zenoh thread behind `guarded`: an exception is counted (the
channel's `err`), told once on stderr, a query still gets an error reply, and Zenoh never
sees it.  Commands are parsed there (sitl.links.zenoh.commands), queries' parameters too.
"""

from __future__ import annotations

import json
import re
import threading
from collections.abc import Sequence

import zenoh

from sitl.autopilot.modes import Notice
from sitl.autopilot.notices import Event, MissionChanged, MissionReached
from sitl.engine.loop import Engine, HookOrder
from sitl.links.channels import ChannelCounters
from sitl.links.zenoh import codec, keys
from sitl.links.zenoh.callbacks import guarded
from sitl.links.zenoh.commands import CommandHandler
from sitl.links.zenoh.publisher import StatePublisher


PARAM_NAME = re.compile(r"[A-Z0-9_]{1,16}")   # PX4 parameter ids: at most 16 characters


# states Zenoh holds for the world view between two reads (the newest; older ones of the
# same vehicle would be overwritten anyway): one per vehicle of a 4 096-vehicle world, read
# each control tick
VIEW_SAMPLES = 4096


class WorldView:
    """The latest decoded state of every vehicle in the world (any process), by vehicle id.

    It subscribes on the first read of `states`: a worker that never looks does not have
    every other vehicle's states routed to it (in a world of workers that traffic cost more
    than their simulation).  Zenoh then queues the samples in a ring of the newest
    VIEW_SAMPLES, without a Python callback per sample (which would take the interpreter lock
    from the simulation thread once per sample); they are decoded when `states` is read and
    by `drain()`, a tick hook of the bus.  A payload that is not a state is counted
    (`rx_bad`) and dropped."""

    def __init__(self, session: zenoh.Session, world: str,
                 counters: ChannelCounters | None = None) -> None:
        self._session, self._key = session, keys.vehicle(world, "*", "state")
        self._states: dict[int, codec.State] = {}
        self.rx_bad = 0
        self._lock = threading.Lock()
        counters = counters if counters is not None else ChannelCounters("zenoh")
        self._take = guarded(counters, "zenoh states", self._on)
        self._sub: zenoh.Subscriber | None = None
        self._closed = False

    @property
    def states(self) -> dict[int, codec.State]:
        """Vehicle id -> its latest state heard since the first read (a dict; copy it to
        iterate safely)."""
        with self._lock:
            if self._sub is None and not self._closed:
                self._sub = self._session.declare_subscriber(
                    self._key, zenoh.handlers.RingChannel(VIEW_SAMPLES))
        self.drain()
        return self._states

    def drain(self, _sim: object = None) -> None:
        """Decode the samples Zenoh has queued (any thread; a tick hook of the bus)."""
        if self._sub is None:
            return
        with self._lock:
            if self._sub is None:
                return
            take, recv = self._take, self._sub.try_recv
            while (sample := recv()) is not None:
                take(sample)

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            st = codec.decode(sample.payload.to_bytes())
        except codec.DecodeError:
            self.rx_bad += 1
            return
        self._states[st.vehicle_id] = st

    def close(self) -> None:
        with self._lock:
            self._closed = True
            if self._sub is not None:
                self._sub.undeclare()
                self._sub = None


def notice_body(event: Event, t_us: int) -> dict:
    """The JSON of one outbox event on `vehicle/<id>/notice`."""
    if isinstance(event, Notice):
        return {"t_us": t_us, "severity": int(event.severity), "text": event.text}
    if isinstance(event, MissionReached):
        return {"t_us": t_us, "mission_reached": event.seq}
    return {"t_us": t_us, "mission_changed": True}   # (not published: MAVLink's trigger)


class VehicleBus:
    """Everything one process puts on the bus for its vehicles (sim index k <-> ids[k])."""

    def __init__(self, session: zenoh.Session, world: str, engine: Engine,
                 vehicle_ids: Sequence[int], rate_hz: float = 50.0, see_world: bool = True,
                 info: dict | None = None) -> None:
        self.session = session
        self.world = world
        self.engine = engine
        self.sim = sim = engine.sim
        self.ports = engine.ports
        self.ids = list(vehicle_ids)
        self._index = {v: k for k, v in enumerate(self.ids)}
        self.inbox = engine.inbox
        self.extra_info = info or {}
        self.states = StatePublisher(session, world, sim, self.ids, rate_hz, engine.ports)
        self._ack_pubs = [session.declare_publisher(keys.vehicle(world, v, "cmd/ack"))
                          for v in self.ids]
        # every notice and mission event of each vehicle, as its MAVLink links get them
        self._notice_pubs = [session.declare_publisher(keys.vehicle(world, v, "notice"))
                             for v in self.ids]
        self._notices = [port.notices() for port in self.ports]
        self.counters = ChannelCounters("zenoh")   # commands and queries
        self.inputs: list[ChannelCounters] = [self.counters]   # in `info`: every channel's
        self.commands = CommandHandler(engine.ports, self._ack, self.inbox, self.counters)
        self._lock = threading.Lock()
        c = self.counters
        self._decl = [
            session.declare_subscriber(keys.vehicle(world, "*", "cmd"),
                                       guarded(c, "zenoh commands", self._on_cmd)),
            session.declare_queryable(keys.vehicle(world, "*", "params"),
                                      guarded(c, "zenoh params", self._on_params)),
            session.declare_queryable(keys.vehicle(world, "*", "info"),
                                      guarded(c, "zenoh info", self._on_info)),
            session.declare_queryable(keys.vehicle(world, "*", "status"),
                                      guarded(c, "zenoh status", self._on_status)),
        ]
        self.world_view = WorldView(session, world, c) if see_world else None

    # ------------------------------------------------------------------ simulation thread
    def attach(self, publish_now: bool = True) -> None:
        """Hook into the engine: states published on sim time."""
        if self.states.needs_step_hook:
            self.engine.add_step_hook(self.states.on_step)
        else:
            self.engine.add_tick_hook(self.states.on_step, HookOrder.BUS)
        self.engine.add_tick_hook(self._publish_notices, HookOrder.BUS)
        if self.world_view is not None:
            self.engine.add_tick_hook(self.world_view.drain, HookOrder.BUS)
        if publish_now:   # the initial state, at once
            self.states.publish(self.sim)

    def _publish_notices(self, sim: object) -> None:
        """Tick hook: each vehicle's new notices and mission events, one JSON sample each."""
        for k, reader in enumerate(self._notices):
            if reader.waiting:
                for event in reader.take():
                    if not isinstance(event, MissionChanged):   # MISSION_CURRENT's trigger
                        self._notice_pubs[k].put(json.dumps(notice_body(event,
                                                                        self.sim.t_us)))

    def _ack(self, k: int, body: dict) -> None:
        self._ack_pubs[k].put(json.dumps(body))
        self.states.publish_status(self.sim)

    # --------------------------------------------------------------------- Zenoh threads
    def _on_cmd(self, sample: zenoh.Sample) -> None:
        k = self._index.get(keys.vehicle_id_of(str(sample.key_expr)))
        if k is not None:   # ours: parsed here, acted on on the simulation thread
            self.commands.receive(k, sample.payload.to_bytes())

    def _matching(self, query: zenoh.Query, leaf: str):
        for k, vid in enumerate(self.ids):
            key = keys.vehicle(self.world, vid, leaf)
            if zenoh.KeyExpr(key).intersects(query.key_expr):
                yield k, vid, key

    def _on_params(self, query: zenoh.Query) -> None:
        """All parameters, or ?name=NAME for one ({"error": ...} when there is none)."""
        matching = list(self._matching(query, "params"))
        if not matching:
            return
        self.counters.count("rx")
        name = query.parameters.get("name")
        if name is not None and not PARAM_NAME.fullmatch(name):
            self.counters.count("ref")
            name_error = {"error": f"name must be a parameter id (A-Z, 0-9, _; at most 16 "
                                   f"characters), got {name[:20]!r}"}
        for k, vid, key in matching:
            params = self.ports[k].params
            if name is None:
                body = {n: params[n] for n in params}
            elif not PARAM_NAME.fullmatch(name):
                body = name_error
            else:
                body = {name: params[name]} if name in params else \
                    {"error": f"no parameter {name!r}"}
            query.reply(key, json.dumps(body))

    def _on_status(self, query: zenoh.Query) -> None:
        """The latest status (published only on change, so late joiners ask)."""
        for k, _vid, key in self._matching(query, "status"):
            body = self.states.last_status[k]
            if body is not None:
                query.reply(key, body)

    def _on_info(self, query: zenoh.Query) -> None:
        sim = self.sim
        for k, vid, key in self._matching(query, "info"):
            m = sim.models[k]
            lat, lon, alt = self.ports[k].origin
            query.reply(key, json.dumps({
                "id": vid, "world": self.world, "index": k, "n_rotors": m.n_rotors,
                "mass_kg": m.mass_kg, "physics_dt_us": sim.physics_dt_us,
                "control_dt_us": sim.control_dt_us, "state_layout_version": codec.VERSION,
                "state_rate_hz": 1e6 / (self.states.every_steps * sim.physics_dt_us),
                "origin": {"lat_deg": lat, "lon_deg": lon, "alt_amsl_m": alt},
                "t_us": sim.t_us, **self.extra_info,
                "inputs": {ch.name: ch.snapshot() for ch in list(self.inputs)}}))

    def close(self) -> None:
        for d in self._decl:
            d.undeclare()
        for p in self._ack_pubs + self._notice_pubs:
            p.undeclare()
        if self.world_view is not None:
            self.world_view.close()
        self.states.close()
