"""The Python API for test code: a whole simulation in-process, no sockets, stepped by you.

    from sitl.api import Sim
    from sitl.autopilot import commands as cmd

    sim = Sim.from_scenario("configs/scenarios/swarm4.toml")   # or Sim(count=3)
    v = sim.vehicle(0)
    v.command(cmd.Arm()); v.command(cmd.Takeoff(5.0))
    sim.run_until(10.0)                 # simulated seconds; sim.step(n) = n physics steps
    print(v.truth.pos_ned_m, v.estimate.pos_ned_m, v.mode)
    v.fail_motor(0)                     # faults: motor off/degraded, external force/moment
    v.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OFF)   # as MAV_CMD_INJECT_FAILURE

Commands go through the same path as MAVLink commands (same results and refusals); the
scenario's [[setpoints]] timeline and [[disturbances]] apply as in `sitl run`.  Truth is in the
world NED frame; the estimate (what telemetry reports) in the vehicle's own local frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sitl.autopilot import commands as c
from sitl.autopilot.manual import Sticks
from sitl.autopilot.modes import CommandResult, FlightMode, LandedState, Notice
from sitl.autopilot.plan_file import read_plan
from sitl.autopilot.setpoint import SetpointKind, setpoint_row
from sitl.config.loader import Scenario, load_scenario
from sitl.physics.state import EULER, OMEGA, POS, QUAT, VEL
from sitl.engine.build import RunSettings, build_fleet, fleet_members
from sitl.sensors.faults import FailureType, FailureUnit
from sitl.engine.loop import Engine
from sitl.engine.simulation import Simulation

__all__ = ["Sim", "Vehicle", "StateView", "FailureUnit", "FailureType"]


class StateView(NamedTuple):
    """A copy of one vehicle's state (world frame for truth, local frame for the estimate)."""

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    q_ned_frd: np.ndarray
    euler_rad: np.ndarray          # roll, pitch, yaw (yaw unwrapped)
    omega_frd_radps: np.ndarray

    @classmethod
    def of(cls, t_s: float, row: np.ndarray) -> "StateView":
        return cls(t_s, row[POS].copy(), row[VEL].copy(), row[QUAT].copy(), row[EULER].copy(),
                   row[OMEGA].copy())


class Vehicle:
    """One vehicle of a Sim: read its state, command it, inject faults."""

    def __init__(self, owner: "Sim", index: int, instance: int) -> None:
        self._owner = owner
        self.index = index
        self.instance = instance
        self.sysid = instance + 1
        self.port = owner.engine.ports[index]   # the same write surface every link uses
        self._notices = self.port.notices()

    @property
    def _sim(self) -> Simulation:
        return self._owner.simulation

    @property
    def truth(self) -> StateView:
        return StateView.of(self._sim.t_s, self._sim.truth[self.index])

    @property
    def estimate(self) -> StateView:
        return StateView.of(self._sim.t_s, self._sim.estimator.estimate[self.index])

    @property
    def rotor_speeds_radps(self) -> np.ndarray:
        n = int(self._sim.n_rotors[self.index])
        return self._sim.bodies.rotor_speed_radps[self.index, :n].copy()

    @property
    def armed(self) -> bool:
        return self.port.armed

    @property
    def mode(self) -> FlightMode:
        return self.port.mode

    @property
    def landed_state(self) -> LandedState:
        return self.port.landed_state

    @property
    def crashed(self) -> bool:
        """Has crash detection fired (cleared by a reboot)?"""
        return self.port.crashed

    def gcs_heartbeat(self) -> None:
        """A ground station's HEARTBEAT arrives now (what the links do for MAV_TYPE_GCS); the
        GCS-link-loss failsafe (NAV_DLL_ACT) watches these on sim time."""
        self.port.gcs_heartbeat()

    def events(self) -> list[Notice]:
        """What the vehicle said (STATUSTEXT) since the last call."""
        return self._notices.notices()

    def command(self, cmd: c.Command) -> CommandResult:
        """Carry out a typed command (sitl.autopilot.commands) as a MAVLink command would."""
        return self.port.command(cmd)

    def offboard(self, kind: SetpointKind = SetpointKind.TRAJECTORY, **fields: object) -> None:
        """Send an offboard setpoint (fields of sitl.autopilot.setpoint.setpoint_row: pos, vel,
        acc, yaw, yaw_rate, q, rates, thrust, rotor_speeds; local NED).  Tracked once the
        vehicle is in Offboard mode: `command(SetMode(FlightMode.OFFBOARD))`.  As over MAVLink
        the setpoint is clamped to the vehicle's limits and must stream (>= 2 Hz of sim time,
        lost after COM_OF_LOSS_T): send one every few control periods."""
        self.port.offboard(setpoint_row(kind, **fields), "api", clock=None)

    def manual_control(self, pitch: float = 0.0, roll: float = 0.0, throttle: float = 0.0,
                       yaw: float = 0.0) -> None:
        """Stick input as MANUAL_CONTROL gives it (PX4's ranges: -1..1, throttle centre 0 =
        hold altitude / hover), for the Position, Altitude, Stabilized and Acro modes.  As
        over MAVLink it must stream: lost after COM_RC_LOSS_T of sim time (NAV_RCL_ACT)."""
        self.port.manual_control(Sticks(pitch, roll, throttle, yaw), "api", clock=None)

    def follow_target(self, pos_ned_m: Sequence[float],
                      vel_ned_mps: Sequence[float] | None = None) -> None:
        """Where the Follow Target mode's target is now (local NED m), as FOLLOW_TARGET
        tells it; its velocity when known (else estimated from successive positions)."""
        self.port.follow_target(np.asarray(pos_ned_m, dtype=float),
                                None if vel_ned_mps is None else np.asarray(vel_ned_mps,
                                                                            dtype=float))

    def fail_motor(self, rotor: int, factor: float = 0.0) -> None:
        """Rotor (0-based) spins at factor x its command from now on (0: off)."""
        self.port.fail_motor(rotor, factor)

    def inject_failure(self, unit: FailureUnit | int, ftype: FailureType | int,
                       instance: int = 0, value: float | None = None) -> CommandResult:
        """Inject a failure as MAV_CMD_INJECT_FAILURE does (sitl.engine.faults), without the
        SYS_FAILURE_EN gate (that one guards the MAVLink command, `command(InjectFailure)`).
        Motors are numbered 1.. in the vehicle file's order (0: all); FailureType.OK heals."""
        return self.port.inject_failure(int(unit), int(ftype), instance, value)

    @property
    def position_valid(self) -> bool:
        """Whether the estimator still trusts its horizontal position (False after
        EKF2_NOAID_TOUT of dead reckoning, e.g. with the GPS failed)."""
        return bool(self._sim.estimator.position_valid[self.index])

    def load_plan(self, path: str | Path) -> None:
        """Replace this vehicle's mission, geofence and rally points with a .plan file's
        (ConfigError, and nothing replaced, when the file is bad)."""
        self.port.load_plan(read_plan(path))

    def push(self, force_frd_n: Sequence[float] | None = None,
             moment_frd_nm: Sequence[float] | None = None) -> None:
        """A constant external force/moment on the body (the model's r and n, docs/model.md),
        added to the scenario's disturbances; push((0, 0, 0), (0, 0, 0)) removes it."""
        self.port.push(force_frd_n, moment_frd_nm)


class Sim:
    """A Simulation of one or many vehicles with the scenario's timeline, stepped by the caller."""

    def __init__(self, scenario: Scenario | None = None, count: int | None = None,
                 mission: str | Path | None = None) -> None:
        """mission: a QGroundControl .plan loaded into every vehicle (as `sitl run
        --mission`); a bad file raises ConfigError before anything is built."""
        plan = read_plan(mission) if mission is not None else None
        members = fleet_members(scenario, count)
        settings = RunSettings.of(scenario, ground=True)
        self.scenario = scenario
        self.simulation = build_fleet(members, settings,
                                      scenario.config.params if scenario else None)
        self.engine = Engine.of(self.simulation, scenario, [m.instance for m in members])
        self.vehicles = [Vehicle(self, k, m.instance) for k, m in enumerate(members)]
        if plan is not None:
            self.engine.load_plan(plan)

    @classmethod
    def from_scenario(cls, path: str | Path, count: int | None = None,
                      mission: str | Path | None = None) -> "Sim":
        """Load a scenario file (its [[vehicles]], or count copies of its vehicle)."""
        return cls(load_scenario(path), count, mission)

    def vehicle(self, index: int) -> Vehicle:
        return self.vehicles[index]

    @property
    def t_s(self) -> float:
        return self.simulation.t_s

    @property
    def t_us(self) -> int:
        return self.simulation.t_us

    @property
    def physics_steps(self) -> int:
        return self.simulation.physics_steps

    def step(self, n: int = 1) -> None:
        """Advance exactly n physics steps (the timeline applies at control boundaries)."""
        self.engine.step(n)

    def run_until(self, t_s: float) -> None:
        """Advance until simulated time reaches t_s."""
        sim = self.simulation
        left_us = int(round(t_s * 1e6)) - sim.t_us
        if left_us > 0:
            self.step(-(-left_us // sim.physics_dt_us))

    def run_for(self, seconds: float) -> None:
        self.run_until(self.t_s + seconds)
