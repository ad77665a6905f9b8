"""The individual failsafe checks: each reads FailsafeInputs and returns a Decision (or None).

A check keeps only its own memory (since when a condition holds, what it already reported or
acted on); it never changes the vehicle.  The commander carries out what a Decision asks for
(sitl.autopilot.failsafe explains the order and the rules).
"""

from __future__ import annotations

import math

from sitl.autopilot.failsafe_decision import (
    BAT_ACTIONS, DLL_ACTIONS, GF_ACTIONS, Action, BatteryLevel, Decision, FailsafeInputs,
)
from sitl.autopilot.geofence import Fence
from sitl.autopilot.modes import Notice, Severity
from sitl.physics.state import PITCH, POS_D, POS_E, POS_N, ROLL

IMPACT_HEIGHT_M = 0.2         # "at the ground": below this height above the ground plane ...
IMPACT_WINDOW_S = 0.25        # ... within this long of descending faster than FD_CRASH_VZ
TILT_CRASH_HEIGHT_M = 1.0     # an attitude failure this close to the ground is a crash
FENCE_REARM_S = 1.0           # back inside this long before a new breach is reported
GPS_3D_FIX = 3


def _crash(why: str) -> Decision:
    return Decision((Notice(Severity.CRITICAL, f"Crash detected: {why}, disarming"),),
                    Action.DISARM, forced=True)


class CrashCheck:
    """Impact (a fast descent ending at the ground) and attitude failure (FD_FAIL_R/P)."""

    def __init__(self) -> None:
        self.crashed = False          # until a reboot (a new autopilot)
        self._fast_at_s = -math.inf
        self._fast_vd_mps = 0.0
        self._roll_since_s: float | None = None
        self._pitch_since_s: float | None = None
        self._attitude_warned = False

    def impact(self, t_s: float, vel_d_mps: float, height_m: float, armed: bool,
               crash_vd_mps: float) -> Decision | None:
        """Runs on every check call (also the fast-descending ticks between periodic ones)."""
        if vel_d_mps > crash_vd_mps:  # remember the fastest descent of the impact window
            recent = t_s - self._fast_at_s <= IMPACT_WINDOW_S
            self._fast_vd_mps = max(self._fast_vd_mps, vel_d_mps) if recent else vel_d_mps
            self._fast_at_s = t_s
        if armed and height_m < IMPACT_HEIGHT_M and t_s - self._fast_at_s <= IMPACT_WINDOW_S:
            self.crashed = True
            return _crash(f"impact at {self._fast_vd_mps:.1f} m/s")
        return None

    def attitude(self, inp: FailsafeInputs) -> Decision | None:
        """Roll or pitch beyond its limit for its trigger time (armed vehicles only)."""
        t_s, e, p = inp.t_s, inp.est, inp.params
        roll_bad = abs(e[ROLL]) > p.fail_roll_rad
        pitch_bad = abs(e[PITCH]) > p.fail_pitch_rad
        if not (roll_bad or pitch_bad):
            self._roll_since_s = self._pitch_since_s = None
            self._attitude_warned = False
            return None
        if roll_bad:
            self._roll_since_s = self._roll_since_s if self._roll_since_s is not None else t_s
        else:
            self._roll_since_s = None
        if pitch_bad:
            self._pitch_since_s = self._pitch_since_s if self._pitch_since_s is not None else t_s
        else:
            self._pitch_since_s = None
        failed = (self._roll_since_s is not None
                  and t_s - self._roll_since_s >= p.roll_trigger_s) or \
            (self._pitch_since_s is not None and t_s - self._pitch_since_s >= p.pitch_trigger_s)
        if not failed:
            return None
        if inp.height_m < TILT_CRASH_HEIGHT_M:
            self.crashed = True
            return _crash(f"tilt {math.degrees(max(abs(e[ROLL]), abs(e[PITCH]))):.0f} deg")
        if not self._attitude_warned:  # PX4 terminates only with CBRK_FLIGHTTERM off
            self._attitude_warned = True
            return Decision((Notice(Severity.CRITICAL, "Critical failure detected: attitude"),))
        return None


class GcsLinkCheck:
    """GCS link loss: silent for COM_DL_LOSS_T of sim time, and of wall time when the
    heartbeats came with wall stamps."""

    def __init__(self) -> None:
        self.heard_s: float | None = None      # sim time of the last GCS heartbeat
        self.heard_wall_s: float | None = None
        self.lost = False
        self._acted = False

    def heartbeat(self, t_s: float, wall_s: float | None) -> None:
        """A GCS heartbeat at sim time t_s (wall_s: its time.monotonic(), or None)."""
        self.heard_s, self.heard_wall_s = t_s, wall_s

    def decide(self, inp: FailsafeInputs, airborne: bool) -> Decision | None:
        """(Only once a first heartbeat was heard.)"""
        assert self.heard_s is not None
        limit = inp.params.dl_loss_s
        lost = inp.t_s - self.heard_s > limit and (
            self.heard_wall_s is None or inp.wall_s - self.heard_wall_s > limit)
        notices: tuple[Notice, ...] = ()
        if lost != self.lost:
            self.lost = lost
            if lost:
                notices = (Notice(Severity.WARNING, "Connection to ground station lost"),)
            else:
                self._acted = False
                notices = (Notice(Severity.INFO, "GCS connection regained"),)
        action = Action.NONE
        if lost and airborne and not self._acted:
            self._acted = True
            action = DLL_ACTIONS.get(inp.params.dll_act, Action.NONE)
        return Decision(notices, action, "no GCS connection") if notices or action else None


class BatteryCheck:
    """Battery levels: a warning once per level reached, an action at critical / emergency."""

    def __init__(self) -> None:
        self.level = BatteryLevel.OK
        self._acted = BatteryLevel.OK

    def decide(self, inp: FailsafeInputs, airborne: bool) -> Decision | None:
        """(Only with a battery bound.)"""
        remaining = inp.battery_remaining   # includes an injected battery failure
        assert remaining is not None
        low, crit, emergency = inp.params.bat_thresholds
        level = BatteryLevel.EMERGENCY if remaining <= emergency else \
            BatteryLevel.CRITICAL if remaining <= crit else \
            BatteryLevel.LOW if remaining <= low else BatteryLevel.OK
        notices: tuple[Notice, ...] = ()
        if level != self.level:
            if level > self.level:   # warn once per level reached
                pct = max(0, round(remaining * 100))
                if level is BatteryLevel.LOW:
                    n = Notice(Severity.WARNING, f"Low battery level! Return advised ({pct}%)")
                elif level is BatteryLevel.CRITICAL:
                    n = Notice(Severity.CRITICAL, f"Critical battery level! Land now ({pct}%)")
                else:
                    n = Notice(Severity.CRITICAL, f"Emergency battery level! Land now ({pct}%)")
                notices = (n,)
            self.level = level
            self._acted = min(self._acted, level)   # a fresh battery re-arms it
        action = Action.NONE
        if airborne and level >= BatteryLevel.CRITICAL and level > self._acted:
            self._acted = level
            critical, emergency_act = BAT_ACTIONS[inp.params.low_bat_act]
            action = critical if level is BatteryLevel.CRITICAL else emergency_act
        if not (notices or action):
            return None
        return Decision(notices, action, f"battery {level.name.lower()}")


class PositionCheck:
    """Position (GPS) loss: no 3D fix for COM_POS_FS_DELAY."""

    def __init__(self) -> None:
        self.gps_ok = True
        self.blind_descent = False    # landing without position (AUTO.LAND, as PX4 shows)
        self._lost_at_s: float | None = None

    def decide(self, inp: FailsafeInputs, airborne: bool,
               needs_position: bool) -> Decision | None:
        """needs_position: does the active mode steer by position?"""
        fix = inp.gps_fix_type
        assert fix is not None
        if fix >= GPS_3D_FIX:
            self._lost_at_s = None
            if not self.gps_ok:
                self.gps_ok = True
                self.blind_descent = False
                return Decision((Notice(Severity.INFO, "GPS fix regained: position valid"),))
            return None
        if self._lost_at_s is None:
            self._lost_at_s = inp.t_s
        notices: tuple[Notice, ...] = ()
        if self.gps_ok and inp.t_s - self._lost_at_s >= inp.params.pos_fs_delay_s:
            self.gps_ok = False
            notices = (Notice(Severity.CRITICAL, "GPS lost: no position estimate"),)
        action = Action.NONE
        if not self.gps_ok and airborne and not self.blind_descent and needs_position:
            action = Action.DESCEND
        return Decision(notices, action, "no position") if notices or action else None


class GeofenceCheck:
    """GF_MAX_HOR_DIST / GF_MAX_VER_DIST about home and the uploaded fence (airborne only)."""

    def __init__(self) -> None:
        self.fence = Fence()
        self.breached = False
        self._inside_since_s: float | None = None

    def set_fence(self, fence: Fence) -> None:
        """A new fence (not breached yet)."""
        self.fence = fence
        self.breached = False

    def decide(self, inp: FailsafeInputs) -> Decision | None:
        """(Only airborne, with GF_ACTION set.)"""
        p, e, home = inp.params, inp.est, inp.home_ned_m
        max_hor_m, max_ver_m = p.gf_max_hor_m, p.gf_max_ver_m
        n, east, d = e[POS_N], e[POS_E], e[POS_D]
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
            if self.breached:  # (a vehicle hovering on the line must not chatter)
                if self._inside_since_s is None:
                    self._inside_since_s = inp.t_s
                elif inp.t_s - self._inside_since_s >= FENCE_REARM_S:
                    self.breached = False
                    return Decision((Notice(Severity.INFO, "Geofence: back inside"),))
            return None
        self._inside_since_s = None
        if self.breached:
            return None
        self.breached = True
        return Decision((Notice(Severity.CRITICAL, f"Geofence breached: {why}"),),
                        GF_ACTIONS.get(p.gf_action, Action.WARN), "geofence")

