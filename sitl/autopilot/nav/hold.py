"""AUTO.LOITER (and POSCTL, the same without RC): hold position, or fly to a point and hold."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.nav.base import NavContext, NavMode


class HoldMode(NavMode):
    """Brake to the stopping point and hold it, keeping the heading; or reposition."""

    def __init__(self, ctx: NavContext, mode: FlightMode) -> None:
        super().__init__(ctx, mode)
        # Hold's tick is the guidance's track: the hover path stays one call deep
        self.update = ctx.guidance.track  # type: ignore[method-assign, assignment]

    def enter(self, target_ned_m: Sequence[float] | None = None, speed_mps: float | None = None,
              yaw_rad: float | None = None) -> None:
        """Hold here (target None), or fly from the current setpoint to target_ned_m at
        speed_mps (None: the speed so far) and turn to yaw_rad (None/NaN: keep), then hold."""
        g = self.ctx.guidance
        if target_ned_m is None:
            g.enter_hold()
            return
        if speed_mps is not None:
            g.speed_xy_mps = speed_mps
        g.start_line_here(np.asarray(target_ned_m, dtype=float))
        if yaw_rad is not None and math.isfinite(yaw_rad):
            assert g.yaw is not None
            g.yaw.set_target(yaw_rad)
