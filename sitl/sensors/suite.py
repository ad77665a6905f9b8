"""The sensors of N vehicles, sampled from the true state at their own rates.

Every sensor has its own random generator spawned from the scenario seed, so adding or
re-rating one sensor never changes another's noise.  Values are held between samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sitl.config.schema import HomeConfig, SensorNoiseConfig
from sitl.physics.state import POS, QUAT, VEL, OMEGA
from sitl.sensors.faults import (
    GPS_WRONG_ALT_M, GPS_WRONG_DEG, GPS_WRONG_VEL_NED_MPS, FailureType, SensorFaults,
)
from sitl.sensors.geo import ned_to_geodetic

# Earth's field at PX4's default SITL home (Zurich), gauss, NED
MAG_FIELD_NED_GAUSS = np.array([0.2147, 0.0141, 0.4282])
SEA_LEVEL_PA = 101325.0


@dataclass(frozen=True)
class SensorRates:
    """Sample periods in microseconds (PX4 SITL: IMU at the control rate, GPS 8 Hz, baro 20 Hz,
    mag 50 Hz)."""

    gps_us: int = 125_000
    baro_us: int = 50_000
    mag_us: int = 20_000


@njit(cache=True, inline="always")
def _to_body(w: float, x: float, y: float, z: float, a: float, b: float, c: float
             ) -> tuple[float, float, float]:
    """R^T (a, b, c) for the attitude quaternion (w, x, y, z)."""
    return ((1 - 2 * (y * y + z * z)) * a + 2 * (x * y + w * z) * b + 2 * (x * z - w * y) * c,
            2 * (x * y - w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z + w * x) * c,
            2 * (x * z + w * y) * a + 2 * (y * z - w * x) * b + (1 - 2 * (x * x + y * y)) * c)


@njit(cache=True)
def body_from_ned(q: np.ndarray, v_ned: np.ndarray) -> np.ndarray:
    """R^T v for rows of quaternions q (N, 4) and vectors v (N, 3) (or one v (3,) for all)."""
    n = q.shape[0]
    out = np.empty((n, 3))
    one = v_ned.ndim == 1
    for i in range(n):
        if one:
            a, b, c = v_ned[0], v_ned[1], v_ned[2]
        else:
            a, b, c = v_ned[i, 0], v_ned[i, 1], v_ned[i, 2]
        out[i, 0], out[i, 1], out[i, 2] = _to_body(q[i, 0], q[i, 1], q[i, 2], q[i, 3], a, b, c)
    return out


_Q_W, _W_X = QUAT.start, OMEGA.start


@njit(cache=True)
def _imu(truth: np.ndarray, gyro_bias: np.ndarray, accel_ned_mps2: np.ndarray,
         gravity_mps2: np.ndarray, gyro_out: np.ndarray, accel_out: np.ndarray) -> None:
    """Noise-free gyro (body rate plus bias) and accelerometer (specific force in FRD) of
    every vehicle, one call per control tick."""
    for i in range(truth.shape[0]):
        for k in range(3):
            gyro_out[i, k] = truth[i, _W_X + k] + gyro_bias[i, k]
        accel_out[i, 0], accel_out[i, 1], accel_out[i, 2] = _to_body(
            truth[i, _Q_W], truth[i, _Q_W + 1], truth[i, _Q_W + 2], truth[i, _Q_W + 3],
            accel_ned_mps2[i, 0], accel_ned_mps2[i, 1], accel_ned_mps2[i, 2] - gravity_mps2[i])


@njit(cache=True)
def differentiate(vel: np.ndarray, prev_vel: np.ndarray, dt_s: float, accel_out: np.ndarray
                  ) -> None:
    """accel_out = (vel - prev_vel) / dt_s, then prev_vel = vel (the accelerometer's input
    over one control period)."""
    for i in range(vel.shape[0]):
        for k in range(3):
            accel_out[i, k] = (vel[i, k] - prev_vel[i, k]) / dt_s
            prev_vel[i, k] = vel[i, k]


def pressure_pa(alt_amsl_m: np.ndarray) -> np.ndarray:
    """ISA pressure at an altitude."""
    return SEA_LEVEL_PA * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


class SensorSuite:
    """IMU, barometer, magnetometer and GPS of N vehicles (arrays with one row per vehicle)."""

    def __init__(self, n: int, noise: SensorNoiseConfig, home: HomeConfig, seed: int,
                 rates: SensorRates = SensorRates()) -> None:
        self.n = n
        self.noise = noise
        self.home = home
        self.rates = rates
        streams = np.random.SeedSequence(seed).spawn(5)
        self._rng_imu, self._rng_baro, self._rng_mag, self._rng_gps, bias = (
            np.random.default_rng(s) for s in streams)
        on = noise.noise
        self.gyro_bias_frd_radps = bias.normal(0.0, noise.gyro_bias, (n, 3)) if on else np.zeros((n, 3))
        self.gyro_frd_radps = np.zeros((n, 3))
        self.accel_frd_mps2 = np.zeros((n, 3))
        self.baro_alt_m = np.full(n, home.altitude)
        self.baro_pressure_pa = pressure_pa(self.baro_alt_m)
        self.mag_frd_gauss = np.tile(MAG_FIELD_NED_GAUSS, (n, 1))
        self.gps_lat_deg = np.full(n, home.latitude)
        self.gps_lon_deg = np.full(n, home.longitude)
        self.gps_alt_m = np.full(n, home.altitude)
        self.gps_vel_ned_mps = np.zeros((n, 3))
        self.gps_fix_type = np.full(n, 3, dtype=np.int64)
        self.gps_satellites = np.full(n, 12, dtype=np.int64)
        self.gps_eph_m = np.full(n, 0.8)
        self._next_gps_us = 0
        self._next_baro_us = 0
        self._next_mag_us = 0
        self.faults = SensorFaults(n, seed)   # injected failures, applied to fresh samples

    # the arrays each sensor writes (what a STUCK sensor keeps)
    FAULT_ARRAYS = {"gyro": ("gyro_frd_radps",), "accel": ("accel_frd_mps2",),
                    "mag": ("mag_frd_gauss",), "baro": ("baro_alt_m",),
                    "gps": ("gps_lat_deg", "gps_lon_deg", "gps_alt_m", "gps_vel_ned_mps")}

    def set_fault(self, name: str, i: int, ftype: FailureType, value: float | None = None) -> None:
        """Sensor `name` (gyro, accel, mag, baro, gps) of vehicle i fails as ftype (OK: heals)."""
        current = {key: getattr(self, key) for key in self.FAULT_ARRAYS[name]}
        self.faults.set(name, i, ftype, value, current)
        if name == "gps" and ftype is FailureType.OK:
            self.gps_fix_type[i], self.gps_satellites[i], self.gps_eph_m[i] = 3, 12, 0.8

    def sample(self, t_us: int, truth: np.ndarray, accel_ned_mps2: np.ndarray,
               gravity_mps2: np.ndarray) -> None:
        """Sample every sensor that is due at t_us from the true state and acceleration."""
        nz = self.noise
        on = nz.noise
        q = truth[:, QUAT]
        _imu(truth, self.gyro_bias_frd_radps, accel_ned_mps2, gravity_mps2,
             self.gyro_frd_radps, self.accel_frd_mps2)
        if on:
            draws = self._rng_imu.standard_normal((self.n, 6))
            self.gyro_frd_radps += nz.gyro_noise * draws[:, :3]
            self.accel_frd_mps2 += nz.accel_noise * draws[:, 3:]
        fl = self.faults
        if fl.active:
            fl.apply("gyro", self.gyro_frd_radps, "gyro_frd_radps")
            fl.apply("accel", self.accel_frd_mps2, "accel_frd_mps2")
        if t_us >= self._next_baro_us:
            self._next_baro_us = t_us + self.rates.baro_us
            alt = self.home.altitude - truth[:, POS][:, 2]
            if on:
                alt = alt + self._rng_baro.normal(0.0, nz.baro_noise, self.n)
            self.baro_alt_m[:] = alt
            if fl.active:
                fl.apply("baro", self.baro_alt_m, "baro_alt_m")
            alt = self.baro_alt_m
            self.baro_pressure_pa[:] = pressure_pa(alt)
        if t_us >= self._next_mag_us:
            self._next_mag_us = t_us + self.rates.mag_us
            self.mag_frd_gauss[:] = body_from_ned(q, MAG_FIELD_NED_GAUSS)
            if on:
                self.mag_frd_gauss += self._rng_mag.normal(0.0, nz.mag_noise, (self.n, 3))
            if fl.active:
                fl.apply("mag", self.mag_frd_gauss, "mag_frd_gauss")
        if t_us >= self._next_gps_us:
            self._next_gps_us = t_us + self.rates.gps_us
            pos = truth[:, POS]
            err = self._rng_gps.normal(0.0, nz.gps_noise, (self.n, 3)) if on else np.zeros((self.n, 3))
            h = self.home
            for i in range(self.n):
                n_m, e_m, d_m = pos[i] + err[i]
                self.gps_lat_deg[i], self.gps_lon_deg[i], self.gps_alt_m[i] = ned_to_geodetic(
                    n_m, e_m, d_m, h.latitude, h.longitude, h.altitude)
            self.gps_vel_ned_mps[:] = truth[:, VEL]
            if fl.active:
                self._gps_faults(pos)

    def _gps_faults(self, pos: np.ndarray) -> None:
        """Apply the GPS failures to the fresh fix (PX4's failureInjection semantics)."""
        fl, h = self.faults, self.home
        for i in np.flatnonzero(fl.mode["gps"]):
            t = fl.mode["gps"][i]
            if t == FailureType.OFF:  # no receiver data: what a GPS without a fix reports
                self.gps_lat_deg[i] = self.gps_lon_deg[i] = self.gps_alt_m[i] = 0.0
                self.gps_vel_ned_mps[i] = 0.0
                self.gps_fix_type[i], self.gps_satellites[i], self.gps_eph_m[i] = 0, 0, 99.99
            elif t == FailureType.STUCK:
                for key in self.FAULT_ARRAYS["gps"]:
                    getattr(self, key)[i] = fl.held[key][i]
            elif t == FailureType.GARBAGE:
                n_m, e_m, d_m = pos[i] + fl.gps_garbage()
                self.gps_lat_deg[i], self.gps_lon_deg[i], self.gps_alt_m[i] = ned_to_geodetic(
                    n_m, e_m, d_m, h.latitude, h.longitude, h.altitude)
            elif t == FailureType.WRONG:
                self.gps_lat_deg[i] += GPS_WRONG_DEG
                self.gps_lon_deg[i] += GPS_WRONG_DEG
                self.gps_alt_m[i] += GPS_WRONG_ALT_M
                self.gps_vel_ned_mps[i] += GPS_WRONG_VEL_NED_MPS
