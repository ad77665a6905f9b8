"""Flight logs -> the data a picture is drawn from: a `sitl simulate` CSV or a MAVLink .tlog."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sitl.sensors.geo import geodetic_to_ned

if TYPE_CHECKING:
    from sitl.autopilot.plan_file import PlanFile

# PX4 custom modes (main, sub) -> names, for the mode bands
PX4_MODE_NAMES = {(3, 0): "Position", (4, 2): "Takeoff", (4, 3): "Hold", (4, 4): "Mission",
                  (4, 5): "Return", (4, 6): "Land", (6, 0): "Offboard", (2, 0): "Altitude",
                  (7, 0): "Stabilized", (5, 0): "Acro", (3, 1): "Orbit", (4, 8): "Follow"}
CSV_MODE_NAMES = ["Position", "Hold", "Takeoff", "Land", "Return", "Mission", "Offboard",
                  "Altitude", "Stabilized", "Acro", "Orbit", "Follow"]   # closedloop.MODE_CODES


@dataclass
class FlightData:
    """Time series of one flight; every array's first column is time in seconds."""

    source: str
    track: np.ndarray                          # (N, 4): t, north, east, down (m)
    attitude: np.ndarray | None = None         # (N, 4): t, roll, pitch, yaw (rad)
    velocity: np.ndarray | None = None         # (N, 4): t, vn, ve, vd (m/s)
    rates: np.ndarray | None = None            # (N, 4): t, wx, wy, wz (rad/s)
    rotors: np.ndarray | None = None           # (N, 1 + R): t, rotor outputs
    rotor_unit: str = "rad/s"
    battery: np.ndarray | None = None          # (N, 2): t, remaining %
    modes: list[tuple[float, str]] = field(default_factory=list)   # (start t, name)
    home_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    waypoints_ned: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    origin: tuple[float, float, float] | None = None   # lat, lon, alt AMSL of NED 0 (if known)


def _cols(rows: np.ndarray, idx: dict[str, int], names: list[str]) -> np.ndarray | None:
    if not all(n in idx for n in names):
        return None
    return rows[:, [idx["t"]] + [idx[n] for n in names]]


def from_csv(path: str | Path) -> FlightData:
    """A ground-truth CSV written by `sitl simulate --out`."""
    from sitl.output.csvlog import read_csv

    columns, rows = read_csv(path)
    idx = {c: i for i, c in enumerate(columns)}
    rotor_names = [c for c in columns if c.startswith("rotor")]
    modes: list[tuple[float, str]] = []
    if "mode" in idx:
        last = None
        for t, code in zip(rows[:, idx["t"]], rows[:, idx["mode"]]):
            if code != last and code == code:
                modes.append((float(t), CSV_MODE_NAMES[int(code)]))
                last = code
    track = _cols(rows, idx, ["x", "y", "z"])
    if track is None:
        raise ValueError(f"{path}: not a sitl simulate CSV (it needs columns t, x, y, z)")
    return FlightData(str(path), track, _cols(rows, idx, ["roll", "pitch", "yaw"]),
                      _cols(rows, idx, ["vx", "vy", "vz"]), _cols(rows, idx, ["wx", "wy", "wz"]),
                      _cols(rows, idx, rotor_names) if rotor_names else None, "rad/s", None,
                      modes)


def from_tlog(path: str | Path) -> FlightData:
    """A MAVLink telemetry log (`sitl run --log`): positions, attitude, outputs, modes."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path))
    track: dict[int, tuple] = {}
    att: dict[int, tuple] = {}
    servo: dict[int, tuple] = {}
    battery: list[tuple[float, float]] = []
    modes: list[tuple[float, str]] = []
    items: dict[int, tuple] = {}
    home = None
    t_ms = 0
    while True:
        m = log.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE", "SERVO_OUTPUT_RAW",
                                 "BATTERY_STATUS", "HEARTBEAT", "HOME_POSITION",
                                 "MISSION_ITEM_INT"])
        if m is None:
            break
        kind = m.get_type()
        if kind == "LOCAL_POSITION_NED":
            t_ms = m.time_boot_ms
            track[t_ms] = (m.x, m.y, m.z)   # both links log it: keyed by time, once
        elif kind == "ATTITUDE":
            att[m.time_boot_ms] = (m.roll, m.pitch, m.yaw)
        elif kind == "SERVO_OUTPUT_RAW":
            servo[m.time_usec // 1000] = (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw)
        elif kind == "BATTERY_STATUS":
            battery.append((t_ms / 1000.0, float(m.battery_remaining)))
        elif kind == "HEARTBEAT" and m.get_srcComponent() == 1 and m.autopilot == 12:
            name = PX4_MODE_NAMES.get(((m.custom_mode >> 16) & 0xFF, m.custom_mode >> 24), "?")
            if not modes or modes[-1][1] != name:
                modes.append((t_ms / 1000.0, name))
        elif kind == "HOME_POSITION" and home is None:
            home = m
        elif kind == "MISSION_ITEM_INT" and m.mission_type == 0 and (m.x or m.y):
            items[m.seq] = (m.x * 1e-7, m.y * 1e-7, m.z)
    if not track:
        raise ValueError(f"{path}: no LOCAL_POSITION_NED in this log")

    def series(d: dict[int, tuple]) -> np.ndarray | None:
        if not d:
            return None
        keys = sorted(d)
        return np.array([(k / 1000.0, *d[k]) for k in keys], dtype=float)

    home_ned = np.zeros(3)
    waypoints = np.zeros((0, 3))
    if home is not None:
        home_ned = np.array([home.x, home.y, home.z])
        lat0, lon0, alt0 = home.latitude * 1e-7, home.longitude * 1e-7, home.altitude / 1000.0
        waypoints = np.array([np.array(geodetic_to_ned(lat, lon, alt0 + z, lat0, lon0, alt0))
                              + home_ned for lat, lon, z in (items[k] for k in sorted(items))]
                             ).reshape(-1, 3)
    track_arr = series(track)
    assert track_arr is not None
    origin = None
    if home is not None:   # the local frame's origin: home's geodetic position less its NED
        origin = tuple(float(v) for v in _origin_of_home(home, home_ned))
    return FlightData(str(path), track_arr, series(att), None, None, series(servo), "PWM us",
                      np.array(battery) if battery else None, modes, home_ned, waypoints,
                      origin)


def _origin_of_home(home, home_ned: np.ndarray) -> tuple[float, float, float]:
    """Geodetic origin of the local frame from HOME_POSITION (its lat/lon/alt and x, y, z)."""
    from sitl.sensors.geo import ned_to_geodetic

    lat, lon, alt = home.latitude * 1e-7, home.longitude * 1e-7, home.altitude / 1000.0
    lat0, lon0, alt0 = ned_to_geodetic(-home_ned[0], -home_ned[1], -home_ned[2], lat, lon, alt)
    return lat0, lon0, alt0


def with_plan(data: FlightData, plan: "PlanFile") -> FlightData:
    """data with the plan's mission waypoints in place of any from the log, in the log's
    local frame (origin: the log's, else the plan's planned home, else its first item)."""
    from sitl.autopilot.mission import item_ned

    positioned = [it for it in plan.mission if it.x or it.y]
    if not positioned:
        return data
    origin = data.origin or plan.planned_home or (positioned[0].x * 1e-7,
                                                   positioned[0].y * 1e-7, 0.0)
    home = data.home_ned
    wps = np.array([item_ned(it, home, home, origin) for it in positioned]).reshape(-1, 3)
    return dataclasses.replace(data, waypoints_ned=wps)


def load_flight(path: str | Path) -> FlightData:
    """Read a .tlog, a ULog (.ulg) or a `sitl simulate` CSV."""
    p = Path(path)
    if p.suffix == ".tlog":
        return from_tlog(p)
    if p.suffix == ".ulg":
        from sitl.output.ulog_read import from_ulog
        return from_ulog(p)
    return from_csv(p)
