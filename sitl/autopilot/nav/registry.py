"""Which NavMode flies which FlightMode (add a mode: its module, and one line here)."""

from __future__ import annotations

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.nav.base import NavContext, NavMode
from sitl.autopilot.nav.follow_target import FollowTargetMode
from sitl.autopilot.nav.hold import HoldMode
from sitl.autopilot.nav.land import LandMode
from sitl.autopilot.nav.manual import AcroMode, AltitudeMode, PositionMode, StabilizedMode
from sitl.autopilot.nav.mission import MissionMode
from sitl.autopilot.nav.offboard import OffboardMode
from sitl.autopilot.nav.orbit import OrbitMode
from sitl.autopilot.nav.rtl import RtlMode
from sitl.autopilot.nav.takeoff import TakeoffMode

MODES: dict[FlightMode, type[NavMode]] = {
    FlightMode.POSCTL: PositionMode,  # sticks once MANUAL_CONTROL was seen, else it holds
    FlightMode.HOLD: HoldMode,
    FlightMode.TAKEOFF: TakeoffMode,
    FlightMode.LAND: LandMode,
    FlightMode.RTL: RtlMode,
    FlightMode.MISSION: MissionMode,
    FlightMode.OFFBOARD: OffboardMode,
    FlightMode.ALTCTL: AltitudeMode,
    FlightMode.STABILIZED: StabilizedMode,
    FlightMode.ACRO: AcroMode,
    FlightMode.ORBIT: OrbitMode,
    FlightMode.FOLLOW_TARGET: FollowTargetMode,
}


def build_modes(ctx: NavContext) -> dict[FlightMode, NavMode]:
    """One instance of every registered mode for one vehicle."""
    return {mode: cls(ctx, mode) for mode, cls in MODES.items()}
