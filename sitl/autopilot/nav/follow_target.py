"""AUTO.FOLLOW_TARGET (PX4's Follow Target, AUTO sub mode 8): keep FLW_TGT_DST from a moving
target (FOLLOW_TARGET messages), at FLW_TGT_FA from its course, FLW_TGT_HT up, facing it.

As PX4's FlightTaskAutoFollowTarget and its target estimator:
- the target's position is filtered (FLW_TGT_RS: 0 raw, towards 1 smoother) and predicted by
  its velocity (the message's when it says it carries one, else from successive positions);
- the drone's place is the target plus FLW_TGT_DST along the follow angle FLW_TGT_FA from the
  target's course (0 in front, 180 behind, clockwise +); when the course turns, the drone
  swings around the target at no more than FLW_TGT_MAX_VEL;
- altitude (FLW_TGT_ALT_M): 0 and 1 (the ground is flat) keep FLW_TGT_HT above home, or more
  if the vehicle was higher; 2 stays FLW_TGT_HT above the target;
- the horizontal follow starts only within 3 m of that altitude (climb first);
- a target silent for 1.5 s (or never heard) is lost: the vehicle stops and hovers there,
  still in Follow Target, and follows again when it is heard from.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.nav.base import NavContext, NavMode
from sitl.autopilot.setpoint import (
    SP_ACC, SP_KIND, SP_POS, SP_VEL, SP_YAW, SP_YAWRATE, SetpointKind,
)
from sitl.physics.state import POS, YAW

TARGET_TIMEOUT_S = 1.5
ALT_ACCEPTANCE_M = 3.0
MIN_SPEED_FOR_COURSE_MPS = 0.5       # slower targets keep the last course
MIN_DISTANCE_FOR_YAW_M = 1.0
VEL_WINDOW_S = 0.8                   # positions the target's velocity is fitted to


class FollowTargetMode(NavMode):
    """Track the latest target estimate."""

    def __init__(self, ctx: NavContext, mode: FlightMode) -> None:
        super().__init__(ctx, mode)
        self._meas: tuple[float, np.ndarray, np.ndarray | None] | None = None  # t, pos, vel
        self._history: deque[tuple[float, np.ndarray]] = deque(maxlen=64)
        self._pos: np.ndarray | None = None      # filtered target position (NED)
        self._vel = np.zeros(3)                   # target velocity estimate
        self._course = (1.0, 0.0)                 # unit vector of the target's course
        self._bearing: float | None = None        # target -> drone bearing setpoint (rad)
        self._alt_d: float | None = None
        self._swing_radps = 0.0                   # how fast the bearing turns now
        self._swing_acc = 0.0                     # ... and how that changes (rad/s^2)

    def denied(self) -> str | None:
        """Only in the air (PX4 takes off first; here: take off, then follow)."""
        st = self.ctx.state
        if not st.armed or st.landed:
            return "Follow target denied: not in air"
        return None

    def target(self, t_s: float, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray | None) -> None:
        """A FOLLOW_TARGET: the target's position (NED m) at sim time t_s, and its velocity
        when the sender estimates one (else a straight-line fit of the last VEL_WINDOW_S of
        positions gives it: arrival jitter and repeated samples average out)."""
        hist = self._history
        if hist and t_s - hist[-1][0] >= TARGET_TIMEOUT_S:
            hist.clear()
        hist.append((t_s, pos_ned_m.copy()))
        while len(hist) > 2 and t_s - hist[0][0] > VEL_WINDOW_S:
            hist.popleft()
        if vel_ned_mps is not None:
            self._vel = vel_ned_mps.copy()
            self._meas = (t_s, pos_ned_m.copy(), vel_ned_mps)
            return
        t = np.array([h[0] for h in hist])
        if len(hist) < 2 or t[-1] - t[0] < 0.05:
            self._vel = np.zeros(3) if len(hist) < 2 else self._vel
            self._meas = (t_s, pos_ned_m.copy(), None)
            return
        p = np.array([h[1] for h in hist])
        tc = t - t.mean()
        self._vel = (tc[:, None] * (p - p.mean(axis=0))).sum(axis=0) / (tc * tc).sum()
        self._meas = (t_s, p.mean(axis=0) + self._vel * (t_s - t.mean()), None)

    def enter(self) -> None:
        """Start from where the vehicle is, heading unchanged, until a target is heard."""
        pos, _ = self.ctx.guidance.est_pos_vel()
        p = self.ctx.state.params
        self._alt_d = min(float(pos[2]), self.ctx.state.home_ned_m[2] - p["FLW_TGT_HT"])
        self._pos = None
        self._bearing = None
        self.ctx.guidance.enter_hold()

    def _lost(self) -> bool:
        m = self._meas
        return m is None or self.ctx.state.t_s - m[0] > TARGET_TIMEOUT_S

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """Follow the target; hover where the vehicle is while it is lost."""
        st = self.ctx.state
        g = self.ctx.guidance
        if self._lost() or st.est is None:
            if self._pos is not None:   # just lost: stop here
                self._pos = None
                g.enter_hold()
            g.track(dt_s, height_m, sp)
            return
        est = st.est
        target = self._estimate(dt_s)
        want = self._desired(dt_s, target)
        here = est[POS]
        sp[SP_KIND] = SetpointKind.TRAJECTORY
        if abs(want[2] - float(here[2])) < ALT_ACCEPTANCE_M:
            # feed-forward: the target's velocity and the swing around it
            b, swing = self._bearing, self._swing_radps * st.params["FLW_TGT_DST"]
            assert b is not None
            vel = self._vel.copy()
            vel[0] -= swing * math.sin(b)
            vel[1] += swing * math.cos(b)
            vel[2] = 0.0 if int(st.params["FLW_TGT_ALT_M"]) != 2 else vel[2]
            sp[SP_POS] = want
            sp[SP_VEL] = vel
            # and the acceleration of the swing (centripetal and along)
            dist, w = st.params["FLW_TGT_DST"], self._swing_radps
            c, sn = math.cos(b), math.sin(b)
            sp[SP_ACC.start] = -dist * w * w * c - dist * self._swing_acc * sn
            sp[SP_ACC.start + 1] = -dist * w * w * sn + dist * self._swing_acc * c
        else:   # climb (or descend) to the follow altitude first
            sp[SP_POS] = (float(here[0]), float(here[1]), want[2])
            sp[SP_VEL.start:SP_VEL.start + 2] = 0.0
        to_target = target[:2] - here[:2]
        if math.hypot(*to_target) > MIN_DISTANCE_FOR_YAW_M:
            sp[SP_YAW] = math.atan2(to_target[1], to_target[0])
        else:
            sp[SP_YAW] = float(est[YAW])
        sp[SP_YAWRATE] = math.nan
        g.hold_at(est)   # a mode entered next starts from the vehicle

    def _estimate(self, dt_s: float) -> np.ndarray:
        """The filtered, predicted target position now."""
        assert self._meas is not None
        t0, p0, _ = self._meas
        rs = self.ctx.state.params["FLW_TGT_RS"]
        tau = rs / max(1e-6, 1.0 - rs)       # 0.1 -> ~0.11 s
        predicted = p0 + self._vel * (self.ctx.state.t_s - t0)
        if self._pos is None:
            self._pos = predicted.copy()
        else:
            k = 1.0 if tau <= 0 else min(1.0, dt_s / tau)
            self._pos = self._pos + k * (predicted - self._pos)
        return self._pos

    def _swing(self, dt_s: float, err_rad: float, dist_m: float) -> None:
        """Turn the bearing towards err_rad more: at most FLW_TGT_MAX_VEL around the target,
        speeding up and braking at MPC_ACC_HOR, so the drone's setpoint stays flyable."""
        p = self.ctx.state.params
        rate_max = p["FLW_TGT_MAX_VEL"] / max(dist_m, 1.0)
        acc = p["MPC_ACC_HOR"] / max(dist_m, 1.0)
        want = math.copysign(min(rate_max, math.sqrt(2.0 * acc * abs(err_rad))), err_rad)
        step = acc * dt_s
        rate = self._swing_radps + max(-step, min(step, want - self._swing_radps))
        assert self._bearing is not None
        if dt_s > 0.0 and abs(rate * dt_s) > abs(err_rad) and rate * err_rad > 0:
            rate = err_rad / dt_s    # arrive without overshoot
        self._bearing += rate * dt_s
        self._swing_acc = (rate - self._swing_radps) / dt_s if dt_s > 0.0 else 0.0
        self._swing_radps = rate

    def _desired(self, dt_s: float, target: np.ndarray) -> np.ndarray:
        """The drone's place for this target estimate: distance, angle and altitude."""
        p = self.ctx.state.params
        speed = math.hypot(self._vel[0], self._vel[1])
        if speed > MIN_SPEED_FOR_COURSE_MPS:
            self._course = (self._vel[0] / speed, self._vel[1] / speed)
        dist = p["FLW_TGT_DST"]
        want_bearing = math.atan2(self._course[1], self._course[0]) + math.radians(
            p["FLW_TGT_FA"])
        if self._bearing is None:
            est = self.ctx.state.est
            assert est is not None
            rel = est[POS][:2] - target[:2]
            self._bearing = math.atan2(rel[1], rel[0]) if math.hypot(*rel) > 0.5 \
                else want_bearing
        self._swing(dt_s, math.remainder(want_bearing - self._bearing, 2.0 * math.pi), dist)
        if int(p["FLW_TGT_ALT_M"]) == 2:
            alt_d = float(target[2]) - p["FLW_TGT_HT"]
        else:
            assert self._alt_d is not None
            alt_d = self._alt_d
        return np.array([target[0] + dist * math.cos(self._bearing),
                         target[1] + dist * math.sin(self._bearing), alt_d])
