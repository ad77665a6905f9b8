"""Geodetic <-> local NED about a home point: PX4's azimuthal equidistant map projection."""

from __future__ import annotations

import math

EARTH_RADIUS_M = 6371000.0


def ned_to_geodetic(north_m: float, east_m: float, down_m: float, lat0_deg: float,
                    lon0_deg: float, alt0_m: float) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED point about home (lat0, lon0, alt0)."""
    lat0 = math.radians(lat0_deg)
    lon0 = math.radians(lon0_deg)
    x = north_m / EARTH_RADIUS_M
    y = east_m / EARTH_RADIUS_M
    c = math.hypot(x, y)
    if c > 0.0:
        sc, cc = math.sin(c), math.cos(c)
        lat = math.asin(cc * math.sin(lat0) + x * sc * math.cos(lat0) / c)
        lon = lon0 + math.atan2(y * sc, c * math.cos(lat0) * cc - x * math.sin(lat0) * sc)
    else:
        lat, lon = lat0, lon0
    return math.degrees(lat), math.degrees(lon), alt0_m - down_m


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float, lat0_deg: float,
                    lon0_deg: float, alt0_m: float) -> tuple[float, float, float]:
    """Local NED (m) of a geodetic point about home; the inverse of ned_to_geodetic."""
    lat0 = math.radians(lat0_deg)
    lat = math.radians(lat_deg)
    dlon = math.radians(lon_deg - lon0_deg)
    arg = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * math.cos(dlon)
    c = math.acos(max(-1.0, min(1.0, arg)))
    k = c / math.sin(c) if abs(c) > 0.0 else 1.0
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * math.cos(dlon))
    east = k * math.cos(lat) * math.sin(dlon)
    return north * EARTH_RADIUS_M, east * EARTH_RADIUS_M, alt0_m - alt_m
