"""AUTO.MISSION: fly the stored mission (the executor, sitl.autopilot.mission_executor)."""

from __future__ import annotations

import numpy as np

from sitl.autopilot.nav.base import NavMode


class MissionMode(NavMode):
    """Runs the executor each tick, then flies the line it set (descending on landing items,
    through the RTL phases on a return item)."""

    def denied(self) -> str | None:
        """An empty mission cannot be flown."""
        return None if self.ctx.mission.items else "Mission denied: no valid mission"

    def enter(self) -> None:
        """Start (or resume) the mission."""
        self.ctx.mission.start()

    def exit(self) -> None:
        """Pause an active mission."""
        self.ctx.mission.pause()

    @property
    def taking_off(self) -> bool:  # type: ignore[override]
        """Climbing first or an item under way."""
        ex = self.ctx.mission
        return ex.active and ex.flying_from_ground

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """Run the executor, then fly its line."""
        ctx = self.ctx
        ex, g = ctx.mission, ctx.guidance
        active = ex.active
        if active and not ex.waits_on_ground():
            ex.tick(height_m)
            if ctx.state.mode is not self.mode:   # finished in the air: holding now
                ctx.state.nav.update(dt_s, height_m, sp)   # type: ignore[union-attr]
                return
            active = ex.active
        if not g.track(dt_s, height_m, sp, idle_on_ground=not (active and ex.flying_from_ground)):
            return
        if ex.landing():
            g.descend(height_m, sp)
        traj = g.traj
        assert traj is not None
        if ex.active and ex.returning() and traj.arrived:
            ctx.rtl.advance()
