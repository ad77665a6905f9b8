"""Publish every vehicle's true state (binary, codec.py) and status (JSON, on change) on sim
time, from the simulation thread: call `on_step(sim)` after each physics step or control tick.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
import zenoh

from sitl.links.zenoh import codec, keys
from sitl.physics.state import OMEGA, POS, QUAT, VEL
from sitl.engine.port import VehiclePort
from sitl.engine.simulation import Simulation


def _record_dtype(n_rotors: int) -> np.dtype:
    """Numpy twin of codec.py's layout: one row is one message, byte for byte."""
    return np.dtype([("version", "<u1"), ("n", "<u1"), ("vid", "<u2"), ("seq", "<u4"),
                     ("t_us", "<u8"), ("v", "<f8", (13 + n_rotors,))])


class StatePublisher:
    """State every `every_steps` physics steps, status when it changes, a liveliness token per
    vehicle while the publisher exists."""

    def __init__(self, session: zenoh.Session, world: str, sim: Simulation,
                 vehicle_ids: Sequence[int], rate_hz: float,
                 ports: Sequence[VehiclePort]) -> None:
        self._ports = ports
        physics_hz = 1e6 / sim.physics_dt_us
        if not 0.0 < rate_hz <= physics_hz:
            raise ValueError(f"--zenoh-rate must be within 0..{physics_hz:g} Hz (the physics "
                             f"rate), got {rate_hz:g}")
        self.world = world
        self.ids = list(vehicle_ids)
        self.every_steps = max(1, round(physics_hz / rate_hz))
        # a period that is not whole control periods needs the (slower) per-step hook
        self.needs_step_hook = self.every_steps % sim.control_div != 0
        self.sent = 0
        self._pubs = [session.declare_publisher(keys.vehicle(world, v, "state"),
                                                congestion_control=zenoh.CongestionControl.DROP)
                      for v in self.ids]
        self._status_pubs = [session.declare_publisher(keys.vehicle(world, v, "status"))
                             for v in self.ids]
        self._tokens = [session.liveliness().declare_token(keys.alive(world, v))
                        for v in self.ids]
        self._groups: list[tuple[np.ndarray, np.ndarray]] = []   # (vehicle indices, records)
        n_rot = np.asarray(sim.n_rotors)
        for r in sorted(set(n_rot.tolist())):
            idx = np.flatnonzero(n_rot == r)
            rec = np.zeros(len(idx), _record_dtype(int(r)))
            rec["version"], rec["n"] = codec.VERSION, r
            rec["vid"] = [self.ids[k] for k in idx]
            self._groups.append((idx, rec))
        self._status: list[tuple | None] = [None] * len(self.ids)
        self.last_status: list[str | None] = [None] * len(self.ids)   # for `get .../status`

    def on_step(self, sim: Simulation) -> None:
        """Hook: publish when sim time is a multiple of the state period (world time, so
        processes that joined a world late publish at the same instants)."""
        if (sim.t_us // sim.physics_dt_us) % self.every_steps == 0:
            self.publish(sim)

    def publish(self, sim: Simulation) -> None:
        """Send every vehicle's state now, and the status of those whose status changed."""
        s = sim.bodies.state
        rotors = sim.bodies.rotor_speed_radps
        seq = self.sent
        for idx, rec in self._groups:
            r = rec["v"].shape[1] - 13
            v = rec["v"]
            v[:, 0:3] = s[idx, POS]
            v[:, 3:6] = s[idx, VEL]
            v[:, 6:10] = s[idx, QUAT]
            v[:, 10:13] = s[idx, OMEGA]
            v[:, 13:] = rotors[idx, :r]
            rec["seq"] = seq
            rec["t_us"] = sim.t_us
            buf = rec.tobytes()
            size = rec.dtype.itemsize
            pubs = self._pubs
            for row, k in enumerate(idx.tolist()):
                pubs[k].put(buf[row * size:(row + 1) * size])
        self.sent += 1
        self.publish_status(sim)

    def publish_status(self, sim: Simulation, force: bool = False) -> None:
        """Status JSON of every vehicle whose armed/mode/landed/battery changed."""
        remaining = np.floor(sim.battery.remaining * 100.0).astype(int).tolist()
        for k, port in enumerate(self._ports):
            st = (port.armed, port.mode, port.landed_state, remaining[k])
            if force or st != self._status[k]:
                self._status[k] = st
                body = self.last_status[k] = json.dumps({
                    "id": self.ids[k], "t_us": sim.t_us, "armed": st[0], "mode": st[1].value,
                    "landed": st[2].name, "battery_remaining_pct": st[3]})
                self._status_pubs[k].put(body)

    def close(self) -> None:
        for tok in self._tokens:
            tok.undeclare()
        for p in (*self._pubs, *self._status_pubs):
            p.undeclare()
