"""Small helpers that put the simulator in a given state (the tests' only way into sitl)."""

from __future__ import annotations

import numpy as np

from reference_model import VEHICLES
from sitl.config import load_vehicle
from sitl.physics.bodies import Integrator, RigidBodies
from sitl.config.model import build_vehicle_model
from sitl.physics.model import VehicleModel
from sitl.physics.state import EULER, OMEGA, POS, QUAT, VEL


def model(stem: str) -> VehicleModel:
    """The physical model of configs/vehicles/<stem>.toml."""
    return build_vehicle_model(load_vehicle(VEHICLES / f"{stem}.toml"))


def bodies(stem: str, integrator: str | Integrator, speeds=(0.0, 0.0, 0.0, 0.0),
           pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0),
           w=(0.0, 0.0, 0.0), r=(0.0, 0.0, 0.0), n=(0.0, 0.0, 0.0)) -> RigidBodies:
    """One vehicle of configs/vehicles/<stem>.toml in the given state, inputs set."""
    b = RigidBodies([model(stem)], Integrator(integrator))
    b.set_state(0, pos, vel, euler, w)
    b.rotor_speed_radps[0, :] = speeds
    b.ext_force_frd_n[0, :] = r
    b.ext_moment_frd_nm[0, :] = n
    return b


def row12(x: np.ndarray) -> np.ndarray:
    """[pos, vel, euler, w] of one state row: the order of reference_model's Euler form."""
    return np.concatenate((x[POS], x[VEL], x[EULER], x[OMEGA]))


def row16(x: np.ndarray) -> np.ndarray:
    """[pos, vel, q, w, euler] of one state row: the order of reference_model.solve_quat."""
    return np.concatenate((x[POS], x[VEL], x[QUAT], x[OMEGA], x[EULER]))
