"""`sitl simulate`: pick the open-loop or the closed-loop runner for a scenario."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sitl.config.errors import ConfigError
from sitl.config.loader import Scenario
from sitl.physics.bodies import Integrator
from sitl.engine.clock import Pacer
from sitl.engine.openloop import CSV_COLUMNS, run_open_loop


def simulate_scenario(scenario: Scenario, integrator: Integrator | None = None,
                      pacer: Pacer | None = None,
                      progress: Callable[[float], None] | None = None) -> tuple[list[str], np.ndarray, list[tuple[float, str]]]:
    """Run a scenario without any network: (CSV columns, rows, autopilot notices (t_s, text)).

    The open-loop case always runs free; a pacer paces the closed loop."""
    cfg, path = scenario.config, str(scenario.path)
    if cfg.input is None and not cfg.setpoints:
        raise ConfigError(path, "setpoints", "sitl simulate needs either [input] rotor_speeds "
                          "(open loop) or [[setpoints]] (closed loop)")
    if cfg.vehicles:
        raise ConfigError(path, "vehicles", "sitl simulate flies one vehicle; fly [[vehicles]] "
                          "with sitl run or the Python API (sitl.api)")
    if scenario.config.input is not None:
        return list(CSV_COLUMNS), run_open_loop(scenario, integrator, progress), []
    from sitl.engine.closedloop import run_closed_loop

    result = run_closed_loop(scenario, integrator, pacer, progress)
    return result.columns, result.rows, result.events
