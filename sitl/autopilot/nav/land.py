"""AUTO.LAND: descend where the vehicle is (without position: level, drifting)."""

from __future__ import annotations

import numpy as np

from sitl.autopilot.failsafe import blind_descent_setpoint
from sitl.autopilot.modes import LandedState
from sitl.autopilot.nav.base import NavMode


class LandMode(NavMode):
    """Holds the horizontal position and descends at the landing speed of the height."""

    landed_state = LandedState.LANDING

    def enter(self) -> None:
        """Brake and hold the horizontal position."""
        self.ctx.guidance.enter_hold()

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """Descend (idle once landed; no horizontal setpoint without position)."""
        g = self.ctx.guidance
        if g.track(dt_s, height_m, sp):
            g.descend(height_m, sp)
            if self.ctx.failsafe.blind_descent:
                blind_descent_setpoint(sp)
