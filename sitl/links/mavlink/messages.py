"""Telemetry messages built from a VehicleSnapshot, and the stream tables (rates per link).

All timestamps come from sim time (time_boot_ms = sim ms since start).  Positions are the
estimate, as PX4 reports its EKF's; geodetic values are NED about the simulation's home.

Each message's values are computed once, by one function (``@message``): its builder makes the
pymavlink object of them, and payloads.py packs the same values without an object.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.setpoint import O_Q, O_RATES, O_THRUST_N, SP_ACC, SP_POS, SP_VEL, SP_YAW, SP_YAWRATE
from sitl.physics.state import EULER, OMEGA, POS, POS_D, QUAT, VEL, VEL_D, VEL_E, VEL_N, YAW
from sitl.sensors.geo import ned_to_geodetic
from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink import px4
from sitl.links.sandbox import Sandbox

SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_AHRS
           | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_SENSOR_BATTERY)
PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
UINT16_UNKNOWN = 65535
_NAN21 = [math.nan] * 21          # unknown covariances
_TARGET_IGNORE_BITS = (1, 2, 4, 8, 16, 32, 64, 128, 256, 1024, 2048)
# POSITION_TARGET_LOCAL_NED's values, contiguous in a setpoint row: one slice of them
_TARGET_FIELDS = slice(SP_POS.start, SP_YAWRATE + 1)
assert (SP_VEL.start, SP_ACC.start, SP_YAW) == (SP_POS.stop, SP_VEL.stop, SP_ACC.stop) \
    and SP_YAWRATE == SP_YAW + 1


@dataclass
class LinkContext:
    """What builders need besides the snapshot."""

    sysid: int
    motor_order: list[int]
    wall_epoch_us: int          # unix time at sim time 0
    home_alt_m: float           # AMSL of the NED origin
    home_lat_deg: float
    home_lon_deg: float
    log_root: Path | None = None   # the vehicle's directory: its ULogs are in log_root/log/
    rx_errors: int = 0
    rx_total: int = 0
    rx_refused: int = 0       # content refused (bad values, unknown names); SYS_STATUS count1
    rx_rejected: int = 0      # unsigned / badly signed with signing on; count2
    rx_dropped: int = 0       # inbox full (flood); count3
    sp_clamped: int = 0       # setpoints clamped to the limits; count4
    files: Sandbox | None = None   # the vehicle's FTP root (None: a temporary directory)


def _ms(s: VehicleSnapshot) -> int:
    return (s.t_us // 1000) & 0xFFFFFFFF


# The messages of one tick read one snapshot after the other, several of them its estimate
# and its geodetic position: the last snapshot's are kept (one entry: no growth, and the held
# reference keeps its id from being reused; each entry is replaced whole, never mutated, so a
# builder on another thread reads a consistent one).
_est_memo: tuple = (None, [])
_geo_memo: tuple = (None, (), (0.0, 0.0, 0.0))


def _est(s: VehicleSnapshot) -> list[float]:
    """s.estimate as Python floats (the same values), converted once per snapshot."""
    global _est_memo
    memo = _est_memo
    if memo[0] is s:
        return memo[1]
    est = s.estimate.tolist()
    _est_memo = (s, est)
    return est


def _geo(s: VehicleSnapshot, c: LinkContext) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of the estimate about c's home, once per snapshot."""
    global _geo_memo
    home = (c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
    memo = _geo_memo
    if memo[0] is s and memo[1] == home:
        return memo[2]
    n, e, d = _est(s)[POS]
    geo = ned_to_geodetic(n, e, d, *home)
    _geo_memo = (s, home, geo)
    return geo


Fields = tuple   # a message's field values in its constructor's order (trailing defaults left out)
FieldsFn = Callable[[VehicleSnapshot, LinkContext], Fields]
Builder = Callable[[VehicleSnapshot, LinkContext], mav.MAVLink_message]
FIELDS: dict[int, FieldsFn] = {}
"""Every builder's field values by message id (payloads.py packs them without an object)."""
_NAMES = ("__module__", "__name__", "__qualname__", "__doc__")   # a builder's, from its fields


def message(cls: type[mav.MAVLink_message]) -> Callable[[FieldsFn], Builder]:
    """Decorator: the function computes cls's field values, in the order of cls's constructor;
    the decorated name is the builder of a cls object from them, and FIELDS keeps the function
    itself, so the object and the payload packed without one take the same values."""
    def register(fields: FieldsFn) -> Builder:
        FIELDS[cls.id] = fields

        def build(s: VehicleSnapshot, c: LinkContext) -> mav.MAVLink_message:
            return cls(*fields(s, c))
        return functools.wraps(fields, assigned=_NAMES)(build)
    return register


def system_status(s: VehicleSnapshot) -> int:
    """MAV_STATE as PX4 tells it: STANDBY disarmed, ACTIVE armed, CRITICAL armed with a
    failsafe action in progress; EMERGENCY once a crash was detected."""
    if s.crashed:
        return mav.MAV_STATE_EMERGENCY
    if s.armed:
        return mav.MAV_STATE_CRITICAL if s.failsafe else mav.MAV_STATE_ACTIVE
    return mav.MAV_STATE_STANDBY


@message(mav.MAVLink_heartbeat_message)
def heartbeat(s: VehicleSnapshot, c: LinkContext) -> Fields:
    status = system_status(s)
    return (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, px4.base_mode(s.mode, s.armed),
            px4.custom_mode(s.mode), status, 3)


@message(mav.MAVLink_sys_status_message)
def sys_status(s: VehicleSnapshot, c: LinkContext) -> Fields:
    health = SENSORS | (PREARM if s.can_arm else 0)
    drop = int(10000 * c.rx_errors / c.rx_total) if c.rx_total else 0
    return (
        SENSORS | PREARM, SENSORS | PREARM, health, 250, int(s.battery_voltage_v * 1000),
        int(s.battery_current_a * 100), int(round(s.battery_remaining * 100)),
        min(drop, 10000), min(c.rx_errors, 65535), min(c.rx_refused, 65535),
        min(c.rx_rejected, 65535), min(c.rx_dropped, 65535), min(c.sp_clamped, 65535))


@message(mav.MAVLink_gps_raw_int_message)
def gps_raw_int(s: VehicleSnapshot, c: LinkContext) -> Fields:
    vn, ve, vd = s.gps_vel_ned_mps.tolist()
    cog = (math.degrees(math.atan2(ve, vn)) % 360.0) if math.hypot(vn, ve) > 0.1 else 0.0
    return (
        s.t_us, s.gps_fix_type, int(round(s.gps_lat_deg * 1e7)), int(round(s.gps_lon_deg * 1e7)),
        int(round(s.gps_alt_m * 1000)), int(s.gps_eph_m * 100), int(s.gps_eph_m * 150),
        int(math.hypot(vn, ve) * 100), int(cog * 100), s.gps_satellites)


@message(mav.MAVLink_attitude_message)
def attitude(s: VehicleSnapshot, c: LinkContext) -> Fields:
    est = _est(s)
    r, p, y = est[EULER]
    return (_ms(s), r, p, math.remainder(y, 2.0 * math.pi), *est[OMEGA])


@message(mav.MAVLink_attitude_quaternion_message)
def attitude_quaternion(s: VehicleSnapshot, c: LinkContext) -> Fields:
    est = _est(s)
    return (_ms(s), *est[QUAT], *est[OMEGA], [0.0] * 4)


@message(mav.MAVLink_local_position_ned_message)
def local_position_ned(s: VehicleSnapshot, c: LinkContext) -> Fields:
    est = _est(s)
    return (_ms(s), *est[POS], *est[VEL])


@message(mav.MAVLink_global_position_int_message)
def global_position_int(s: VehicleSnapshot, c: LinkContext) -> Fields:
    lat, lon, alt = _geo(s, c)
    est = _est(s)
    vx, vy, vz = est[VEL]
    hdg = int(round(math.degrees(est[YAW]) % 360.0 * 100)) % 36000
    return (
        _ms(s), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        int(round((alt - s.home_alt_m) * 1000)), int(vx * 100), int(vy * 100), int(vz * 100), hdg)


@message(mav.MAVLink_odometry_message)
def odometry(s: VehicleSnapshot, c: LinkContext) -> Fields:
    est = _est(s)
    x, y, z = est[POS]
    w, qx, qy, qz = q = est[QUAT]   # a new list (a slice): the memo's stays as it is
    vn, ve, vd = est[VEL]
    # velocity in the body frame (child frame FRD), as PX4 sends it: R^T v
    vb = (
        (1 - 2 * (qy * qy + qz * qz)) * vn + 2 * (qx * qy + w * qz) * ve + 2 * (qx * qz - w * qy) * vd,
        2 * (qx * qy - w * qz) * vn + (1 - 2 * (qx * qx + qz * qz)) * ve + 2 * (qy * qz + w * qx) * vd,
        2 * (qx * qz + w * qy) * vn + 2 * (qy * qz - w * qx) * ve + (1 - 2 * (qx * qx + qy * qy)) * vd,
    )
    wx, wy, wz = est[OMEGA]
    return (
        s.t_us, mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD, x, y, z, q, *vb, wx, wy,
        wz, _NAN21, _NAN21, 0, mav.MAV_ESTIMATOR_TYPE_NAIVE, 100)


@message(mav.MAVLink_highres_imu_message)
def highres_imu(s: VehicleSnapshot, c: LinkContext) -> Fields:
    return (  # as floats: unpacking an array makes a numpy scalar of each element
        s.t_us, *s.accel_frd_mps2.tolist(), *s.gyro_frd_radps.tolist(),
        *s.mag_frd_gauss.tolist(), s.baro_pressure_pa / 100.0, 0.0,
        s.baro_alt_m, 25.0, 0x1FFF, 0)


@message(mav.MAVLink_scaled_pressure_message)
def scaled_pressure(s: VehicleSnapshot, c: LinkContext) -> Fields:
    return (_ms(s), s.baro_pressure_pa / 100.0, 0.0, 2500, 0)


@message(mav.MAVLink_altitude_message)
def altitude(s: VehicleSnapshot, c: LinkContext) -> Fields:
    _, _, alt = _geo(s, c)
    rel = alt - s.home_alt_m
    local = -_est(s)[POS_D]
    return (s.t_us, alt, alt, local, rel, math.nan, rel)


@message(mav.MAVLink_vfr_hud_message)
def vfr_hud(s: VehicleSnapshot, c: LinkContext) -> Fields:
    est = _est(s)
    _, _, alt = _geo(s, c)
    thrust = float(s.control_out[O_THRUST_N])
    throttle = 0 if math.isnan(thrust) else int(round(100 * thrust / s.max_thrust_n))
    hdg = int(math.degrees(est[YAW]) % 360.0) % 360
    ground = math.hypot(est[VEL_N], est[VEL_E])
    return (ground, ground, hdg, throttle, alt, -est[VEL_D])


@message(mav.MAVLink_extended_sys_state_message)
def extended_sys_state(s: VehicleSnapshot, c: LinkContext) -> Fields:
    return (mav.MAV_VTOL_STATE_UNDEFINED, int(s.landed_state))


@message(mav.MAVLink_battery_status_message)
def battery_status(s: VehicleSnapshot, c: LinkContext) -> Fields:
    cell_mv = int(round(s.battery_voltage_v / s.battery_cells * 1000))
    cells = [cell_mv] * min(s.battery_cells, 10) + [UINT16_UNKNOWN] * (10 - min(s.battery_cells, 10))
    return (
        0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, cells,
        int(s.battery_current_a * 100), int(s.battery_consumed_mah), -1,
        int(round(s.battery_remaining * 100)))


@message(mav.MAVLink_system_time_message)
def system_time(s: VehicleSnapshot, c: LinkContext) -> Fields:
    return (c.wall_epoch_us + s.t_us, _ms(s))


@message(mav.MAVLink_attitude_target_message)
def attitude_target(s: VehicleSnapshot, c: LinkContext) -> Fields:
    out = s.control_out.tolist()   # one conversion, not one per slice
    q, rates, thrust = out[O_Q], out[O_RATES], out[O_THRUST_N]
    qv = [1.0, 0.0, 0.0, 0.0] if math.isnan(q[0]) else q
    rv = [0.0 if math.isnan(v) else v for v in rates]
    th = 0.0 if math.isnan(thrust) else thrust / s.max_thrust_n
    return (_ms(s), 0, qv, *rv, th)


@message(mav.MAVLink_position_target_local_ned_message)
def position_target_local_ned(s: VehicleSnapshot, c: LinkContext) -> Fields:
    vals = s.setpoint[_TARGET_FIELDS].tolist()
    mask = 0
    for bit, v in zip(_TARGET_IGNORE_BITS, vals):
        if v != v:  # NaN: not controlled
            mask |= bit
    return (_ms(s), mav.MAV_FRAME_LOCAL_NED, mask, *vals)


def _pwm(s: VehicleSnapshot, c: LinkContext) -> list[int]:
    """Rotor outputs in PX4's motor order as PWM microseconds (1000 stopped, 2000 full)."""
    top = s.max_rotor_speed_radps
    if not top:
        return [1000] * len(c.motor_order)
    speeds = s.rotor_speed_radps.tolist()
    pwm = []
    for k in c.motor_order:   # min(1, max(0, x)) spelled out: the same values, no calls
        x = speeds[k] / top
        x = x if x > 0.0 else 0.0
        pwm.append(round(1000 + 1000 * (x if x < 1.0 else 1.0)))
    return pwm


@message(mav.MAVLink_servo_output_raw_message)
def servo_output_raw(s: VehicleSnapshot, c: LinkContext) -> Fields:
    pwm = _pwm(s, c) + [0] * 16
    return (s.t_us & 0xFFFFFFFF, 0, *pwm[:16])


@message(mav.MAVLink_actuator_output_status_message)
def actuator_output_status(s: VehicleSnapshot, c: LinkContext) -> Fields:
    pwm = _pwm(s, c)
    return (
        s.t_us, (1 << len(pwm)) - 1, [float(v) for v in pwm] + [0.0] * (32 - len(pwm)))


@message(mav.MAVLink_home_position_message)
def home_position(s: VehicleSnapshot, c: LinkContext) -> Fields:
    x, y, z = s.home_ned_m.tolist()
    return (
        int(round(s.home_lat_deg * 1e7)), int(round(s.home_lon_deg * 1e7)),
        int(round(s.home_alt_m * 1000)), x, y, z, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, s.t_us)


@message(mav.MAVLink_autopilot_version_message)
def autopilot_version(s: VehicleSnapshot, c: LinkContext) -> Fields:
    return (
        px4.CAPABILITIES, px4.FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
        c.sysid - 1 + 1000, [0] * 18)


@message(mav.MAVLink_mission_current_message)
def mission_current(s: VehicleSnapshot, c: LinkContext) -> Fields:
    seq = min(s.mission_seq, max(0, s.mission_total - 1))
    mode = 1 if s.mode is FlightMode.MISSION else 2
    return (seq, s.mission_total, s.mission_state, mode)



BUILDERS: dict[int, Builder] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mav.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mav.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mav.MAVLINK_MSG_ID_ODOMETRY: odometry,
    mav.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    mav.MAVLINK_MSG_ID_SCALED_PRESSURE: scaled_pressure,
    mav.MAVLINK_MSG_ID_ALTITUDE: altitude,
    mav.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    mav.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    mav.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
}


class LinkProfile(Enum):
    """PX4's mavlink instance modes: the API link streams 'onboard', the GCS link 'normal'."""

    ONBOARD = "onboard"
    NORMAL = "normal"


_M = mav
# Hz per message: PX4's onboard and normal sets (the GCS link with px4-rc.mavlink's SITL
# overrides); docs/mavlink.md lists them
DEFAULT_RATES_HZ: dict[LinkProfile, dict[int, float]] = {
    LinkProfile.ONBOARD: {
        _M.MAVLINK_MSG_ID_ATTITUDE: 100.0, _M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
        _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0, _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
        _M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0, _M.MAVLINK_MSG_ID_ODOMETRY: 30.0,
        _M.MAVLINK_MSG_ID_GPS_RAW_INT: 8.0, _M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
        _M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0, _M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
        _M.MAVLINK_MSG_ID_HOME_POSITION: 0.5, _M.MAVLINK_MSG_ID_ALTITUDE: 10.0,
        _M.MAVLINK_MSG_ID_VFR_HUD: 10.0, _M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
        _M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0, _M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
        _M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0, _M.MAVLINK_MSG_ID_SCALED_PRESSURE: 1.0,
        _M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    },
    LinkProfile.NORMAL: {
        _M.MAVLINK_MSG_ID_ATTITUDE: 50.0, _M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
        _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0, _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
        _M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0, _M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
        _M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0, _M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
        _M.MAVLINK_MSG_ID_HOME_POSITION: 0.5, _M.MAVLINK_MSG_ID_ALTITUDE: 1.0,
        _M.MAVLINK_MSG_ID_VFR_HUD: 4.0, _M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 50.0,
        _M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 50.0, _M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 50.0,
        _M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0, _M.MAVLINK_MSG_ID_SCALED_PRESSURE: 1.0,
        _M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    },
}
