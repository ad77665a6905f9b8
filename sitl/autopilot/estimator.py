"""State estimation behind one small interface.

The estimate has the physics state layout (sitl.physics.state).  TruthEstimator passes the true
state through, optionally with EKF-like errors: slowly varying (first-order Gauss-Markov)
position and velocity errors, a small attitude error, and the gyro's own (noisy, biased) rates.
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

    def update(self, t_us: int, dt_s: float, truth: np.ndarray, sensors: SensorSuite) -> None:
        est = self.estimate
        est[:] = truth
        nz = self.noise
        if not nz.noise:
            return
        n = truth.shape[0]
        a = math.exp(-dt_s / ERROR_TIME_CONSTANT_S)
        draws = self._rng.standard_normal((n, 9))
        _apply_errors(est, truth, self._pos_err, self._vel_err, draws, a,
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
