"""A scenario's input timeline on sim time: [[setpoints]] entries and [[disturbances]] windows.

Applied at control-period boundaries only, so a run is the same whether the clock runs free,
paced or in lockstep."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sitl.autopilot.setpoint import SetpointKind
from sitl.config.schema import DisturbanceConfig, SetpointConfig
from sitl.physics.rotation import euler_to_quat
from sitl.physics.state import QUAT
from sitl.sensors.suite import body_from_ned
from sitl.sim.simulation import Simulation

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


class Timeline:
    """Due setpoints go to their vehicle (or all); external force/moment = the scenario's active
    disturbances + what the caller injected (`extra_*`, FRD)."""

    def __init__(self, setpoints: Sequence[SetpointConfig],
                 disturbances: Sequence[DisturbanceConfig], instances: Sequence[int]) -> None:
        self._entries = sorted(setpoints, key=lambda e: e.t)
        self._next = 0
        self._disturbances = list(disturbances)
        self._index = {inst: k for k, inst in enumerate(instances)}
        n = len(instances)
        self.extra_force_frd_n = np.zeros((n, 3))
        self.extra_moment_frd_nm = np.zeros((n, 3))
        self._forces_on = bool(self._disturbances)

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
        sim.bodies.ext_force_frd_n[:] = force
        sim.bodies.ext_moment_frd_nm[:] = moment
