"""Return to launch: climb to RTL_RETURN_ALT (or stay higher), fly home, land."""

from __future__ import annotations

from enum import Enum

import numpy as np

from sitl.autopilot.guidance import Guidance
from sitl.autopilot.modes import LandedState, Notice, Severity
from sitl.autopilot.nav.base import NavMode
from sitl.autopilot.state import AutopilotState
from sitl.physics.state import POS_D


class RtlPhase(Enum):
    """Where an RTL is."""

    CLIMB = "climb"
    RETURN = "return"
    LAND = "land"


class RtlPhases:
    """The climb / return / land sequence, shared by the RTL mode and a mission's RTL item."""

    def __init__(self, state: AutopilotState, guidance: Guidance) -> None:
        self._st = state
        self._guidance = guidance
        self.phase = RtlPhase.CLIMB
        self.return_alt_d_m = 0.0      # NED down of the return leg

    def begin(self) -> None:
        """Start climbing where the vehicle is."""
        st, g = self._st, self._guidance
        pos, vel = g.est_pos_vel()
        self.return_alt_d_m = min(pos[POS_D], st.home_ned_m[2] - st.params["RTL_RETURN_ALT"])
        self.phase = RtlPhase.CLIMB
        g.start_line(pos, vel, np.array([pos[0], pos[1], self.return_alt_d_m]))

    def advance(self) -> None:
        """The setpoint reached the end of its line: on to the next phase."""
        if self.phase is RtlPhase.CLIMB:
            self.phase = RtlPhase.RETURN
            home = self._st.home_ned_m
            traj = self._guidance.traj
            assert traj is not None
            traj.set_target(np.array([home[0], home[1], self.return_alt_d_m]))
        elif self.phase is RtlPhase.RETURN:
            self.phase = RtlPhase.LAND
            self._st.outbox.post(Notice(Severity.INFO, "Return: landing at home"))


class RtlMode(NavMode):
    """AUTO.RTL: the phases, reported as LANDING once descending at home."""

    def enter(self) -> None:
        """Start climbing."""
        self.ctx.rtl.begin()

    @property
    def landed_state(self) -> LandedState:  # type: ignore[override]
        """LANDING once descending at home."""
        return LandedState.LANDING if self.ctx.rtl.phase is RtlPhase.LAND else \
            LandedState.IN_AIR

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """Fly the phase's line (descending in the last); next phase at its end."""
        ctx = self.ctx
        g, rtl = ctx.guidance, ctx.rtl
        if not g.track(dt_s, height_m, sp):
            return
        if rtl.phase is RtlPhase.LAND:
            g.descend(height_m, sp)
        traj = g.traj
        assert traj is not None
        if traj.arrived:
            rtl.advance()
