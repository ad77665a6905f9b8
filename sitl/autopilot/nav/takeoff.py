"""AUTO.TAKEOFF: climb straight up to an altitude above home, then hold."""

from __future__ import annotations

import numpy as np

from sitl.autopilot.guidance import ARRIVED_RADIUS_M
from sitl.autopilot.modes import FlightMode, LandedState, Notice, Severity
from sitl.autopilot.nav.base import NavMode
from sitl.physics.state import POS_D


class TakeoffMode(NavMode):
    """Climbs at MPC_TKO_SPEED (the guidance's takeoff limits); Hold once there."""

    landed_state = LandedState.TAKEOFF
    taking_off = True

    def enter(self, altitude_m: float | None = None) -> None:
        """Climb to altitude_m above home (None: MIS_TAKEOFF_ALT); from rest on the ground."""
        st, g = self.ctx.state, self.ctx.guidance
        alt = st.params["MIS_TAKEOFF_ALT"] if altitude_m is None else altitude_m
        pos, vel = g.est_pos_vel()
        target = np.array([pos[0], pos[1], st.home_ned_m[2] - alt])
        g.start_line(pos, vel if not st.landed else np.zeros(3), target)

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """Climb (never idle on the ground); "Takeoff complete" and Hold once there."""
        ctx = self.ctx
        g, est = ctx.guidance, ctx.state.est
        g.track(dt_s, height_m, sp, idle_on_ground=False)
        traj = g.traj
        assert traj is not None
        if traj.arrived and est is not None and \
                abs(float(est[POS_D]) - traj.target[2]) < ARRIVED_RADIUS_M:
            ctx.state.outbox.post(Notice(Severity.INFO, "Takeoff complete"))
            ctx.commander.switch_mode(FlightMode.HOLD)
