"""PX4-like failsafes of one vehicle: GCS link loss, battery, position (GPS) loss, geofence and
crash detection.  (Offboard loss stays in the autopilot, next to the offboard mode.)

Autopilot.update calls ``Failsafes.check`` every CHECK_PERIOD_S of sim time (10 Hz, about the
rate of PX4's failsafe state machine) and on any tick descending faster than FD_CRASH_VZ, so a
healthy flight pays two float comparisons per control tick.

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
while it holds) and never downgrades a more severe failsafe action in progress; the user may
take over by switching mode, except that without position the vehicle keeps descending.
"""

from __future__ import annotations

import math
import time
from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np

from sitl.autopilot.geofence import Fence, build_fence
from sitl.autopilot.mission import MissionItem
from sitl.autopilot.modes import FlightMode, Severity
from sitl.autopilot.setpoint import SP_KIND, SP_POS, SP_VEL, SetpointKind
from sitl.physics.state import PITCH, POS_D, POS_E, POS_N, ROLL, VEL_D

if TYPE_CHECKING:
    from sitl.autopilot.autopilot import Autopilot
    from sitl.sensors.battery import Battery
    from sitl.sensors.suite import SensorSuite

CHECK_PERIOD_S = 0.1          # sim time between checks
IMPACT_HEIGHT_M = 0.2         # "at the ground": below this height above the ground plane ...
IMPACT_WINDOW_S = 0.25        # ... within this long of descending faster than FD_CRASH_VZ
TILT_CRASH_HEIGHT_M = 1.0     # an attitude failure this close to the ground is a crash
FENCE_REARM_S = 1.0           # back inside this long before a new breach is reported
GPS_3D_FIX = 3


class Action(IntEnum):
    """Failsafe reactions, in increasing severity."""

    NONE = 0
    WARN = 1
    HOLD = 2
    RTL = 3
    LAND = 4
    DESCEND = 5       # land without position: level, drifting (PX4's Descend)
    TERMINATE = 6
    DISARM = 7


_VERB = {Action.HOLD: "holding position", Action.RTL: "returning", Action.LAND: "landing",
         Action.DESCEND: "descending", Action.TERMINATE: "terminating",
         Action.DISARM: "disarming"}
DLL_ACTIONS = {1: Action.HOLD, 2: Action.RTL, 3: Action.LAND, 4: Action.HOLD,
               5: Action.TERMINATE, 6: Action.DISARM}                     # NAV_DLL_ACT
GF_ACTIONS = {1: Action.WARN, 2: Action.HOLD, 3: Action.RTL, 4: Action.TERMINATE,
              5: Action.LAND}                                            # GF_ACTION
BAT_ACTIONS = {0: (Action.WARN, Action.WARN), 1: (Action.RTL, Action.RTL),
               2: (Action.LAND, Action.LAND), 3: (Action.RTL, Action.LAND)}  # COM_LOW_BAT_ACT
# (critical, emergency): PX4's Failsafe::fromBatteryWarningActParam


class BatteryLevel(IntEnum):
    """PX4's battery_status warning levels."""

    OK = 0
    LOW = 1
    CRITICAL = 2
    EMERGENCY = 3


def blind_descent_setpoint(sp: np.ndarray) -> None:
    """Turn a descending trajectory setpoint into one that needs no horizontal position or
    velocity: zero horizontal acceleration demand keeps the vehicle level (it drifts)."""
    p, v = SP_POS.start, SP_VEL.start
    sp[p] = sp[p + 1] = sp[v] = sp[v + 1] = math.nan


class Failsafes:
    """The failsafe checks of one autopilot (sim thread only)."""

    def __init__(self, ap: "Autopilot") -> None:
        self._ap = ap
        self.next_check_s = 0.0
        self.crash_vd_mps = math.inf      # FD_CRASH_VZ (inf: off); read on the hot path
        self.crashed = False
        self.gps_ok = True                # position valid (False once lost COM_POS_FS_DELAY)
        self.gcs_lost = False
        self.battery_level = BatteryLevel.OK
        self.fence = Fence()
        self.fence_breached = False
        self._inside_since_s: float | None = None
        self.blind_descent = False        # landing without position (AUTO.LAND, as PX4 shows)
        self.active = Action.NONE         # the failsafe action in progress
        self._active_mode: FlightMode | None = None
        self._battery: "Battery | None" = None
        self._sensors: "SensorSuite | None" = None
        self._index = 0
        self._gcs_sim_s: float | None = None
        self._gcs_wall_s: float | None = None
        self._gcs_acted = False
        self._bat_acted = BatteryLevel.OK
        self._gps_lost_at_s: float | None = None
        self._fast_at_s = -math.inf
        self._fast_vd_mps = 0.0
        self._roll_since_s: float | None = None
        self._pitch_since_s: float | None = None
        self._attitude_warned = False
        self._param_version = -1
        self._read_params()

    # ------------------------------------------------------------------------------ inputs
    def bind(self, battery: "Battery", sensors: "SensorSuite", index: int) -> None:
        """Read vehicle index's battery and GPS fix from these (the Simulation's) objects."""
        self._battery, self._sensors, self._index = battery, sensors, index

    def gcs_heartbeat(self, t_s: float, wall_s: float | None = None) -> None:
        """A HEARTBEAT from a ground station arrived at sim time t_s (wall_s: time.monotonic()
        when it arrived, from the links; None in-process)."""
        self._gcs_sim_s = t_s
        self._gcs_wall_s = wall_s

    def set_fence(self, items: list[MissionItem]) -> None:
        """A new fence upload (mission type 1)."""
        ap = self._ap
        self.fence = build_fence(items, ap.origin)
        self.fence_breached = False
        for problem in self.fence.problems:
            ap._notice(f"Geofence: {problem}", Severity.WARNING)
        if items:
            ap._notice(f"Geofence uploaded: {len(self.fence.areas)} areas")

    def arming_blocker(self) -> str | None:
        """Why arming is refused now (None: nothing here refuses it)."""
        if self.crashed:
            return "Arming denied: crash detected, reboot first"
        if not self.gps_ok:
            return "Arming denied: no position (GPS)"
        return None

    def _read_params(self) -> None:
        p = self._ap.params
        self._param_version = p.version
        vz = p["FD_CRASH_VZ"]
        self.crash_vd_mps = vz if vz > 0.0 else math.inf
        self._fail_r_rad = math.radians(p["FD_FAIL_R"])
        self._fail_p_rad = math.radians(p["FD_FAIL_P"])
        self._ttri_r_s = p["FD_FAIL_R_TTRI"]
        self._ttri_p_s = p["FD_FAIL_P_TTRI"]
        self._dl_loss_s = p["COM_DL_LOSS_T"]
        self._bat_thr = (p["BAT_LOW_THR"], p["BAT_CRIT_THR"], p["BAT_EMERGEN_THR"])
        self._pos_fs_delay_s = p["COM_POS_FS_DELAY"]
        self._gf = (int(p["GF_ACTION"]), p["GF_MAX_HOR_DIST"], p["GF_MAX_VER_DIST"])

    # ------------------------------------------------------------------------------- check
    def check(self, t_s: float, e: list[float], height_m: float) -> None:
        """Run the checks that are due (e: the estimate row as floats; height above ground)."""
        ap = self._ap
        if ap.params.version != self._param_version:
            self._read_params()
        vd = e[VEL_D]
        if vd > self.crash_vd_mps:  # remember the fastest descent of the impact window
            recent = t_s - self._fast_at_s <= IMPACT_WINDOW_S
            self._fast_vd_mps = max(self._fast_vd_mps, vd) if recent else vd
            self._fast_at_s = t_s
        if ap.armed and height_m < IMPACT_HEIGHT_M and t_s - self._fast_at_s <= IMPACT_WINDOW_S:
            self._crash(f"impact at {self._fast_vd_mps:.1f} m/s")
        if t_s < self.next_check_s:
            return
        self.next_check_s = t_s + CHECK_PERIOD_S
        if self._active_mode is not None and (ap.mode is not self._active_mode or not ap.armed):
            self.active, self._active_mode = Action.NONE, None   # over, or the user took over
            self.blind_descent = False
        if ap.armed:
            self._attitude(t_s, e, height_m)
        airborne = ap.armed and not ap.landed
        if self._gcs_sim_s is not None:
            self._gcs_link(t_s, airborne)
        if self._battery is not None:
            self._battery_check(airborne)
        if self._sensors is not None:
            self._position(t_s, airborne)
        if airborne and self._gf[0] != 0:
            self._geofence(t_s, e)

    def _apply(self, action: Action, cause: str) -> None:
        """Carry out a failsafe action (never a downgrade of one in progress)."""
        ap = self._ap
        if not self.gps_ok and Action.HOLD <= action <= Action.LAND:
            action = Action.DESCEND  # hold, return and land all need a position
        if action <= self.active or (action in (Action.HOLD, Action.RTL)
                                     and ap.mode is FlightMode.LAND):
            ap._notice(f"Failsafe: {cause}", Severity.WARNING)
            return
        ap._notice(f"Failsafe: {cause}, {_VERB[action]}", Severity.CRITICAL)
        if action is Action.HOLD:
            ap.hold()
        elif action is Action.RTL:
            if not ap.return_to_launch().accepted:
                ap.land()
        elif action is Action.LAND or action is Action.DESCEND:
            ap.land()
            self.blind_descent = action is Action.DESCEND
        elif action is Action.TERMINATE:
            ap.terminate()
        elif action is Action.DISARM:
            ap.disarm(force=True)
        self.active = action
        self._active_mode = ap.mode if ap.armed else None

    # ------------------------------------------------------------------------- each check
    def _crash(self, why: str) -> None:
        self.crashed = True
        self._ap._notice(f"Crash detected: {why}, disarming", Severity.CRITICAL)
        self._ap.disarm(force=True)

    def _attitude(self, t_s: float, e: list[float], height_m: float) -> None:
        roll_bad = abs(e[ROLL]) > self._fail_r_rad
        pitch_bad = abs(e[PITCH]) > self._fail_p_rad
        if not (roll_bad or pitch_bad):
            self._roll_since_s = self._pitch_since_s = None
            self._attitude_warned = False
            return
        if roll_bad:
            self._roll_since_s = self._roll_since_s if self._roll_since_s is not None else t_s
        else:
            self._roll_since_s = None
        if pitch_bad:
            self._pitch_since_s = self._pitch_since_s if self._pitch_since_s is not None else t_s
        else:
            self._pitch_since_s = None
        failed = (self._roll_since_s is not None and t_s - self._roll_since_s >= self._ttri_r_s) \
            or (self._pitch_since_s is not None and t_s - self._pitch_since_s >= self._ttri_p_s)
        if not failed:
            return
        if height_m < TILT_CRASH_HEIGHT_M:
            self._crash(f"tilt {math.degrees(max(abs(e[ROLL]), abs(e[PITCH]))):.0f} deg")
        elif not self._attitude_warned:  # PX4 terminates only with CBRK_FLIGHTTERM off
            self._attitude_warned = True
            self._ap._notice("Critical failure detected: attitude", Severity.CRITICAL)

    def _gcs_link(self, t_s: float, airborne: bool) -> None:
        assert self._gcs_sim_s is not None
        limit = self._dl_loss_s
        lost = t_s - self._gcs_sim_s > limit and (
            self._gcs_wall_s is None or time.monotonic() - self._gcs_wall_s > limit)
        ap = self._ap
        if lost != self.gcs_lost:
            self.gcs_lost = lost
            if lost:
                ap._notice("Connection to ground station lost", Severity.WARNING)
            else:
                self._gcs_acted = False
                ap._notice("GCS connection regained")
        if lost and airborne and not self._gcs_acted:
            self._gcs_acted = True
            action = DLL_ACTIONS.get(int(ap.params["NAV_DLL_ACT"]))
            if action is not None:
                self._apply(action, "no GCS connection")

    def _battery_check(self, airborne: bool) -> None:
        b, i = self._battery, self._index
        assert b is not None
        remaining = b.remaining_of(i)   # includes an injected battery failure
        low, crit, emergency = self._bat_thr
        level = BatteryLevel.EMERGENCY if remaining <= emergency else \
            BatteryLevel.CRITICAL if remaining <= crit else \
            BatteryLevel.LOW if remaining <= low else BatteryLevel.OK
        ap = self._ap
        if level != self.battery_level:
            if level > self.battery_level:   # warn once per level reached
                pct = max(0, round(remaining * 100))
                if level is BatteryLevel.LOW:
                    ap._notice(f"Low battery level! Return advised ({pct}%)", Severity.WARNING)
                elif level is BatteryLevel.CRITICAL:
                    ap._notice(f"Critical battery level! Land now ({pct}%)", Severity.CRITICAL)
                else:
                    ap._notice(f"Emergency battery level! Land now ({pct}%)", Severity.CRITICAL)
            self.battery_level = level
            self._bat_acted = min(self._bat_acted, level)   # a fresh battery re-arms it
        if airborne and level >= BatteryLevel.CRITICAL and level > self._bat_acted:
            self._bat_acted = level
            critical, emergency_act = BAT_ACTIONS[int(ap.params["COM_LOW_BAT_ACT"])]
            action = critical if level is BatteryLevel.CRITICAL else emergency_act
            if action is not Action.WARN:
                self._apply(action, f"battery {level.name.lower()}")

    def _needs_position(self) -> bool:
        ap = self._ap
        if ap.mode is not FlightMode.OFFBOARD:
            return True
        direct = ap._direct
        return direct is None or int(direct[SP_KIND]) == SetpointKind.TRAJECTORY

    def _position(self, t_s: float, airborne: bool) -> None:
        assert self._sensors is not None
        ap = self._ap
        if int(self._sensors.gps_fix_type[self._index]) >= GPS_3D_FIX:
            self._gps_lost_at_s = None
            if not self.gps_ok:
                self.gps_ok = True
                self.blind_descent = False
                ap._notice("GPS fix regained: position valid")
            return
        if self._gps_lost_at_s is None:
            self._gps_lost_at_s = t_s
        if self.gps_ok and t_s - self._gps_lost_at_s >= self._pos_fs_delay_s:
            self.gps_ok = False
            ap._notice("GPS lost: no position estimate", Severity.CRITICAL)
        if not self.gps_ok and airborne and not self.blind_descent and self._needs_position():
            self._apply(Action.DESCEND, "no position")

    def _geofence(self, t_s: float, e: list[float]) -> None:
        ap = self._ap
        action_param, max_hor_m, max_ver_m = self._gf
        n, east, d = e[POS_N], e[POS_E], e[POS_D]
        home = ap.home_ned_m
        why = None
        if max_hor_m > 0.0:
            dist = math.hypot(n - home[0], east - home[1])
            if dist > max_hor_m:
                why = f"{dist:.0f} m from home (max {max_hor_m:g})"
        if why is None and max_ver_m > 0.0 and home[2] - d > max_ver_m:
            why = f"{home[2] - d:.0f} m above home (max {max_ver_m:g})"
        if why is None and self.fence and not self.fence.contains(n, east):
            why = "outside the fence"
        if why is None:
            if self.fence_breached:  # (a vehicle hovering on the line must not chatter)
                if self._inside_since_s is None:
                    self._inside_since_s = t_s
                elif t_s - self._inside_since_s >= FENCE_REARM_S:
                    self.fence_breached = False
                    ap._notice("Geofence: back inside")
            return
        self._inside_since_s = None
        if self.fence_breached:
            return
        self.fence_breached = True
        ap._notice(f"Geofence breached: {why}", Severity.CRITICAL)
        action = GF_ACTIONS.get(action_param, Action.WARN)
        if action is not Action.WARN:
            self._apply(action, "geofence")
