"""The one write surface of a vehicle: every change to it, from any transport, goes through here.

MAVLink, Zenoh, the Python API and the scenario timeline all call the same methods, so a
clamp, a stream-liveness rule, a refusal text or a notice is the same whatever carried the
request.  Links translate bytes into these calls and read `snapshot()`; they never reach
into the simulation.  Everything here runs on the simulation thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from sitl.autopilot import commands as c
from sitl.autopilot.manual import Sticks
from sitl.autopilot.mission import MissionItem, Plan
from sitl.autopilot.modes import CommandResult, FlightMode, LandedState, Notice, Severity
from sitl.autopilot.nav.orbit import OrbitStatus
from sitl.autopilot.notices import Event, Reader
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.plan_file import PlanFile
from sitl.engine.commands import execute
from sitl.engine.faults import inject_failure
from sitl.engine.limits import clamp_setpoint
from sitl.engine.offboard import OffboardWatch
from sitl.engine.snapshot import VehicleSnapshot

if TYPE_CHECKING:
    from sitl.engine.loop import Engine


class VehiclePort:
    """Vehicle `index` of an Engine, as every client sees it."""

    def __init__(self, engine: "Engine", index: int) -> None:
        self._engine = engine
        self._sim = engine.sim
        self.index = index
        # offboard stream liveness per source (read by the engine: judged only when any)
        self.offboard_watches: dict[Hashable, OffboardWatch] = {}
        self._clamp_told: set[str] = set()     # say each clamp once, not 20 times a second
        self._ignored_told: set[str] = set()
        self.manual_watches: dict[Hashable, OffboardWatch] = {}

    # ------------------------------------------------------------------------------ reads
    def snapshot(self) -> VehicleSnapshot:
        """An immutable picture of the vehicle now."""
        return self._sim.snapshot(self.index)

    @property
    def t_us(self) -> int:
        return self._sim.t_us

    @property
    def params(self) -> Parameters:
        """The vehicle's parameters, to read (write with set_param)."""
        return self._sim.params[self.index]

    @property
    def plan(self) -> Plan:
        """The uploaded mission, geofence and rally points, to read (write with set_plan)."""
        return self._sim.autopilots[self.index].plan

    @property
    def armed(self) -> bool:
        return self._sim.autopilots[self.index].armed

    @property
    def mode(self) -> FlightMode:
        return self._sim.autopilots[self.index].mode

    @property
    def landed_state(self) -> LandedState:
        return self._sim.autopilots[self.index].landed_state

    @property
    def crashed(self) -> bool:
        """Has crash detection fired (until a reboot)?"""
        return self._sim.autopilots[self.index].crashed

    @property
    def origin(self) -> tuple[float, float, float]:
        """Geodetic (lat deg, lon deg, alt m AMSL) of the vehicle's local NED origin."""
        return self._sim.autopilots[self.index].origin

    def notices(self, replay: bool = True) -> Reader:
        """A reader of the vehicle's notices and mission events, its own cursor."""
        return self._sim.outboxes[self.index].reader(replay=replay)

    # ----------------------------------------------------------------------------- writes
    def notify(self, text: str, severity: Severity = Severity.WARNING) -> None:
        """Tell every client something (a STATUSTEXT)."""
        self._sim.outboxes[self.index].post(Notice(severity, text))

    def post(self, event: Event) -> None:
        self._sim.outboxes[self.index].post(event)

    def command(self, cmd: c.Command) -> CommandResult:
        """Carry out a typed command; refusals say why (as a notice, too)."""
        return execute(self._sim, self.index, cmd)

    def refuse(self, result: CommandResult) -> CommandResult:
        """A request refused before it became a command (bad coordinates, unknown mode, ...):
        tell the clients why, as the vehicle's own refusals do."""
        if result.reason:
            self.notify(result.reason)
        return result

    def set_param(self, name: str, value: float) -> CommandResult:
        return self.command(c.SetParam(name, value))

    def set_plan(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the mission (0), geofence (1) or rally points (2)."""
        self._sim.autopilots[self.index].set_plan(mission_type, items)

    def load_plan(self, plan: PlanFile) -> None:
        """Replace mission, geofence and rally points at once with a checked .plan file's."""
        for mission_type, items in plan.by_type().items():
            self.set_plan(mission_type, items)

    def gcs_heartbeat(self, wall_s: float | None = None) -> None:
        """A ground station's HEARTBEAT arrived (the GCS-link-loss failsafe watches these)."""
        self._sim.autopilots[self.index].gcs_heartbeat(self._sim.t_s, wall_s)

    def inject_failure(self, unit: int, ftype: int, instance: int = 0,
                       value: float | None = None) -> CommandResult:
        """Make a unit fail as MAV_CMD_INJECT_FAILURE does, without its SYS_FAILURE_EN gate."""
        return inject_failure(self._sim, self.index, unit, ftype, instance, value)

    def fail_motor(self, rotor: int, factor: float = 0.0) -> None:
        """Rotor (0-based) spins at factor x its command from now on (0: off)."""
        self._sim.set_rotor_health(self.index, rotor, factor)

    def push(self, force_frd_n: Sequence[float] | None = None,
             moment_frd_nm: Sequence[float] | None = None) -> None:
        """A constant external force/moment on the body (replaces the last one)."""
        self._engine.timeline.inject(self.index, force_frd_n, moment_frd_nm)

    # --------------------------------------------------------------------------- offboard
    def offboard(self, row: np.ndarray, source: Hashable,
                 clock: Callable[[], float] | None = time.monotonic) -> list[str]:
        """An offboard setpoint row from `source` (a link, the Zenoh bus, the API): clamped to
        the vehicle's limits (each kind of clamp told once), proof of life of that source's
        stream, tracked in Offboard mode.  `clock` is the source's clock (None: sim time).
        Returns what was clamped."""
        ap = self._sim.autopilots[self.index]
        clamped = clamp_setpoint(row, ap.params)
        for what in clamped:
            if what not in self._clamp_told:
                self._clamp_told.add(what)
                self.notify(f"Offboard setpoint clamped: {what}")
        watch = self._watch(self.offboard_watches, source, clock)
        watch.seen()
        ap.offboard_setpoint(row)
        # judge the stream now: a mode switch queued right behind this setpoint must see it
        alive, start_ok = watch.state(ap.params["COM_OF_LOSS_T"])
        ap.set_offboard_signal(ap.offboard_alive or alive, ap.offboard_start_ok or start_ok)
        return clamped

    def offboard_ignored(self, what: str) -> None:
        """A setpoint that could not be used: say so once per reason."""
        if what not in self._ignored_told:
            self._ignored_told.add(what)
            self.notify(what)

    # ----------------------------------------------------------------- manual control, targets
    def manual_control(self, sticks: Sticks, source: Hashable,
                       clock: Callable[[], float] | None = time.monotonic) -> None:
        """A manual control sample from `source` (on that source's clock; None: sim time):
        the sticks of the stick modes, and proof of life of its stream (COM_RC_LOSS_T)."""
        ap = self._sim.autopilots[self.index]
        ignored = ap.manual_control(sticks)
        if ignored is not None:
            self.offboard_ignored(ignored)
            return
        self._watch(self.manual_watches, source, clock).seen()
        ap.set_manual_signal(True)

    def _watch(self, watches: dict[Hashable, OffboardWatch], source: Hashable,
               clock: Callable[[], float] | None) -> OffboardWatch:
        """The liveness watch of one source's stream (made at its first sample, on the
        source's clock; None: sim time)."""
        watch = watches.get(source)
        if watch is None:
            watch = watches[source] = OffboardWatch(
                clock if clock is not None else lambda: self._sim.t_s)
        return watch

    def follow_target(self, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray | None) -> None:
        """Where the target of Follow Target is now (NED m) and its velocity if known."""
        self._sim.autopilots[self.index].follow_target(pos_ned_m, vel_ned_mps)

    def orbit_status(self) -> OrbitStatus | None:
        """The orbit being flown, or None."""
        return self._sim.autopilots[self.index].orbit_status()

    def judge_offboard(self) -> None:
        """Once per control period: is any source's stream alive / fit to start Offboard?
        (and is the manual control stream alive?)"""
        if self.manual_watches:
            ap = self._sim.autopilots[self.index]
            loss_s = ap.params["COM_RC_LOSS_T"]
            ap.set_manual_signal(any(w.state(loss_s)[0]
                                     for w in self.manual_watches.values()))
        if not self.offboard_watches:
            return
        ap = self._sim.autopilots[self.index]
        loss_s = ap.params["COM_OF_LOSS_T"]
        alive = start_ok = False
        for watch in self.offboard_watches.values():
            a, s = watch.state(loss_s)
            alive, start_ok = alive or a, start_ok or s
        ap.set_offboard_signal(alive, start_ok)
