"""One vehicle's commander and navigator: arming, modes, flight primitives, auto-disarm.

Pure logic on the simulation clock: each control tick it reads the state estimate and writes
the setpoint row that the cascaded controller (sitl.autopilot.control) tracks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sitl.autopilot import mission as ms
from sitl.autopilot.failsafe import Action, Decision, Failsafes, offboard_loss
from sitl.autopilot.guidance import Guidance
from sitl.autopilot.mission_executor import MissionExecutor
from sitl.autopilot.modes import (
    CommandResult, FlightMode, LandedState, Notice, Refusal, Severity,
)
from sitl.autopilot.nav.base import NavContext
from sitl.autopilot.nav.offboard import OffboardMode
from sitl.autopilot.nav.registry import build_modes
from sitl.autopilot.nav.rtl import RtlPhases
from sitl.autopilot.notices import Outbox
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.setpoint import SP_KIND, SetpointKind, setpoint_row
from sitl.autopilot.state import AutopilotState
from sitl.physics.model import VehicleModel
from sitl.physics.state import POS, POS_D, VEL_D, VEL_E, VEL_N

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
        self.state = AutopilotState(params, self.outbox, origin, ground_d_m, home_ned_m)
        self.guidance = Guidance(self.state)
        self.rtl = RtlPhases(self.state, self.guidance)
        self._armed_at_s = 0.0
        self._landed_at_s = 0.0
        self._has_flown = False
        self._pending_air_start = False
        self._pending_takeoff_alt_m: float | None = None
        self.mission = MissionExecutor(self.state, self.guidance, self.rtl, self)
        self._weight_n = model.mass_kg * model.gravity_mps2   # the model is frozen
        # GCS link, battery, GPS, geofence, crash (sitl.autopilot.failsafe)
        self.failsafe = Failsafes(params)
        self._modes = build_modes(NavContext(self.state, self.guidance, self.rtl, self.mission,
                                             self.failsafe, self))
        self.state.nav = self._modes[self.state.mode]
        offboard = self._modes[FlightMode.OFFBOARD]
        assert isinstance(offboard, OffboardMode)
        self._offboard = offboard

    @property
    def armed(self) -> bool:
        return self.state.armed

    @property
    def mode(self) -> FlightMode:
        return self.state.mode

    @property
    def home_ned_m(self) -> np.ndarray:
        return self.state.home_ned_m

    @property
    def plan(self) -> ms.Plan:
        return self.mission.plan

    @property
    def mission_seq(self) -> int:
        return self.mission.seq

    @property
    def mission_state(self) -> ms.MissionState:
        return self.mission.mission_state

    # ----------------------------------------------------------------- state the outside reads
    @property
    def landed(self) -> bool:
        return self.state.land_detector.landed

    @property
    def landed_state(self) -> LandedState:
        if self.landed:
            return LandedState.ON_GROUND
        nav = self.state.nav
        assert nav is not None
        return nav.landed_state

    @property
    def offboard_alive(self) -> bool:
        return self._offboard.alive

    @property
    def offboard_start_ok(self) -> bool:
        return self._offboard.start_ok

    @property
    def can_arm(self) -> bool:
        """Would an arm command be accepted now (the pre-arm check)?"""
        return not self.state.armed and self.landed and self.failsafe.arming_blocker() is None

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

    def switch_mode(self, mode: FlightMode) -> None:
        """Make mode the active one (announcing it)."""
        st = self.state
        if mode is not st.mode:
            assert st.nav is not None
            st.nav.exit()
            st.mode = mode
            st.nav = self._modes[mode]
            self._notice(f"Mode: {mode.value}")

    def _refuse(self, refusal: Refusal, reason: str) -> CommandResult:
        self._notice(reason, Severity.WARNING)
        return CommandResult.refuse(refusal, reason)

    # ----------------------------------------------------------------------------- commands
    def arm(self, force: bool = False) -> CommandResult:
        if self.state.armed:
            return CommandResult.ok()
        if not self.landed and not force:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Arming denied: not landed")
        blocker = None if force else self.failsafe.arming_blocker()   # 21196 overrides
        if blocker is not None:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, blocker)
        self.state.armed = True
        self._armed_at_s = self.state.t_s
        self._has_flown = False
        if self.state.est is not None:  # PX4 sets home where the vehicle arms
            self.state.home_ned_m = np.array([self.state.est[POS][0], self.state.est[POS][1], self.state.ground_d_m])
        self._notice("Armed")
        if self.state.mode is FlightMode.TAKEOFF:  # armed in Takeoff mode: go
            self.takeoff(self._pending_takeoff_alt_m)
        return CommandResult.ok()

    def disarm(self, force: bool = False) -> CommandResult:
        if not self.state.armed:
            return CommandResult.ok()
        if not self.landed and not force:
            return self._refuse(Refusal.TEMPORARILY_REJECTED,
                                "Disarming denied: not landed (force with 21196)")
        self._disarm("Disarmed")
        return CommandResult.ok()

    def _disarm(self, text: str) -> None:
        self.state.armed = False
        self._offboard.release()
        self._notice(text)

    def takeoff(self, altitude_m: float | None = None) -> CommandResult:
        """Climb to altitude_m above home (NaN/None: MIS_TAKEOFF_ALT), then hold."""
        if not self.state.armed:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Takeoff denied: not armed")
        self.guidance.speed_xy_mps = None
        alt = self.params["MIS_TAKEOFF_ALT"] if altitude_m is None or math.isnan(altitude_m) \
            else float(altitude_m)
        if not math.isfinite(alt) or alt <= 0.0:
            return self._refuse(Refusal.DENIED, f"Takeoff denied: bad altitude {alt!r}")
        self._modes[FlightMode.TAKEOFF].enter(alt)  # type: ignore[call-arg]
        self.switch_mode(FlightMode.TAKEOFF)
        return CommandResult.ok()

    def set_mode(self, mode: FlightMode) -> CommandResult:
        """A ground station's mode switch (PX4's rules, as far as this vehicle has them)."""
        if mode is self.state.mode and mode is not FlightMode.TAKEOFF:
            return CommandResult.ok()
        if mode is FlightMode.HOLD or mode is FlightMode.POSCTL:
            res = self.hold()
            self.switch_mode(mode)
            return res
        if mode is FlightMode.TAKEOFF:
            if not self.state.armed:  # PX4 takes off once armed in Takeoff mode
                self._pending_takeoff_alt_m = None
                self.switch_mode(FlightMode.TAKEOFF)
                return CommandResult.ok()
            return self.takeoff(None)
        if mode is FlightMode.LAND:
            return self.land()
        if mode is FlightMode.RTL:
            return self.return_to_launch()
        if mode is FlightMode.MISSION:
            return self.start_mission()
        nav = self._modes.get(mode)   # OFFBOARD, and any other registered mode
        if nav is None:
            return self._refuse(Refusal.UNSUPPORTED, f"Mode {mode.value} not supported")
        reason = nav.denied()
        if reason is not None:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, reason)
        nav.enter()
        self.switch_mode(mode)
        return CommandResult.ok()

    def offboard_setpoint(self, row: np.ndarray) -> None:
        """An external (offboard) setpoint: proof of life in any mode, tracked in Offboard."""
        self._offboard.setpoint(row)

    def set_offboard_signal(self, alive: bool, start_ok: bool) -> None:
        """Links report whether the setpoint stream is alive (younger than COM_OF_LOSS_T) and
        fit to start offboard (>= 2 Hz)."""
        self._offboard.alive = alive
        self._offboard.start_ok = start_ok

    def offboard_lost(self) -> None:
        """The offboard stream died: carry out COM_OBL_RC_ACT."""
        act = int(self.params["COM_OBL_RC_ACT"])
        self._offboard.drop()
        self.apply_failsafe(offboard_loss(act, self.landed))

    def apply_failsafe(self, d: Decision) -> None:
        """Carry out a failsafe decision: its notices, then its action."""
        for notice in d.notices:
            self.outbox.post(notice)
        action = d.action
        if action <= Action.WARN:
            return
        if d.forced:
            self._carry_out(action, d.disarm_text)
            return
        fs = self.failsafe
        action, notice = fs.arbitrate(action, d.cause, self.state.mode is FlightMode.LAND)
        self.outbox.post(notice)
        if action is Action.NONE:
            return
        self._carry_out(action, d.disarm_text)
        fs.engaged(action, self.state.mode if self.state.armed else None)

    def _carry_out(self, action: Action, disarm_text: str) -> None:
        if action is Action.HOLD:
            self.hold()
        elif action is Action.RTL:
            if not self.return_to_launch().accepted:
                self.land()
        elif action is Action.LAND or action is Action.DESCEND:
            self.land()
        elif action is Action.TERMINATE:
            self.terminate()
        elif action is Action.DISARM and self.state.armed:
            self._disarm(disarm_text)

    # ------------------------------------------------------------------------- missions
    def set_plan(self, mission_type: int, items: list[ms.MissionItem]) -> None:
        """Replace the stored items of one mission type (0 mission, 1 fence, 2 rally)."""
        self.plan.set(mission_type, items)
        if mission_type == 1:
            for notice in self.failsafe.set_fence(items, self.origin):
                self.outbox.post(notice)
        if mission_type == 0:
            self.mission.set_items(items)

    def set_mission_current(self, seq: int) -> CommandResult:
        """Continue the mission from item seq (MISSION_SET_CURRENT)."""
        if not self.mission.set_current(seq):
            return self._refuse(Refusal.DENIED, f"Mission: no item {seq}")
        return CommandResult.ok()

    def start_mission(self) -> CommandResult:
        """AUTO.MISSION: fly the stored mission from the current item (taking off first)."""
        if not self.mission.items:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Mission denied: no valid mission")
        self._modes[FlightMode.MISSION].enter()
        self.switch_mode(FlightMode.MISSION)
        return CommandResult.ok()

    def change_speed(self, speed_mps: float) -> CommandResult:
        """Set the horizontal speed of autonomous moves (DO_CHANGE_SPEED)."""
        if not (math.isfinite(speed_mps) and speed_mps > 0.0):
            return self._refuse(Refusal.DENIED, f"Speed change denied: bad speed {speed_mps!r}")
        self.guidance.speed_xy_mps = min(speed_mps, self.params["MPC_XY_VEL_MAX"])
        return CommandResult.ok()

    def set_home(self, home_ned_m: Sequence[float] | None) -> CommandResult:
        """Move home (None: to the current position)."""
        if home_ned_m is None:
            pos, _ = self.guidance.est_pos_vel()
            home = np.array([pos[0], pos[1], self.state.ground_d_m])
        else:
            home = np.array(home_ned_m, dtype=float)
        if not np.all(np.isfinite(home)):
            return self._refuse(Refusal.DENIED, "Set home denied: position not finite")
        self.state.home_ned_m = home
        self._notice("Home position set")
        return CommandResult.ok()

    def terminate(self) -> CommandResult:
        """Flight termination: rotors off at once, wherever the vehicle is."""
        if not self.state.armed:
            return self._refuse(Refusal.DENIED, "Termination denied: not armed")
        self._disarm("Flight termination: rotors stopped")
        return CommandResult.ok()

    def hold(self) -> CommandResult:
        """Stop and hold position and heading."""
        self.switch_mode(FlightMode.HOLD)
        self._modes[FlightMode.HOLD].enter()
        return CommandResult.ok()

    def goto(self, pos_ned_m: Sequence[float], speed_mps: float | None = None,
             yaw_rad: float | None = None) -> CommandResult:
        """Fly to a point (NED m) in Hold, at speed_mps (None: MPC_XY_CRUISE), then hold."""
        if not self.state.armed or self.landed:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Reposition denied: not in air")
        target = np.array(pos_ned_m, dtype=float)
        if not np.all(np.isfinite(target)):
            return self._refuse(Refusal.DENIED, "Reposition denied: target not finite")
        if speed_mps is not None and not (math.isfinite(speed_mps) and speed_mps > 0.0):
            return self._refuse(Refusal.DENIED, f"Reposition denied: bad speed {speed_mps!r}")
        self.switch_mode(FlightMode.HOLD)
        self._modes[FlightMode.HOLD].enter(target, speed_mps, yaw_rad)  # type: ignore[call-arg]
        return CommandResult.ok()

    def land(self) -> CommandResult:
        """Descend where the vehicle is, detect touchdown, then auto-disarm."""
        self.switch_mode(FlightMode.LAND)
        self._modes[FlightMode.LAND].enter()
        return CommandResult.ok()

    def return_to_launch(self) -> CommandResult:
        """Climb to RTL_RETURN_ALT (or stay higher), fly home, land."""
        if not self.state.armed or self.landed:
            return self._refuse(Refusal.TEMPORARILY_REJECTED, "Return denied: not in air")
        self._modes[FlightMode.RTL].enter()
        self.switch_mode(FlightMode.RTL)
        return CommandResult.ok()

    def set_direct(self, kind: SetpointKind, *, pos: Sequence[float] | None = None,
                   vel: Sequence[float] | None = None, acc: Sequence[float] | None = None,
                   yaw: float | None = None, yaw_rate: float | None = None,
                   q: Sequence[float] | None = None, rates: Sequence[float] | None = None,
                   thrust: float | None = None,
                   rotor_speeds: Sequence[float] | None = None) -> CommandResult:
        """Track a raw setpoint (offboard-style); None fields are not controlled."""
        row = setpoint_row(kind, pos=pos, vel=vel, acc=acc, yaw=yaw, yaw_rate=yaw_rate, q=q,
                           rates=rates, thrust=thrust, rotor_speeds=rotor_speeds)
        self._offboard.enter(row)
        self.switch_mode(FlightMode.OFFBOARD)
        return CommandResult.ok()

    def start_in_air(self) -> None:
        """Begin armed and airborne, holding the first estimated position (scenarios)."""
        self.state.armed = True
        self._has_flown = True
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
        if was_landed and not landed:
            self._has_flown = True
        if not was_landed and landed:
            self._landed_at_s = t_s
            self._notice("Landing detected")
        if st.armed and landed:  # (_auto_disarm does nothing otherwise)
            self._auto_disarm()
        fs = self.failsafe
        if t_s >= fs.next_check_s or e[VEL_D] > fs.crash_vd_mps:  # (10 Hz, or falling fast)
            fs.check(t_s, e, height, st, self.apply_failsafe)
        sp.fill(_NAN)
        if not st.armed:
            sp[SP_KIND] = _KIND_OFF
            return
        st.nav.update(dt_s, height, sp)

    def _auto_disarm(self) -> None:
        if not (self.state.armed and self.landed) or self.state.nav.taking_off:
            return
        p = self.params
        if self._has_flown:
            limit, since, why = p["COM_DISARM_LAND"], self._landed_at_s, "after landing"
        else:
            limit, since, why = p["COM_DISARM_PRFLT"], self._armed_at_s, "no takeoff"
        if limit >= 0.0 and self.state.t_s - since >= limit:
            self._disarm(f"Auto-disarmed ({why})")
