"""Mixer: the inverse of the layout's allocation, with PX4-like saturation priorities.

Works in squared-speed space s_k = Omega_k**2, where the allocation is linear.  Collective thrust
and roll/pitch are fitted first: if they cannot all be met, thrust is shifted (along the thrust
column) as little as possible and, only if that is not enough, roll/pitch are scaled down.  Yaw is
added last, scaled down as far as needed to stay within the rotor limits: yaw is given up first.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _thrust_shift(s, b0, n, lo, hi):
    """Interval [k_lo, k_hi] of shifts s + k b0 that keep every rotor in [lo, hi]."""
    k_lo = -1e300
    k_hi = 1e300
    for k in range(n):
        if b0[k] > 1e-12:
            k_lo = max(k_lo, (lo - s[k]) / b0[k])
            k_hi = min(k_hi, (hi - s[k]) / b0[k])
        elif s[k] < lo or s[k] > hi:
            return 1.0, 0.0  # empty
    return k_lo, k_hi


@njit(cache=True)
def _yaw_fraction(s, sy, n, lo, hi):
    """Largest alpha in [0, 1] with s + alpha sy inside [lo, hi] for every rotor, or -1."""
    a_lo = 0.0
    a_hi = 1.0
    for k in range(n):
        if sy[k] > 0.0:
            a_lo = max(a_lo, (lo - s[k]) / sy[k])
            a_hi = min(a_hi, (hi - s[k]) / sy[k])
        elif sy[k] < 0.0:
            a_lo = max(a_lo, (hi - s[k]) / sy[k])
            a_hi = min(a_hi, (lo - s[k]) / sy[k])
        elif s[k] < lo or s[k] > hi:
            return -1.0
    return a_hi if a_lo <= a_hi else -1.0


MIX_WORK_ROWS = 5   # mix_into's scratch rows


@njit(cache=True)
def mix(mix_m: np.ndarray, n: int, thrust_n: float, tx: float, ty: float, tz: float,
        speed_min: float, speed_max: float, out_speed: np.ndarray) -> tuple:
    """Rotor speeds (out_speed[:n], rad/s) for a wrench demand; returns (sat_rp, sat_yaw).

    mix_m is the (R, 4) inverse allocation: s = mix_m @ [thrust, tx, ty, tz].
    """
    return mix_into(mix_m, n, thrust_n, tx, ty, tz, speed_min, speed_max, out_speed,
                    np.empty((MIX_WORK_ROWS, n)))


@njit(cache=True)
def mix_into(mix_m: np.ndarray, n: int, thrust_n: float, tx: float, ty: float, tz: float,
             speed_min: float, speed_max: float, out_speed: np.ndarray, work: np.ndarray
             ) -> tuple:
    """``mix`` with its scratch rows given (work: (MIX_WORK_ROWS, >= n)), so a fleet's
    control tick allocates nothing per vehicle."""
    lo = speed_min * speed_min
    hi = speed_max * speed_max
    s, rp, b0, sy, trial = work[0], work[1], work[2], work[3], work[4]
    for k in range(n):
        b0[k] = mix_m[k, 0]
        s[k] = mix_m[k, 0] * thrust_n
        rp[k] = mix_m[k, 1] * tx + mix_m[k, 2] * ty
        sy[k] = mix_m[k, 3] * tz
        trial[k] = s[k] + rp[k]
    sat_rp = False
    # thrust and roll/pitch exactly, with as much yaw as fits (all of it when feasible)
    alpha = _yaw_fraction(trial, sy, n, lo, hi)
    if alpha < 0.0:
        # they do not fit: shift thrust as little as possible, and if even that is not
        # enough, keep the largest feasible fraction of roll/pitch (bisection)
        sat_rp = True
        k_lo, k_hi = _thrust_shift(trial, b0, n, lo, hi)
        lam = 1.0
        if k_lo > k_hi:
            a, b = 0.0, 1.0
            for _ in range(30):
                mid = 0.5 * (a + b)
                for k in range(n):
                    trial[k] = s[k] + mid * rp[k]
                k_lo, k_hi = _thrust_shift(trial, b0, n, lo, hi)
                if k_lo <= k_hi:
                    a = mid
                else:
                    b = mid
            lam = a
            for k in range(n):
                trial[k] = s[k] + lam * rp[k]
            k_lo, k_hi = _thrust_shift(trial, b0, n, lo, hi)
            if k_lo > k_hi:  # cannot happen when lo <= hi; stay safe
                k_lo = k_hi = 0.0
        shift = min(max(0.0, k_lo), k_hi)
        for k in range(n):
            trial[k] += shift * b0[k]
        alpha = max(0.0, _yaw_fraction(trial, sy, n, lo, hi))
    sat_yaw = alpha < 1.0
    for k in range(n):
        v = min(hi, max(lo, trial[k] + alpha * sy[k]))
        out_speed[k] = math.sqrt(v)
    return sat_rp, sat_yaw
