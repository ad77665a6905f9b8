"""The vehicle's limits on what any client may ask for: one implementation for every transport.

A usable setpoint with values past the vehicle's limits is clamped to them (the parameters
MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP/DN, MPC_ACC_*, MPC_TILTMAX_AIR, MC_*RATE_MAX; thrust 0..1;
positions within MAX_HORIZONTAL_M / MAX_ALTITUDE_M of the local origin), whether it came over
MAVLink, Zenoh, the Python API or a scenario; the port says so once per kind.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from sitl.autopilot.setpoint import (
    SP_ACC, SP_KIND, SP_POS, SP_Q, SP_RATES, SP_THRUST, SP_VEL, SP_YAW, SP_YAWRATE, SetpointKind,
)

GRAVITY_MPS2 = 9.80665
MAX_HORIZONTAL_M = 100_000.0   # |north|, |east| of any target about the local origin
MAX_ALTITUDE_M = 10_000.0      # highest target above the local origin
MAX_DEPTH_M = 1_000.0          # lowest target below it (the ground stops the vehicle anyway)


def position_problem(n: float, e: float, d: float) -> str | None:
    """Why a local NED target (m) cannot be flown to, or None; NaN components are 'unset'."""
    for v in (n, e, d):
        if math.isinf(v):
            return "not finite"
    if abs(n) > MAX_HORIZONTAL_M or abs(e) > MAX_HORIZONTAL_M:
        return f"more than {MAX_HORIZONTAL_M:g} m from the origin"
    if d < -MAX_ALTITUDE_M or d > MAX_DEPTH_M:
        return f"altitude outside -{MAX_DEPTH_M:g}..{MAX_ALTITUDE_M:g} m"
    return None


def _clip(row: np.ndarray, col: int, lo: float, hi: float) -> bool:
    v = row[col]
    if v != v:
        return False
    c = min(hi, max(lo, v))
    row[col] = c
    return c != v


def _clip_norm2(row: np.ndarray, cols: slice, limit: float) -> bool:
    """Scale the first two components of row[cols] to a horizontal norm <= limit."""
    x, y = row[cols][:2]
    if x != x or y != y:   # one axis unset: clip each on its own
        a = _clip(row, cols.start, -limit, limit)
        return _clip(row, cols.start + 1, -limit, limit) or a
    n = math.hypot(x, y)
    if n <= limit:
        return False
    row[cols.start] = x * limit / n
    row[cols.start + 1] = y * limit / n
    return True


def _limit_tilt(q: np.ndarray, tilt_max_rad: float) -> np.ndarray | None:
    """q (w, x, y, z; NED <- FRD) with its tilt (swing off the vertical) limited, or None."""
    w, x, y, z = q
    t = math.hypot(w, z)
    if t < 1e-9:   # upside down about a horizontal axis: keep the yaw-free level attitude
        twist = np.array([1.0, 0.0, 0.0, 0.0])
    else:
        twist = np.array([w / t, 0.0, 0.0, z / t])
    # swing = q * conj(twist): a rotation about a horizontal axis
    tw, _, _, tz = twist
    sw = w * tw + z * tz
    sx = x * tw - y * tz
    sy = y * tw + x * tz
    sz = z * tw - w * tz
    norm = math.sqrt(sx * sx + sy * sy + sz * sz)
    angle = 2.0 * math.atan2(norm, abs(sw))
    if angle <= tilt_max_rad:
        return None
    axis = np.array([sx, sy, sz]) * (1.0 if sw >= 0 else -1.0) / norm
    half = 0.5 * tilt_max_rad
    s = np.array([math.cos(half), *(math.sin(half) * axis)])
    # q' = swing' * twist
    a0, a1, a2, a3 = s
    b0, b1, b2, b3 = twist
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                     a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                     a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])


def clamp_setpoint(row: np.ndarray, params: Mapping[str, float]) -> list[str]:
    """Clamp an offboard setpoint row in place to the vehicle's limits; the kinds clamped.

    Finite values only reach here (decoders refuse Inf); NaN components mean "not set"."""
    clamped: list[str] = []
    kind = int(row[SP_KIND])
    yaw_rate_max = math.radians(params["MC_YAWRATE_MAX"])
    if kind == SetpointKind.TRAJECTORY:
        p = SP_POS.start
        if (_clip(row, p, -MAX_HORIZONTAL_M, MAX_HORIZONTAL_M)
                | _clip(row, p + 1, -MAX_HORIZONTAL_M, MAX_HORIZONTAL_M)
                | _clip(row, p + 2, -MAX_ALTITUDE_M, MAX_DEPTH_M)):
            clamped.append("position")
        if _clip_norm2(row, SP_VEL, params["MPC_XY_VEL_MAX"]):
            clamped.append("horizontal velocity (MPC_XY_VEL_MAX)")
        if _clip(row, SP_VEL.start + 2, -params["MPC_Z_VEL_MAX_UP"], params["MPC_Z_VEL_MAX_DN"]):
            clamped.append("vertical velocity (MPC_Z_VEL_MAX_UP/DN)")
        acc_xy = GRAVITY_MPS2 * math.tan(math.radians(params["MPC_TILTMAX_AIR"]))
        if _clip_norm2(row, SP_ACC, acc_xy):
            clamped.append("horizontal acceleration (MPC_TILTMAX_AIR)")
        if _clip(row, SP_ACC.start + 2, -params["MPC_ACC_UP_MAX"], params["MPC_ACC_DOWN_MAX"]):
            clamped.append("vertical acceleration (MPC_ACC_UP/DOWN_MAX)")
        yaw = row[SP_YAW]
        if yaw == yaw:
            row[SP_YAW] = math.remainder(yaw, 2.0 * math.pi)   # huge angles are still angles
    elif kind in (SetpointKind.ATTITUDE, SetpointKind.RATES):
        if _clip(row, SP_THRUST, 0.0, 1.0):
            clamped.append("thrust (0..1)")
        if kind == SetpointKind.ATTITUDE:
            q = _limit_tilt(row[SP_Q], math.radians(params["MPC_TILTMAX_AIR"]))
            if q is not None:
                row[SP_Q] = q
                clamped.append("tilt (MPC_TILTMAX_AIR)")
        else:
            r = SP_RATES.start
            limits = (math.radians(params["MC_ROLLRATE_MAX"]),
                      math.radians(params["MC_PITCHRATE_MAX"]), yaw_rate_max)
            if any([_clip(row, r + k, -lim, lim) for k, lim in enumerate(limits)]):
                clamped.append("body rates (MC_*RATE_MAX)")
    if _clip(row, SP_YAWRATE, -yaw_rate_max, yaw_rate_max):
        clamped.append("yaw rate (MC_YAWRATE_MAX)")
    return clamped
