"""What the parts of one autopilot share: the clock, the latest estimate, arming, mode, home."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from sitl.autopilot.land_detector import LandDetector
from sitl.autopilot.manual import ManualInput
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.notices import Outbox
from sitl.autopilot.parameters import Parameters

if TYPE_CHECKING:
    from sitl.autopilot.nav.base import NavMode


class AutopilotState:
    """One vehicle's autopilot state (sim thread only).

    Writers: Autopilot.update sets t_s and est every control tick; the Commander sets armed,
    mode with nav (the active navigator mode) and home_ned_m.  Everyone else reads."""

    __slots__ = ("params", "outbox", "origin", "ground_d_m", "home_ned_m", "home_manual",
                 "land_detector", "t_s", "est", "armed", "mode", "nav", "manual", "hover_thrust")

    def __init__(self, params: Parameters, outbox: Outbox, origin: tuple[float, float, float],
                 ground_d_m: float, home_ned_m: Sequence[float]) -> None:
        self.params = params
        self.outbox = outbox                  # notices and mission events
        self.origin = origin                  # geodetic (lat, lon, alt AMSL) of NED (0, 0, 0)
        self.ground_d_m = ground_d_m          # NED down of the ground plane under the vehicle
        self.home_ned_m = np.array(home_ned_m, dtype=float)
        self.home_manual = False   # set by hand to a position: arming keeps it (PX4)
        self.land_detector = LandDetector(landed=True)
        self.t_s = 0.0                        # sim time of the last control tick
        self.est: np.ndarray | None = None    # the last estimate row (None before the first)
        self.armed = False
        self.mode = FlightMode.HOLD
        self.nav: NavMode | None = None       # the navigator mode of `mode`
        self.manual = ManualInput()           # the sticks (MANUAL_CONTROL)
        self.hover_thrust = 0.5               # collective thrust fraction that hovers

    @property
    def landed(self) -> bool:
        """On the ground, as the land detector says."""
        return self.land_detector.landed

    @property
    def needs_position(self) -> bool:
        """Does the active mode steer by position?"""
        return self.nav is None or self.nav.needs_position
