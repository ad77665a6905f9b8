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
def mix(mix_m: np.ndarray, n: int, thrust_n: float, tx: float, ty: float, tz: float,
        speed_min: float, speed_max: float, out_speed: np.ndarray) -> tuple:
    """Rotor speeds (out_speed[:n], rad/s) for a wrench demand; returns (sat_rp, sat_yaw).

    mix_m is the (R, 4) inverse allocation: s = mix_m @ [thrust, tx, ty, tz].
    """
    lo = speed_min * speed_min
    hi = speed_max * speed_max
    s = np.empty(n)
    rp = np.empty(n)
    b0 = np.empty(n)
    sy = np.empty(n)
    for k in range(n):
        b0[k] = mix_m[k, 0]
        s[k] = mix_m[k, 0] * thrust_n
        rp[k] = mix_m[k, 1] * tx + mix_m[k, 2] * ty
        sy[k] = mix_m[k, 3] * tz
    sat_rp = False
    trial = np.empty(n)
    for k in range(n):
        trial[k] = s[k] + rp[k]
    k_lo, k_hi = _thrust_shift(trial, b0, n, lo, hi)
    if k_lo > k_hi:
        # roll/pitch alone do not fit: largest feasible fraction of them, by bisection
        sat_rp = True
        a, b = 0.0, 1.0
        for _ in range(30):
            lam = 0.5 * (a + b)
            for k in range(n):
                trial[k] = s[k] + lam * rp[k]
            k_lo, k_hi = _thrust_shift(trial, b0, n, lo, hi)
            if k_lo <= k_hi:
                a = lam
            else:
                b = lam
        for k in range(n):
            trial[k] = s[k] + a * rp[k]
        k_lo, k_hi = _thrust_shift(trial, b0, n, lo, hi)
        if k_lo > k_hi:  # not even pure thrust fits (cannot happen when lo <= hi)
            k_lo = k_hi = 0.0
    shift = min(max(0.0, k_lo), k_hi)
    if shift != 0.0:
        sat_rp = True
    for k in range(n):
        s[k] = trial[k] + shift * b0[k]
    # yaw last: the largest fraction that stays within the limits
    alpha = 1.0
    for k in range(n):
        if sy[k] > 0.0:
            alpha = min(alpha, (hi - s[k]) / sy[k])
        elif sy[k] < 0.0:
            alpha = min(alpha, (lo - s[k]) / sy[k])
    alpha = max(0.0, alpha)
    sat_yaw = alpha < 1.0
    for k in range(n):
        v = min(hi, max(lo, s[k] + alpha * sy[k]))
        out_speed[k] = math.sqrt(v)
    return sat_rp, sat_yaw
