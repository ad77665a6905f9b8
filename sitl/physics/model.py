"""A vehicle's physical model: constants, allocation, rotor limits (built from a vehicle file by
sitl.config.model)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.physics.layout import Rotor
from sitl.physics.state import P_GRAVITY, P_IXX, P_IYY, P_IZZ, P_JRP, P_MASS, PARAM_DIM


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """Everything the physics and the mixer need to know about one airframe."""

    name: str
    mass_kg: float
    gravity_mps2: float
    inertia_kgm2: tuple[float, float, float]
    rotors: tuple[Rotor, ...]
    ct: float                    # N / (rad/s)^2
    cm: float                    # N m / (rad/s)^2
    jrp_kgm2: float
    idle_speed_radps: float
    max_speed_radps: float
    alloc: np.ndarray            # (4, R)
    gyro: np.ndarray             # (R,)
    mix: np.ndarray              # (R, 4)
    battery_cells: int = 4
    battery_capacity_mah: float = 5000.0
    battery_resistance_ohm: float = 0.02
    drag_coefficient: float = 0.0  # N / (m/s)^2, F = -c |v_air| v_air (with a [wind] section)

    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def hover_speed_radps(self) -> float:
        """Equal rotor speed whose thrust equals the weight: sqrt(m g / (R cT))."""
        return math.sqrt(self.mass_kg * self.gravity_mps2 / (self.n_rotors * self.ct))

    @property
    def max_thrust_n(self) -> float:
        return self.n_rotors * self.ct * self.max_speed_radps ** 2

    def params_row(self) -> np.ndarray:
        """This vehicle's row of the kernels' parameter array."""
        p = np.zeros(PARAM_DIM)
        p[P_MASS] = self.mass_kg
        p[P_GRAVITY] = self.gravity_mps2
        p[P_IXX], p[P_IYY], p[P_IZZ] = self.inertia_kgm2
        p[P_JRP] = self.jrp_kgm2
        return p
