"""The individual failsafe checks: each reads a FailsafeInputs and returns a Decision (or None).

A check keeps only its own memory (since when a condition holds, what it already reported or
acted on); it never changes the vehicle.  The commander carries out what a Decision asks for
(sitl.autopilot.failsafe explains the order and the rules).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sitl.autopilot.geofence import Fence
from sitl.autopilot.modes import Notice, Severity
from sitl.autopilot.parameters import Parameters
from sitl.physics.state import PITCH, POS_D, POS_E, POS_N, ROLL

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


@dataclass(frozen=True, slots=True)
class Decision:
    """What a check wants done: post `notices` (in order), then react with `action`.

    A reaction above WARN is weighed against the one in progress and announced as
    "Failsafe: {cause}, ..." (Failsafes.arbitrate), unless `forced` (crash detection, offboard
    loss): then it is carried out as it is.  A DISARM posts `disarm_text`."""

    notices: tuple[Notice, ...] = ()
    action: Action = Action.NONE
    cause: str = ""
    forced: bool = False
    disarm_text: str = "Disarmed"


@dataclass(frozen=True, slots=True)
class FailsafeParams:
    """The parameters the checks read, taken again whenever Parameters.version moves."""

    version: int
    crash_vd_mps: float        # FD_CRASH_VZ (inf: impact detection off)
    fail_roll_rad: float
    fail_pitch_rad: float
    roll_trigger_s: float
    pitch_trigger_s: float
    dl_loss_s: float           # COM_DL_LOSS_T
    dll_act: int               # NAV_DLL_ACT
    bat_thresholds: tuple[float, float, float]   # low, critical, emergency (fractions)
    low_bat_act: int           # COM_LOW_BAT_ACT
    pos_fs_delay_s: float      # COM_POS_FS_DELAY
    gf_action: int
    gf_max_hor_m: float
    gf_max_ver_m: float

    @classmethod
    def of(cls, p: Parameters) -> "FailsafeParams":
        """Read them from p now."""
        vz = p["FD_CRASH_VZ"]
        return cls(p.version, vz if vz > 0.0 else math.inf, math.radians(p["FD_FAIL_R"]),
                   math.radians(p["FD_FAIL_P"]), p["FD_FAIL_R_TTRI"], p["FD_FAIL_P_TTRI"],
                   p["COM_DL_LOSS_T"], int(p["NAV_DLL_ACT"]),
                   (p["BAT_LOW_THR"], p["BAT_CRIT_THR"], p["BAT_EMERGEN_THR"]),
                   int(p["COM_LOW_BAT_ACT"]), p["COM_POS_FS_DELAY"], int(p["GF_ACTION"]),
                   p["GF_MAX_HOR_DIST"], p["GF_MAX_VER_DIST"])


@dataclass(frozen=True, slots=True)
class FailsafeInputs:
    """What one periodic check reads.  est: the estimate row as floats; height_m: above the
    ground plane; wall_s: time.monotonic() now; battery_remaining (0..1) and gps_fix_type are
    None when no battery / sensors are bound."""

    t_s: float
    est: list[float]
    height_m: float
    wall_s: float
    battery_remaining: float | None
    gps_fix_type: int | None
    home_ned_m: np.ndarray
    params: FailsafeParams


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
        self.fence = fence
        self.breached = False

    def decide(self, inp: FailsafeInputs) -> Decision | None:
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

