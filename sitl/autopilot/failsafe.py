"""PX4-like failsafes of one vehicle as decisions: GCS link loss, battery, position (GPS) loss,
geofence, crash detection, and the reaction to a lost offboard stream.

The checks (sitl.autopilot.failsafe_checks) read a frozen FailsafeInputs and return a
Decision (sitl.autopilot.failsafe_decision): notices to post and an Action (NONE / WARN / HOLD / RTL / LAND / DESCEND /
TERMINATE / DISARM).  They never touch the vehicle: `Failsafes.check` hands each decision at
once to the commander's `act` callback, which carries it out, so the next check of the same
round sees its effect (a mode switched, a vehicle disarmed).

The autopilot calls ``Failsafes.check`` every CHECK_PERIOD_S of sim time (10 Hz, about the
rate of PX4's failsafe state machine) and on any tick descending faster than FD_CRASH_VZ
(``next_check_s`` and ``crash_vd_mps`` are public for that gate), so a healthy flight pays
two float comparisons per control tick.

Inputs, kept as plain attributes so that fault injection drives the same ones:
- battery: ``Battery.remaining_of(i)`` of the Simulation (``bind``; injected failures count);
- position: ``SensorSuite.gps_fix_type[i]`` (below 3, no 3D fix: no position) (``bind``);
- GCS link: ``gcs_heartbeat(t_s, wall_s)``, called by the links for every HEARTBEAT of
  MAV_TYPE_GCS (as PX4 counts only those), or by test code in-process.

Clocks: everything is judged on sim time.  The GCS link is the exception that the links' wall
clock joins: a ground station sends its heartbeat at 1 Hz on *its* clock, so at a speed factor
of 20 two heartbeats are 20 s of sim time apart.  The link counts as lost only when it has been
silent for COM_DL_LOSS_T both in sim time and in wall time (when the heartbeat came with a wall
stamp): a speed factor does not trip it, a paused or slow lockstep clock does not either, and
in-process (no wall stamps) it is plain, deterministic sim time.

Every action is taken once per event (the condition appearing, or the vehicle becoming airborne
while it holds) and never downgrades a more severe failsafe action in progress (``arbitrate``);
the user may take over by switching mode, except that without position the vehicle keeps
descending.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

import numpy as np

from sitl.autopilot.failsafe_checks import (
    BatteryCheck, CrashCheck, GcsLinkCheck, GeofenceCheck, PositionCheck,
)
from sitl.autopilot.failsafe_decision import (
    Action, BatteryLevel, Decision, FailsafeInputs, FailsafeParams,
)
from sitl.autopilot.geofence import Fence, build_fence
from sitl.autopilot.mission import MissionItem
from sitl.autopilot.modes import FlightMode, Notice, Severity
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.setpoint import SP_POS, SP_VEL
from sitl.physics.state import VEL_D

if TYPE_CHECKING:
    from sitl.sensors.battery import Battery
    from sitl.sensors.suite import SensorSuite

__all__ = ["Action", "BatteryLevel", "CHECK_PERIOD_S", "Decision", "FailsafeInputs",
           "FailsafeParams", "Failsafes", "VehicleStatus", "blind_descent_setpoint",
           "offboard_loss"]

CHECK_PERIOD_S = 0.1          # sim time between checks

_VERB = {Action.HOLD: "holding position", Action.RTL: "returning", Action.LAND: "landing",
         Action.DESCEND: "descending", Action.TERMINATE: "terminating",
         Action.DISARM: "disarming"}


class VehicleStatus(Protocol):
    """What the checks read of the vehicle, fresh at each step of a round."""

    @property
    def armed(self) -> bool:
        """Rotors armed?"""
        ...

    @property
    def landed(self) -> bool:
        """On the ground?"""
        ...

    @property
    def mode(self) -> FlightMode:
        """The flight mode."""
        ...

    @property
    def home_ned_m(self) -> np.ndarray:
        """Home (NED m)."""
        ...

    @property
    def needs_position(self) -> bool:
        """Does the active mode steer by position (everything but offboard attitude, rates
        or rotor setpoints)?"""
        ...


def blind_descent_setpoint(sp: np.ndarray) -> None:
    """Turn a descending trajectory setpoint into one that needs no horizontal position or
    velocity: zero horizontal acceleration demand keeps the vehicle level (it drifts)."""
    p, v = SP_POS.start, SP_VEL.start
    sp[p] = sp[p + 1] = sp[v] = sp[v + 1] = math.nan


def offboard_loss(act: int, landed: bool) -> Decision:
    """The reaction to a lost offboard stream (COM_OBL_RC_ACT = act), carried out as it is."""
    def says(verb: str) -> tuple[Notice, ...]:   # (the one notice, CRITICAL)
        return (Notice(Severity.CRITICAL, f"Failsafe: offboard signal lost, {verb}"),)

    if act == 7:
        return Decision(says("disarming"), Action.DISARM, forced=True,
                        disarm_text="Disarmed by failsafe")
    if act == 6:
        return Decision(says("terminating"), Action.TERMINATE, forced=True)
    if act == 3 and not landed:
        return Decision(says("returning"), Action.RTL, forced=True)
    if act in (2, 4):
        return Decision(says("landing"), Action.LAND, forced=True)
    # 0 Position, 1 Altitude, 5 Hold: without RC all of them hold position
    return Decision(says("holding position"), Action.HOLD, forced=True)


class Failsafes:
    """The failsafe checks of one autopilot and the failsafe action in progress (sim thread)."""

    def __init__(self, params: Parameters) -> None:
        self._params = params
        self.next_check_s = 0.0
        self.active = Action.NONE          # the failsafe action in progress
        self._active_mode: FlightMode | None = None
        self.crash = CrashCheck()
        self.gcs_link = GcsLinkCheck()
        self.battery = BatteryCheck()
        self.position = PositionCheck()
        self.geofence = GeofenceCheck()
        self._battery_source: "Battery | None" = None
        self._sensors: "SensorSuite | None" = None
        self._index = 0
        self._p = FailsafeParams.of(params)
        self.crash_vd_mps = self._p.crash_vd_mps   # FD_CRASH_VZ (inf: off); hot-path gate

    # ------------------------------------------------------------------- state others read
    @property
    def crashed(self) -> bool:
        """Has crash detection fired (until a reboot)?"""
        return self.crash.crashed

    @property
    def gps_ok(self) -> bool:
        """Position valid (False once lost for COM_POS_FS_DELAY)?"""
        return self.position.gps_ok

    @property
    def blind_descent(self) -> bool:
        """Landing without position: Land must not steer horizontally."""
        return self.position.blind_descent

    @property
    def gcs_lost(self) -> bool:
        """Is the GCS link lost now?"""
        return self.gcs_link.lost

    @property
    def battery_level(self) -> BatteryLevel:
        """The battery warning level last seen."""
        return self.battery.level

    @property
    def fence(self) -> Fence:
        """The uploaded fence (empty: none)."""
        return self.geofence.fence

    @property
    def fence_breached(self) -> bool:
        """Outside the geofence (until back inside for FENCE_REARM_S)?"""
        return self.geofence.breached

    def arming_blocker(self) -> str | None:
        """Why arming is refused now (None: nothing here refuses it)."""
        if self.crashed:
            return "Arming denied: crash detected, reboot first"
        if not self.gps_ok:
            return "Arming denied: no position (GPS)"
        return None

    # ------------------------------------------------------------------------------ inputs
    def bind(self, battery: "Battery", sensors: "SensorSuite", index: int) -> None:
        """Read vehicle index's battery and GPS fix from these (the Simulation's) objects."""
        self._battery_source, self._sensors, self._index = battery, sensors, index

    def gcs_heartbeat(self, t_s: float, wall_s: float | None = None) -> None:
        """A HEARTBEAT from a ground station arrived at sim time t_s (wall_s: time.monotonic()
        when it arrived, from the links; None in-process)."""
        self.gcs_link.heartbeat(t_s, wall_s)

    def set_fence(self, items: list[MissionItem],
                  origin: tuple[float, float, float]) -> tuple[Notice, ...]:
        """A new fence upload (mission type 1); returns the notices to post about it."""
        fence = build_fence(items, origin)
        self.geofence.set_fence(fence)
        notices = [Notice(Severity.WARNING, f"Geofence: {problem}")
                   for problem in fence.problems]
        if items:
            notices.append(Notice(Severity.INFO, f"Geofence uploaded: {len(fence.areas)} areas"))
        return tuple(notices)

    def _inputs(self, t_s: float, e: list[float], height_m: float, home_ned_m: np.ndarray,
                p: FailsafeParams) -> FailsafeInputs:
        b, s, i = self._battery_source, self._sensors, self._index
        return FailsafeInputs(t_s, e, height_m, time.monotonic(),
                              None if b is None else b.remaining_of(i),
                              None if s is None else int(s.gps_fix_type[i]), home_ned_m, p)

    # ------------------------------------------------------------------------------- check
    def check(self, t_s: float, e: list[float], height_m: float, vehicle: VehicleStatus,
              act: Callable[[Decision], None]) -> None:
        """Run the checks that are due (e: the estimate row as floats; height above ground);
        act(decision) carries out each decision before the next check runs."""
        p = self._p
        if self._params.version != p.version:
            p = self._p = FailsafeParams.of(self._params)
            self.crash_vd_mps = p.crash_vd_mps
        d = self.crash.impact(t_s, e[VEL_D], height_m, vehicle.armed, p.crash_vd_mps)
        if d is not None:
            act(d)
        if t_s < self.next_check_s:
            return
        self.next_check_s = t_s + CHECK_PERIOD_S
        if self._active_mode is not None and (vehicle.mode is not self._active_mode
                                              or not vehicle.armed):
            self.active, self._active_mode = Action.NONE, None   # over, or the user took over
            self.position.blind_descent = False
        inp = self._inputs(t_s, e, height_m, vehicle.home_ned_m, p)
        if vehicle.armed and (d := self.crash.attitude(inp)) is not None:
            act(d)
        airborne = vehicle.armed and not vehicle.landed
        if self.gcs_link.heard_s is not None and \
                (d := self.gcs_link.decide(inp, airborne)) is not None:
            act(d)
        if inp.battery_remaining is not None and \
                (d := self.battery.decide(inp, airborne)) is not None:
            act(d)
        if inp.gps_fix_type is not None and \
                (d := self.position.decide(inp, airborne, vehicle.needs_position)) is not None:
            act(d)
        if airborne and p.gf_action != 0 and (d := self.geofence.decide(inp)) is not None:
            act(d)

    def arbitrate(self, action: Action, cause: str, landing: bool) -> tuple[Action, Notice]:
        """The reaction to carry out for a check's action, and the notice that says so.
        NONE: only a warning (never a downgrade of the action in progress; neither hold nor
        return interrupts a landing).  Without position hold/return/land become DESCEND."""
        if not self.gps_ok and Action.HOLD <= action <= Action.LAND:
            action = Action.DESCEND  # hold, return and land all need a position
        if action <= self.active or (action in (Action.HOLD, Action.RTL) and landing):
            return Action.NONE, Notice(Severity.WARNING, f"Failsafe: {cause}")
        return action, Notice(Severity.CRITICAL, f"Failsafe: {cause}, {_VERB[action]}")

    def engaged(self, action: Action, mode: FlightMode | None) -> None:
        """The commander carried out an arbitrated action; mode: the mode it put the vehicle
        in (None: disarmed).  The action lasts until the mode changes or the vehicle disarms."""
        if action is Action.LAND or action is Action.DESCEND:
            self.position.blind_descent = action is Action.DESCEND
        self.active = action
        self._active_mode = mode
