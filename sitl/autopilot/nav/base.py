"""The navigator-mode interface: what every flight mode's module implements.

A mode is a NavMode subclass registered for its FlightMode in sitl.autopilot.nav.registry
(adding a mode: one module with the class, one line there).  The commander owns the switching:
it runs its checks, calls ``enter(...)`` (``denied()`` first for a plain mode switch), switches
(``exit()`` on the mode left), and while the vehicle is armed the autopilot calls the active
mode's ``update(dt_s, height_m, sp)`` every control tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from sitl.autopilot.modes import FlightMode, LandedState

if TYPE_CHECKING:
    from sitl.autopilot.failsafe import Failsafes
    from sitl.autopilot.guidance import Guidance
    from sitl.autopilot.mission_executor import MissionExecutor
    from sitl.autopilot.nav.rtl import RtlPhases
    from sitl.autopilot.state import AutopilotState


class ModeCommands(Protocol):
    """What a mode asks of the commander."""

    def switch_mode(self, mode: FlightMode) -> None:
        """Make mode the active one (announcing it)."""
        ...

    def offboard_lost(self) -> None:
        """The offboard stream died: carry out COM_OBL_RC_ACT."""
        ...


@dataclass(frozen=True)
class NavContext:
    """What the modes of one vehicle share."""

    state: AutopilotState
    guidance: Guidance
    rtl: RtlPhases
    mission: MissionExecutor
    failsafe: Failsafes
    commander: ModeCommands


class NavMode:
    """One flight mode's navigation (subclass it; the defaults suit a mode in the air)."""

    landed_state = LandedState.IN_AIR   # what the vehicle reports while airborne in it
    needs_position = True               # steers by position (the GPS-loss failsafe acts)
    taking_off = False                  # about to leave the ground (auto-disarm waits)

    def __init__(self, ctx: NavContext, mode: FlightMode) -> None:
        self.ctx = ctx
        self.mode = mode

    def denied(self) -> str | None:
        """Why a switch into this mode is refused now (None: it is not)."""
        return None

    def enter(self) -> None:
        """Start flying this mode from where the vehicle is (the commander switches next)."""

    def exit(self) -> None:
        """The vehicle leaves this mode."""

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """One control tick while armed: write the setpoint row sp (it comes all NaN).
        height_m: above the ground plane."""
        raise NotImplementedError
