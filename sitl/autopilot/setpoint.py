"""Layout of the controller's setpoint, gain and output arrays (one row per vehicle).

A setpoint row says which loop the cascade enters at (its kind) and carries that loop's inputs.
Trajectory setpoints follow PX4's trajectory_setpoint: each position, velocity and acceleration
component may be NaN ("not controlled"); position components that are set add a P term to the
velocity feed-forward, velocity components that are set add a PID term to the acceleration
feed-forward.  Yaw NaN keeps the current heading; yaw rate NaN means zero feed-forward.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import IntEnum

import numpy as np


class SetpointKind(IntEnum):
    """Where the cascade is entered."""

    OFF = 0          # disarmed: rotors stopped
    IDLE = 1         # armed on the ground: rotors at idle
    TRAJECTORY = 2   # position / velocity / acceleration (+ yaw or yaw rate)
    ATTITUDE = 3     # attitude quaternion + collective thrust 0..1 (+ yaw-rate feed-forward)
    RATES = 4        # body rates + collective thrust 0..1
    ROTORS = 5       # direct rotor speeds (rad/s)


MAX_ROTORS = 8

# --- setpoint columns ------------------------------------------------------------------------
SP_KIND = 0
SP_POS = slice(1, 4)          # m NED
SP_VEL = slice(4, 7)          # m/s NED
SP_ACC = slice(7, 10)         # m/s^2 NED
SP_YAW = 10                   # rad
SP_YAWRATE = 11               # rad/s
SP_Q = slice(12, 16)          # q_ned_frd
SP_RATES = slice(16, 19)      # rad/s FRD
SP_THRUST = 19                # collective, fraction of the maximum thrust
SP_ROTORS = slice(20, 20 + MAX_ROTORS)  # rad/s
SP_DIM = 20 + MAX_ROTORS

# --- gain columns (from parameters; see gains_row) ------------------------------------------
G_RATE_P = slice(0, 3)
G_RATE_I = slice(3, 6)
G_RATE_D = slice(6, 9)
G_RATE_INT_LIM = slice(9, 12)
G_ATT_P = slice(12, 15)
G_RATE_MAX = slice(15, 18)    # rad/s
G_POS_P = slice(18, 21)       # xy, xy, z
G_VEL_P = slice(21, 24)
G_VEL_I = slice(24, 27)
G_VEL_D = slice(27, 30)
G_VEL_MAX_XY = 30
G_VEL_MAX_UP = 31
G_VEL_MAX_DN = 32
G_TILT_MAX = 33               # rad
G_THR_MIN = 34                # fraction of maximum thrust
G_THR_MAX = 35
G_DIM = 36

# --- controller memory columns ----------------------------------------------------------------
C_VEL_INT = slice(0, 3)       # m/s^2
C_RATE_INT = slice(3, 6)      # rad/s^2
C_PREV_RATE = slice(6, 9)     # rad/s, for the D term on measurement
C_PREV_VEL = slice(9, 12)     # m/s
C_PREV_VALID = 12             # 1 once the previous values exist
C_DIM = 13

# --- controller outputs (for telemetry and logs) ----------------------------------------------
O_THRUST_N = 0
O_Q = slice(1, 5)             # attitude target q_ned_frd
O_RATES = slice(5, 8)         # body-rate target
O_ACC = slice(8, 11)          # acceleration target (NED)
O_VEL = slice(11, 14)         # velocity target (NED), NaN where not controlled
O_TORQUE = slice(14, 17)      # torque demand (N m, FRD)
O_SAT_RP = 17                 # 1 when roll/pitch or thrust had to give way in the mixer
O_SAT_YAW = 18                # 1 when yaw was reduced
O_DIM = 19


def empty_setpoints(n: int) -> np.ndarray:
    """n setpoint rows of kind OFF, everything else NaN (not set)."""
    sp = np.full((n, SP_DIM), np.nan)
    sp[:, SP_KIND] = SetpointKind.OFF
    return sp


def setpoint_row(kind: SetpointKind, *, pos: Sequence[float] | None = None,
                 vel: Sequence[float] | None = None, acc: Sequence[float] | None = None,
                 yaw: float | None = None, yaw_rate: float | None = None,
                 q: Sequence[float] | None = None, rates: Sequence[float] | None = None,
                 thrust: float | None = None,
                 rotor_speeds: Sequence[float] | None = None) -> np.ndarray:
    """One setpoint row of the given kind; None fields (and NaN entries) are not controlled."""
    row = np.full(SP_DIM, np.nan)
    row[SP_KIND] = kind
    for sl, v in ((SP_POS, pos), (SP_VEL, vel), (SP_ACC, acc), (SP_Q, q), (SP_RATES, rates)):
        if v is not None:
            row[sl] = v
    if rotor_speeds is not None:
        row[SP_ROTORS.start:SP_ROTORS.start + len(rotor_speeds)] = rotor_speeds
    row[SP_YAW] = np.nan if yaw is None else yaw
    row[SP_YAWRATE] = np.nan if yaw_rate is None else yaw_rate
    row[SP_THRUST] = np.nan if thrust is None else thrust
    return row
