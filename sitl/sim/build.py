"""Build a Simulation from a validated scenario."""

from __future__ import annotations

import math

from sitl.autopilot.parameters import Parameters
from sitl.config.loader import Scenario
from sitl.physics.bodies import Integrator
from sitl.physics.model import build_vehicle_model
from sitl.sim.simulation import InitialState, Simulation


def build_simulation(scenario: Scenario, integrator: Integrator | None = None) -> Simulation:
    """One vehicle flying the scenario's vehicle from its initial state."""
    cfg = scenario.config
    model = build_vehicle_model(scenario.vehicle)
    ini = cfg.initial
    physics_dt_us = int(round(cfg.run.dt * 1e6))
    control_div = int(round((1.0 / cfg.run.dt) / cfg.run.control_rate))
    height = -ini.position[2]
    initial = InitialState(ini.position, ini.velocity, ini.euler, ini.body_rates,
                           armed_in_air=ini.armed)
    if ini.armed and math.isclose(height, 0.0):
        initial = InitialState(ini.position, ini.velocity, ini.euler, ini.body_rates)
    params = Parameters(cfg.params)
    return Simulation([model], [params], [initial],
                      integrator=integrator or Integrator(cfg.run.integrator),
                      physics_dt_us=physics_dt_us, control_div=control_div,
                      ground=cfg.run.ground, noise=cfg.sensors, home=cfg.home, seed=cfg.seed)
