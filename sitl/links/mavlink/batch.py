"""The high-rate telemetry payloads of every vehicle at once: one compiled pass per message.

A swarm's links stream the same few messages (attitude, position, outputs, setpoints at
30-100 Hz) for every vehicle at the same sim times.  Built per vehicle from a snapshot, each
costs microseconds of Python; here a tick's payloads of one message type come out of one
numba kernel over all vehicles, written straight into a record array of the message's wire
layout (pymavlink's field order and types), so a payload is a row's bytes.

The values are the builders' own (messages.py), computed by the same operations in the same
order: IEEE arithmetic without fast-math, and Python's math where Python has its own
definitions (pymath.py); Python's round() is np.rint (both round half to even).  A row whose values a builder could not pack (non-finite
where an integer is due, an integer out of its field's range) is marked, and the streams
build that one from the snapshot as before (GPS_RAW_INT, ALTITUDE and VFR_HUD: their
kernels are in batch_nav.py).  tests/test_payload_batch.py checks every row against
pymavlink's packing of the builder's message.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit
from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.setpoint import O_Q, O_RATES, O_THRUST_N, SP_POS
from sitl.physics.state import POS_D, POS_E, POS_N, Q_W, Q_X, Q_Y, Q_Z, ROLL, PITCH, VEL_D, \
    VEL_E, VEL_N, WX, WY, WZ, YAW
from sitl.links.mavlink.batch_nav import altitude, gps_raw_int, row_geodetic, vfr_hud
from sitl.links.mavlink.pymath import I32, RAD_TO_DEG, fits, py_mod, py_remainder

_WIRE_TYPES = {"float": "<f4", "double": "<f8", "uint8_t": "u1", "int8_t": "i1",
               "uint16_t": "<u2", "int16_t": "<i2", "uint32_t": "<u4", "int32_t": "<i4",
               "uint64_t": "<u8", "int64_t": "<i8"}


def wire_dtype(cls: type[mav.MAVLink_message]) -> np.dtype:
    """The record type of cls's payload: its fields in pymavlink's wire order and types,
    little-endian, packed (checked against the size of pymavlink's struct)."""
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    dtype = np.dtype([(n, _WIRE_TYPES[types[n]], (lengths[n],)) if lengths[n]
                      else (n, _WIRE_TYPES[types[n]]) for n in cls.ordered_fieldnames])
    if dtype.itemsize != cls.unpacker.size:
        raise TypeError(f"{cls.msgname}: record of {dtype.itemsize} bytes, struct of "
                        f"{cls.unpacker.size}")
    return dtype


@dataclass
class Columns:
    """The per-vehicle inputs of a tick's payloads (row i: vehicle i), the snapshot's values."""

    t_us: np.ndarray            # (N,) int64 sim time
    estimate: np.ndarray        # (N, STATE_DIM)
    accel_frd_mps2: np.ndarray  # (N, 3)
    gyro_frd_radps: np.ndarray  # (N, 3)
    mag_frd_gauss: np.ndarray   # (N, 3)
    baro_pressure_pa: np.ndarray  # (N,)
    baro_alt_m: np.ndarray      # (N,)
    rotor_speed_radps: np.ndarray  # (N, R)
    max_rotor_speed_radps: np.ndarray  # (N,)
    motor_order: np.ndarray     # (N, K) int64 rotor indices in PX4's order (-1 after the last)
    setpoint: np.ndarray        # (N, SP_DIM)
    control_out: np.ndarray     # (N, O_DIM)
    max_thrust_n: np.ndarray    # (N,)
    home_alt_m: np.ndarray | None  # (N,) the snapshot's home (AMSL)
    origin: np.ndarray          # (N, 3) the link context's lat_deg, lon_deg, alt_m
    gps_lat_deg: np.ndarray     # (N,) the GPS receiver's fix
    gps_lon_deg: np.ndarray     # (N,)
    gps_alt_m: np.ndarray       # (N,)
    gps_vel_ned_mps: np.ndarray  # (N, 3)
    gps_eph_m: np.ndarray       # (N,)
    gps_fix_type: np.ndarray    # (N,) int64
    gps_satellites: np.ndarray  # (N,) int64


_TWO_PI = 2.0 * math.pi
# constants as plain ints (numba freezes module globals)
_FRAME_LOCAL_NED, _FRAME_BODY_FRD = mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD
_ESTIMATOR_NAIVE = mav.MAV_ESTIMATOR_TYPE_NAIVE
_O_Q, _O_RATES, _SP_POS = O_Q.start, O_RATES.start, SP_POS.start
_I16 = 2.0 ** 15


# ---------------------------------------------------------------------------- the kernels
@njit(cache=True)
def _attitude(t_us, est, out, ok):
    for i in range(out.shape[0]):
        r, y = out[i], est[i, YAW]
        r.time_boot_ms = (t_us[i] // 1000) & 0xFFFFFFFF
        r.roll, r.pitch = est[i, ROLL], est[i, PITCH]
        ok[i] = math.isfinite(y)
        r.yaw = py_remainder(y, _TWO_PI) if ok[i] else 0.0
        r.rollspeed, r.pitchspeed, r.yawspeed = est[i, WX], est[i, WY], est[i, WZ]


@njit(cache=True)
def _attitude_quaternion(t_us, est, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        r.time_boot_ms = (t_us[i] // 1000) & 0xFFFFFFFF
        r.q1, r.q2, r.q3, r.q4 = est[i, Q_W], est[i, Q_X], est[i, Q_Y], est[i, Q_Z]
        r.rollspeed, r.pitchspeed, r.yawspeed = est[i, WX], est[i, WY], est[i, WZ]
        ok[i] = True


@njit(cache=True)
def _local_position_ned(t_us, est, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        r.time_boot_ms = (t_us[i] // 1000) & 0xFFFFFFFF
        r.x, r.y, r.z = est[i, POS_N], est[i, POS_E], est[i, POS_D]
        r.vx, r.vy, r.vz = est[i, VEL_N], est[i, VEL_E], est[i, VEL_D]
        ok[i] = True


@njit(cache=True)
def _global_position_int(t_us, est, origin, home_alt_m, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        lat, lon, alt, computed = row_geodetic(est, origin, i)
        vals = (np.rint(lat * 1e7), np.rint(lon * 1e7), np.rint(alt * 1000),
                np.rint((alt - home_alt_m[i]) * 1000))
        vel = (math.trunc(est[i, VEL_N] * 100), math.trunc(est[i, VEL_E] * 100),
               math.trunc(est[i, VEL_D] * 100))
        yaw = est[i, YAW]
        good = computed and math.isfinite(yaw)
        for v in vals:
            good = good and fits(v, I32)
        for v in vel:
            good = good and fits(v, _I16)
        ok[i] = good
        if not good:
            continue
        r.time_boot_ms = (t_us[i] // 1000) & 0xFFFFFFFF
        r.lat, r.lon, r.alt, r.relative_alt = int(vals[0]), int(vals[1]), int(vals[2]), \
            int(vals[3])
        r.vx, r.vy, r.vz = int(vel[0]), int(vel[1]), int(vel[2])
        r.hdg = int(np.rint(py_mod(yaw * RAD_TO_DEG, 360.0) * 100)) % 36000


@njit(cache=True)
def _highres_imu(t_us, accel, gyro, mag, baro_pa, baro_alt, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        r.time_usec = t_us[i]
        r.xacc, r.yacc, r.zacc = accel[i, 0], accel[i, 1], accel[i, 2]
        r.xgyro, r.ygyro, r.zgyro = gyro[i, 0], gyro[i, 1], gyro[i, 2]
        r.xmag, r.ymag, r.zmag = mag[i, 0], mag[i, 1], mag[i, 2]
        r.abs_pressure = baro_pa[i] / 100.0
        r.diff_pressure = 0.0
        r.pressure_alt = baro_alt[i]
        r.temperature = 25.0
        r.fields_updated = 0x1FFF
        r.id = 0
        ok[i] = True


@njit(cache=True)
def _odometry(t_us, est, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        w, qx, qy, qz = est[i, Q_W], est[i, Q_X], est[i, Q_Y], est[i, Q_Z]
        vn, ve, vd = est[i, VEL_N], est[i, VEL_E], est[i, VEL_D]
        r.time_usec = t_us[i]
        r.frame_id, r.child_frame_id = _FRAME_LOCAL_NED, _FRAME_BODY_FRD
        r.x, r.y, r.z = est[i, POS_N], est[i, POS_E], est[i, POS_D]
        r.q[0], r.q[1], r.q[2], r.q[3] = w, qx, qy, qz
        # the builder's expression, term for term (R^T v)
        r.vx = (1 - 2 * (qy * qy + qz * qz)) * vn + 2 * (qx * qy + w * qz) * ve \
            + 2 * (qx * qz - w * qy) * vd
        r.vy = 2 * (qx * qy - w * qz) * vn + (1 - 2 * (qx * qx + qz * qz)) * ve \
            + 2 * (qy * qz + w * qx) * vd
        r.vz = 2 * (qx * qz + w * qy) * vn + 2 * (qy * qz - w * qx) * ve \
            + (1 - 2 * (qx * qx + qy * qy)) * vd
        r.rollspeed, r.pitchspeed, r.yawspeed = est[i, WX], est[i, WY], est[i, WZ]
        for k in range(21):
            r.pose_covariance[k] = math.nan
            r.velocity_covariance[k] = math.nan
        r.reset_counter = 0
        r.estimator_type = _ESTIMATOR_NAIVE
        r.quality = 100
        ok[i] = True


@njit(cache=True)
def _servo_output_raw(t_us, rotors, top_radps, order, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        r.time_usec = t_us[i] & 0xFFFFFFFF
        r.port = 0
        pwm = np.zeros(16, np.int64)
        top = top_radps[i]
        for j in range(min(order.shape[1], 16)):
            k = order[i, j]
            if k < 0:
                break
            if top == 0.0:
                pwm[j] = 1000
                continue
            x = rotors[i, k] / top
            x = x if x > 0.0 else 0.0
            pwm[j] = int(np.rint(1000 + 1000 * (x if x < 1.0 else 1.0)))
        r.servo1_raw, r.servo2_raw, r.servo3_raw, r.servo4_raw = pwm[0], pwm[1], pwm[2], pwm[3]
        r.servo5_raw, r.servo6_raw, r.servo7_raw, r.servo8_raw = pwm[4], pwm[5], pwm[6], pwm[7]
        r.servo9_raw, r.servo10_raw, r.servo11_raw, r.servo12_raw = pwm[8], pwm[9], pwm[10], \
            pwm[11]
        r.servo13_raw, r.servo14_raw, r.servo15_raw, r.servo16_raw = pwm[12], pwm[13], \
            pwm[14], pwm[15]
        ok[i] = True


@njit(cache=True)
def _attitude_target(t_us, ctrl, max_thrust, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        r.time_boot_ms = (t_us[i] // 1000) & 0xFFFFFFFF
        r.type_mask = 0
        if math.isnan(ctrl[i, _O_Q]):
            r.q[0], r.q[1], r.q[2], r.q[3] = 1.0, 0.0, 0.0, 0.0
        else:
            for k in range(4):
                r.q[k] = ctrl[i, _O_Q + k]
        rates = (ctrl[i, _O_RATES], ctrl[i, _O_RATES + 1], ctrl[i, _O_RATES + 2])
        r.body_roll_rate = 0.0 if math.isnan(rates[0]) else rates[0]
        r.body_pitch_rate = 0.0 if math.isnan(rates[1]) else rates[1]
        r.body_yaw_rate = 0.0 if math.isnan(rates[2]) else rates[2]
        th = ctrl[i, O_THRUST_N]
        r.thrust = 0.0 if math.isnan(th) else th / max_thrust[i]
        ok[i] = True


_TARGET_IGNORE_BITS = np.array((1, 2, 4, 8, 16, 32, 64, 128, 256, 1024, 2048))


@njit(cache=True)
def _position_target_local_ned(t_us, sp, out, ok):
    for i in range(out.shape[0]):
        r = out[i]
        s0 = _SP_POS
        mask = 0
        for k in range(11):
            if sp[i, s0 + k] != sp[i, s0 + k]:
                mask |= _TARGET_IGNORE_BITS[k]
        r.time_boot_ms = (t_us[i] // 1000) & 0xFFFFFFFF
        r.coordinate_frame = _FRAME_LOCAL_NED
        r.type_mask = mask
        r.x, r.y, r.z = sp[i, s0], sp[i, s0 + 1], sp[i, s0 + 2]
        r.vx, r.vy, r.vz = sp[i, s0 + 3], sp[i, s0 + 4], sp[i, s0 + 5]
        r.afx, r.afy, r.afz = sp[i, s0 + 6], sp[i, s0 + 7], sp[i, s0 + 8]
        r.yaw, r.yaw_rate = sp[i, s0 + 9], sp[i, s0 + 10]
        ok[i] = True


Kernel = Callable[[Columns, np.ndarray, np.ndarray], None]
_KERNELS: dict[int, Kernel] = {
    mav.MAVLINK_MSG_ID_ATTITUDE: lambda c, o, k: _attitude(c.t_us, c.estimate, o, k),
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        lambda c, o, k: _attitude_quaternion(c.t_us, c.estimate, o, k),
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        lambda c, o, k: _local_position_ned(c.t_us, c.estimate, o, k),
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: lambda c, o, k: _global_position_int(
        c.t_us, c.estimate, c.origin, c.home_alt_m, o, k),
    mav.MAVLINK_MSG_ID_HIGHRES_IMU: lambda c, o, k: _highres_imu(
        c.t_us, c.accel_frd_mps2, c.gyro_frd_radps, c.mag_frd_gauss, c.baro_pressure_pa,
        c.baro_alt_m, o, k),
    mav.MAVLINK_MSG_ID_ODOMETRY: lambda c, o, k: _odometry(c.t_us, c.estimate, o, k),
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: lambda c, o, k: _servo_output_raw(
        c.t_us, c.rotor_speed_radps, c.max_rotor_speed_radps, c.motor_order, o, k),
    mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: lambda c, o, k: _attitude_target(
        c.t_us, c.control_out, c.max_thrust_n, o, k),
    mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
        lambda c, o, k: _position_target_local_ned(c.t_us, c.setpoint, o, k),
    mav.MAVLINK_MSG_ID_ALTITUDE: lambda c, o, k: altitude(
        c.t_us, c.estimate, c.origin, c.home_alt_m, o, k),
    mav.MAVLINK_MSG_ID_VFR_HUD: lambda c, o, k: vfr_hud(
        c.estimate, c.origin, c.control_out, c.max_thrust_n, o, k),
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: lambda c, o, k: gps_raw_int(
        c.t_us, c.gps_lat_deg, c.gps_lon_deg, c.gps_alt_m, c.gps_vel_ned_mps, c.gps_eph_m,
        c.gps_fix_type, c.gps_satellites, o, k),
}
NEEDS_HOME = frozenset((mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_ALTITUDE))
"""The kernels that read Columns.home_alt_m (the others leave it None)."""
DTYPES: dict[int, np.dtype] = {mid: wire_dtype(mav.mavlink_map[mid]) for mid in _KERNELS}
BATCHED = frozenset(_KERNELS)
"""The message ids packed here; the others are built per snapshot."""


def pack_rows(msg_id: int, columns: Columns,
              into: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """The payloads of message msg_id for every row of columns: (N, size) uint8 and which
    rows hold a payload (False: build that one from the snapshot).  ``into``: the buffers
    of ``buffers(msg_id, N)`` to pack into (reused tick after tick)."""
    out, ok, rows = into if into is not None else buffers(msg_id, columns.t_us.shape[0])
    _KERNELS[msg_id](columns, out, ok)
    return rows, ok


ORDER: tuple[int, ...] = tuple(sorted(BATCHED))
"""The batched messages in one fixed order (their columns in a PayloadBlock)."""
OFFSETS = tuple(int(x) for x in np.cumsum([0] + [DTYPES[mid].itemsize for mid in ORDER]))


class PayloadBlock:
    """A tick's payloads of every batched message for N vehicles in one array: row i holds
    vehicle i's payloads side by side (message m at OFFSETS[m]), flags[m, i] whether it
    holds one; ``buffers[msg_id]`` are the (records, flags, bytes) views pack_rows fills."""

    def __init__(self, n: int) -> None:
        self.payloads = np.zeros((n, OFFSETS[-1]), np.uint8)
        self.flags = np.zeros((len(ORDER), n), np.bool_)
        self.buffers: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        for m, mid in enumerate(ORDER):
            raw = self.payloads[:, OFFSETS[m]:OFFSETS[m + 1]]
            self.buffers[mid] = (raw.view(DTYPES[mid])[:, 0], self.flags[m], raw)


def buffers(msg_id: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zeroed buffers for n payloads of msg_id: (records, row flags, the records as bytes)."""
    out = np.zeros(n, DTYPES[msg_id])
    return out, np.zeros(n, np.bool_), out.view(np.uint8).reshape(n, DTYPES[msg_id].itemsize)
