"""Return to launch: climb to RTL_RETURN_ALT (or stay higher), fly to the destination, land.

The destination is PX4's for RTL_TYPE (chosen when the return begins): 0 and 3 the closest of
home and the uploaded rally points, 1 the closest rally point (home when there is none), 2 home.
Mission landing patterns (DO_LAND_START) are not modelled, so 3 is 0 here.
"""

from __future__ import annotations

import math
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
        self.rally_ne_m: list[tuple[float, float]] = []   # rally points (north, east m)
        self.destination_ne_m: tuple[float, float] | None = None   # None: home
        self._dest_name = "home"

    def _destination(self, pos_ne_m: tuple[float, float]) -> tuple[float, float] | None:
        """The rally point to return to (None: home), by RTL_TYPE."""
        rtl_type = int(self._st.params["RTL_TYPE"])
        if not self.rally_ne_m or rtl_type == 2:
            return None

        def dist(p: tuple[float, float]) -> float:
            return math.hypot(p[0] - pos_ne_m[0], p[1] - pos_ne_m[1])

        rally = min(self.rally_ne_m, key=dist)
        home = self._st.home_ned_m
        if rtl_type == 1 or dist(rally) < dist((float(home[0]), float(home[1]))):
            return rally
        return None

    def begin(self) -> None:
        """Choose the destination, start climbing where the vehicle is."""
        st, g = self._st, self._guidance
        pos, vel = g.est_pos_vel()
        self.destination_ne_m = self._destination((float(pos[0]), float(pos[1])))
        self._dest_name = "home" if self.destination_ne_m is None else "rally point"
        self.return_alt_d_m = min(pos[POS_D], st.home_ned_m[2] - st.params["RTL_RETURN_ALT"])
        self.phase = RtlPhase.CLIMB
        g.start_line(pos, vel, np.array([pos[0], pos[1], self.return_alt_d_m]))

    def advance(self) -> None:
        """The setpoint reached the end of its line: on to the next phase."""
        if self.phase is RtlPhase.CLIMB:
            self.phase = RtlPhase.RETURN
            dest = self.destination_ne_m
            if dest is None:
                home = self._st.home_ned_m
                dest = (float(home[0]), float(home[1]))
            traj = self._guidance.traj
            assert traj is not None
            traj.set_target(np.array([dest[0], dest[1], self.return_alt_d_m]))
        elif self.phase is RtlPhase.RETURN:
            self.phase = RtlPhase.LAND
            self._st.outbox.post(Notice(Severity.INFO, f"Return: landing at {self._dest_name}"))


class RtlMode(NavMode):
    """AUTO.RTL: the phases, reported as LANDING once descending at the destination."""

    def enter(self) -> None:
        """Start climbing."""
        self.ctx.rtl.begin()

    @property
    def landed_state(self) -> LandedState:  # type: ignore[override]
        """LANDING once descending at the destination."""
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
