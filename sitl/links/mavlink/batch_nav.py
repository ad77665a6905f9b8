"""The batched payloads of the slower navigation messages: GPS_RAW_INT (the receiver's fix),
ALTITUDE and VFR_HUD, one numba kernel each over every vehicle (batch.py's other kernels
and its rules: the builders' values by the same operations, a row marked where the builder
could not pack it)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl.autopilot.setpoint import O_THRUST_N
from sitl.links.mavlink.pymath import I32, RAD_TO_DEG, f4, fits, geodetic, py_hypot, py_mod
from sitl.physics.state import POS_D, POS_E, POS_N, VEL_D, VEL_E, VEL_N, YAW


@njit(cache=True)
def gps_raw_int(t_us, lat, lon, alt, vel, eph, fix, sats, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        vn, ve = vel[i, 0], vel[i, 1]
        ground = py_hypot(vn, ve)
        cog = py_mod(math.atan2(ve, vn) * RAD_TO_DEG, 360.0) if ground > 0.1 else 0.0
        ints = (np.rint(lat[i] * 1e7), np.rint(lon[i] * 1e7), np.rint(alt[i] * 1000))
        # (int() truncates; a NaN or an infinity: the builder raises, as struct does beyond
        # a field's range)
        u16 = (eph[i] * 100, eph[i] * 150, ground * 100, cog * 100)
        good = 0 <= fix[i] <= 255 and 0 <= sats[i] <= 255
        for v in ints:
            good = good and fits(v, I32)
        for v in u16:
            good = good and -1.0 < v < 65536.0
        ok[i] = good
        if not good:
            continue
        r.time_usec = t_us[i]
        r.fix_type, r.satellites_visible = fix[i], sats[i]
        r.lat, r.lon, r.alt = int(ints[0]), int(ints[1]), int(ints[2])
        r.eph, r.epv = int(math.trunc(u16[0])), int(math.trunc(u16[1]))
        r.vel, r.cog = int(math.trunc(u16[2])), int(math.trunc(u16[3]))
        r.alt_ellipsoid = 0
        r.h_acc = r.v_acc = r.vel_acc = r.hdg_acc = 0
        r.yaw = 0


@njit(cache=True)
def row_geodetic(est: np.ndarray, origin: np.ndarray, i: int
                 ) -> tuple[float, float, float, bool]:
    """(lat_deg, lon_deg, alt_m) of vehicle i's estimate about its link's origin, and
    whether the builder could compute it (an infinite north or east: its math.sin raises)."""
    lat, lon, alt = geodetic(est[i, POS_N], est[i, POS_E], est[i, POS_D],
                             origin[i, 0], origin[i, 1], origin[i, 2])
    return lat, lon, alt, not math.isinf(est[i, POS_N]) and not math.isinf(est[i, POS_E])


@njit(cache=True)
def altitude(t_us, est, origin, home_alt_m, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        _, _, alt, computed = row_geodetic(est, origin, i)
        rel = alt - home_alt_m[i]
        local = -est[i, POS_D]
        ok[i] = computed and f4(alt) and f4(rel) and f4(local)
        r.time_usec = t_us[i]
        r.altitude_monotonic = r.altitude_amsl = alt
        r.altitude_local = local
        r.altitude_relative = r.bottom_clearance = rel
        r.altitude_terrain = math.nan


@njit(cache=True)
def vfr_hud(est, origin, ctrl, max_thrust, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        _, _, alt, computed = row_geodetic(est, origin, i)
        deg, thrust = est[i, YAW] * RAD_TO_DEG, ctrl[i, O_THRUST_N]
        ground = py_hypot(est[i, VEL_N], est[i, VEL_E])
        climb = -est[i, VEL_D]
        throttle = 0.0
        good = computed and math.isfinite(deg) and f4(ground) and f4(alt) and f4(climb)
        if not math.isnan(thrust):   # (the builder divides: no top thrust, no throttle)
            good = good and max_thrust[i] != 0.0
            throttle = np.rint(100 * thrust / max_thrust[i]) if good else 0.0
            good = good and 0.0 <= throttle <= 65535.0
        ok[i] = good
        if not good:
            continue
        r.airspeed = r.groundspeed = ground
        r.alt = alt
        r.climb = climb
        r.heading = int(math.trunc(py_mod(deg, 360.0))) % 360
        r.throttle = int(throttle)
