"""An immutable picture of one vehicle, taken by the simulation loop for the links to read."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sitl.autopilot.modes import FlightMode, LandedState


class VehicleSnapshot(NamedTuple):
    """Everything telemetry needs about vehicle ``index`` at sim time ``t_us``.

    Arrays are private copies; positions are NED metres about the vehicle's spawn point.
    A NamedTuple: immutable and cheap to build at every control tick.
    """

    index: int
    t_us: int
    estimate: np.ndarray          # (STATE_DIM,) estimated state, layout of physics/state.py
    truth: np.ndarray             # (STATE_DIM,) true state
    accel_frd_mps2: np.ndarray    # (3,) IMU specific force
    gyro_frd_radps: np.ndarray    # (3,)
    mag_frd_gauss: np.ndarray     # (3,)
    baro_pressure_pa: float
    baro_alt_m: float
    gps_lat_deg: float
    gps_lon_deg: float
    gps_alt_m: float
    gps_vel_ned_mps: np.ndarray   # (3,)
    gps_fix_type: int
    gps_satellites: int
    gps_eph_m: float
    rotor_speed_radps: np.ndarray  # (R,) document numbering of the vehicle file
    max_rotor_speed_radps: float
    setpoint: np.ndarray          # (SP_DIM,) what the controller tracks
    control_out: np.ndarray       # (O_DIM,) controller targets
    armed: bool
    mode: FlightMode
    landed_state: LandedState
    can_arm: bool
    home_ned_m: np.ndarray        # (3,)
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float             # AMSL
    battery_voltage_v: float
    battery_current_a: float
    battery_consumed_mah: float
    battery_remaining: float      # 0..1
    battery_cells: int
    max_thrust_n: float
    mission_seq: int
    mission_total: int
    mission_state: int           # MAVLink MISSION_STATE
    failsafe: bool = False        # a failsafe action in progress (hold, return, land, ...)
    crashed: bool = False         # crash detection fired (until a reboot)
