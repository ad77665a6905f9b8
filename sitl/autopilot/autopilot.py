"""One vehicle's commander and navigator: arming, modes, flight primitives, auto-disarm.

Pure logic on the simulation clock: each control tick it reads the state estimate and writes
the setpoint row that the cascaded controller (sitl.autopilot.control) tracks.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from enum import Enum

import numpy as np

from sitl.autopilot import mission as ms
from sitl.autopilot.failsafe import Failsafes, blind_descent_setpoint
from sitl.autopilot.land_detector import LandDetector
from sitl.autopilot.notices import MISSION_CHANGED, MissionReached, Outbox
from sitl.autopilot.modes import (
    CommandResult, FlightMode, LandedState, Notice, Refusal, Severity,
)
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.setpoint import (
    SP_ACC, SP_KIND, SP_POS, SP_VEL, SP_YAW, SP_YAWRATE, SetpointKind, setpoint_row,
)
from sitl.autopilot.trajectory import LineTrajectory, Limits, YawTrajectory
from sitl.physics.model import VehicleModel
from sitl.physics.state import POS, POS_D, VEL, VEL_D, VEL_E, VEL_N, YAW
from sitl.sensors.geo import geodetic_to_ned

ORIGIN_DEFAULT = (47.397742, 8.545594, 488.0)   # geodetic of the NED origin (PX4 SITL's home)
MAX_INSTANT_ITEMS = 16   # mission items without motion processed in one tick (DO_JUMP loops)

ARRIVED_RADIUS_M = 0.1  # takeoff complete once the vehicle is this close to the target

# The per-tick path writes plain floats into the setpoint row.  A trajectory setpoint fills
# columns 0..11 (kind, pos, vel, acc, yaw, yaw rate): one struct.pack_into of the float64 row
# costs less than half of twelve numpy item assignments, and stores the same bits.
_KIND_OFF = float(SetpointKind.OFF)
_KIND_IDLE = float(SetpointKind.IDLE)
_KIND_TRAJECTORY = float(SetpointKind.TRAJECTORY)
_SP_PD, _SP_VD, _SP_AD = SP_POS.start + 2, SP_VEL.start + 2, SP_ACC.start + 2
assert (SP_KIND, SP_POS.start, SP_VEL.start, SP_ACC.start, SP_YAW, SP_YAWRATE) == \
    (0, 1, 4, 7, 10, 11), "the trajectory setpoint columns moved: update _pack_trajectory"
_pack_trajectory = struct.Struct("@12d").pack_into
_F64 = np.dtype(np.float64)
_NAN = math.nan
# enum members the tick compares against, as module names: in Python 3.11 each lookup of a
# member on its class (FlightMode.HOLD) costs ~65 ns, and the tick made about eight
_OFFBOARD, _MISSION, _TAKEOFF = FlightMode.OFFBOARD, FlightMode.MISSION, FlightMode.TAKEOFF
_LAND, _RTL = FlightMode.LAND, FlightMode.RTL
_ACTIVE = ms.MissionState.ACTIVE


class _RtlPhase(Enum):
    CLIMB = "climb"
    RETURN = "return"
    LAND = "land"


class Autopilot:
    """Commander + navigator of one vehicle.  Commands return a CommandResult."""

    def __init__(self, params: Parameters, model: VehicleModel, ground_d_m: float,
                 home_ned_m: Sequence[float] = (0.0, 0.0, 0.0),
                 origin: tuple[float, float, float] = ORIGIN_DEFAULT,
                 outbox: Outbox | None = None) -> None:
        self.params = params
        self.model = model
        self.ground_d_m = ground_d_m          # NED down of the ground plane under the vehicle
        self.home_ned_m = np.array(home_ned_m, dtype=float)
        self._home_manual = False   # set by hand to a position: arming keeps it (PX4)
        self.armed = False
        self.mode = FlightMode.HOLD
        self.land_detector = LandDetector(landed=True)
        self.outbox = outbox if outbox is not None else Outbox()   # notices, mission events
        self._t_s = 0.0
        self._est: np.ndarray | None = None
        self._traj: LineTrajectory | None = None
        self._yaw: YawTrajectory | None = None
        self._direct: np.ndarray | None = None
        self._rtl_phase = _RtlPhase.CLIMB
        self._rtl_alt_d_m = 0.0
        self._armed_at_s = 0.0
        self._landed_at_s = 0.0
        self._has_flown = False
        self._pending_air_start = False
        self._pending_takeoff_alt_m: float | None = None
        self._speed_xy: float | None = None
        self.origin = origin                   # geodetic (lat, lon, alt AMSL) of NED (0, 0, 0)
        # offboard: the latest external setpoint and whether its stream is alive (the links
        # judge that on the client's wall clock; without links a setpoint is always alive)
        self._offboard_sp: np.ndarray | None = None
        self.offboard_alive = True
        self.offboard_start_ok = True
        # missions
        self.plan = ms.Plan()
        self.mission_seq = 0
        self.mission_state = ms.MissionState.NO_MISSION
        self._unlim_reached: int | None = None  # LOITER_UNLIM item already announced
        self.outbox.post(MISSION_CHANGED)      # MISSION_CURRENT is due
        self._plan_version = -1
        self._item_started: int | None = None
        self._item_arrived_at_s: float | None = None
        self._mission_takeoff = False
        self._jumps: dict[int, int] = {}
        self._land_phase = False
        # per-tick values derived from the parameters, re-read when params.version moves
        self._limits_cache: tuple[int, bool, float | None, Limits] | None = None
        self._param_version = -1
        self._yaw_rate_max_radps = 0.0
        self._weight_n = model.mass_kg * model.gravity_mps2   # the model is frozen
        # GCS link, battery, GPS, geofence, crash (sitl.autopilot.failsafe)
        self.failsafe = Failsafes(self)

    # ----------------------------------------------------------------- state the outside reads
    @property
    def landed(self) -> bool:
        return self.land_detector.landed

    @property
    def landed_state(self) -> LandedState:
        if self.landed:
            return LandedState.ON_GROUND
        if self.mode is FlightMode.TAKEOFF:
            return LandedState.TAKEOFF
        if self.mode is FlightMode.LAND or (
                self.mode is FlightMode.RTL and self._rtl_phase is _RtlPhase.LAND):
            return LandedState.LANDING
        return LandedState.IN_AIR

    @property
    def can_arm(self) -> bool:
        """Would an arm command be accepted now (the pre-arm check)?"""
        return not self.armed and self.landed and self.failsafe.arming_blocker() is None

    @property
    def crashed(self) -> bool:
        """Has crash detection fired (until a reboot)?"""
        return self.failsafe.crashed

    @property
    def gps_ok(self) -> bool:
        """Is the position valid (no GPS loss longer than COM_POS_FS_DELAY)?"""
        return self.failsafe.gps_ok

    def gcs_heartbeat(self, t_s: float, wall_s: float | None = None) -> None:
        """A ground station's HEARTBEAT arrived (links: wall_s = time.monotonic())."""
        self.failsafe.gcs_heartbeat(t_s, wall_s)

    def _notice(self, text: str, severity: Severity = Severity.INFO) -> None:
        self.outbox.post(Notice(severity, text))

    def _set_mode(self, mode: FlightMode) -> None:
        if mode is not self.mode:
            if self.mode is FlightMode.MISSION and \
                    self.mission_state is ms.MissionState.ACTIVE:
                self.mission_state = ms.MissionState.PAUSED
                self.outbox.post(MISSION_CHANGED)
            self.mode = mode
            self._notice(f"Mode: {mode.value}")

    def _refuse(self, refusal: Refusal, reason: str) -> CommandResult:
        self._notice(reason, Severity.WARNING)
        return CommandResult.refuse(refusal, reason)

    # ----------------------------------------------------------------------------- commands
    def arm(self, force: bool = False) -> CommandResult:
        if self.armed:
            return CommandResult.ok()
        if not self.landed and not force:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Arming denied: not landed")
        blocker = None if force else self.failsafe.arming_blocker()   # 21196 overrides
        if blocker is not None:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, blocker)
        self.armed = True
        self._armed_at_s = self._t_s
        self._has_flown = False
        if self._est is not None and not self._home_manual:  # PX4 sets home where it arms
            self.home_ned_m = np.array([self._est[POS][0], self._est[POS][1], self.ground_d_m])
        self._notice("Armed")
        if self.mode is FlightMode.TAKEOFF:  # armed in Takeoff mode: go
            self.takeoff(self._pending_takeoff_alt_m)
        return CommandResult.ok()

    def disarm(self, force: bool = False) -> CommandResult:
        if not self.armed:
            return CommandResult.ok()
        if not self.landed and not force:
            return self._refuse(Refusal.TEMPORARILY_REJECTED,
                                "Disarming denied: not landed (force with 21196)")
        self._disarm("Disarmed")
        return CommandResult.ok()

    def _disarm(self, text: str) -> None:
        self.armed = False
        self._direct = None
        self._notice(text)

    def takeoff(self, altitude_m: float | None = None) -> CommandResult:
        """Climb to altitude_m above home (NaN/None: MIS_TAKEOFF_ALT), then hold."""
        if not self.armed:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Takeoff denied: not armed")
        self._speed_xy = None
        alt = self.params["MIS_TAKEOFF_ALT"] if altitude_m is None or math.isnan(altitude_m) \
            else float(altitude_m)
        if not math.isfinite(alt) or alt <= 0.0:
            return self._refuse(Refusal.DENIED, f"Takeoff denied: bad altitude {alt!r}")
        pos, vel = self._est_pos_vel()
        target = np.array([pos[0], pos[1], self.home_ned_m[2] - alt])
        self._start_line(pos, vel if not self.landed else np.zeros(3), target)
        self._set_mode(FlightMode.TAKEOFF)
        return CommandResult.ok()

    def set_mode(self, mode: FlightMode) -> CommandResult:
        """A ground station's mode switch (PX4's rules, as far as this vehicle has them)."""
        if mode is self.mode and mode is not FlightMode.TAKEOFF:
            return CommandResult.ok()
        if mode is FlightMode.HOLD or mode is FlightMode.POSCTL:
            res = self.hold()
            self._set_mode(mode)
            return res
        if mode is FlightMode.TAKEOFF:
            if not self.armed:  # PX4 takes off once armed in Takeoff mode
                self._pending_takeoff_alt_m = None
                self._set_mode(FlightMode.TAKEOFF)
                return CommandResult.ok()
            return self.takeoff(None)
        if mode is FlightMode.LAND:
            return self.land()
        if mode is FlightMode.RTL:
            return self.return_to_launch()
        if mode is FlightMode.MISSION:
            return self.start_mission()
        if mode is FlightMode.OFFBOARD:
            if self._offboard_sp is None or not (self.offboard_alive and self.offboard_start_ok):
                return self._refuse(Refusal.TEMPORARILY_REJECTED,
                                    "Offboard denied: no setpoint stream (>= 2 Hz) yet")
            self._direct = self._offboard_sp
            self._set_mode(FlightMode.OFFBOARD)
            return CommandResult.ok()
        return self._refuse(Refusal.UNSUPPORTED, f"Mode {mode.value} not supported")

    def offboard_setpoint(self, row: np.ndarray) -> None:
        """An external (offboard) setpoint: proof of life in any mode, tracked in Offboard."""
        self._offboard_sp = row
        if self.mode is FlightMode.OFFBOARD:
            self._direct = row

    def set_offboard_signal(self, alive: bool, start_ok: bool) -> None:
        """Links report whether the setpoint stream is alive (younger than COM_OF_LOSS_T) and
        fit to start offboard (>= 2 Hz)."""
        self.offboard_alive = alive
        self.offboard_start_ok = start_ok

    def _offboard_failsafe(self) -> None:
        act = int(self.params["COM_OBL_RC_ACT"])
        self._offboard_sp = None
        self._direct = None
        if act == 7:
            self._notice("Failsafe: offboard signal lost, disarming", Severity.CRITICAL)
            self._disarm("Disarmed by failsafe")
        elif act == 6:
            self._notice("Failsafe: offboard signal lost, terminating", Severity.CRITICAL)
            self.terminate()
        elif act == 3 and not self.landed:
            self._notice("Failsafe: offboard signal lost, returning", Severity.CRITICAL)
            self.return_to_launch()
        elif act in (2, 4):
            self._notice("Failsafe: offboard signal lost, landing", Severity.CRITICAL)
            self.land()
        else:  # 0 Position, 1 Altitude, 5 Hold: without RC all of them hold position
            self._notice("Failsafe: offboard signal lost, holding position", Severity.CRITICAL)
            self.hold()

    # ------------------------------------------------------------------------- missions
    def set_plan(self, mission_type: int, items: list[ms.MissionItem]) -> None:
        """Replace the stored items of one mission type (0 mission, 1 fence, 2 rally)."""
        self.plan.set(mission_type, items)
        if mission_type == 1:
            self.failsafe.set_fence(items)
        if mission_type == 0:
            current = [k for k, it in enumerate(items) if it.current]
            self.mission_seq = current[0] if current else 0
            self._reset_mission_progress()

    def _reset_mission_progress(self) -> None:
        self.mission_state = (ms.MissionState.NOT_STARTED if self.plan.items[0]
                              else ms.MissionState.NO_MISSION)
        self._item_started = None
        self._unlim_reached = None
        self._jumps.clear()
        self.outbox.post(MISSION_CHANGED)
        if self.mode is FlightMode.MISSION and not self.plan.items[0]:
            self.hold()

    def set_mission_current(self, seq: int) -> CommandResult:
        """Continue the mission from item seq (MISSION_SET_CURRENT)."""
        if not 0 <= seq < len(self.plan.items[0]):
            return self._refuse(Refusal.DENIED, f"Mission: no item {seq}")
        self.mission_seq = seq
        self._item_started = None
        self._unlim_reached = None
        if self.mission_state is ms.MissionState.COMPLETE:
            self.mission_state = ms.MissionState.NOT_STARTED
        self.outbox.post(MISSION_CHANGED)
        return CommandResult.ok()

    def start_mission(self) -> CommandResult:
        """AUTO.MISSION: fly the stored mission from the current item (taking off first)."""
        items = self.plan.items[0]
        if not items:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Mission denied: no valid mission")
        if self.mission_state is ms.MissionState.COMPLETE:
            self.mission_seq = 0
            self._jumps.clear()
        self._item_started = None
        self._unlim_reached = None
        self._mission_takeoff = self.armed and self.landed and \
            items[self.mission_seq].command != ms.NAV_TAKEOFF
        if self._mission_takeoff:
            pos, _ = self._est_pos_vel()
            alt = self.params["MIS_TAKEOFF_ALT"]
            self._start_line(pos, np.zeros(3),
                             np.array([pos[0], pos[1], self.home_ned_m[2] - alt]))
        self.mission_state = ms.MissionState.ACTIVE
        self.outbox.post(MISSION_CHANGED)
        self._set_mode(FlightMode.MISSION)
        return CommandResult.ok()

    def _item_ned(self, it: ms.MissionItem) -> np.ndarray:
        """NED target of a global-frame item (current position where lat/lon are 0)."""
        pos, _ = self._est_pos_vel()
        lat0, lon0, alt0 = self.origin
        if it.x == 0 and it.y == 0:
            n, e = pos[0], pos[1]
        else:
            n, e, _ = geodetic_to_ned(it.x * 1e-7, it.y * 1e-7, alt0, lat0, lon0, alt0)
        if not math.isfinite(it.z):
            d = pos[2]
        elif it.frame in ms.RELATIVE_FRAMES:
            d = self.home_ned_m[2] - it.z
        else:
            d = alt0 - it.z
        return np.array([n, e, d])

    def _mission_done(self) -> None:
        self.mission_state = ms.MissionState.COMPLETE
        self.outbox.post(MISSION_CHANGED)
        self._notice("Mission finished")
        if self.armed and not self.landed:
            self.hold()

    def _advance(self) -> None:
        self.outbox.post(MissionReached(self.mission_seq))
        self.mission_seq += 1
        self._item_started = None
        self._unlim_reached = None
        self.outbox.post(MISSION_CHANGED)

    def _mission_tick(self, height_m: float) -> None:
        """Run the current mission item (AUTO.MISSION)."""
        items = self.plan.items[0]
        if self._mission_takeoff:
            if self._traj is not None and self._traj.arrived and self._est is not None and \
                    abs(float(self._est[POS_D]) - self._traj.target[2]) < ARRIVED_RADIUS_M:
                self._mission_takeoff = False
            return
        for _ in range(MAX_INSTANT_ITEMS):
            if self.mission_seq >= len(items):
                if self.mission_state is not ms.MissionState.COMPLETE:
                    self._mission_done()
                return
            it = items[self.mission_seq]
            start = self._item_started != self.mission_seq
            if start:
                self._item_started = self.mission_seq
                self._item_arrived_at_s = None
                self.outbox.post(MISSION_CHANGED)
            if not self._run_item(it, start, height_m):
                return  # this item takes time: continue next tick

    def _run_item(self, it: ms.MissionItem, start: bool, height_m: float) -> bool:
        """Advance on it; True when it finished in this tick (the next one may start)."""
        cmd = it.command
        if cmd in ms.POSITION_COMMANDS or cmd == ms.NAV_DELAY:
            if start:
                pos, vel = self._est_pos_vel()
                target = pos if cmd == ms.NAV_DELAY else self._item_ned(it)
                if cmd == ms.NAV_TAKEOFF:
                    target = np.array([pos[0], pos[1], target[2]])
                from_pos = self._traj.pos_ned_m if self._traj is not None else pos
                from_vel = self._traj.vel_ned_mps if self._traj is not None else vel
                self._start_line(from_pos, from_vel, target)
                if cmd == ms.NAV_WAYPOINT and math.isfinite(it.param4) and self._yaw is not None:
                    self._yaw.set_target(math.radians(it.param4))
            assert self._traj is not None and self._est is not None
            if self._item_arrived_at_s is None:
                err = self._est[POS] - self._traj.target_ned_m
                radius = it.param2 if cmd == ms.NAV_WAYPOINT and it.param2 > 0 else \
                    self.params["NAV_ACC_RAD"]
                if cmd == ms.NAV_TAKEOFF:
                    arrived = abs(err[2]) < 0.3 and self._traj.arrived
                elif cmd == ms.NAV_DELAY:
                    arrived = True
                else:
                    arrived = float(np.linalg.norm(err[:2])) < radius and abs(err[2]) < 1.0
                if not arrived:
                    return False
                self._item_arrived_at_s = self._t_s
            wait = 0.0
            if cmd in (ms.NAV_WAYPOINT, ms.NAV_LOITER_TIME, ms.NAV_DELAY):
                wait = it.param1 if math.isfinite(it.param1) and it.param1 > 0 else 0.0
            if cmd == ms.NAV_LOITER_UNLIM:
                if self._unlim_reached != self.mission_seq:   # once per arrival
                    self._unlim_reached = self.mission_seq
                    self.outbox.post(MissionReached(self.mission_seq))
                return False  # holds until the user moves the mission on
            if self._t_s - self._item_arrived_at_s < wait:
                return False
            self._advance()
            return True
        if cmd == ms.NAV_LAND or cmd == ms.NAV_RETURN_TO_LAUNCH:
            if start:
                if cmd == ms.NAV_RETURN_TO_LAUNCH:
                    self._begin_rtl()  # the RTL phases run inside the mission
                else:
                    self._enter_hold()
                    if it.x or it.y:
                        assert self._traj is not None
                        target = self._item_ned(it)
                        self._traj.set_target(np.array([target[0], target[1],
                                                        self._traj.target[2]]))
                self._land_phase = cmd == ms.NAV_LAND and not (it.x or it.y)
            if self.landed:
                self._advance()
                return True
            return False
        if cmd == ms.DO_CHANGE_SPEED:
            if math.isfinite(it.param2) and it.param2 > 0:
                self._speed_xy = min(it.param2, self.params["MPC_XY_VEL_MAX"])
        elif cmd == ms.DO_JUMP:
            target = int(it.param1)
            left = self._jumps.get(self.mission_seq, int(it.param2))
            if left != 0 and 0 <= target < len(self.plan.items[0]):
                self._jumps[self.mission_seq] = left - 1 if left > 0 else left
                self.outbox.post(MissionReached(self.mission_seq))
                self.mission_seq = target
                self._item_started = None
                self._unlim_reached = None
                self.outbox.post(MISSION_CHANGED)
                return True
        elif cmd == ms.DO_SET_HOME:
            if it.param1 > 0.5 or not (it.x or it.y):
                self.set_home(None)
            else:
                self.set_home(self._item_ned(it))
        self._advance()
        return True

    def change_speed(self, speed_mps: float) -> CommandResult:
        """Set the horizontal speed of autonomous moves (DO_CHANGE_SPEED)."""
        if not (math.isfinite(speed_mps) and speed_mps > 0.0):
            return self._refuse(Refusal.DENIED, f"Speed change denied: bad speed {speed_mps!r}")
        self._speed_xy = min(speed_mps, self.params["MPC_XY_VEL_MAX"])
        return CommandResult.ok()

    def set_home(self, home_ned_m: Sequence[float] | None) -> CommandResult:
        """Move home (None: to the current position)."""
        if home_ned_m is None:
            pos, _ = self._est_pos_vel()
            home = np.array([pos[0], pos[1], self.ground_d_m])
        else:
            home = np.array(home_ned_m, dtype=float)
        if not np.all(np.isfinite(home)):
            return self._refuse(Refusal.DENIED, "Set home denied: position not finite")
        self.home_ned_m = home
        self._home_manual = home_ned_m is not None
        self._notice("Home position set")
        return CommandResult.ok()

    def terminate(self) -> CommandResult:
        """Flight termination: rotors off at once, wherever the vehicle is."""
        if not self.armed:
            return self._refuse(Refusal.DENIED, "Termination denied: not armed")
        self._disarm("Flight termination: rotors stopped")
        return CommandResult.ok()

    def hold(self) -> CommandResult:
        """Stop and hold position and heading."""
        self._set_mode(FlightMode.HOLD)
        self._enter_hold()
        return CommandResult.ok()

    def goto(self, pos_ned_m: Sequence[float], speed_mps: float | None = None,
             yaw_rad: float | None = None) -> CommandResult:
        """Fly to a point (NED m) in Hold, at speed_mps (None: MPC_XY_CRUISE), then hold."""
        if not self.armed or self.landed:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Reposition denied: not in air")
        target = np.array(pos_ned_m, dtype=float)
        if not np.all(np.isfinite(target)):
            return self._refuse(Refusal.DENIED, "Reposition denied: target not finite")
        if speed_mps is not None and not (math.isfinite(speed_mps) and speed_mps > 0.0):
            return self._refuse(Refusal.DENIED, f"Reposition denied: bad speed {speed_mps!r}")
        self._set_mode(FlightMode.HOLD)
        pos, vel = self._est_pos_vel()
        if speed_mps is not None:
            self._speed_xy = speed_mps
        self._start_line(self._traj.pos_ned_m if self._traj else pos,
                         self._traj.vel_ned_mps if self._traj else vel, target)
        if yaw_rad is not None and math.isfinite(yaw_rad):
            assert self._yaw is not None
            self._yaw.set_target(yaw_rad)
        return CommandResult.ok()

    def land(self) -> CommandResult:
        """Descend where the vehicle is, detect touchdown, then auto-disarm."""
        self._set_mode(FlightMode.LAND)
        self._enter_hold()
        return CommandResult.ok()

    def return_to_launch(self) -> CommandResult:
        """Climb to RTL_RETURN_ALT (or stay higher), fly home, land."""
        if not self.armed or self.landed:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Return denied: not in air")
        self._begin_rtl()
        self._set_mode(FlightMode.RTL)
        return CommandResult.ok()

    def _begin_rtl(self) -> None:
        pos, vel = self._est_pos_vel()
        self._rtl_alt_d_m = min(pos[POS_D], self.home_ned_m[2] - self.params["RTL_RETURN_ALT"])
        self._rtl_phase = _RtlPhase.CLIMB
        self._start_line(pos, vel, np.array([pos[0], pos[1], self._rtl_alt_d_m]))

    def set_direct(self, kind: SetpointKind, *, pos: Sequence[float] | None = None,
                   vel: Sequence[float] | None = None, acc: Sequence[float] | None = None,
                   yaw: float | None = None, yaw_rate: float | None = None,
                   q: Sequence[float] | None = None, rates: Sequence[float] | None = None,
                   thrust: float | None = None,
                   rotor_speeds: Sequence[float] | None = None) -> CommandResult:
        """Track a raw setpoint (offboard-style); None fields are not controlled."""
        row = setpoint_row(kind, pos=pos, vel=vel, acc=acc, yaw=yaw, yaw_rate=yaw_rate, q=q,
                           rates=rates, thrust=thrust, rotor_speeds=rotor_speeds)
        self._direct = row
        self._set_mode(FlightMode.OFFBOARD)
        return CommandResult.ok()

    def start_in_air(self) -> None:
        """Begin armed and airborne, holding the first estimated position (scenarios)."""
        self.armed = True
        self._has_flown = True
        self.land_detector.landed = False
        self._pending_air_start = True

    # ----------------------------------------------------------------------------- helpers

    def _est_pos_vel(self) -> tuple[np.ndarray, np.ndarray]:
        if self._est is None:
            return self.home_ned_m.copy(), np.zeros(3)
        return self._est[POS].copy(), self._est[VEL].copy()

    def _limits(self, speed_xy: float | None = None) -> Limits:
        p = self.params
        takeoff = self.mode is _TAKEOFF
        c = self._limits_cache
        # the limits only change with the parameters, the mode (takeoff or not) and speed_xy
        if c is None or c[0] != p.version or c[1] is not takeoff or c[2] != speed_xy:
            up = p["MPC_TKO_SPEED"] if takeoff else p["MPC_Z_VEL_MAX_UP"]
            lim = Limits(speed_xy or p["MPC_XY_CRUISE"], up, p["MPC_Z_VEL_MAX_DN"],
                         p["MPC_ACC_HOR"], p["MPC_ACC_UP_MAX"], p["MPC_ACC_DOWN_MAX"])
            self._limits_cache = c = (p.version, takeoff, speed_xy, lim)
        return c[3]

    def _start_line(self, pos: np.ndarray, vel: np.ndarray, target: np.ndarray) -> None:
        self._traj = LineTrajectory(pos, vel)
        self._traj.set_target(target)
        yaw = float(self._est[YAW]) if self._est is not None else 0.0
        if self._yaw is None:
            self._yaw = YawTrajectory(yaw)

    def _enter_hold(self) -> None:
        """Brake to the stopping point and hold there, keeping the heading."""
        pos, vel = self._est_pos_vel()
        p = self.params
        stop = pos.copy()
        stop[:2] += vel[:2] * np.hypot(*vel[:2]) / (2.0 * p["MPC_ACC_HOR"])
        acc_v = p["MPC_ACC_DOWN_MAX"] if vel[2] > 0 else p["MPC_ACC_UP_MAX"]
        stop[2] += vel[2] * abs(vel[2]) / (2.0 * acc_v)
        self._start_line(pos, vel, stop)
        if self._est is not None:
            self._yaw = YawTrajectory(float(self._est[YAW]))

    def _descent_speed(self, height_m: float) -> float:
        p = self.params
        fast, slow = p["MPC_Z_VEL_MAX_DN"], p["MPC_LAND_SPEED"]
        alt1, alt2 = p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"]
        if height_m <= alt2:
            return slow
        if height_m >= alt1 or alt1 <= alt2:
            return fast
        return slow + (fast - slow) * (height_m - alt2) / (alt1 - alt2)

    # ------------------------------------------------------------------------ control tick
    def update(self, t_us: int, dt_s: float, est: np.ndarray, thrust_n: float,
               sp: np.ndarray) -> None:
        """One control tick: read the estimate row, write the setpoint row sp."""
        # (hot: runs for every vehicle every tick, so plain floats and few attribute lookups)
        self._t_s = t_s = t_us * 1e-6
        self._est = est
        if self._pending_air_start:
            self._pending_air_start = False
            self._traj = LineTrajectory(est[POS])
            self._yaw = YawTrajectory(float(est[YAW]))
        e = est.tolist()
        height = self.ground_d_m - e[POS_D]
        speed = math.sqrt(e[VEL_N] ** 2 + e[VEL_E] ** 2 + e[VEL_D] ** 2)
        ld = self.land_detector
        was_landed = ld.landed
        below = not (thrust_n == thrust_n) or thrust_n < 0.9 * self._weight_n
        ld.update(dt_s, height, speed, self.armed, below)
        landed = ld.landed
        if was_landed and not landed:
            self._has_flown = True
        if not was_landed and landed:
            self._landed_at_s = t_s
            self._notice("Landing detected")
        if self.armed and landed:  # (_auto_disarm does nothing otherwise)
            self._auto_disarm()
        fs = self.failsafe
        if t_s >= fs.next_check_s or e[VEL_D] > fs.crash_vd_mps:  # (10 Hz, or falling fast)
            fs.check(t_s, e, height)
        sp.fill(_NAN)
        if not self.armed:
            sp[SP_KIND] = _KIND_OFF
            return
        if self.mode is _OFFBOARD:
            if not self.offboard_alive:
                self._offboard_failsafe()
            if self.mode is _OFFBOARD and self._direct is not None:
                sp[: len(self._direct)] = self._direct
                return
        active = self.mode is _MISSION and self.mission_state is _ACTIVE
        if active:
            if not (self.landed and not self._mission_takeoff and self._item_started is None
                    and self.mission_seq < len(self.plan.items[0])
                    and self.plan.items[0][self.mission_seq].command != ms.NAV_TAKEOFF):
                self._mission_tick(height)
                active = self.mode is _MISSION and self.mission_state is _ACTIVE
        if ld.landed and self.mode is not _TAKEOFF and not (
                active and (self._mission_takeoff or self._item_started is not None)):
            sp[SP_KIND] = _KIND_IDLE
            return
        self._navigate(dt_s, height, sp)

    def _mission_item(self) -> ms.MissionItem | None:
        items = self.plan.items[0]
        if self.mission_state is not ms.MissionState.ACTIVE or self._item_started is None \
                or not 0 <= self.mission_seq < len(items):
            return None
        return items[self.mission_seq]

    def _mission_rtl(self) -> bool:
        it = self._mission_item()
        return it is not None and it.command == ms.NAV_RETURN_TO_LAUNCH

    def _mission_landing(self) -> bool:
        """A mission NAV_LAND descending (after reaching its lat/lon), or RTL's landing."""
        it = self._mission_item()
        if it is None:
            return False
        if it.command == ms.NAV_RETURN_TO_LAUNCH:
            return self._rtl_phase is _RtlPhase.LAND
        if it.command != ms.NAV_LAND:
            return False
        if not self._land_phase and self._traj is not None and self._traj.arrived:
            self._land_phase = True
        return self._land_phase

    def _auto_disarm(self) -> None:
        if not (self.armed and self.landed) or self.mode is FlightMode.TAKEOFF:
            return
        if self.mode is FlightMode.MISSION and self.mission_state is ms.MissionState.ACTIVE \
                and (self._mission_takeoff or self._item_started is not None):
            return
        p = self.params
        if self._has_flown:
            limit, since, why = p["COM_DISARM_LAND"], self._landed_at_s, "after landing"
        else:
            limit, since, why = p["COM_DISARM_PRFLT"], self._armed_at_s, "no takeoff"
        if limit >= 0.0 and self._t_s - since >= limit:
            self._disarm(f"Auto-disarmed ({why})")

    def _navigate(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        traj, yaw = self._traj, self._yaw
        if traj is None or yaw is None:
            self._enter_hold()
            traj, yaw = self._traj, self._yaw
        assert traj is not None and yaw is not None
        if self.params.version != self._param_version:
            self._param_version = self.params.version
            self._yaw_rate_max_radps = math.radians(self.params["MPC_YAWRAUTO_MAX"])
        if not traj.at_rest:  # (at rest, update neither moves nor reads the limits)
            traj.update(dt_s, self._limits(self._speed_xy))
        yaw.update(dt_s, self._yaw_rate_max_radps)
        (pn, pe, pd), (vn, ve, vd), (an, ae, ad) = traj.pos, traj.vel, traj.acc
        if sp.dtype is _F64 and sp.flags.c_contiguous:  # (the rows of Simulation.setpoints)
            _pack_trajectory(sp, 0, _KIND_TRAJECTORY, pn, pe, pd, vn, ve, vd, an, ae, ad,
                             yaw.yaw_rad, yaw.rate_radps)
        else:
            sp[:SP_YAWRATE + 1] = (_KIND_TRAJECTORY, pn, pe, pd, vn, ve, vd, an, ae, ad,
                                   yaw.yaw_rad, yaw.rate_radps)
        mode = self.mode
        descending = mode is _LAND or (mode is _RTL and self._rtl_phase is _RtlPhase.LAND) or (
            mode is _MISSION and self._mission_landing())
        if descending:
            sp[_SP_PD] = _NAN
            sp[_SP_VD] = self._descent_speed(height_m)
            sp[_SP_AD] = _NAN
            if mode is _LAND and self.failsafe.blind_descent:
                blind_descent_setpoint(sp)
        if mode is _TAKEOFF and traj.arrived and self._est is not None and \
                abs(float(self._est[POS_D]) - traj.target[2]) < ARRIVED_RADIUS_M:
            self._notice("Takeoff complete")
            self._set_mode(FlightMode.HOLD)
        elif (mode is _RTL or (self.mission_state is _ACTIVE and self._mission_rtl())) \
                and traj.arrived:
            if self._rtl_phase is _RtlPhase.CLIMB:
                self._rtl_phase = _RtlPhase.RETURN
                traj.set_target(np.array([self.home_ned_m[0], self.home_ned_m[1],
                                          self._rtl_alt_d_m]))
            elif self._rtl_phase is _RtlPhase.RETURN:
                self._rtl_phase = _RtlPhase.LAND
                self._notice("Return: landing at home")
