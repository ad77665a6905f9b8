"""The uploaded geofence (mission type 1): inclusion/exclusion polygons and circles.

Items follow the MAVLink fence protocol as PX4 reads it: a polygon is param1 (its vertex
count) consecutive MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION/EXCLUSION items; a circle is one
MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION/EXCLUSION item with its radius in param1.  A position is
inside the fence when it is inside at least one inclusion area (if there is any) and outside
every exclusion area (PX4's Geofence::isInsidePolygonOrCircle).  Areas are converted once, at
upload, to the vehicle's local NE frame (m about its origin); altitude is the job of
GF_MAX_VER_DIST, as in PX4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sitl.autopilot.mission import MissionItem
from sitl.sensors.geo import geodetic_to_ned

FENCE_RETURN_POINT = 5000
FENCE_POLYGON_INCLUSION = 5001
FENCE_POLYGON_EXCLUSION = 5002
FENCE_CIRCLE_INCLUSION = 5003
FENCE_CIRCLE_EXCLUSION = 5004


@dataclass(frozen=True)
class Polygon:
    """A fence polygon: vertices (north_m, east_m) in the local frame."""

    vertices_ne_m: tuple[tuple[float, float], ...]
    inclusion: bool

    def contains(self, n_m: float, e_m: float) -> bool:
        """Ray casting (even-odd rule); points on an edge may fall either way."""
        inside = False
        v = self.vertices_ne_m
        j = len(v) - 1
        for i in range(len(v)):
            ni, ei = v[i]
            nj, ej = v[j]
            if (ei > e_m) != (ej > e_m) and n_m < (nj - ni) * (e_m - ei) / (ej - ei) + ni:
                inside = not inside
            j = i
        return inside


@dataclass(frozen=True)
class Circle:
    """A fence circle about (north_m, east_m) in the local frame."""

    center_ne_m: tuple[float, float]
    radius_m: float
    inclusion: bool

    def contains(self, n_m: float, e_m: float) -> bool:
        return math.hypot(n_m - self.center_ne_m[0], e_m - self.center_ne_m[1]) <= self.radius_m


@dataclass(frozen=True)
class Fence:
    """The areas of an uploaded fence, and what was wrong with the items left out."""

    areas: tuple[Polygon | Circle, ...] = ()
    problems: tuple[str, ...] = field(default=())

    def __bool__(self) -> bool:
        return bool(self.areas)

    def contains(self, n_m: float, e_m: float) -> bool:
        """Is a local NE position inside the fence (True when there is no fence)?"""
        had_inclusion = inside_inclusion = False
        for area in self.areas:
            if area.inclusion:
                had_inclusion = True
                if not inside_inclusion and area.contains(n_m, e_m):
                    inside_inclusion = True
            elif area.contains(n_m, e_m):
                return False
        return inside_inclusion or not had_inclusion


def _ne(it: MissionItem, origin: tuple[float, float, float]) -> tuple[float, float] | None:
    lat, lon = it.x * 1e-7, it.y * 1e-7
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return None
    lat0, lon0, alt0 = origin
    n, e, _ = geodetic_to_ned(lat, lon, alt0, lat0, lon0, alt0)
    return n, e


def build_fence(items: list[MissionItem], origin: tuple[float, float, float]) -> Fence:
    """The fence of the uploaded items (x, y in degE7) about origin (lat, lon, alt AMSL).

    Malformed areas (a vertex count that does not match, fewer than 3 vertices, a radius that
    is not positive, coordinates out of range) are left out and named in ``problems``.
    """
    areas: list[Polygon | Circle] = []
    problems: list[str] = []
    k = 0
    while k < len(items):
        it = items[k]
        cmd = it.command
        if cmd in (FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION):
            count = int(it.param1) if math.isfinite(it.param1) else 0
            group = items[k:k + max(count, 1)]
            ok = count >= 3 and len(group) == count and all(
                g.command == cmd and g.param1 == it.param1 for g in group)
            verts = [_ne(g, origin) for g in group] if ok else []
            if ok and all(v is not None for v in verts):
                areas.append(Polygon(tuple(verts), cmd == FENCE_POLYGON_INCLUSION))
                k += count
                continue
            problems.append(f"polygon at item {it.seq} ({count} vertices) ignored")
            # skip the rest of this broken polygon: items of the same command and count
            k += 1
            while k < len(items) and items[k].command == cmd and items[k].param1 == it.param1:
                k += 1
            continue
        if cmd in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION):
            center = _ne(it, origin)
            if center is not None and math.isfinite(it.param1) and it.param1 > 0:
                areas.append(Circle(center, float(it.param1), cmd == FENCE_CIRCLE_INCLUSION))
            else:
                problems.append(f"circle at item {it.seq} ignored (radius {it.param1!r})")
        elif cmd != FENCE_RETURN_POINT:
            problems.append(f"item {it.seq}: command {cmd} is not a fence item, ignored")
        k += 1
    return Fence(tuple(areas), tuple(problems))
