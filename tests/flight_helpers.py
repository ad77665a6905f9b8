"""Helpers for the closed-loop flight tests: build a simulation and fly it (no sockets)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sitl.autopilot.parameters import Parameters
from sitl.config.loader import load_vehicle
from sitl.config.schema import SensorNoiseConfig
from sitl.config.model import build_vehicle_model
from sitl.physics.model import VehicleModel
from sitl.engine.simulation import InitialState, Simulation

ROOT = Path(__file__).resolve().parent.parent
VEHICLES = ("seed_x", "seed_plus", "seed_plus_doc002")


def model(name: str = "seed_x") -> VehicleModel:
    return build_vehicle_model(load_vehicle(ROOT / "configs" / "vehicles" / f"{name}.toml"))


def make_sim(vehicle: str = "seed_x", noise: bool = False, seed: int = 0,
             params: dict | None = None, **initial) -> Simulation:
    return Simulation([model(vehicle)], [Parameters(params)], [InitialState(**initial)],
                      noise=SensorNoiseConfig(noise=noise), seed=seed)


def period(sim: Simulation) -> None:
    """Finish the current control period (the control cascade alone: no timeline, no ports)."""
    sim.step(sim.control_div - sim.phase)


def fly(sim: Simulation, duration_s: float) -> dict[str, np.ndarray]:
    """Run for duration_s; return per-control-tick arrays of time and true state."""
    t, states, speeds, armed = [], [], [], []
    end = sim.t_us + int(round(duration_s * 1e6))
    while sim.t_us < end:
        period(sim)
        t.append(sim.t_s)
        states.append(sim.truth[0].copy())
        speeds.append(sim.bodies.rotor_speed_radps[0].copy())
        armed.append(sim.autopilots[0].armed)
    return {"t": np.array(t), "x": np.array(states), "rotors": np.array(speeds),
            "armed": np.array(armed)}


def settle_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """Time after which |err| stays within tol (inf if it never does)."""
    outside = np.nonzero(np.abs(err) > tol)[0]
    if len(outside) == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return float("inf")
    return float(t[outside[-1] + 1])


def take_off(sim: Simulation, altitude_m: float = 10.0, settle_s: float = 8.0) -> None:
    ap = sim.autopilots[0]
    assert ap.arm().accepted
    sim.step(100)
    assert ap.takeoff(altitude_m).accepted
    fly(sim, settle_s)
