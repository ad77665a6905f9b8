"""Missions: the stored plan (items as uploaded) and what its items mean (MAV_CMD, frames).

Items are kept exactly as received (MISSION_ITEM_INT fields) so a download returns them
byte-exact; sitl.autopilot.mission_executor flies them (PX4's navigator, simplified).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from sitl.sensors.geo import geodetic_to_ned

# MAV_CMD ids the executor understands (the rest are stepped over, reported as reached)
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_DELAY = 93
DO_JUMP = 177
DO_CHANGE_SPEED = 178
DO_SET_HOME = 179
DO_SET_ROI_LOCATION = 195
DO_SET_ROI_NONE = 197
DO_SET_ROI = 201
ROI_NONE, ROI_LOCATION = 0, 3            # MAV_ROI modes of DO_SET_ROI's param1
NAV_RALLY_POINT = 5100
# camera, gimbal and payload items a bare quadcopter cannot act on: stepped over, each with
# one notice (PX4 hands them to a camera or gimbal that is not there)
PAYLOAD_COMMANDS = {
    181: "DO_SET_RELAY", 183: "DO_SET_SERVO", 187: "DO_SET_ACTUATOR", 196: "DO_SET_ROI_WPNEXT",
    202: "DO_DIGICAM_CONFIGURE", 203: "DO_DIGICAM_CONTROL", 204: "DO_MOUNT_CONFIGURE",
    205: "DO_MOUNT_CONTROL", 206: "DO_SET_CAM_TRIGG_DIST", 211: "DO_GRIPPER",
    214: "DO_SET_CAM_TRIGG_INTERVAL", 220: "DO_MOUNT_CONTROL_QUAT", 530: "SET_CAMERA_MODE",
    531: "SET_CAMERA_ZOOM", 532: "SET_CAMERA_FOCUS", 1000: "DO_GIMBAL_MANAGER_PITCHYAW",
    1001: "DO_GIMBAL_MANAGER_CONFIGURE", 2000: "IMAGE_START_CAPTURE",
    2001: "IMAGE_STOP_CAPTURE", 2003: "DO_TRIGGER_CONTROL", 2500: "VIDEO_START_CAPTURE",
    2501: "VIDEO_STOP_CAPTURE", 30001: "PAYLOAD_PREPARE_DEPLOY",
    30002: "PAYLOAD_CONTROL_DEPLOY", 42600: "DO_WINCH",
}
NAV_COMMANDS = {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH, NAV_LAND,
                NAV_TAKEOFF, NAV_DELAY}
POSITION_COMMANDS = {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_TAKEOFF}

# MAV_FRAME values accepted for position items
FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
GLOBAL_FRAMES = {FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT,
                 FRAME_GLOBAL_RELATIVE_ALT_INT}
RELATIVE_FRAMES = {FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT}
MAX_ITEMS = 500
MAX_ITEM_ALT_M = 100_000.0     # |altitude| of any item


class MissionState(IntEnum):
    """MAVLink MISSION_STATE."""

    UNKNOWN = 0
    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT as received (x, y: degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0


def validate_item(item: MissionItem) -> str | None:
    """Why an item cannot be flown (None if it can): the MISSION_ACK error names."""
    if item.command in POSITION_COMMANDS or (item.command in (NAV_LAND, DO_SET_HOME)
                                             and (item.x or item.y)):
        if item.frame not in GLOBAL_FRAMES:
            return "UNSUPPORTED_FRAME"
        if not math.isfinite(item.z) and item.command != NAV_TAKEOFF:
            return "INVALID_PARAM7"
        if item.command != NAV_TAKEOFF or item.x or item.y:
            if not -90e7 <= item.x <= 90e7:
                return "INVALID_PARAM5_X"
            if not -180e7 <= item.y <= 180e7:
                return "INVALID_PARAM6_Y"
    if item.command == DO_SET_ROI_LOCATION or (item.command == DO_SET_ROI
                                                 and item.param1 == ROI_LOCATION):
        if not -90e7 <= item.x <= 90e7:
            return "INVALID_PARAM5_X"
        if not -180e7 <= item.y <= 180e7:
            return "INVALID_PARAM6_Y"
    if item.command == DO_JUMP and not (math.isfinite(item.param1) and item.param1 >= 0):
        return "INVALID_PARAM1"
    if item.command == DO_JUMP and not math.isfinite(item.param2):
        return "INVALID_PARAM2"
    if abs(item.z) > MAX_ITEM_ALT_M:   # finite but absurd (a float32 can hold 3e38 m)
        return "INVALID_PARAM7"
    for v in (item.param1, item.param2, item.param3, item.param4, item.z):
        if math.isinf(v):
            return "INVALID"
    return None


def item_ned(it: MissionItem, pos_ned_m: np.ndarray, home_ned_m: np.ndarray,
             origin: tuple[float, float, float]) -> np.ndarray:
    """NED target of a global-frame item: the current position pos_ned_m where lat/lon are 0
    (and its altitude where z is NaN); relative-frame altitudes are above home."""
    lat0, lon0, alt0 = origin
    if it.x == 0 and it.y == 0:
        n, e = pos_ned_m[0], pos_ned_m[1]
    else:
        n, e, _ = geodetic_to_ned(it.x * 1e-7, it.y * 1e-7, alt0, lat0, lon0, alt0)
    if not math.isfinite(it.z):
        d = pos_ned_m[2]
    elif it.frame in RELATIVE_FRAMES:
        d = home_ned_m[2] - it.z
    else:
        d = alt0 - it.z
    return np.array([n, e, d])


def _lat_lon_ok(it: MissionItem) -> bool:
    return -90e7 <= it.x <= 90e7 and -180e7 <= it.y <= 180e7


def rally_points(items: list[MissionItem], origin: tuple[float, float, float]
                 ) -> list[tuple[float, float]]:
    """North, east (m about the origin) of the usable NAV_RALLY_POINT items of a rally plan."""
    lat0, lon0, alt0 = origin
    out = []
    for it in items:
        if it.command == NAV_RALLY_POINT and _lat_lon_ok(it) and (it.x or it.y):
            n, e, _ = geodetic_to_ned(it.x * 1e-7, it.y * 1e-7, alt0, lat0, lon0, alt0)
            out.append((float(n), float(e)))
    return out


@dataclass
class Plan:
    """The stored plans of one vehicle, per mission type (0 mission, 1 fence, 2 rally)."""

    items: dict[int, list[MissionItem]] = field(default_factory=lambda: {0: [], 1: [], 2: []})
    version: int = 0   # bumps at every change, so executors restart

    def set(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the items of one mission type."""
        self.items[mission_type] = list(items)
        self.version += 1
