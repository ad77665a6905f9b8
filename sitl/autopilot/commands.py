"""Typed commands that links hand to the simulation loop (one dataclass per action)."""

from __future__ import annotations

from dataclasses import dataclass

from sitl.autopilot.modes import FlightMode


@dataclass(frozen=True)
class Arm:
    force: bool = False


@dataclass(frozen=True)
class Disarm:
    force: bool = False


@dataclass(frozen=True)
class Takeoff:
    altitude_m: float | None = None   # above home; None: MIS_TAKEOFF_ALT


@dataclass(frozen=True)
class Land:
    pass


@dataclass(frozen=True)
class ReturnToLaunch:
    pass


@dataclass(frozen=True)
class SetMode:
    mode: FlightMode


@dataclass(frozen=True)
class Reposition:
    """Fly to a point and hold there; None fields keep the current value."""

    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    speed_mps: float | None = None
    yaw_rad: float | None = None


@dataclass(frozen=True)
class ChangeSpeed:
    speed_mps: float


@dataclass(frozen=True)
class SetHome:
    """None: use the current position."""

    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None


@dataclass(frozen=True)
class Reboot:
    pass


@dataclass(frozen=True)
class Terminate:
    pass


@dataclass(frozen=True)
class InjectFailure:
    """MAV_CMD_INJECT_FAILURE (needs SYS_FAILURE_EN = 1): unit and type are MAVLink's
    FAILURE_UNIT / FAILURE_TYPE (sitl.sensors.faults); instance 0 = all; motors are numbered
    1.. in the vehicle file's order; value: degrade factor / charge left / offset (optional)."""

    unit: int
    type: int
    instance: int = 0
    value: float | None = None


Command = (Arm | Disarm | Takeoff | Land | ReturnToLaunch | SetMode | Reposition | ChangeSpeed |
           SetHome | Reboot | Terminate | InjectFailure)
