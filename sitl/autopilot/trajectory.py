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


def _scale_for(direction: np.ndarray, xy: float, up: float, down: float) -> float:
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
        """Advance the setpoint by dt_s."""
        e = self.target_ned_m - self.pos_ned_m
        dist = float(np.linalg.norm(e))
        v = self.vel_ned_mps
        if dist < 1e-9:
            if not v.any():
                self.acc_ned_mps2 = np.zeros(3)
                self.pos_ned_m = self.target_ned_m.copy()  # close enough: on the target
                return
            direction = -v / np.linalg.norm(v)
        else:
            direction = e / dist
        vmax = _scale_for(direction, lim.speed_xy, lim.speed_up, lim.speed_down)
        # braking decelerates against the direction of travel: its limit is the opposite one
        amax = _scale_for(-direction, lim.acc_xy, lim.acc_up, lim.acc_down)
        speed = min(vmax, math.sqrt(2.0 * amax * dist)) if dist >= 1e-9 else 0.0
        desired = direction * speed if dist >= 1e-9 else np.zeros(3)
        dv = desired - v
        dvn = float(np.linalg.norm(dv))
        dv_dir = dv / dvn if dvn > 0.0 else dv
        step = min(dvn, _scale_for(dv_dir, lim.acc_xy, lim.acc_up, lim.acc_down) * dt_s) \
            if dvn > 0.0 else 0.0
        v = v + dv_dir * step
        move = v * dt_s
        if float(np.linalg.norm(move)) >= dist and float(np.dot(move, e)) >= 0.0 and \
                float(np.linalg.norm(v)) <= amax * dt_s * 2.0 + 1e-9:
            # close enough to stop on the target this tick
            self.acc_ned_mps2 = -self.vel_ned_mps / dt_s if dt_s > 0 else np.zeros(3)
            self.pos_ned_m = self.target_ned_m.copy()
            self.vel_ned_mps = np.zeros(3)
            return
        self.acc_ned_mps2 = (v - self.vel_ned_mps) / dt_s if dt_s > 0 else np.zeros(3)
        self.pos_ned_m = self.pos_ned_m + move
        self.vel_ned_mps = v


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
