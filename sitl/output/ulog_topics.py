"""The uORB topics a flight's ULog holds, with PX4's topic and field names (msg/*.msg of
PX4-Autopilot, a subset of each topic's fields: the ones Flight Review and PlotJuggler plot
first) and the intervals of PX4's default logger profile (logged_topics.cpp).

Every control period the writer keeps an IMU row per vehicle (layout ``I_*``, for
``sensor_combined``), and a full row (layout ``R_*``) at the start of every 20 ms (the shortest
interval of the other topics) and whenever a discrete state changes; at flush time each topic
picks the rows it is due at and fills its records column by column.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sitl.autopilot.modes import FlightMode, LandedState
from sitl.autopilot.setpoint import (
    O_DIM, O_Q, O_RATES, O_THRUST_N, SP_ACC, SP_DIM, SP_POS, SP_VEL, SP_YAW, SP_YAWRATE,
)
from sitl.output.ulog_format import Field
from sitl.physics.state import OMEGA, POS, QUAT, STATE_DIM, VEL, YAW
from sitl.sensors.geo import ned_to_geodetic

MAX_OUTPUTS = 8
# row layout: one float64 row per vehicle and control period
R_T = 0
R_EST = 1                                   # estimate, physics/state.py layout
R_ACC = R_EST + STATE_DIM                   # IMU specific force, FRD
R_GYRO = R_ACC + 3
R_SP = R_GYRO + 3                           # setpoint row
R_OUT = R_SP + SP_DIM                       # controller outputs
R_ROT = R_OUT + O_DIM                       # rotor speeds (rad/s), the vehicle file's order
R_BAT = R_ROT + MAX_OUTPUTS                 # voltage, current, consumed mAh, remaining 0..1
R_EPH = R_BAT + 4
R_ARMED = R_EPH + 1
R_NAV = R_ARMED + 1                         # PX4 nav_state
R_LANDED = R_NAV + 1                        # MAV_LANDED_STATE
R_CRASHED = R_LANDED + 1
R_MAN = R_CRASHED + 1                       # sticks: pitch, roll, throttle, yaw (-1..1)
R_MAN_SEEN = R_MAN + 4                      # a manual control stream was seen (0/1)
R_MAN_ALIVE = R_MAN_SEEN + 1                # ... and is alive (0/1)
ROW_DIM = R_MAN_ALIVE + 1
FULL_ROW_US = 20_000                        # full rows at least this often (sim time)
I_T, I_ACC, I_GYRO, IMU_DIM = 0, 1, 4, 7    # IMU rows: t, accel FRD, gyro FRD

# FlightMode -> vehicle_status.nav_state (PX4's NAVIGATION_STATE_*)
NAV_STATE = {FlightMode.ALTCTL: 1, FlightMode.POSCTL: 2, FlightMode.MISSION: 3,
             FlightMode.HOLD: 4, FlightMode.RTL: 5, FlightMode.ACRO: 10, FlightMode.OFFBOARD: 14,
             FlightMode.STABILIZED: 15, FlightMode.TAKEOFF: 17, FlightMode.LAND: 18,
             FlightMode.FOLLOW_TARGET: 19, FlightMode.ORBIT: 21}


@dataclass(frozen=True)
class VehicleInfo:
    """What a topic needs besides the rows: the local frame's origin and the airframe."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float
    max_thrust_n: float
    n_rotors: int
    battery_cells: int
    battery_capacity_mah: float
    sysid: int
    motor_order: tuple[int, ...]    # PX4 output k is rotor motor_order[k]
    max_speed_radps: float


Filler = Callable[[np.ndarray, np.ndarray, VehicleInfo], None]   # (records, rows, info)


@dataclass(frozen=True)
class Topic:
    """One logged topic: PX4's name, fields (timestamp first), interval (0: every period) and
    the row columns whose change makes it due at once (discrete states)."""

    name: str
    fields: tuple[Field, ...]
    interval_us: int
    fill: Filler
    on_change: tuple[int, ...] = ()
    imu: bool = False               # from the IMU rows, not the full rows
    only_if: int | None = None      # a column that must be nonzero (a topic that may not exist)

    def due(self, rows: np.ndarray) -> np.ndarray:
        """Which rows this topic logs: the first (the previous flush's last row, or the log's
        first), then each that starts a new interval or changes an ``on_change`` column."""
        due = np.ones(len(rows), bool)
        if self.interval_us > 0 and len(rows) > 1:
            bucket = rows[:, R_T] // self.interval_us
            due[1:] = bucket[1:] != bucket[:-1]
            for col in self.on_change:
                v = rows[:, col]
                due[1:] |= v[1:] != v[:-1]
        if self.only_if is not None:
            due &= rows[:, self.only_if] != 0
        return due


def _finite(x: np.ndarray) -> np.ndarray:
    """NaN (not controlled) as 0 (cheaper than np.nan_to_num's dtype lookups)."""
    return np.where(x == x, x, 0.0)


def _ts(rec: np.ndarray, rows: np.ndarray) -> None:
    rec["timestamp"] = rows[:, R_T]
    if "timestamp_sample" in rec.dtype.names:
        rec["timestamp_sample"] = rows[:, R_T]


def _attitude(rec, rows, info) -> None:
    _ts(rec, rows)
    rec["q"] = rows[:, R_EST + QUAT.start:R_EST + QUAT.stop]


def _local_position(rec, rows, info) -> None:
    _ts(rec, rows)
    for name, col in zip(("x", "y", "z"), range(R_EST + POS.start, R_EST + POS.stop)):
        rec[name] = rows[:, col]
    for name, col in zip(("vx", "vy", "vz"), range(R_EST + VEL.start, R_EST + VEL.stop)):
        rec[name] = rows[:, col]
    rec["z_deriv"] = rows[:, R_EST + VEL.start + 2]
    for name, col in zip(("ax", "ay", "az"), range(R_SP + SP_ACC.start, R_SP + SP_ACC.stop)):
        rec[name] = _finite(rows[:, col])
    rec["heading"] = np.remainder(rows[:, R_EST + YAW] + np.pi, 2 * np.pi) - np.pi
    for flag in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid", "xy_global", "z_global",
                 "heading_good_for_control"):
        rec[flag] = 1
    rec["ref_lat"], rec["ref_lon"], rec["ref_alt"] = info.lat0_deg, info.lon0_deg, info.alt0_m
    rec["dist_bottom"] = -rows[:, R_EST + POS.start + 2]
    rec["eph"] = rows[:, R_EPH]
    rec["epv"] = rows[:, R_EPH] * 1.5


def _global_position(rec, rows, info) -> None:
    _ts(rec, rows)
    for k, row in enumerate(rows):
        n, e, d = row[R_EST + POS.start:R_EST + POS.stop]
        rec["lat"][k], rec["lon"][k], rec["alt"][k] = ned_to_geodetic(
            n, e, d, info.lat0_deg, info.lon0_deg, info.alt0_m)
    rec["alt_ellipsoid"] = rec["alt"]
    rec["eph"] = rows[:, R_EPH]
    rec["epv"] = rows[:, R_EPH] * 1.5
    rec["terrain_alt"] = info.alt0_m
    rec["terrain_alt_valid"] = 1


def _status(rec, rows, info) -> None:
    _ts(rec, rows)
    rec["arming_state"] = np.where(rows[:, R_ARMED] > 0, 2, 1)   # ARMING_STATE_ARMED / DISARMED
    rec["nav_state"] = rows[:, R_NAV]
    rec["nav_state_user_intention"] = rows[:, R_NAV]
    rec["vehicle_type"] = 1         # VEHICLE_TYPE_ROTARY_WING
    rec["system_type"] = 2          # MAV_TYPE_QUADROTOR
    rec["system_id"] = info.sysid
    rec["component_id"] = 1
    rec["pre_flight_checks_pass"] = 1


def _land_detected(rec, rows, info) -> None:
    _ts(rec, rows)
    landed = rows[:, R_LANDED] == LandedState.ON_GROUND
    rec["landed"] = rec["maybe_landed"] = rec["ground_contact"] = landed
    rec["at_rest"] = landed
    rec["in_descend"] = rows[:, R_LANDED] == LandedState.LANDING
    rec["alt_max"] = -1.0


def _outputs(rec, rows, info) -> None:
    _ts(rec, rows)
    rec["noutputs"] = info.n_rotors
    armed = rows[:, R_ARMED:R_ARMED + 1] > 0
    order = np.asarray(info.motor_order[:MAX_OUTPUTS], int)
    speed = rows[:, R_ROT + order] / (info.max_speed_radps or 1.0)
    pwm = np.round(1000.0 + 1000.0 * np.clip(speed, 0.0, 1.0))
    rec["output"][:, :len(order)] = np.where(armed, pwm, 900.0)


def _sensor_combined(rec, rows, info) -> None:
    rec["timestamp"] = rows[:, I_T]
    rec["gyro_rad"] = rows[:, I_GYRO:I_GYRO + 3]
    rec["accelerometer_m_s2"] = rows[:, I_ACC:I_ACC + 3]
    dt = np.diff(rows[:, I_T], prepend=rows[0, I_T] - 4000.0) if len(rows) else 0
    rec["gyro_integral_dt"] = rec["accelerometer_integral_dt"] = dt


def _angular_velocity(rec, rows, info) -> None:
    _ts(rec, rows)
    rec["xyz"] = rows[:, R_EST + OMEGA.start:R_EST + OMEGA.stop]


def _battery(rec, rows, info) -> None:
    _ts(rec, rows)
    rec["connected"] = 1
    rec["voltage_v"] = rows[:, R_BAT]
    rec["current_a"] = rec["current_average_a"] = rows[:, R_BAT + 1]
    rec["discharged_mah"] = rows[:, R_BAT + 2]
    rec["remaining"] = rows[:, R_BAT + 3]
    rec["scale"] = 1.0
    rec["temperature"] = np.nan
    rec["cell_count"] = info.battery_cells
    rec["capacity"] = int(info.battery_capacity_mah)


def _local_setpoint(rec, rows, info) -> None:
    _ts(rec, rows)
    sp = rows[:, R_SP:R_SP + SP_DIM]
    for name, k in zip(("x", "y", "z", "vx", "vy", "vz"),
                       (*range(SP_POS.start, SP_POS.stop), *range(SP_VEL.start, SP_VEL.stop))):
        rec[name] = sp[:, k]
    rec["acceleration"] = sp[:, SP_ACC]
    rec["yaw"] = sp[:, SP_YAW]
    rec["yawspeed"] = sp[:, SP_YAWRATE]
    rec["thrust"][:, 2] = -_thrust(rows, info)


def _thrust(rows: np.ndarray, info: VehicleInfo) -> np.ndarray:
    top = info.max_thrust_n or 1.0
    return _finite(rows[:, R_OUT + O_THRUST_N]) / top


def _attitude_setpoint(rec, rows, info) -> None:
    _ts(rec, rows)
    rec["q_d"] = rows[:, R_OUT + O_Q.start:R_OUT + O_Q.stop]
    rec["thrust_body"][:, 2] = -_thrust(rows, info)
    rec["yaw_sp_move_rate"] = _finite(rows[:, R_SP + SP_YAWRATE])


def _rates_setpoint(rec, rows, info) -> None:
    _ts(rec, rows)
    rates = rows[:, R_OUT + O_RATES.start:R_OUT + O_RATES.stop]
    rec["roll"], rec["pitch"], rec["yaw"] = rates[:, 0], rates[:, 1], rates[:, 2]
    rec["thrust_body"][:, 2] = -_thrust(rows, info)


def _failure_detector(rec, rows, info) -> None:
    rec["timestamp"] = rows[:, R_T]
    crashed = rows[:, R_CRASHED] > 0
    rec["fd_roll"] = rec["fd_pitch"] = crashed



def _manual_control(rec, rows, info) -> None:
    _ts(rec, rows)
    rec["valid"] = rows[:, R_MAN_ALIVE] > 0
    rec["data_source"] = 2   # SOURCE_MAVLINK_0: MANUAL_CONTROL
    for name, col in zip(("pitch", "roll", "throttle", "yaw"), range(R_MAN, R_MAN + 4)):
        rec[name] = rows[:, col]


_U8, _F4, _U64 = "uint8_t", "float", "uint64_t"
TOPICS: tuple[Topic, ...] = (
    Topic("vehicle_attitude", (("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"),
                               ("float[4]", "q"), ("float[4]", "delta_q_reset"),
                               (_U8, "quat_reset_counter")), 50_000, _attitude),
    Topic("vehicle_local_position", (
        (_U64, "timestamp"), (_U64, "timestamp_sample"), ("bool", "xy_valid"),
        ("bool", "z_valid"), ("bool", "v_xy_valid"), ("bool", "v_z_valid"),
        (_F4, "x"), (_F4, "y"), (_F4, "z"), (_F4, "vx"), (_F4, "vy"), (_F4, "vz"),
        (_F4, "z_deriv"), (_F4, "ax"), (_F4, "ay"), (_F4, "az"), (_F4, "heading"),
        ("bool", "heading_good_for_control"), ("bool", "xy_global"), ("bool", "z_global"),
        ("double", "ref_lat"), ("double", "ref_lon"), (_F4, "ref_alt"),
        (_F4, "dist_bottom"), (_F4, "eph"), (_F4, "epv")), 100_000, _local_position),
    Topic("vehicle_global_position", (
        (_U64, "timestamp"), (_U64, "timestamp_sample"), ("double", "lat"), ("double", "lon"),
        (_F4, "alt"), (_F4, "alt_ellipsoid"), (_F4, "eph"), (_F4, "epv"),
        (_F4, "terrain_alt"), ("bool", "terrain_alt_valid")), 200_000, _global_position),
    Topic("vehicle_status", (
        (_U64, "timestamp"), (_U8, "arming_state"), (_U8, "nav_state"),
        (_U8, "nav_state_user_intention"), (_U8, "vehicle_type"), (_U8, "system_type"),
        (_U8, "system_id"), (_U8, "component_id"), ("bool", "failsafe"),
        ("bool", "pre_flight_checks_pass")), 500_000, _status, (R_ARMED, R_NAV)),
    Topic("vehicle_land_detected", (
        (_U64, "timestamp"), (_F4, "alt_max"), ("bool", "freefall"),
        ("bool", "ground_contact"), ("bool", "maybe_landed"), ("bool", "landed"),
        ("bool", "in_ground_effect"), ("bool", "in_descend"), ("bool", "at_rest")),
          1_000_000, _land_detected, (R_LANDED,)),
    Topic("actuator_outputs", ((_U64, "timestamp"), ("uint32_t", "noutputs"),
                               ("float[16]", "output")), 100_000, _outputs),
    Topic("sensor_combined", (
        (_U64, "timestamp"), ("float[3]", "gyro_rad"), ("uint32_t", "gyro_integral_dt"),
        ("int32_t", "accelerometer_timestamp_relative"), ("float[3]", "accelerometer_m_s2"),
        ("uint32_t", "accelerometer_integral_dt"), (_U8, "accelerometer_clipping"),
        (_U8, "gyro_clipping")), 0, _sensor_combined, imu=True),
    Topic("vehicle_angular_velocity", ((_U64, "timestamp"), (_U64, "timestamp_sample"),
                                       ("float[3]", "xyz"), ("float[3]", "xyz_derivative")),
          20_000, _angular_velocity),
    Topic("battery_status", (
        (_U64, "timestamp"), ("bool", "connected"), (_F4, "voltage_v"), (_F4, "current_a"),
        (_F4, "current_average_a"), (_F4, "discharged_mah"), (_F4, "remaining"),
        (_F4, "scale"), (_F4, "temperature"), (_U8, "cell_count"), ("uint16_t", "capacity"),
        (_U8, "warning")), 200_000, _battery),
    Topic("vehicle_local_position_setpoint", (
        (_U64, "timestamp"), (_F4, "x"), (_F4, "y"), (_F4, "z"), (_F4, "vx"), (_F4, "vy"),
        (_F4, "vz"), ("float[3]", "acceleration"), ("float[3]", "thrust"), (_F4, "yaw"),
        (_F4, "yawspeed")), 100_000, _local_setpoint),
    Topic("vehicle_attitude_setpoint", (
        (_U64, "timestamp"), (_F4, "yaw_sp_move_rate"), ("float[4]", "q_d"),
        ("float[3]", "thrust_body")), 50_000, _attitude_setpoint),
    Topic("vehicle_rates_setpoint", ((_U64, "timestamp"), (_F4, "roll"), (_F4, "pitch"),
                                     (_F4, "yaw"), ("float[3]", "thrust_body")),
          20_000, _rates_setpoint),
    Topic("failure_detector_status", (
        (_U64, "timestamp"), ("bool", "fd_roll"), ("bool", "fd_pitch"), ("bool", "fd_alt"),
        ("bool", "fd_ext"), ("bool", "fd_arm_escs"), ("bool", "fd_battery"),
        ("bool", "fd_imbalanced_prop"), ("bool", "fd_motor"),
        (_F4, "imbalanced_prop_metric"), ("uint16_t", "motor_failure_mask")),
          100_000, _failure_detector, (R_CRASHED,)),
    Topic("manual_control_setpoint", (
        (_U64, "timestamp"), (_U64, "timestamp_sample"), ("bool", "valid"),
        (_U8, "data_source"), (_F4, "roll"), (_F4, "pitch"), (_F4, "yaw"), (_F4, "throttle")),
          200_000, _manual_control, (R_MAN_ALIVE,), only_if=R_MAN_SEEN),
)
