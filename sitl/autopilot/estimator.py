"""State estimation behind one small interface.

The estimate has the physics state layout (sitl.physics.state).  TruthEstimator passes the true
state through, optionally with EKF-like errors: slowly varying (first-order Gauss-Markov)
position and velocity errors, a small attitude error, and the gyro's own (noisy, biased) rates.

Injected sensor failures reach the estimate the way they reach EKF2, kept simple:
- GPS not OK (off, stuck, garbage or wrong, which EKF2's innovation checks reject): the
  horizontal estimate dead-reckons from the moment of the loss: its velocity error grows from
  an accelerometer bias of DEAD_RECKONING_BIAS_MPS2 in a seeded random direction, the position
  integrates that velocity, so the estimate drifts away from the truth (quadratically) and a
  position-holding vehicle drifts with it.  After NO_AID_TIMEOUT_S (EKF2_NOAID_TOUT's default)
  ``position_valid`` goes False.  When the GPS comes back the estimate resets onto it.
- GPS and baro both failed: the vertical estimate dead-reckons too.
- gyro not OK: the body rates of the estimate are the (failed) gyro's, which the rate loop flies.
Magnetometer and accelerometer failures only change what their sensors report.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numba import njit

from sitl.config.schema import SensorNoiseConfig
from sitl.physics.rotation import quat_to_euler, wrap_pi
from sitl.physics.state import PITCH, POS_N, Q_W, Q_X, Q_Y, Q_Z, ROLL, VEL_N, WX, YAW
from sitl.sensors.suite import SensorSuite

ERROR_TIME_CONSTANT_S = 1.0
DEAD_RECKONING_BIAS_MPS2 = 0.15
NO_AID_TIMEOUT_S = 5.0


class Estimator(Protocol):
    """Fills ``estimate`` (N, STATE_DIM) each control tick."""

    estimate: np.ndarray

    def update(self, t_us: int, dt_s: float, truth: np.ndarray, sensors: SensorSuite) -> None:
        ...


class TruthEstimator:
    """The true state, plus optional seeded estimation errors."""

    def __init__(self, n: int, noise: SensorNoiseConfig, seed: int, state_dim: int) -> None:
        self.noise = noise
        self.estimate = np.zeros((n, state_dim))
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 0xE57]))
        self._pos_err = np.zeros((n, 3))
        self._vel_err = np.zeros((n, 3))
        self.position_valid = np.ones(n, dtype=bool)   # False: dead-reckoning past the timeout
        self._dr_since_us = np.full(n, -1, dtype=np.int64)   # -1: aided (GPS OK)
        self._dr_pos = np.zeros((n, 3))
        self._dr_vel_err = np.zeros((n, 3))
        self._dr_bias = np.zeros((n, 3))
        self._dr_rng = np.random.default_rng(np.random.SeedSequence([seed, 0xD7]))
        self._reckoning = False

    def update(self, t_us: int, dt_s: float, truth: np.ndarray, sensors: SensorSuite) -> None:
        est = self.estimate
        est[:] = truth
        nz = self.noise
        if nz.noise:
            self._noise(dt_s, truth, sensors)
        if sensors.faults.active or self._reckoning:
            self._faults(t_us, dt_s, sensors)

    def _faults(self, t_us: int, dt_s: float, sensors: SensorSuite) -> None:
        """Dead reckoning without GPS; a failed gyro's rates (see the module docstring)."""
        est, fl = self.estimate, sensors.faults
        gps_bad = fl.faulty("gps")
        vertical_bad = gps_bad & fl.faulty("baro")
        for i in range(est.shape[0]):
            if gps_bad[i]:
                if self._dr_since_us[i] < 0:  # loss starts: freeze the estimate, draw a bias
                    self._dr_since_us[i] = t_us
                    self._dr_pos[i] = est[i, POS_N:POS_N + 3]
                    self._dr_vel_err[i] = 0.0
                    a = self._dr_rng.uniform(0.0, 2.0 * math.pi)
                    self._dr_bias[i] = (DEAD_RECKONING_BIAS_MPS2 * math.cos(a),
                                        DEAD_RECKONING_BIAS_MPS2 * math.sin(a),
                                        0.5 * DEAD_RECKONING_BIAS_MPS2)
                self._dr_vel_err[i] += self._dr_bias[i] * dt_s
                axes = 3 if vertical_bad[i] else 2
                for j in range(axes):
                    est[i, VEL_N + j] += self._dr_vel_err[i, j]
                    self._dr_pos[i, j] += est[i, VEL_N + j] * dt_s
                    est[i, POS_N + j] = self._dr_pos[i, j]
                self.position_valid[i] = (t_us - self._dr_since_us[i]) < NO_AID_TIMEOUT_S * 1e6
            elif self._dr_since_us[i] >= 0:  # GPS back: EKF2 resets onto it
                self._dr_since_us[i] = -1
                self.position_valid[i] = True
        self._reckoning = bool((self._dr_since_us >= 0).any())
        gyro_bad = fl.faulty("gyro")
        if gyro_bad.any():
            est[gyro_bad, WX:WX + 3] = sensors.gyro_frd_radps[gyro_bad]

    def _noise(self, dt_s: float, truth: np.ndarray, sensors: SensorSuite) -> None:
        nz = self.noise
        n = truth.shape[0]
        a = math.exp(-dt_s / ERROR_TIME_CONSTANT_S)
        draws = self._rng.standard_normal((n, 9))
        _apply_errors(self.estimate, truth, self._pos_err, self._vel_err, draws, a,
                      nz.position_noise, nz.velocity_noise, nz.attitude_noise,
                      sensors.gyro_frd_radps)


@njit(cache=True)
def _apply_errors(est, truth, pos_err, vel_err, draws, a, sig_pos, sig_vel, sig_att, gyro):
    """Gauss-Markov position/velocity errors, a small body-frame attitude error, gyro rates."""
    b = math.sqrt(1.0 - a * a)
    for i in range(est.shape[0]):
        for j in range(3):
            pos_err[i, j] = a * pos_err[i, j] + b * sig_pos * draws[i, j]
            vel_err[i, j] = a * vel_err[i, j] + b * sig_vel * draws[i, 3 + j]
            est[i, POS_N + j] = truth[i, POS_N + j] + pos_err[i, j]
            est[i, VEL_N + j] = truth[i, VEL_N + j] + vel_err[i, j]
            est[i, WX + j] = gyro[i, j]
        hx = 0.5 * sig_att * draws[i, 6]
        hy = 0.5 * sig_att * draws[i, 7]
        hz = 0.5 * sig_att * draws[i, 8]
        hn = math.sqrt(1.0 + hx * hx + hy * hy + hz * hz)
        w2, x2, y2, z2 = 1.0 / hn, hx / hn, hy / hn, hz / hn
        w1, x1, y1, z1 = truth[i, Q_W], truth[i, Q_X], truth[i, Q_Y], truth[i, Q_Z]
        qw = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
        qx = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
        qy = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
        qz = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
        est[i, Q_W], est[i, Q_X], est[i, Q_Y], est[i, Q_Z] = qw, qx, qy, qz
        r, p, y = quat_to_euler(qw, qx, qy, qz)
        est[i, ROLL] = r
        est[i, PITCH] = p
        est[i, YAW] = truth[i, YAW] + wrap_pi(y - truth[i, YAW])
