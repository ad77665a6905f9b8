"""N rigid bodies stepped together by the compiled kernel: the physics' public face."""

from __future__ import annotations

import os
from collections.abc import Sequence
from enum import Enum

import numpy as np

from sitl.physics.kernels import INTEGRATOR_DOCUMENT, INTEGRATOR_RK4, step, step_parallel
from sitl.physics.model import VehicleModel
from sitl.physics.rotation import euler_to_quat
from sitl.physics.state import EULER, OMEGA, PARAM_DIM, POS, QUAT, VEL, empty_state


# below this many vehicle-steps per call, waking numba's worker threads costs more than it saves
PARALLEL_MIN_VEHICLE_STEPS = 1024


class Integrator(str, Enum):
    """Stepping schemes: the reference model's semi-implicit Euler, or RK4 on a quaternion."""

    DOCUMENT = "document"
    RK4 = "rk4"

    @property
    def code(self) -> int:
        return INTEGRATOR_RK4 if self is Integrator.RK4 else INTEGRATOR_DOCUMENT


class RigidBodies:
    """State, parameters and inputs of N vehicles, laid out for the kernels (see state.py)."""

    def __init__(self, models: Sequence[VehicleModel], integrator: Integrator) -> None:
        n = len(models)
        r = max(m.n_rotors for m in models)
        self.models = tuple(models)
        self.integrator = integrator
        self.state = empty_state(n)
        self.params = np.zeros((n, PARAM_DIM))
        self.alloc = np.zeros((n, 4, r))     # unused rotor columns stay zero
        self.gyro = np.zeros((n, r))
        for i, m in enumerate(models):
            self.params[i] = m.params_row()
            self.alloc[i, :, : m.n_rotors] = m.alloc
            self.gyro[i, : m.n_rotors] = m.gyro
        self.rotor_speed_radps = np.zeros((n, r))
        self.ext_force_frd_n = np.zeros((n, 3))
        self.ext_moment_frd_nm = np.zeros((n, 3))
        self.ground_d_m = np.full(n, np.nan)  # NaN: no ground
        self.contact = np.zeros(n, dtype=np.bool_)
        self._blocks = min(os.cpu_count() or 1, n)

    @property
    def n(self) -> int:
        return self.state.shape[0]

    def set_state(self, i: int, pos_ned_m: Sequence[float], vel_ned_mps: Sequence[float],
                  euler_rad: Sequence[float], omega_frd_radps: Sequence[float]) -> None:
        """Put vehicle i in the given state (attitude as Z-Y-X Euler angles)."""
        x = self.state[i]
        x[POS] = pos_ned_m
        x[VEL] = vel_ned_mps
        x[EULER] = euler_rad
        x[QUAT] = euler_to_quat(*[float(a) for a in euler_rad])
        x[OMEGA] = omega_frd_radps

    def step(self, dt_s: float, n_steps: int = 1) -> None:
        """Advance all vehicles n_steps of dt_s with the current inputs held constant
        (large fleets on every core; small ones on the calling thread, cheaper to start)."""
        args = (self.state, self.params, self.alloc, self.gyro, self.rotor_speed_radps,
                self.ext_force_frd_n, self.ext_moment_frd_nm, dt_s, n_steps,
                self.integrator.code, self.ground_d_m, self.contact)
        if self._blocks > 1 and self.state.shape[0] * n_steps >= PARALLEL_MIN_VEHICLE_STEPS:
            step_parallel(*args, self._blocks)
        else:
            step(*args)
