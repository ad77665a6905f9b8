"""A running simulation's batched telemetry: the tick's payloads of every vehicle
(batch.py's kernels over the simulation's own arrays), and what a HEARTBEAT needs without a
snapshot.  The runtime makes one TickPayloads per control tick and hands it to every link."""

from __future__ import annotations

from typing import Any

import numpy as np

from sitl.links.mavlink.batch import BATCHED, NEEDS_HOME, Columns, PayloadBlock, pack_rows


class TickPayloads:
    """One control tick's batched payloads of every vehicle, each message type packed on its
    first request, and the vehicles' link states (simulation thread, during the tick)."""

    __slots__ = ("_source", "_columns", "_rows", "_states")

    def __init__(self, source: "SimulationColumns") -> None:
        self._source = source
        self._columns: Columns | None = None
        self._rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._states: dict[int, tuple] = {}

    def rows(self, msg_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Every vehicle's payload of batched message msg_id this tick: (N, size) bytes and
        which rows hold one (packed on the first call of the tick)."""
        entry = self._rows.get(msg_id)
        if entry is None:
            source = self._source
            if self._columns is None:
                self._columns = source.columns()
            if msg_id in NEEDS_HOME and self._columns.home_alt_m is None:
                self._columns.home_alt_m = source.home_alt_m()
            entry = self._rows[msg_id] = pack_rows(msg_id, self._columns,
                                                   source.buffers[msg_id])
        return entry

    def payload(self, msg_id: int, i: int) -> bytes | None:
        """Vehicle i's payload of batched message msg_id (None: build it from the snapshot)."""
        rows, ok = self.rows(msg_id)
        return rows[i].tobytes() if ok[i] else None

    def state(self, i: int) -> tuple:
        """What a HEARTBEAT tells of vehicle i (armed, mode, failsafe, crashed), as its
        snapshot would."""
        state = self._states.get(i)
        if state is None:
            state = self._states[i] = self._source.autopilots[i].link_state()
        return state


class SimulationColumns:
    """A simulation's Columns at its current sim time; the per-vehicle constants (PX4 motor
    order, top rotor speed and thrust, the links' geodetic origin) fixed at the start, and
    one set of payload buffers per message, reused every tick."""

    def __init__(self, sim: Any, contexts: dict[int, Any]) -> None:
        self.sim = sim
        self.autopilots = sim.autopilots
        n = sim.n
        width = max([len(c.motor_order) for c in contexts.values()] + [1])
        self._order = np.full((n, width), -1, np.int64)
        self._origin = np.zeros((n, 3))
        for i, c in contexts.items():
            self._order[i, :len(c.motor_order)] = c.motor_order
            self._origin[i] = (c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
        self._top_radps = np.array([m.max_speed_radps for m in sim.models], float)
        self._thrust_n = np.array([m.max_thrust_n for m in sim.models], float)
        self._t_us = np.zeros(n, np.int64)
        self.block = PayloadBlock(n)
        self.buffers = self.block.buffers

    def tick(self) -> TickPayloads:
        return TickPayloads(self)

    def warm_up(self) -> None:
        """Load (or, the first time after installing, compile: seconds) every kernel now,
        before the vehicles say they are ready, not at their first streaming tick."""
        tick = self.tick()
        for mid in BATCHED:
            tick.payload(mid, 0)

    def columns(self) -> Columns:
        """The arrays as they are now (the snapshot's home: ``home_alt_m()``, when needed)."""
        sim = self.sim
        s = sim.sensors
        self._t_us[:] = sim.t_us
        return Columns(
            self._t_us, sim.estimator.estimate, s.accel_frd_mps2, s.gyro_frd_radps,
            s.mag_frd_gauss, s.baro_pressure_pa, s.baro_alt_m, sim.bodies.rotor_speed_radps,
            self._top_radps, self._order, sim.setpoints, sim.ctrl_out, self._thrust_n, None,
            self._origin, s.gps_lat_deg, s.gps_lon_deg, s.gps_alt_m, s.gps_vel_ned_mps,
            s.gps_eph_m, s.gps_fix_type, s.gps_satellites)

    def home_alt_m(self) -> np.ndarray:
        """Each vehicle's home AMSL as its snapshot has it (its origin's altitude less
        home's down)."""
        return np.array([ap.origin[2] - float(ap.home_ned_m[2]) for ap in self.autopilots])
