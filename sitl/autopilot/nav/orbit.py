"""ORBIT (PX4's Orbit, POSCTL sub mode 1): circle a centre at a radius and tangential speed.

As PX4's FlightTaskOrbit: the vehicle first flies a line to the closest point of the circle
(at MPC_XY_CRUISE, facing the circle), then circles with a tangential velocity feed-forward,
a radial correction of (radius - distance) per second and the centripetal acceleration.  The
sign of the speed is the direction: positive clockwise seen from above.  The radius is kept
within 1 m .. MC_ORBIT_RAD_MAX, the speed below 10 m/s, and the centripetal acceleration
v^2 / r below 2 m/s^2 (a smaller radius wins over speed).  The heading follows the yaw
behaviour of MAV_CMD_DO_ORBIT (ORBIT_YAW_BEHAVIOUR), turning at most MPC_YAWRAUTO_MAX.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.autopilot.nav.base import NavContext, NavMode
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.setpoint import (
    SP_ACC, SP_KIND, SP_POS, SP_VEL, SP_YAW, SP_YAWRATE, SetpointKind,
)
from sitl.autopilot.trajectory import YawTrajectory
from sitl.physics.state import POS, YAW

RADIUS_MIN_M = 1.0
SPEED_MAX_MPS = 10.0
ACC_MAX_MPS2 = 2.0
DEFAULT_RADIUS_M = 1.0      # PX4 starts an orbit at its smallest radius and 1 m/s
DEFAULT_SPEED_MPS = 1.0

YAW_FRONT_TO_CENTRE, YAW_HOLD_INITIAL, YAW_UNCONTROLLED, YAW_TANGENT, YAW_RC = range(5)


@dataclass(frozen=True)
class OrbitStatus:
    """What ORBIT_EXECUTION_STATUS reports: signed radius (+ clockwise), centre NED, yaw mode."""

    radius_m: float
    centre_n_m: float
    centre_e_m: float
    centre_d_m: float
    yaw_behaviour: int


def limited(radius_m: float, speed_mps: float, radius_max_m: float) -> tuple[float, float]:
    """PX4's orbit limits: radius within 1 .. radius_max_m, |speed| below 10 m/s, and the
    centripetal acceleration below 2 m/s^2 (the speed gives way); speed keeps its sign."""
    r = min(max(abs(radius_m), RADIUS_MIN_M), max(radius_max_m, RADIUS_MIN_M))
    v = min(abs(speed_mps), SPEED_MAX_MPS, math.sqrt(ACC_MAX_MPS2 * r))
    return r, math.copysign(v, speed_mps)


class OrbitMode(NavMode):
    """Fly to the circle, then around it."""

    def __init__(self, ctx: NavContext, mode: FlightMode) -> None:
        super().__init__(ctx, mode)
        self.radius_m = DEFAULT_RADIUS_M
        self.speed_mps = DEFAULT_SPEED_MPS
        self.centre_ned_m = np.zeros(3)
        self.yaw_behaviour = YAW_FRONT_TO_CENTRE
        self.approaching = True
        self._initial_yaw_rad = 0.0
        self._yaw: YawTrajectory | None = None

    def denied(self) -> str | None:
        """Only in the air."""
        st = self.ctx.state
        if not st.armed or st.landed:
            return "Orbit denied: not in air"
        return None

    def enter(self, centre_n_m: float | None = None, centre_e_m: float | None = None,
              centre_d_m: float | None = None, radius_m: float | None = None,
              speed_mps: float | None = None, yaw_behaviour: int | None = None) -> None:
        """Orbit about a centre (None: the current centre when orbiting, else the vehicle's
        position) at radius_m (sign: direction, + clockwise; None: keep) and tangential
        speed_mps (None: keep), heading by yaw_behaviour (None: MC_ORBIT_YAW_MOD)."""
        st = self.ctx.state
        pos, _ = self.ctx.guidance.est_pos_vel()
        orbiting = st.mode is self.mode
        if not orbiting:
            self.radius_m, self.speed_mps = DEFAULT_RADIUS_M, DEFAULT_SPEED_MPS
            self.centre_ned_m = pos.copy()
        clockwise = self.speed_mps >= 0.0
        if radius_m is not None:
            clockwise = radius_m > 0.0
            self.radius_m = abs(radius_m)
        speed = abs(self.speed_mps) if speed_mps is None else abs(speed_mps)
        self.radius_m, self.speed_mps = limited(self.radius_m, speed if clockwise else -speed,
                                                st.params["MC_ORBIT_RAD_MAX"])
        if centre_n_m is not None and centre_e_m is not None:
            self.centre_ned_m[:2] = (centre_n_m, centre_e_m)
        if centre_d_m is not None:
            self.centre_ned_m[2] = centre_d_m
        self.yaw_behaviour = int(st.params["MC_ORBIT_YAW_MOD"]) if yaw_behaviour is None \
            else yaw_behaviour
        est = st.est
        self._initial_yaw_rad = float(est[YAW]) if est is not None else 0.0
        self._yaw = YawTrajectory(self._initial_yaw_rad)
        self._approach(pos)

    def _approach(self, pos: np.ndarray) -> None:
        """Line to the closest point of the circle, at the orbit's altitude, facing it."""
        g = self.ctx.guidance
        c = self.centre_ned_m
        rel = pos[:2] - c[:2]
        d = float(np.hypot(*rel))
        unit = rel / d if d > 1e-6 else np.array([1.0, 0.0])
        target = np.array([c[0] + unit[0] * self.radius_m, c[1] + unit[1] * self.radius_m,
                           c[2]])
        g.speed_xy_mps = None
        g.start_line_here(target)
        assert g.yaw is not None
        to_circle = target[:2] - pos[:2]
        if float(np.hypot(*to_circle)) > 1.0:
            g.yaw.set_target(math.atan2(to_circle[1], to_circle[0]))
        self.approaching = True

    def status(self) -> OrbitStatus:
        """The orbit now (for ORBIT_EXECUTION_STATUS)."""
        c = self.centre_ned_m
        return OrbitStatus(math.copysign(self.radius_m, self.speed_mps), float(c[0]),
                           float(c[1]), float(c[2]), self.yaw_behaviour)

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """The approach line until it ends on the circle, then the circle."""
        g = self.ctx.guidance
        if self.approaching:
            g.track(dt_s, height_m, sp)
            if g.traj is not None and g.traj.arrived:
                self.approaching = False
                assert g.yaw is not None and self._yaw is not None
                self._yaw = YawTrajectory(g.yaw.yaw_rad)
            return
        est = self.ctx.state.est
        assert est is not None
        self._circle(dt_s, est, sp)
        g.hold_at(est)   # a mode entered next starts from the vehicle

    def _circle(self, dt_s: float, est: np.ndarray, sp: np.ndarray) -> None:
        c, r, v = self.centre_ned_m, self.radius_m, self.speed_mps
        pn, pe = float(est[POS][0]) - c[0], float(est[POS][1]) - c[1]
        d = math.hypot(pn, pe)
        un, ue = (pn / d, pe / d) if d > 1e-6 else (1.0, 0.0)
        sp[SP_KIND] = SetpointKind.TRAJECTORY
        sp[SP_VEL.start] = -ue * v + (r - d) * un
        sp[SP_VEL.start + 1] = un * v + (r - d) * ue
        sp[SP_VEL.start + 2] = 0.0
        sp[SP_POS.start + 2] = c[2]
        sp[SP_ACC.start] = -un * v * v / r
        sp[SP_ACC.start + 1] = -ue * v * v / r
        yaw, rate = self._yaw_target(un, ue, v / r)
        if yaw is None:
            return   # uncontrolled: the heading stays as it is
        assert self._yaw is not None
        self._yaw.set_target(yaw)
        self._yaw.update(dt_s, math.radians(self.ctx.state.params["MPC_YAWRAUTO_MAX"]))
        sp[SP_YAW] = self._yaw.yaw_rad
        sp[SP_YAWRATE] = rate if abs(self._yaw.target_rad - self._yaw.yaw_rad) < 1e-3 else \
            self._yaw.rate_radps

    def _yaw_target(self, un: float, ue: float, rate: float) -> tuple[float | None, float]:
        b = self.yaw_behaviour
        if b == YAW_UNCONTROLLED:
            return None, 0.0
        if b == YAW_HOLD_INITIAL or b == YAW_RC:
            return self._initial_yaw_rad, 0.0
        if b == YAW_TANGENT:
            s = 1.0 if self.speed_mps >= 0 else -1.0
            return math.atan2(s * un, -s * ue), rate
        return math.atan2(-ue, -un), rate
