"""One vehicle's autopilot: the facade the simulation, the links and the API use.

Pure logic on the simulation clock: each control tick it reads the state estimate and writes
the setpoint row that the cascaded controller (sitl.autopilot.control) tracks.  The parts:

- ``state`` (AutopilotState): clock, estimate, arming, mode, home, land detector;
- ``commander`` (Commander): arming, mode switching, flight commands, notices, results;
- the navigator modes (sitl.autopilot.nav), flying along the shared ``guidance`` (Guidance);
- ``mission`` (MissionExecutor): the stored plans and the mission progress;
- ``failsafe`` (Failsafes): the checks whose decisions the commander carries out.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from sitl.autopilot import mission as ms
from sitl.autopilot.commander import Commander
from sitl.autopilot.failsafe import Action, Failsafes
from sitl.autopilot.guidance import Guidance
from sitl.autopilot.manual import Sticks
from sitl.autopilot.mission_executor import MissionExecutor
from sitl.autopilot.modes import CommandResult, FlightMode, LandedState, Refusal
from sitl.autopilot.motor_test import MotorTest
from sitl.autopilot.nav.base import NavContext
from sitl.autopilot.nav.follow_target import FollowTargetMode
from sitl.autopilot.nav.hold import HoldMode
from sitl.autopilot.nav.orbit import OrbitMode, OrbitStatus
from sitl.autopilot.nav.registry import build_modes
from sitl.autopilot.nav.rtl import RtlPhases
from sitl.autopilot.notices import Outbox
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.setpoint import SP_KIND, SetpointKind, setpoint_row
from sitl.autopilot.state import AutopilotState
from sitl.autopilot.steady import STATE_CHANGING, SteadySlot
from sitl.physics.model import VehicleModel
from sitl.physics.state import POS_D, VEL_D, VEL_E, VEL_N

ORIGIN_DEFAULT = (47.397742, 8.545594, 488.0)   # geodetic of the NED origin (PX4 SITL's home)

_KIND_OFF = float(SetpointKind.OFF)
_NAN = math.nan


class Autopilot:
    """Commander + navigator of one vehicle.  Commands return a CommandResult."""

    def __init__(self, params: Parameters, model: VehicleModel, ground_d_m: float,
                 home_ned_m: Sequence[float] = (0.0, 0.0, 0.0),
                 origin: tuple[float, float, float] = ORIGIN_DEFAULT,
                 outbox: Outbox | None = None) -> None:
        self.params = params
        self.model = model
        self.outbox = outbox if outbox is not None else Outbox()   # notices, mission events
        self.origin = origin                   # geodetic (lat, lon, alt AMSL) of NED (0, 0, 0)
        st = self.state = AutopilotState(params, self.outbox, origin, ground_d_m, home_ned_m)
        self.guidance = Guidance(st)
        # GCS link, battery, GPS, geofence, crash (sitl.autopilot.failsafe)
        self.failsafe = Failsafes(params)
        self.commander = Commander(st, self.guidance, self.failsafe)
        rtl = self._rtl = RtlPhases(st, self.guidance)
        self.mission = MissionExecutor(st, self.guidance, rtl, self.commander)
        modes = build_modes(NavContext(st, self.guidance, rtl, self.mission, self.failsafe,
                                       self.commander))
        self.commander.use_modes(modes)
        self._offboard = self.commander.offboard
        self._pending_air_start = False
        self._weight_n = model.mass_kg * model.gravity_mps2   # the model is frozen
        self.motor_test_run = MotorTest(model.n_rotors, model.max_speed_radps)
        # what PX4's hover thrust estimator converges to (Stabilized's throttle centre)
        st.hover_thrust = min(1.0, self._weight_n / model.max_thrust_n)
        self._modes = modes
        self.steady: SteadySlot | None = None   # the simulation's, when it skips steady ticks

    # ----------------------------------------------------------------- state the outside reads
    @property
    def armed(self) -> bool:
        """Are the rotors armed?"""
        return self.state.armed

    @property
    def mode(self) -> FlightMode:
        """The flight mode."""
        return self.state.mode

    @property
    def home_ned_m(self) -> np.ndarray:
        """Home (NED m): where the vehicle armed, or where set_home put it."""
        return self.state.home_ned_m

    @property
    def landed(self) -> bool:
        """On the ground (the land detector)?"""
        return self.state.land_detector.landed

    @property
    def landed_state(self) -> LandedState:
        """MAV_LANDED_STATE: on the ground, or what the active mode reports in the air."""
        if self.landed:
            return LandedState.ON_GROUND
        nav = self.state.nav
        assert nav is not None
        return nav.landed_state

    @property
    def can_arm(self) -> bool:
        """Would an arm command be accepted now (the pre-arm check)?"""
        return not self.state.armed and self.landed and self.failsafe.arming_blocker() is None

    @property
    def in_failsafe(self) -> bool:
        """Is a failsafe action (hold, return, land, descend, ...) in progress?"""
        return self.failsafe.active is not Action.NONE

    @property
    def crashed(self) -> bool:
        """Has crash detection fired (until a reboot)?"""
        return self.failsafe.crashed

    def link_state(self) -> tuple[bool, FlightMode, bool, bool]:
        """(armed, mode, in_failsafe, crashed): what a HEARTBEAT tells, in one call (the
        links ask every control period)."""
        st, fs = self.state, self.failsafe
        return (st.armed, st.mode, fs.active is not Action.NONE, fs.crash.crashed)

    @property
    def gps_ok(self) -> bool:
        """Is the position valid (no GPS loss longer than COM_POS_FS_DELAY)?"""
        return self.failsafe.gps_ok

    @property
    def plan(self) -> ms.Plan:
        """The stored plans (mission, fence, rally) as uploaded."""
        return self.mission.plan

    @property
    def mission_seq(self) -> int:
        """The current mission item."""
        return self.mission.seq

    @property
    def mission_state(self) -> ms.MissionState:
        """MAVLink MISSION_STATE of the flight mission."""
        return self.mission.mission_state

    @property
    def offboard_alive(self) -> bool:
        """Is the offboard setpoint stream alive (as the links last said)?"""
        return self._offboard.alive

    @property
    def offboard_start_ok(self) -> bool:
        """Is the offboard stream fit to start offboard (>= 2 Hz)?"""
        return self._offboard.start_ok

    # --------------------------------------------------------------------------- inputs
    def gcs_heartbeat(self, t_s: float, wall_s: float | None = None) -> None:
        """A ground station's HEARTBEAT arrived (links: wall_s = time.monotonic())."""
        self.failsafe.gcs_heartbeat(t_s, wall_s)

    def offboard_setpoint(self, row: np.ndarray) -> None:
        """An external (offboard) setpoint: proof of life in any mode, tracked in Offboard."""
        self._offboard.setpoint(row)

    def set_offboard_signal(self, alive: bool, start_ok: bool) -> None:
        """Links report whether the setpoint stream is alive (younger than COM_OF_LOSS_T) and
        fit to start offboard (>= 2 Hz)."""
        self._offboard.alive = alive
        self._offboard.start_ok = start_ok

    def manual_control(self, sticks: Sticks) -> str | None:
        """A manual control sample (MAVLink MANUAL_CONTROL); why it is ignored, if it is
        (COM_RC_IN_MODE 0: RC only, 4: no manual control)."""
        mode = int(self.params["COM_RC_IN_MODE"])
        if mode in (0, 4):
            return f"Manual control from MAVLink ignored: COM_RC_IN_MODE {mode}"
        self.state.manual.update(sticks)
        return None

    def set_manual_signal(self, alive: bool) -> None:
        """Links report whether the manual control stream is alive (younger than
        COM_RC_LOSS_T); a change is told, a loss handled (NAV_RCL_ACT)."""
        man = self.state.manual
        if not man.seen:   # the first stream: nothing to tell
            man.seen = man.alive = alive
            return
        was, man.alive = man.alive, alive
        if was != alive:
            self.commander.manual_signal(alive)

    def follow_target(self, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray | None) -> None:
        """A FOLLOW_TARGET: the target's position now (NED m) and velocity if it has one."""
        nav = self._modes[FlightMode.FOLLOW_TARGET]
        assert isinstance(nav, FollowTargetMode)
        nav.target(self.state.t_s, pos_ned_m, vel_ned_mps)

    def orbit_status(self) -> OrbitStatus | None:
        """The orbit being flown (None: not in Orbit)."""
        nav = self.state.nav
        return nav.status() if isinstance(nav, OrbitMode) and self.state.armed else None

    def set_plan(self, mission_type: int, items: list[ms.MissionItem]) -> None:
        """Replace the stored items of one mission type (0 mission, 1 fence, 2 rally)."""
        self.plan.set(mission_type, items)
        if mission_type == 1:
            for notice in self.failsafe.set_fence(items, self.origin):
                self.outbox.post(notice)
        if mission_type == 0:
            self.mission.set_items(items)
        if mission_type == 2:   # rally points: where Return may go (RTL_TYPE)
            self._rtl.rally_ne_m = ms.rally_points(items, self.origin)

    # ------------------------------------------------------------------------- commands
    def refuse(self, refusal: Refusal, reason: str) -> CommandResult:
        """Refuse a command, telling the user why (a WARNING notice)."""
        return self.commander.refuse(refusal, reason)

    def arm(self, force: bool = False) -> CommandResult:
        """Arm on the ground when the pre-arm checks pass (force: anywhere, unchecked)."""
        res = self.commander.arm(force)
        if res.accepted:
            self.motor_test_run.stop()
        return res

    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm on the ground (force: anywhere)."""
        return self.commander.disarm(force)

    def takeoff(self, altitude_m: float | None = None) -> CommandResult:
        """Climb to altitude_m above home (NaN/None: MIS_TAKEOFF_ALT), then hold."""
        return self.commander.takeoff(altitude_m)

    def set_mode(self, mode: FlightMode) -> CommandResult:
        """A ground station's mode switch (PX4's rules, as far as this vehicle has them)."""
        return self.commander.set_mode(mode)

    def hold(self) -> CommandResult:
        """Stop and hold position and heading."""
        return self.commander.hold()

    def goto(self, pos_ned_m: Sequence[float], speed_mps: float | None = None,
             yaw_rad: float | None = None) -> CommandResult:
        """Fly to a point (NED m) in Hold, at speed_mps (None: MPC_XY_CRUISE), then hold."""
        return self.commander.goto(pos_ned_m, speed_mps, yaw_rad)

    def land(self) -> CommandResult:
        """Descend where the vehicle is, detect touchdown, then auto-disarm."""
        return self.commander.land()

    def return_to_launch(self) -> CommandResult:
        """Climb to RTL_RETURN_ALT (or stay higher), fly home, land."""
        return self.commander.return_to_launch()

    def start_mission(self) -> CommandResult:
        """AUTO.MISSION: fly the stored mission from the current item (taking off first)."""
        return self.commander.enter_mode(FlightMode.MISSION)

    def set_mission_current(self, seq: int) -> CommandResult:
        """Continue the mission from item seq (MISSION_SET_CURRENT)."""
        if not self.mission.set_current(seq):
            return self.commander.refuse(Refusal.DENIED, f"Mission: no item {seq}")
        return CommandResult.ok()

    def change_speed(self, speed_mps: float) -> CommandResult:
        """Set the horizontal speed of autonomous moves (DO_CHANGE_SPEED)."""
        return self.commander.change_speed(speed_mps)

    def set_home(self, home_ned_m: Sequence[float] | None) -> CommandResult:
        """Move home (None: to the current position)."""
        return self.commander.set_home(home_ned_m)

    def set_roi(self, roi_ne_m: tuple[float, float] | None) -> CommandResult:
        """Face a region of interest (north, east m) in Mission and Hold; None: no more."""
        self.guidance.roi_ne_m = roi_ne_m
        return CommandResult.ok()

    def motor_test(self, rotor: int, fraction: float, duration_s: float) -> CommandResult:
        """Spin one rotor (from 0, the vehicle file's numbering) at a fraction of its
        maximum speed for duration_s, disarmed only (fraction 0 stops the test)."""
        res = self.motor_test_run.start(rotor, fraction, duration_s, self.state.t_s,
                                        self.state.armed,
                                        int(self.params["COM_MOT_TEST_EN"]) == 1)
        if isinstance(res, CommandResult):
            return self.commander.refuse(res.refusal or Refusal.DENIED, res.reason)
        self.outbox.post(res)
        return CommandResult.ok()

    def terminate(self) -> CommandResult:
        """Flight termination: rotors off at once, wherever the vehicle is."""
        return self.commander.terminate()

    def orbit(self, centre_n_m: float | None = None, centre_e_m: float | None = None,
              centre_d_m: float | None = None, radius_m: float | None = None,
              speed_mps: float | None = None, yaw_behaviour: int | None = None
              ) -> CommandResult:
        """Circle a centre (NED m; None: the current one) at radius_m (+ clockwise) and
        speed_mps, heading by ORBIT_YAW_BEHAVIOUR yaw_behaviour (None: MC_ORBIT_YAW_MOD)."""
        return self.commander.orbit(centre_n_m, centre_e_m, centre_d_m, radius_m, speed_mps,
                                    yaw_behaviour)

    def set_direct(self, kind: SetpointKind, *, pos: Sequence[float] | None = None,
                   vel: Sequence[float] | None = None, acc: Sequence[float] | None = None,
                   yaw: float | None = None, yaw_rate: float | None = None,
                   q: Sequence[float] | None = None, rates: Sequence[float] | None = None,
                   thrust: float | None = None,
                   rotor_speeds: Sequence[float] | None = None) -> CommandResult:
        """Track a raw setpoint (offboard-style); None fields are not controlled."""
        row = setpoint_row(kind, pos=pos, vel=vel, acc=acc, yaw=yaw, yaw_rate=yaw_rate, q=q,
                           rates=rates, thrust=thrust, rotor_speeds=rotor_speeds)
        return self.commander.track_direct(row)

    def start_in_air(self) -> None:
        """Begin armed and airborne, holding the first estimated position (scenarios)."""
        self.commander.start_in_air()
        self.state.land_detector.landed = False
        self._pending_air_start = True

    # ------------------------------------------------------------------------ control tick
    def update(self, t_us: int, dt_s: float, est: np.ndarray, thrust_n: float,
               sp: np.ndarray) -> None:
        """One control tick: read the estimate row, write the setpoint row sp."""
        # (hot: runs for every vehicle every tick, so plain floats and few attribute lookups)
        st = self.state
        st.t_s = t_s = t_us * 1e-6
        st.est = est
        steady = self.steady
        if steady is not None and steady.on:
            steady.drop()
        if self._pending_air_start:
            self._pending_air_start = False
            self.guidance.hold_at(est)
        e = est.tolist()
        height = st.ground_d_m - e[POS_D]
        speed = math.sqrt(e[VEL_N] ** 2 + e[VEL_E] ** 2 + e[VEL_D] ** 2)
        ld = st.land_detector
        was_landed = ld.landed
        below = not (thrust_n == thrust_n) or thrust_n < 0.9 * self._weight_n
        ld.update(dt_s, height, speed, st.armed, below)
        landed = ld.landed
        if landed != was_landed:
            self.commander.landing_changed(landed)
        if st.armed and landed:  # (auto_disarm does nothing otherwise)
            self.commander.auto_disarm()
        fs = self.failsafe
        if t_s >= fs.next_check_s or e[VEL_D] > fs.crash_vd_mps:  # (10 Hz, or falling fast)
            fs.check(t_s, e, height, st, self.commander.apply_failsafe)
        sp.fill(_NAN)
        if not st.armed:
            sp[SP_KIND] = _KIND_OFF
            if self.motor_test_run.running:
                self.motor_test_run.write(t_s, sp)
            elif steady is not None and ld.landed and not self._pending_air_start:
                # on the ground, disarmed: steady at any height (an infinite ground plane)
                steady.hold(sp, fs.next_check_s, fs.crash_vd_mps, math.inf)
            return
        st.nav.update(dt_s, height, sp)  # type: ignore[union-attr]
        if steady is not None and type(st.nav) is HoldMode:
            self._steady_check(steady, dt_s, sp)

    def _steady_check(self, steady: SteadySlot, dt_s: float, sp: np.ndarray) -> None:
        """After a tick in Hold: is the vehicle steady (sitl.autopilot.steady)?"""
        st, fs = self.state, self.failsafe
        if st.armed and not self._pending_air_start and st.land_detector.steady_in_air() \
                and self.guidance.holds_still(dt_s):
            steady.hold(sp, fs.next_check_s, fs.crash_vd_mps, st.ground_d_m)


def _drops_steady(method: Callable[..., Any]) -> Callable[..., Any]:
    """The Autopilot method, dropping the vehicle from the steady set first."""
    @functools.wraps(method)
    def changing(self: Autopilot, *args: Any, **kwargs: Any) -> Any:
        steady = self.steady
        if steady is not None and steady.on:
            steady.drop()
        return method(self, *args, **kwargs)
    return changing


for _name in STATE_CHANGING:
    setattr(Autopilot, _name, _drops_steady(getattr(Autopilot, _name)))
