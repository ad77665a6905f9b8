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


class ModeTable(dict[FlightMode, NavMode]):
    """One vehicle's navigator modes, each built the first time it is asked for: a swarm's
    vehicles fly few of the modes (a mode's constructor only sets its own fields)."""

    def __init__(self, ctx: NavContext) -> None:
        super().__init__()
        self._ctx = ctx

    def __missing__(self, mode: FlightMode) -> NavMode:
        nav = self[mode] = MODES[mode](self._ctx, mode)   # KeyError: not a registered mode
        return nav

    def get(self, mode: FlightMode,  # type: ignore[override]
            default: NavMode | None = None) -> NavMode | None:
        """The mode's NavMode (built now if needed), or default for an unregistered mode."""
        return self[mode] if mode in MODES else default


def build_modes(ctx: NavContext) -> ModeTable:
    """Every registered mode of one vehicle (built on first use)."""
    return ModeTable(ctx)
