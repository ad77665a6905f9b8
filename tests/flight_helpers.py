"""Helpers for the closed-loop flight tests: a vehicle on the Python API and a recorder of its
flight, one row per control period (no sockets)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conftest import api_sim
from sitl.api import Sim
from sitl.autopilot import commands as cmd
from sitl.autopilot.parameters import Parameters
from sitl.config.loader import load_vehicle
from sitl.config.schema import SensorNoiseConfig
from sitl.engine.simulation import InitialState, Simulation
from sitl.config.model import build_vehicle_model
from sitl.physics.model import VehicleModel

ROOT = Path(__file__).resolve().parent.parent
VEHICLES = ("seed_x", "seed_plus", "seed_plus_doc002")
CONTROL_PERIOD_S = 0.004    # a scenario's default control rate: 250 Hz


def model(name: str = "seed_x") -> VehicleModel:
    return build_vehicle_model(load_vehicle(ROOT / "configs" / "vehicles" / f"{name}.toml"))


def make_sim(vehicle: str = "seed_x", noise: bool = False, seed: int = 0,
             params: dict | None = None, pos_ned_m=None, euler_rad=None, omega_frd_radps=None,
             armed_in_air: bool = False) -> Sim:
    """One vehicle on the API, from a scenario with that start and those parameters."""
    return api_sim(vehicle, noise=noise, seed=seed, params=params, position=pos_ned_m,
                   euler=euler_rad, body_rates=omega_frd_radps, armed=armed_in_air)


def make_simulation(**initial) -> Simulation:
    """The engine's Simulation itself (for tests of the engine's own clock machinery)."""
    return Simulation([model()], [Parameters()], [InitialState(**initial)],
                      noise=SensorNoiseConfig())


def fly(sim: Sim, duration_s: float, index: int = 0) -> dict[str, np.ndarray]:
    """Run for duration_s; per control period: time, true pos/vel/euler/omega, rotor speeds
    and whether the vehicle is armed."""
    v = sim.vehicle(index)
    rows: dict[str, list] = {k: [] for k in ("t", "pos", "vel", "euler", "omega", "rotors",
                                              "armed")}
    end = sim.t_s + duration_s
    while sim.t_s < end - 1e-9:
        sim.run_for(CONTROL_PERIOD_S)
        x = v.truth
        for key, value in (("t", sim.t_s), ("pos", x.pos_ned_m), ("vel", x.vel_ned_mps),
                           ("euler", x.euler_rad), ("omega", x.omega_frd_radps),
                           ("rotors", v.rotor_speeds_radps), ("armed", v.armed)):
            rows[key].append(value)
    return {k: np.array(v) for k, v in rows.items()}


def settle_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """Time after which |err| stays within tol (inf if it never does)."""
    outside = np.nonzero(np.abs(err) > tol)[0]
    if len(outside) == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return float("inf")
    return float(t[outside[-1] + 1])


def take_off(sim: Sim, altitude_m: float = 10.0, settle_s: float = 8.0) -> None:
    v = sim.vehicle(0)
    assert v.command(cmd.Arm()).accepted
    sim.run_for(0.1)
    assert v.command(cmd.Takeoff(altitude_m)).accepted
    fly(sim, settle_s)
