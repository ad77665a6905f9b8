"""OFFBOARD: track an external setpoint row as it is (any setpoint kind)."""

from __future__ import annotations

import numpy as np

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.nav.base import NavContext, NavMode
from sitl.autopilot.setpoint import SP_KIND, SetpointKind


class OffboardMode(NavMode):
    """The latest external setpoint (proof of life in any mode) and the row tracked.

    Whether the stream is alive is judged outside (the links, on the client's wall clock;
    without links a setpoint is always alive): ``alive`` / ``start_ok``."""

    def __init__(self, ctx: NavContext, mode: FlightMode) -> None:
        super().__init__(ctx, mode)
        self.latest: np.ndarray | None = None   # the last external setpoint received
        self.direct: np.ndarray | None = None   # the row tracked in Offboard
        self.alive = True                       # stream younger than COM_OF_LOSS_T
        self.start_ok = True                    # stream fit to start offboard (>= 2 Hz)

    @property
    def needs_position(self) -> bool:  # type: ignore[override]
        """Only a trajectory setpoint (or none) steers by position."""
        direct = self.direct
        return direct is None or int(direct[SP_KIND]) == SetpointKind.TRAJECTORY

    def setpoint(self, row: np.ndarray) -> None:
        """An external setpoint arrived (tracked at once when in Offboard)."""
        self.latest = row
        if self.ctx.state.mode is self.mode:
            self.direct = row

    def denied(self) -> str | None:
        """Without a live stream (>= 2 Hz) offboard cannot start."""
        if self.latest is None or not (self.alive and self.start_ok):
            return "Offboard denied: no setpoint stream (>= 2 Hz) yet"
        return None

    def enter(self, row: np.ndarray | None = None) -> None:
        """Track row (None: the latest external setpoint)."""
        self.direct = self.latest if row is None else row

    def release(self) -> None:
        """Stop tracking (disarmed)."""
        self.direct = None

    def drop(self) -> None:
        """Forget the stream (lost)."""
        self.latest = None
        self.direct = None

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """React to a lost stream, else write the tracked row as it is."""
        ctx = self.ctx
        if not self.alive:
            ctx.commander.offboard_lost()
        st = ctx.state
        if st.mode is not self.mode:   # the loss reaction switched mode: fly that one
            st.nav.update(dt_s, height_m, sp)   # type: ignore[union-attr]
            return
        direct = self.direct
        if direct is not None:
            sp[: len(direct)] = direct
            return
        ctx.guidance.track(dt_s, height_m, sp)
