"""Smooth setpoints for autonomous moves: a straight line with speed and acceleration limits.

Each control tick moves a setpoint (position + velocity feed-forward) towards the target along
the line to it, accelerating up to the speed limit and braking so that it stops on the target
(a trapezoidal speed profile).  Horizontal and vertical limits are honoured separately, as
PX4's MPC_XY_CRUISE / MPC_Z_VEL_MAX_UP / MPC_Z_VEL_MAX_DN and MPC_ACC_* do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass
class Limits:
    """Speed (m/s) and acceleration (m/s^2) limits; up/down are along -D/+D."""

    speed_xy: float
    speed_up: float
    speed_down: float
    acc_xy: float
    acc_up: float
    acc_down: float


def _scale_for(h: float, v: float, xy: float, up: float, down: float) -> float:
    """Largest magnitude along a direction whose horizontal/vertical parts respect the limits;
    h, v: the direction's horizontal length and its down component."""
    m = math.inf
    if h > 1e-9:
        m = min(m, xy / h)
    if v < -1e-9:
        m = min(m, up / -v)
    elif v > 1e-9:
        m = min(m, down / v)
    return m


Vec3 = tuple[float, float, float]
_ZERO3: Vec3 = (0.0, 0.0, 0.0)


def _vec3(v: Sequence[float] | np.ndarray) -> Vec3:
    x, y, z = np.asarray(v, dtype=float).tolist()
    return (x, y, z)


class LineTrajectory:
    """A position/velocity setpoint that travels to a target and stops there.

    The state is kept as tuples of plain floats (pos, vel, acc, target): update runs every
    control tick for every vehicle, and float arithmetic is much cheaper than numpy scalars
    and 3-element arrays (with the same IEEE results).  The *_ned_m arrays are copies.
    """

    def __init__(self, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray | None = None) -> None:
        self.pos: Vec3 = _vec3(pos_ned_m)
        self.vel: Vec3 = _ZERO3 if vel_ned_mps is None else _vec3(vel_ned_mps)
        self.target: Vec3 = self.pos
        self.acc: Vec3 = _ZERO3   # the last tick's change of velocity (feed-forward)
        # set when an update found the setpoint on the target at rest: from then on every
        # update would recompute the same state, so it returns at once (until set_target)
        self.at_rest = False

    @property
    def pos_ned_m(self) -> np.ndarray:
        return np.array(self.pos)

    @property
    def vel_ned_mps(self) -> np.ndarray:
        return np.array(self.vel)

    @property
    def acc_ned_mps2(self) -> np.ndarray:
        return np.array(self.acc)

    @property
    def target_ned_m(self) -> np.ndarray:
        return np.array(self.target)

    def set_target(self, target_ned_m: np.ndarray) -> None:
        self.target = _vec3(target_ned_m)
        self.at_rest = False

    @property
    def arrived(self) -> bool:
        """True once the setpoint rests on the target."""
        p, t, v = self.pos, self.target, self.vel
        return p[0] == t[0] and p[1] == t[1] and p[2] == t[2] and \
            v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0

    def update(self, dt_s: float, lim: Limits) -> None:
        """Advance the setpoint by dt_s (plain floats: this runs every control tick)."""
        if self.at_rest:
            return  # the stop on the target below repeats itself exactly: skip it
        p0, p1, p2 = self.pos
        vo0, vo1, vo2 = v0, v1, v2 = self.vel
        t = self.target
        e0, e1, e2 = t[0] - p0, t[1] - p1, t[2] - p2
        dist = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        speed_now = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if dist < 1e-9:
            if speed_now == 0.0:
                self.acc = _ZERO3
                self.pos = t  # close enough: on the target
                self.at_rest = True
                return
            desired0 = desired1 = desired2 = 0.0
            amax = 0.0
        else:
            dir0, dir1, dir2 = e0 / dist, e1 / dist, e2 / dist
            # _scale_for along the direction (speed) and against it (braking decelerates
            # against the direction of travel: its limit is the opposite one), inlined
            h = math.hypot(dir0, dir1)
            vmax = amax = math.inf
            if h > 1e-9:
                vmax, amax = lim.speed_xy / h, lim.acc_xy / h
                if not vmax < math.inf:
                    vmax = math.inf
                if not amax < math.inf:
                    amax = math.inf
            if dir2 < -1e-9:
                x, y = lim.speed_up / -dir2, lim.acc_down / -dir2
                vmax = x if x < vmax else vmax
                amax = y if y < amax else amax
            elif dir2 > 1e-9:
                x, y = lim.speed_down / dir2, lim.acc_up / dir2
                vmax = x if x < vmax else vmax
                amax = y if y < amax else amax
            speed = min(vmax, math.sqrt(2.0 * amax * dist))
            desired0, desired1, desired2 = dir0 * speed, dir1 * speed, dir2 * speed
        d0, d1, d2 = desired0 - v0, desired1 - v1, desired2 - v2
        dvn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dvn > 0.0:
            dv0, dv1, dv2 = d0 / dvn, d1 / dvn, d2 / dvn
            step = min(dvn, _scale_for(math.hypot(dv0, dv1), dv2, lim.acc_xy, lim.acc_up,
                                       lim.acc_down) * dt_s)
            v0, v1, v2 = v0 + dv0 * step, v1 + dv1 * step, v2 + dv2 * step
        m0, m1, m2 = v0 * dt_s, v1 * dt_s, v2 * dt_s
        new_speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if math.sqrt(m0 * m0 + m1 * m1 + m2 * m2) >= dist and \
                m0 * e0 + m1 * e1 + m2 * e2 >= 0.0 and new_speed <= amax * dt_s * 2.0 + 1e-9:
            # close enough to stop on the target this tick
            self.acc = _ZERO3  # a last tiny step: no feed-forward kick
            self.pos = t
            self.vel = _ZERO3
            return  # (the next tick takes the first return above, and sets at_rest)
        inv = 1.0 / dt_s if dt_s > 0 else 0.0
        self.acc = ((v0 - vo0) * inv, (v1 - vo1) * inv, (v2 - vo2) * inv)
        self.pos = (p0 + m0, p1 + m1, p2 + m2)
        self.vel = (v0, v1, v2)


def _positive(x: float) -> bool:
    """x has no sign bit (+0 as well)."""
    return math.copysign(1.0, x) > 0.0


class YawTrajectory:
    """A heading setpoint that turns towards a target at a limited rate."""

    def __init__(self, yaw_rad: float) -> None:
        self.yaw_rad = yaw_rad
        self.target_rad = yaw_rad
        self.rate_radps = 0.0

    def set_target(self, yaw_rad: float) -> None:
        # turn the short way: keep the target within pi of the current setpoint
        self.target_rad = self.yaw_rad + math.remainder(yaw_rad - self.yaw_rad, 2.0 * math.pi)

    def at_rest(self, dt_s: float, max_rate_radps: float) -> bool:
        """Would update(dt_s, max_rate_radps) leave yaw and rate exactly as they are?  (The
        error +0, so the step is +0 and the rate stays +0; a finite yaw that is not -0,
        which adding +0 would turn into +0.)"""
        yaw, rate = self.yaw_rad, self.rate_radps
        err = self.target_rad - yaw
        return err == 0.0 and _positive(err) and math.isfinite(yaw) and \
            max_rate_radps * dt_s > 0.0 and rate == 0.0 and _positive(rate) and \
            (yaw != 0.0 or _positive(yaw))

    def update(self, dt_s: float, max_rate_radps: float) -> None:
        err = self.target_rad - self.yaw_rad
        # max(-lim, min(lim, err)) spelt out: cheaper than the builtins, same result and the
        # same operand returned on ties and NaN (so the same signed zeros)
        lim = max_rate_radps * dt_s
        step = err if err < lim else lim
        if not step > -lim:
            step = -lim
        self.yaw_rad += step
        self.rate_radps = step / dt_s if dt_s > 0 else 0.0
