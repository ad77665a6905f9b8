"""What a failsafe check reads and what it decides: FailsafeInputs in, a Decision out.

Actions are ordered by severity (a failsafe never downgrades the one in progress); the tables
map PX4's action parameters onto them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sitl.autopilot.modes import Notice
from sitl.autopilot.parameters import Parameters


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
