"""The open-loop case of docs/model.md: constant rotor speeds, one row of state per step."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sitl.config.loader import Scenario
from sitl.physics.bodies import Integrator, RigidBodies
from sitl.config.model import build_vehicle_model
from sitl.physics.state import EULER, OMEGA, POS, POS_D, VEL

CSV_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "wx", "wy", "wz")


def state_row(t_s: float, x: np.ndarray) -> np.ndarray:
    """One CSV row (CSV_COLUMNS) of a vehicle's state."""
    return np.concatenate(([t_s], x[POS], x[VEL], x[EULER], x[OMEGA]))


def run_open_loop(scenario: Scenario, integrator: Integrator | None = None,
                  progress: Callable[[float], None] | None = None) -> np.ndarray:
    """Run the scenario with its constant rotor speeds; (steps + 1, 13) rows, t = 0 first.

    progress(fraction) is called now and then (e.g. a terminal progress bar)."""
    cfg = scenario.config
    assert cfg.input is not None
    model = build_vehicle_model(scenario.vehicle)
    bodies = RigidBodies([model], integrator or Integrator(cfg.run.integrator))
    ini = cfg.initial
    bodies.set_state(0, ini.position, ini.velocity, ini.euler, ini.body_rates)
    if cfg.run.ground:
        bodies.ground_d_m[0] = max(0.0, ini.position[POS_D])
    bodies.rotor_speed_radps[0, :] = cfg.input.rotor_speeds
    for d in cfg.disturbances:  # open loop: only disturbances active for the whole run
        if d.start <= 0.0 and d.end >= cfg.run.duration and d.frame == "body":
            bodies.ext_force_frd_n[0] += d.force
            bodies.ext_moment_frd_nm[0] += d.moment
    dt = cfg.run.dt
    n = int(round(cfg.run.duration / dt))
    rows = np.empty((n + 1, len(CSV_COLUMNS)))
    rows[0] = state_row(0.0, bodies.state[0])
    for k in range(1, n + 1):
        bodies.step(dt, 1)
        rows[k] = state_row(k * dt, bodies.state[0])
        if progress is not None and (k % 1000 == 0 or k == n):
            progress(k / n)
    return rows
