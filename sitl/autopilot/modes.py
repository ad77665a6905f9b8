"""Flight modes, landed states and command results (the names ground stations know)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum, IntEnum


class FlightMode(Enum):
    """PX4 flight modes the vehicle implements."""

    POSCTL = "POSCTL"
    HOLD = "AUTO.LOITER"
    TAKEOFF = "AUTO.TAKEOFF"
    LAND = "AUTO.LAND"
    RTL = "AUTO.RTL"
    MISSION = "AUTO.MISSION"
    OFFBOARD = "OFFBOARD"
    ALTCTL = "ALTCTL"
    STABILIZED = "STABILIZED"
    ACRO = "ACRO"
    ORBIT = "ORBIT"
    FOLLOW_TARGET = "AUTO.FOLLOW_TARGET"


class LandedState(IntEnum):
    """MAVLink MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class Severity(IntEnum):
    """MAVLink MAV_SEVERITY of a notice."""

    CRITICAL = 2
    WARNING = 4
    NOTICE = 5
    INFO = 6


@dataclass(frozen=True)
class Notice:
    """Something the autopilot tells the user (a STATUSTEXT on MAVLink)."""

    severity: Severity
    text: str


class Refusal(Enum):
    """Why a command was not carried out (maps onto MAV_RESULT later)."""

    TEMPORARILY_REJECTED = "temporarily rejected"
    DENIED = "denied"
    UNSUPPORTED = "unsupported"


@dataclass(frozen=True)
class CommandResult:
    """Outcome of a command: accepted, or refused with a reason for the user."""

    accepted: bool
    refusal: Refusal | None = None
    reason: str = ""

    @staticmethod
    def ok() -> "CommandResult":
        return CommandResult(True)

    @staticmethod
    def refuse(refusal: Refusal, reason: str) -> "CommandResult":
        return CommandResult(False, refusal, reason)
