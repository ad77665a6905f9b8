"""A scenario's input timeline on sim time: [[setpoints]] entries, [[disturbances]] windows,
[[faults]] (injected failures) and the [wind] model's drag.

Applied at control-period boundaries only, so a run is the same whether the clock runs free,
paced or in lockstep."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sitl.autopilot.setpoint import SetpointKind
from sitl.autopilot.modes import Notice, Severity
from sitl.config.schema import DisturbanceConfig, FaultConfig, SetpointConfig, WindConfig
from sitl.physics.rotation import euler_to_quat
from sitl.physics.state import QUAT, VEL
from sitl.physics.wind import WindModel, drag_force_ned
from sitl.sensors.faults import FailureType, FailureUnit
from sitl.sensors.suite import body_from_ned
from sitl.engine.faults import inject_failure
from sitl.engine.simulation import Simulation

T_EPS_S = 1e-9


def apply_setpoint(sim: Simulation, i: int, sp: SetpointConfig) -> None:
    """Hand one timeline entry to vehicle i's autopilot."""
    ap = sim.autopilots[i]
    kind = sp.kind
    if kind == "arm":
        ap.arm()
    elif kind == "disarm":
        ap.disarm()
    elif kind == "takeoff":
        ap.takeoff(sp.altitude)
    elif kind == "hold":
        ap.hold()
    elif kind == "land":
        ap.land()
    elif kind == "goto":
        ap.goto(sp.position, sp.speed, sp.yaw)
    elif kind in ("position", "velocity", "acceleration"):
        ap.set_direct(SetpointKind.TRAJECTORY, pos=sp.position, vel=sp.velocity,
                      acc=sp.acceleration, yaw=sp.yaw, yaw_rate=sp.yaw_rate)
    elif kind == "attitude":
        assert sp.euler is not None
        ap.set_direct(SetpointKind.ATTITUDE, q=euler_to_quat(*sp.euler), thrust=sp.thrust,
                      yaw_rate=sp.yaw_rate)
    elif kind == "rates":
        ap.set_direct(SetpointKind.RATES, rates=sp.rates, thrust=sp.thrust)
    elif kind == "rotors":
        ap.set_direct(SetpointKind.ROTORS, rotor_speeds=sp.rotor_speeds)


FAULT_UNITS = {"gyro": FailureUnit.SENSOR_GYRO, "accel": FailureUnit.SENSOR_ACCEL,
               "mag": FailureUnit.SENSOR_MAG, "baro": FailureUnit.SENSOR_BARO,
               "gps": FailureUnit.SENSOR_GPS, "battery": FailureUnit.SYSTEM_BATTERY,
               "motor": FailureUnit.SYSTEM_MOTOR}


def apply_fault(sim: Simulation, i: int, f: FaultConfig) -> None:
    """Inject one [[faults]] entry into vehicle i (a refusal becomes a STATUSTEXT)."""
    res = inject_failure(sim, i, FAULT_UNITS[f.target], FailureType[f.kind.upper()],
                         f.instance, f.value)
    if not res.accepted:
        sim.autopilots[i].outbox.post(Notice(Severity.WARNING, res.reason))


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

    def inject(self, i: int, force_frd_n: Sequence[float] | None = None,
               moment_frd_nm: Sequence[float] | None = None) -> None:
        """Add a constant external force and/or moment on vehicle i (replaces the last one)."""
        if force_frd_n is not None:
            self.extra_force_frd_n[i] = force_frd_n
        if moment_frd_nm is not None:
            self.extra_moment_frd_nm[i] = moment_frd_nm
        self._forces_on = True

    def apply(self, sim: Simulation) -> None:
        """Call at a control-period boundary, before the control tick."""
        t = sim.t_s
        while self._next < len(self._entries) and self._entries[self._next].t <= t + T_EPS_S:
            sp = self._entries[self._next]
            self._next += 1
            if sp.vehicle is None:
                for i in range(sim.n):
                    apply_setpoint(sim, i, sp)
            elif sp.vehicle in self._index:
                apply_setpoint(sim, self._index[sp.vehicle], sp)
        while self._next_fault < len(self._faults) and \
                self._faults[self._next_fault].t <= t + T_EPS_S:
            f = self._faults[self._next_fault]
            self._next_fault += 1
            for i in (range(sim.n) if f.vehicle is None else
                      ([self._index[f.vehicle]] if f.vehicle in self._index else [])):
                apply_fault(sim, i, f)
        if self._forces_on:
            self._apply_forces(sim, t)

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
