"""Wind: the air's velocity (mean + gusts + turbulence) and the drag it exerts on a vehicle.

Turbulence is Dryden-like: per axis, first-order filtered white noise (a Gauss-Markov process)
with standard deviation `turbulence` and time constant L / V (turbulence_length over the mean
wind speed, at least 1 m/s), which is the Dryden spectrum's first-order form.  Gusts add a
1 - cos pulse.  Each vehicle gets its own turbulence, from one generator seeded by the
scenario seed, sampled once per control period (so a run is repeatable however it is stepped).

Drag is quadratic in the air-relative velocity: F_ned = -c |v - w| (v - w), c in N/(m/s)^2 from
the vehicle file (`drag_coefficient`).  For a vehicle at rest in a steady wind w that is a
constant force c |w| w along the wind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np


class GustSpec(Protocol):
    """One gust (a scenario's [[wind.gusts]] entry)."""

    start: float          # s
    duration: float       # s
    velocity: Sequence[float]   # m/s NED at the peak


class WindSpec(Protocol):
    """What the wind model needs (a scenario's [wind] table has these fields)."""

    mean: Sequence[float]          # m/s NED
    turbulence: float              # m/s, 1 sigma per axis
    turbulence_length: float       # m
    gusts: Sequence[GustSpec]


class WindModel:
    """The wind seen by N vehicles."""

    def __init__(self, cfg: WindSpec, n: int, seed: int) -> None:
        self.cfg = cfg
        self.n = n
        self.mean_ned_mps = np.array(cfg.mean, dtype=float)
        self.turbulence_ned_mps = np.zeros((n, 3))
        self.wind_ned_mps = np.tile(self.mean_ned_mps, (n, 1))
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 0x817D]))
        speed = max(math.hypot(*self.mean_ned_mps.tolist()), 1.0)   # (not BLAS: exact bits)
        self.time_constant_s = cfg.turbulence_length / speed
        if cfg.turbulence > 0.0:  # start in the stationary distribution
            self.turbulence_ned_mps[:] = self._rng.normal(0.0, cfg.turbulence, (n, 3))

    def gust_ned_mps(self, t_s: float) -> np.ndarray:
        """The sum of the gusts active at t_s (NED, m/s)."""
        g = np.zeros(3)
        for gust in self.cfg.gusts:
            x = (t_s - gust.start) / gust.duration
            if 0.0 <= x <= 1.0:
                g += 0.5 * (1.0 - math.cos(2.0 * math.pi * x)) * np.array(gust.velocity)
        return g

    def sample(self, t_s: float, dt_s: float) -> np.ndarray:
        """Advance the turbulence by dt_s and return the wind at t_s, (N, 3) NED m/s."""
        sigma = self.cfg.turbulence
        if sigma > 0.0:
            a = math.exp(-dt_s / self.time_constant_s)
            self.turbulence_ned_mps *= a
            self.turbulence_ned_mps += sigma * math.sqrt(1.0 - a * a) * \
                self._rng.standard_normal((self.n, 3))
        self.wind_ned_mps[:] = self.mean_ned_mps + self.gust_ned_mps(t_s) + \
            self.turbulence_ned_mps
        return self.wind_ned_mps


def drag_force_ned(vel_ned_mps: np.ndarray, wind_ned_mps: np.ndarray,
                   drag_coefficient: np.ndarray) -> np.ndarray:
    """Quadratic drag F = -c |v - w| (v - w) per vehicle, (N, 3) NED newtons."""
    v_air = vel_ned_mps - wind_ned_mps
    speed = np.sqrt((v_air * v_air).sum(axis=1))
    return -(drag_coefficient * speed)[:, None] * v_air
