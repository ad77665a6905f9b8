"""`sitl simulate` with a [[setpoints]] timeline: the autopilot flies, no network involved."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.setpoint import O_Q, O_THRUST_N, SP_POS, SP_VEL, SetpointKind
from sitl.config.loader import Scenario
from sitl.config.schema import SetpointConfig
from sitl.physics.bodies import Integrator
from sitl.physics.rotation import euler_to_quat, quat_to_euler
from sitl.physics.state import QUAT
from sitl.sensors.suite import body_from_ned
from sitl.sim.build import build_simulation
from sitl.sim.clock import Pacer
from sitl.sim.openloop import CSV_COLUMNS, state_row
from sitl.sim.simulation import Simulation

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


def apply_setpoint(sim: Simulation, i: int, sp: SetpointConfig) -> None:
    """Hand one timeline entry to vehicle i's autopilot."""
    ap = sim.autopilots[i]
    kind = sp.kind
    if kind == "arm":
        ap.arm()
    elif kind == "disarm":
        ap.disarm()
    elif kind == "takeoff":
        ap.takeoff(sp.altitude)
    elif kind == "hold":
        ap.hold()
    elif kind == "land":
        ap.land()
    elif kind == "goto":
        ap.goto(sp.position, sp.speed, sp.yaw)
    elif kind in ("position", "velocity", "acceleration"):
        ap.set_direct(SetpointKind.TRAJECTORY, pos=sp.position, vel=sp.velocity,
                      acc=sp.acceleration, yaw=sp.yaw, yaw_rate=sp.yaw_rate)
    elif kind == "attitude":
        assert sp.euler is not None
        ap.set_direct(SetpointKind.ATTITUDE, q=euler_to_quat(*sp.euler), thrust=sp.thrust,
                      yaw_rate=sp.yaw_rate)
    elif kind == "rates":
        ap.set_direct(SetpointKind.RATES, rates=sp.rates, thrust=sp.thrust)
    elif kind == "rotors":
        ap.set_direct(SetpointKind.ROTORS, rotor_speeds=sp.rotor_speeds)


def apply_disturbances(sim: Simulation, scenario: Scenario) -> None:
    """Set document 002's r and n from the scenario's disturbances active now."""
    force = np.zeros(3)
    moment = np.zeros(3)
    t = sim.t_s
    q = sim.truth[0:1, QUAT]
    for d in scenario.config.disturbances:
        if d.start <= t < d.end:
            f = np.array(d.force)
            mo = np.array(d.moment)
            if d.frame == "world":
                f = body_from_ned(q, f[None, :])[0]
                mo = body_from_ned(q, mo[None, :])[0]
            force += f
            moment += mo
    sim.bodies.ext_force_frd_n[0] = force
    sim.bodies.ext_moment_frd_nm[0] = moment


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
    timeline = sorted(cfg.setpoints, key=lambda e: e.t)
    nxt = 0
    events: list[tuple[float, str]] = []
    end_us = n_steps * sim.physics_dt_us
    while sim.t_us < end_us:
        while nxt < len(timeline) and timeline[nxt].t <= sim.t_s + 1e-9:
            apply_setpoint(sim, 0, timeline[nxt])
            nxt += 1
        apply_disturbances(sim, scenario)
        sim.control_tick(hook)
        if pacer is not None:
            pacer.wait(sim.t_us)
        if progress is not None:
            progress(sim.t_us / end_us)
        for notice in ap.events:
            events.append((sim.t_s, notice.text))
        ap.events.clear()
    return ClosedLoopResult(columns, rows[:k], events)
