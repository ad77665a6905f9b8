"""A scenario's input timeline on sim time: [[setpoints]] entries, [[disturbances]] windows,
[[faults]] (injected failures) and the [wind] model's drag.

Applied at control-period boundaries only, so a run is the same whether the clock runs free,
paced or in lockstep."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from sitl.autopilot import commands as c
from sitl.autopilot.setpoint import SetpointKind
from sitl.config.schema import DisturbanceConfig, FaultConfig, SetpointConfig, WindConfig
from sitl.physics.rotation import euler_to_quat
from sitl.physics.state import QUAT, VEL
from sitl.physics.wind import WindModel, drag_force_ned
from sitl.sensors.faults import FailureType, FailureUnit
from sitl.sensors.suite import body_from_ned
from sitl.engine.simulation import Simulation

if TYPE_CHECKING:
    from sitl.engine.port import VehiclePort

T_EPS_S = 1e-9


def setpoint_command(sp: SetpointConfig) -> c.Command:
    """The typed command of one timeline entry (what a client would send for it)."""
    kind = sp.kind
    if kind == "arm":
        return c.Arm()
    if kind == "disarm":
        return c.Disarm()
    if kind == "takeoff":
        return c.Takeoff(sp.altitude)
    if kind == "hold":
        return c.Hold()
    if kind == "land":
        return c.Land()
    if kind == "mission":   # fly the stored mission from its first item (MAV_CMD_MISSION_START)
        return c.StartMission(0)
    if kind == "goto":
        assert sp.position is not None
        n, e, d = sp.position
        return c.Reposition(n, e, d, sp.speed, sp.yaw)
    if kind in ("position", "velocity", "acceleration"):
        return c.Direct(SetpointKind.TRAJECTORY, dict(
            pos=sp.position, vel=sp.velocity, acc=sp.acceleration, yaw=sp.yaw,
            yaw_rate=sp.yaw_rate))
    if kind == "attitude":
        assert sp.euler is not None
        return c.Direct(SetpointKind.ATTITUDE, dict(q=euler_to_quat(*sp.euler),
                                                    thrust=sp.thrust, yaw_rate=sp.yaw_rate))
    if kind == "rates":
        return c.Direct(SetpointKind.RATES, dict(rates=sp.rates, thrust=sp.thrust))
    assert kind == "rotors"
    return c.Direct(SetpointKind.ROTORS, dict(rotor_speeds=sp.rotor_speeds))


FAULT_UNITS = {"gyro": FailureUnit.SENSOR_GYRO, "accel": FailureUnit.SENSOR_ACCEL,
               "mag": FailureUnit.SENSOR_MAG, "baro": FailureUnit.SENSOR_BARO,
               "gps": FailureUnit.SENSOR_GPS, "battery": FailureUnit.SYSTEM_BATTERY,
               "motor": FailureUnit.SYSTEM_MOTOR}


def apply_fault(port: "VehiclePort", f: FaultConfig) -> None:
    """Inject one [[faults]] entry through the vehicle's port (a refusal is told)."""
    res = port.inject_failure(FAULT_UNITS[f.target], FailureType[f.kind.upper()], f.instance,
                              f.value)
    if not res.accepted:
        port.refuse(res)


class Timeline:
    """Due setpoints and faults go to their vehicle (or all); external force/moment = the
    scenario's active disturbances + the wind's drag + what the caller injected (`extra_*`,
    FRD)."""

    def __init__(self, setpoints: Sequence[SetpointConfig],
                 disturbances: Sequence[DisturbanceConfig], instances: Sequence[int],
                 faults: Sequence[FaultConfig] = (), wind: WindConfig | None = None,
                 seed: int = 0) -> None:
        self._entries = sorted(setpoints, key=lambda e: e.t)
        self._next = 0
        self._faults = sorted(faults, key=lambda e: e.t)
        self._next_fault = 0
        self.wind = WindModel(wind, len(instances), seed) if wind is not None else None
        self._drag_c: np.ndarray | None = None
        self._disturbances = list(disturbances)
        self._index = {inst: k for k, inst in enumerate(instances)}
        n = len(instances)
        self.extra_force_frd_n = np.zeros((n, 3))
        self.extra_moment_frd_nm = np.zeros((n, 3))
        self._forces_on = bool(self._disturbances) or self.wind is not None
        self.due_s = -math.inf   # apply() has nothing to do before this sim time (s)
        self._update_due()

    def inject(self, i: int, force_frd_n: Sequence[float] | None = None,
               moment_frd_nm: Sequence[float] | None = None) -> None:
        """Add a constant external force and/or moment on vehicle i (replaces the last one)."""
        if force_frd_n is not None:
            self.extra_force_frd_n[i] = force_frd_n
        if moment_frd_nm is not None:
            self.extra_moment_frd_nm[i] = moment_frd_nm
        self._forces_on = True
        self._update_due()

    def _update_due(self) -> None:
        """When apply() next has work: the next entry's or fault's time, always while forces
        act (the engine skips the call before it: one check instead of a call per period)."""
        if self._forces_on:
            self.due_s = -math.inf
            return
        entry = self._entries[self._next].t if self._next < len(self._entries) else math.inf
        fault = (self._faults[self._next_fault].t if self._next_fault < len(self._faults)
                 else math.inf)
        self.due_s = min(entry, fault)

    def apply(self, sim: Simulation, ports: Sequence["VehiclePort"]) -> None:
        """Call at a control-period boundary, before the control tick; entries reach their
        vehicles through the ports, as a client's commands would."""
        t = sim.t_s
        while self._next < len(self._entries) and self._entries[self._next].t <= t + T_EPS_S:
            sp = self._entries[self._next]
            self._next += 1
            cmd = setpoint_command(sp)
            if sp.vehicle is None:
                for port in ports:
                    port.command(cmd)
            elif sp.vehicle in self._index:
                ports[self._index[sp.vehicle]].command(cmd)
        while self._next_fault < len(self._faults) and \
                self._faults[self._next_fault].t <= t + T_EPS_S:
            f = self._faults[self._next_fault]
            self._next_fault += 1
            for i in (range(sim.n) if f.vehicle is None else
                      ([self._index[f.vehicle]] if f.vehicle in self._index else [])):
                apply_fault(ports[i], f)
        if self._forces_on:
            self._apply_forces(sim, t)
        self._update_due()

    def _apply_forces(self, sim: Simulation, t: float) -> None:
        force = self.extra_force_frd_n.copy()
        moment = self.extra_moment_frd_nm.copy()
        for d in self._disturbances:
            if not d.start <= t < d.end:
                continue
            f = np.array(d.force, dtype=float)
            mo = np.array(d.moment, dtype=float)
            if d.frame == "world":  # fixed in NED: rotate into each vehicle's body frame
                q = np.ascontiguousarray(sim.truth[:, QUAT])
                f, mo = body_from_ned(q, f), body_from_ned(q, mo)
            force += f
            moment += mo
        if self.wind is not None:  # drag of the air-relative velocity, once per control period
            if self._drag_c is None:
                self._drag_c = np.array([m.drag_coefficient for m in sim.models])
            w = self.wind.sample(t, sim.control_dt_us * 1e-6)
            f_ned = drag_force_ned(sim.truth[:, VEL], w, self._drag_c)
            force += body_from_ned(np.ascontiguousarray(sim.truth[:, QUAT]), f_ned)
        sim.bodies.ext_force_frd_n[:] = force
        sim.bodies.ext_moment_frd_nm[:] = moment
