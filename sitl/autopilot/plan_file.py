"""QGroundControl .plan files: a mission, a geofence and rally points as JSON, read into the
stored items the mission protocol keeps (what a MAVLink upload of the same plan would hold).

The format is QGroundControl's ("fileType": "Plan", "version": 1): `mission.items` are
SimpleItems (command, frame, params[7] with null for NaN, autoContinue); `geoFence.polygons`
and `geoFence.circles` (and `breachReturn`) become MAV_CMD_NAV_FENCE_* items,
`rallyPoints.points` become MAV_CMD_NAV_RALLY_POINT items, each with the frame and fields
QGroundControl uploads them with (its GeoFenceManager and RallyPointManager).  A file is
read whole and checked whole before anything is used: any problem is one ConfigError naming
the file and the item, and no vehicle gets a part of the plan.  Mission items pass the same
check as an uploaded item (sitl.autopilot.mission.validate_item) and the same capacity.
Keys QGroundControl writes for its own editor (Altitude, AltitudeMode, doJumpId, ...) are
read past, as QGroundControl itself reads past keys it does not know.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sitl.autopilot import mission as ms
from sitl.autopilot.geofence import (FENCE_CIRCLE_EXCLUSION, FENCE_CIRCLE_INCLUSION,
                                     FENCE_POLYGON_EXCLUSION, FENCE_POLYGON_INCLUSION,
                                     FENCE_RETURN_POINT)
from sitl.config.errors import ConfigError
from sitl.config.untrusted import FLOAT32_MAX, Fields, JsonLimits, Refused, decode, shown

PLAN_LIMITS = JsonLimits(max_bytes=8 * 1024 * 1024, max_depth=6)
MISSION_TYPE, FENCE_TYPE, RALLY_TYPE = 0, 1, 2
MAX_RADIUS_M = 1_000_000.0


@dataclass(frozen=True)
class PlanFile:
    """The items of one .plan file per mission type, ready for VehiclePort.set_plan."""

    path: Path
    mission: tuple[ms.MissionItem, ...]
    fence: tuple[ms.MissionItem, ...]
    rally: tuple[ms.MissionItem, ...]
    planned_home: tuple[float, float, float] | None = None   # lat deg, lon deg, alt m AMSL

    def by_type(self) -> dict[int, list[ms.MissionItem]]:
        """Items per MAV_MISSION_TYPE (0 mission, 1 fence, 2 rally)."""
        return {MISSION_TYPE: list(self.mission), FENCE_TYPE: list(self.fence),
                RALLY_TYPE: list(self.rally)}

    def waypoints_deg(self) -> list[tuple[float, float]]:
        """Latitude, longitude (deg) of the mission items that name a position, in order."""
        return [(it.x * 1e-7, it.y * 1e-7) for it in self.mission
                if it.command in ms.POSITION_COMMANDS | {ms.NAV_LAND} and (it.x or it.y)]


def _deg_e7(value: float) -> int:
    return int(round(value * 1e7))


def _param(value: Any, k: int) -> float:
    """params[k] of a SimpleItem: a number within float32, or null (NaN)."""
    if value is None:
        return math.nan
    bound = 180.0 if k in (4, 5) else FLOAT32_MAX
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not (math.isfinite(float(value)) and abs(value) <= bound):
        raise Refused(f"params[{k}] must be null or a finite number within +-{bound:g}, "
                      f"got {shown(value)}")
    return float(value)


def _simple_item(obj: Any, seq: int) -> ms.MissionItem:
    f = Fields(obj, "the item")
    kind = f.text("type", max_chars=40)
    if kind == "ComplexItem":
        name = obj.get("complexItemType")
        raise Refused(f"ComplexItem ({shown(name)}) is not supported: QGroundControl can "
                      "save it as waypoints (convert it in Plan view) before it is flown")
    if kind != "SimpleItem":
        raise Refused(f"type must be SimpleItem, got {shown(kind)}")
    command = f.integer("command", 0, 65535)
    frame = f.integer("frame", 0, 255)
    params = obj.get("params")
    if not isinstance(params, list) or len(params) != 7:
        raise Refused(f"params needs a list of 7 numbers or nulls, got {shown(params)}")
    p = [_param(v, k) for k, v in enumerate(params)]
    x, y = (_deg_e7(v) if math.isfinite(v) else 0 for v in (p[4], p[5]))
    item = ms.MissionItem(seq, frame, command, 0, int(f.flag("autoContinue", True)),
                          p[0], p[1], p[2], p[3], x, y, p[6], MISSION_TYPE)
    problem = ms.validate_item(item)
    if problem is not None:   # the MISSION_ACK error an upload of this item would get
        raise Refused(f"command {command} in frame {frame} is refused by the vehicle "
                      f"({problem})")
    return item


def _lat_lon(value: Any, what: str) -> tuple[int, int]:
    if not isinstance(value, list) or len(value) < 2:
        raise Refused(f"{what} must be [latitude, longitude], got {shown(value)}")
    f = Fields({"latitude": value[0], "longitude": value[1]}, what)
    return (_deg_e7(f.number("latitude", -90.0, 90.0, unit="deg")),
            _deg_e7(f.number("longitude", -180.0, 180.0, unit="deg")))


def _items(obj: Any, key: str, what: str) -> list[Any]:
    value = obj.get(key) if isinstance(obj, dict) else None
    if value is None:
        return []
    if not isinstance(value, list):
        raise Refused(f"{what}.{key} must be a list, got {shown(value)}")
    return value


def _fence(obj: Any) -> list[ms.MissionItem]:
    """geoFence polygons then circles as fence items (vertices in frame GLOBAL, param1 the
    vertex count, as QGroundControl uploads them); Refused names the area."""
    items: list[ms.MissionItem] = []
    for k, poly in enumerate(_items(obj, "polygons", "geoFence")):
        where = f"geoFence.polygons[{k}]"
        try:
            f = Fields(poly, where)
            cmd = FENCE_POLYGON_INCLUSION if f.flag("inclusion", True) else \
                FENCE_POLYGON_EXCLUSION
            verts = _items(poly, "polygon", where)
            if len(verts) < 3:
                raise Refused(f"a polygon needs at least 3 vertices, got {len(verts)}")
            for j, v in enumerate(verts):
                x, y = _lat_lon(v, f"vertex {j}")
                items.append(ms.MissionItem(len(items), ms.FRAME_GLOBAL, cmd, 0, 0,
                                            float(len(verts)), 0.0, 0.0, 0.0, x, y, 0.0,
                                            FENCE_TYPE))
        except Refused as exc:
            raise _Located(where, str(exc)) from None
    for k, circle in enumerate(_items(obj, "circles", "geoFence")):
        where = f"geoFence.circles[{k}]"
        try:
            f = Fields(circle, where)
            cmd = FENCE_CIRCLE_INCLUSION if f.flag("inclusion", True) else FENCE_CIRCLE_EXCLUSION
            c = Fields(circle.get("circle"), "circle")
            x, y = _lat_lon(circle["circle"].get("center"), "center")
            radius = c.number("radius", 0.0, MAX_RADIUS_M, lo_open=True, unit="m")
            items.append(ms.MissionItem(len(items), ms.FRAME_GLOBAL, cmd, 0, 0, radius, 0.0,
                                        0.0, 0.0, x, y, 0.0, FENCE_TYPE))
        except Refused as exc:
            raise _Located(where, str(exc)) from None
    point = obj.get("breachReturn") if isinstance(obj, dict) else None
    if point is not None:   # where QGroundControl's fence returns to, above home
        try:
            x, y, alt = _lat_lon_alt(point, "breachReturn")
        except Refused as exc:
            raise _Located("geoFence.breachReturn", str(exc)) from None
        items.append(ms.MissionItem(len(items), ms.FRAME_GLOBAL_RELATIVE_ALT,
                                    FENCE_RETURN_POINT, 0, 0, 0.0, 0.0, 0.0, 0.0, x, y, alt,
                                    FENCE_TYPE))
    return items


def _lat_lon_alt(value: Any, what: str) -> tuple[int, int, float]:
    """[latitude, longitude, altitude above home]: degE7, degE7, m."""
    if not isinstance(value, list) or len(value) != 3:
        raise Refused(f"{what} is [latitude, longitude, altitude], got {shown(value)}")
    x, y = _lat_lon(value[:2], what)
    alt = Fields({"altitude": value[2]}, what).number(
        "altitude", -ms.MAX_ITEM_ALT_M, ms.MAX_ITEM_ALT_M, unit="m")
    assert alt is not None
    return x, y, alt


def _rally(obj: Any) -> list[ms.MissionItem]:
    """rallyPoints.points [lat, lon, alt above home] as NAV_RALLY_POINT items."""
    items = []
    for k, point in enumerate(_items(obj, "points", "rallyPoints")):
        try:
            x, y, alt = _lat_lon_alt(point, "a rally point")
            items.append(ms.MissionItem(k, ms.FRAME_GLOBAL_RELATIVE_ALT, ms.NAV_RALLY_POINT, 0,
                                        0, 0.0, 0.0, 0.0, 0.0, x, y, alt, RALLY_TYPE))
        except Refused as exc:
            raise _Located(f"rallyPoints.points[{k}]", str(exc)) from None
    return items


class _Located(Refused):
    """A refusal that knows which item of the file it is about."""

    def __init__(self, where: str, problem: str) -> None:
        super().__init__(problem)
        self.where = where


def _mission(obj: Any) -> tuple[list[ms.MissionItem], tuple[float, float, float] | None]:
    if obj is None:
        return [], None
    f = Fields(obj, "mission")
    try:   # version 1 (QGroundControl before 3.2) kept items in another layout
        f.integer("version", 2, 2, default=None)
    except Refused as exc:
        raise _Located("mission.version", f"{exc} (resave the plan with QGroundControl)") \
            from None
    home = f.numbers("plannedHomePosition", 3, -FLOAT32_MAX, FLOAT32_MAX, default=None)
    if home is not None and not (abs(home[0]) <= 90 and abs(home[1]) <= 180):
        raise _Located("mission.plannedHomePosition",
                       f"latitude, longitude out of range: {home[0]:g}, {home[1]:g}")
    items = []
    for k, raw in enumerate(_items(obj, "items", "mission")):
        try:
            items.append(_simple_item(raw, k))
        except Refused as exc:
            raise _Located(f"mission.items[{k}]", str(exc)) from None
    return items, (tuple(home) if home is not None else None)  # type: ignore[return-value]


def parse_plan(data: bytes | str, path: str | Path = "<plan>") -> PlanFile:
    """The plan in .plan JSON text; ConfigError (file, item, why) when any part is unusable."""
    p = Path(path)
    try:
        obj = decode(data, PLAN_LIMITS)
        top = Fields(obj, "the file")
        top.text("fileType", max_chars=20, choices=("Plan",))
        top.integer("version", 1, 1)
        mission, home = _mission(obj.get("mission"))
        fence, rally = _fence(obj.get("geoFence")), _rally(obj.get("rallyPoints"))
    except _Located as exc:
        raise ConfigError(str(p), exc.where, str(exc)) from None
    except Refused as exc:
        raise ConfigError(str(p), None, str(exc)) from None
    for name, items in (("mission.items", mission), ("geoFence", fence),
                        ("rallyPoints.points", rally)):
        if len(items) > ms.MAX_ITEMS:   # the capacity a MISSION_COUNT upload is held to
            raise ConfigError(str(p), name, f"{len(items)} items; the vehicle stores at most "
                              f"{ms.MAX_ITEMS}")
    return PlanFile(p, tuple(mission), tuple(fence), tuple(rally), home)


def read_plan(path: str | Path) -> PlanFile:
    """Read a .plan file (ConfigError when it cannot be read or used)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > PLAN_LIMITS.max_bytes:
            raise ConfigError(str(p), None, f"{size} bytes; a plan has at most "
                              f"{PLAN_LIMITS.max_bytes} bytes")
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(str(p), None, f"cannot be read: {exc.strerror or exc}") from None
    return parse_plan(data, p)
