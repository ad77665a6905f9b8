"""`sitl simulate` with a [[setpoints]] timeline: the autopilot flies, no network involved."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.setpoint import O_Q, O_THRUST_N, SP_POS, SP_VEL
from sitl.config.loader import Scenario
from sitl.physics.bodies import Integrator
from sitl.physics.rotation import quat_to_euler
from sitl.engine.build import build_simulation
from sitl.engine.clock import Pacer
from sitl.engine.openloop import CSV_COLUMNS, state_row
from sitl.engine.loop import Engine, HookOrder
from sitl.engine.simulation import Simulation

MODE_CODES = {m: k for k, m in enumerate(FlightMode)}


def closed_loop_columns(n_rotors: int) -> list[str]:
    """CSV columns of a closed-loop run: state, rotor speeds, setpoints, status."""
    return (list(CSV_COLUMNS) + [f"rotor{k + 1}" for k in range(n_rotors)] +
            ["sp_x", "sp_y", "sp_z", "sp_vx", "sp_vy", "sp_vz", "sp_roll", "sp_pitch",
             "sp_yaw", "thrust_sp", "armed", "mode", "landed_state"])


@dataclass
class ClosedLoopResult:
    columns: list[str]
    rows: np.ndarray
    events: list[tuple[float, str]] = field(default_factory=list)


def run_closed_loop(scenario: Scenario, integrator: Integrator | None = None,
                    pacer: Pacer | None = None,
                    progress: Callable[[float], None] | None = None) -> ClosedLoopResult:
    """Fly the scenario's setpoint timeline; one CSV row per physics step, t = 0 included.

    Free run unless a pacer is given (real time with a speed factor)."""
    sim = build_simulation(scenario, integrator)
    cfg = scenario.config
    n_rot = sim.models[0].n_rotors
    columns = closed_loop_columns(n_rot)
    n_steps = int(round(cfg.run.duration / cfg.run.dt))
    rows = np.empty((n_steps + 1, len(columns)))
    ap = sim.autopilots[0]
    k = 0

    def record(s: Simulation) -> None:
        nonlocal k
        sp = s.setpoints[0]
        out = s.ctrl_out[0]
        q = out[O_Q]
        att = quat_to_euler(*q) if not math.isnan(q[0]) else (math.nan,) * 3
        rows[k, : len(CSV_COLUMNS)] = state_row(s.t_s, s.truth[0])
        j = len(CSV_COLUMNS)
        rows[k, j:j + n_rot] = s.bodies.rotor_speed_radps[0, :n_rot]
        j += n_rot
        rows[k, j:j + 3] = sp[SP_POS]
        rows[k, j + 3:j + 6] = sp[SP_VEL]
        rows[k, j + 6:j + 9] = att
        rows[k, j + 9] = out[O_THRUST_N]
        rows[k, j + 10] = 1.0 if ap.armed else 0.0
        rows[k, j + 11] = MODE_CODES[ap.mode]
        rows[k, j + 12] = int(ap.landed_state)
        k += 1

    def hook(s: Simulation) -> None:
        if k <= n_steps:
            record(s)

    record(sim)
    engine = Engine.of(sim, scenario, [0])
    events: list[tuple[float, str]] = []
    notices = engine.ports[0].notices()
    end_us = n_steps * sim.physics_dt_us

    def on_tick(s: Simulation) -> None:
        if pacer is not None:
            pacer.wait(s.t_us)
        if progress is not None:
            progress(s.t_us / end_us)
        events.extend((s.t_s, notice.text) for notice in notices.notices())

    engine.add_step_hook(hook)
    engine.add_tick_hook(on_tick, HookOrder.PACE)
    engine.run_until(end_us)
    return ClosedLoopResult(columns, rows[:k], events)
