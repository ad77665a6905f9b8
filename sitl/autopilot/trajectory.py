"""Smooth setpoints for autonomous moves: a straight line with speed and acceleration limits.

Each control tick moves a setpoint (position + velocity feed-forward) towards the target along
the line to it, accelerating up to the speed limit and braking so that it stops on the target
(a trapezoidal speed profile).  Horizontal and vertical limits are honoured separately, as
PX4's MPC_XY_CRUISE / MPC_Z_VEL_MAX_UP / MPC_Z_VEL_MAX_DN and MPC_ACC_* do.
"""

from __future__ import annotations

import math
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


def _scale_for(direction, xy: float, up: float, down: float) -> float:
    """Largest magnitude along direction whose horizontal/vertical parts respect the limits."""
    h = math.hypot(direction[0], direction[1])
    v = direction[2]
    m = math.inf
    if h > 1e-9:
        m = min(m, xy / h)
    if v < -1e-9:
        m = min(m, up / -v)
    elif v > 1e-9:
        m = min(m, down / v)
    return m


class LineTrajectory:
    """A position/velocity setpoint that travels to a target and stops there."""

    def __init__(self, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray | None = None) -> None:
        self.pos_ned_m = np.array(pos_ned_m, dtype=float)
        self.vel_ned_mps = np.zeros(3) if vel_ned_mps is None else np.array(vel_ned_mps, float)
        self.target_ned_m = self.pos_ned_m.copy()
        self.acc_ned_mps2 = np.zeros(3)   # the last tick's change of velocity (feed-forward)

    def set_target(self, target_ned_m: np.ndarray) -> None:
        self.target_ned_m = np.array(target_ned_m, dtype=float)

    @property
    def arrived(self) -> bool:
        """True once the setpoint rests on the target."""
        return bool(np.all(self.pos_ned_m == self.target_ned_m) and not self.vel_ned_mps.any())

    def update(self, dt_s: float, lim: Limits) -> None:
        """Advance the setpoint by dt_s (plain floats: this runs every control tick)."""
        p, v, t = self.pos_ned_m, self.vel_ned_mps, self.target_ned_m
        e0, e1, e2 = t[0] - p[0], t[1] - p[1], t[2] - p[2]
        v0, v1, v2 = float(v[0]), float(v[1]), float(v[2])
        dist = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        speed_now = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if dist < 1e-9:
            if speed_now == 0.0:
                self.acc_ned_mps2 = np.zeros(3)
                self.pos_ned_m = t.copy()  # close enough: on the target
                return
            direction = (-v0 / speed_now, -v1 / speed_now, -v2 / speed_now)
            desired = (0.0, 0.0, 0.0)
            amax = 0.0
        else:
            direction = (e0 / dist, e1 / dist, e2 / dist)
            vmax = _scale_for(direction, lim.speed_xy, lim.speed_up, lim.speed_down)
            # braking decelerates against the direction of travel: its limit is the opposite one
            amax = _scale_for((-direction[0], -direction[1], -direction[2]), lim.acc_xy,
                              lim.acc_up, lim.acc_down)
            speed = min(vmax, math.sqrt(2.0 * amax * dist))
            desired = (direction[0] * speed, direction[1] * speed, direction[2] * speed)
        d0, d1, d2 = desired[0] - v0, desired[1] - v1, desired[2] - v2
        dvn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dvn > 0.0:
            dv_dir = (d0 / dvn, d1 / dvn, d2 / dvn)
            step = min(dvn, _scale_for(dv_dir, lim.acc_xy, lim.acc_up, lim.acc_down) * dt_s)
            v0, v1, v2 = v0 + dv_dir[0] * step, v1 + dv_dir[1] * step, v2 + dv_dir[2] * step
        m0, m1, m2 = v0 * dt_s, v1 * dt_s, v2 * dt_s
        new_speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if math.sqrt(m0 * m0 + m1 * m1 + m2 * m2) >= dist and \
                m0 * e0 + m1 * e1 + m2 * e2 >= 0.0 and new_speed <= amax * dt_s * 2.0 + 1e-9:
            # close enough to stop on the target this tick
            self.acc_ned_mps2 = np.zeros(3)  # a last tiny step: no feed-forward kick
            self.pos_ned_m = t.copy()
            self.vel_ned_mps = np.zeros(3)
            return
        inv = 1.0 / dt_s if dt_s > 0 else 0.0
        self.acc_ned_mps2 = np.array(((v0 - v[0]) * inv, (v1 - v[1]) * inv, (v2 - v[2]) * inv))
        self.pos_ned_m = np.array((p[0] + m0, p[1] + m1, p[2] + m2))
        self.vel_ned_mps = np.array((v0, v1, v2))


class YawTrajectory:
    """A heading setpoint that turns towards a target at a limited rate."""

    def __init__(self, yaw_rad: float) -> None:
        self.yaw_rad = yaw_rad
        self.target_rad = yaw_rad
        self.rate_radps = 0.0

    def set_target(self, yaw_rad: float) -> None:
        # turn the short way: keep the target within pi of the current setpoint
        self.target_rad = self.yaw_rad + math.remainder(yaw_rad - self.yaw_rad, 2.0 * math.pi)

    def update(self, dt_s: float, max_rate_radps: float) -> None:
        err = self.target_rad - self.yaw_rad
        step = max(-max_rate_radps * dt_s, min(max_rate_radps * dt_s, err))
        self.yaw_rad += step
        self.rate_radps = step / dt_s if dt_s > 0 else 0.0
