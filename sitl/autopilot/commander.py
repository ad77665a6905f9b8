"""One vehicle's commander: arming (with the pre-arm checks) and disarming, mode switching,
the flight commands and their results (refusals are posted as WARNING notices), auto-disarm,
and carrying out the failsafes' decisions.  The navigator modes (sitl.autopilot.nav) fly what
the commander starts."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from sitl.autopilot.failsafe import Action, Decision, Failsafes, offboard_loss
from sitl.autopilot.guidance import Guidance
from sitl.autopilot.manual import THROTTLE_ABOVE_CENTRE, THROTTLE_LOW, loss_decision
from sitl.autopilot.modes import CommandResult, FlightMode, Notice, Refusal, Severity
from sitl.autopilot.nav.base import NavMode
from sitl.autopilot.nav.hold import HoldMode
from sitl.autopilot.nav.offboard import OffboardMode
from sitl.autopilot.nav.orbit import OrbitMode
from sitl.autopilot.nav.takeoff import TakeoffMode
from sitl.autopilot.state import AutopilotState
from sitl.physics.state import POS

_M = TypeVar("_M", bound=NavMode)
_CLIMB_RATE_STICKS = (FlightMode.POSCTL, FlightMode.ALTCTL)   # throttle centre: hold altitude
_THRUST_STICKS = (FlightMode.STABILIZED, FlightMode.ACRO)     # throttle: thrust


def _flown_by(modes: dict[FlightMode, NavMode], mode: FlightMode, cls: type[_M]) -> _M:
    nav = modes[mode]
    if not isinstance(nav, cls):
        raise TypeError(f"{mode.value} must be flown by a {cls.__name__} (its commands)")
    return nav


class Commander:
    """Commands of one vehicle; each returns a CommandResult (sim thread only)."""

    def __init__(self, state: AutopilotState, guidance: Guidance, failsafe: Failsafes) -> None:
        self._st = state
        self._guidance = guidance
        self._failsafe = failsafe
        self._modes: dict[FlightMode, NavMode] = {}
        self._hold: HoldMode
        self._takeoff: TakeoffMode
        self._offboard: OffboardMode
        self._armed_at_s = 0.0
        self._landed_at_s = 0.0
        self._has_flown = False
        self._pending_takeoff_alt_m: float | None = None

    def use_modes(self, modes: dict[FlightMode, NavMode]) -> None:
        """The navigator modes to switch between (sitl.autopilot.nav.registry.build_modes)."""
        self._modes = modes
        self._hold = _flown_by(modes, FlightMode.HOLD, HoldMode)
        self._takeoff = _flown_by(modes, FlightMode.TAKEOFF, TakeoffMode)
        self._offboard = _flown_by(modes, FlightMode.OFFBOARD, OffboardMode)
        self._st.nav = modes[self._st.mode]

    @property
    def offboard(self) -> OffboardMode:
        """The offboard mode (its stream state)."""
        return self._offboard

    # -------------------------------------------------------------- notices, modes, results
    def notice(self, text: str, severity: Severity = Severity.INFO) -> None:
        """Tell the user (a STATUSTEXT)."""
        self._st.outbox.post(Notice(severity, text))

    def refuse(self, refusal: Refusal, reason: str) -> CommandResult:
        """A refused command: the reason goes out as a WARNING notice too."""
        self.notice(reason, Severity.WARNING)
        return CommandResult.refuse(refusal, reason)

    def switch_mode(self, mode: FlightMode) -> None:
        """Make mode the active one (announcing it); the mode left hears exit()."""
        st = self._st
        if mode is not st.mode:
            assert st.nav is not None
            st.nav.exit()
            st.mode = mode
            st.nav = self._modes[mode]
            self.notice(f"Mode: {mode.value}")

    def enter_mode(self, mode: FlightMode) -> CommandResult:
        """Switch to a registered mode that needs no arguments, unless it is denied now."""
        nav = self._modes.get(mode)
        if nav is None:
            return self.refuse(Refusal.UNSUPPORTED, f"Mode {mode.value} not supported")
        reason = nav.denied()
        if reason is not None:
            return self.refuse(Refusal.TEMPORARILY_REJECTED, reason)
        nav.enter()
        self.switch_mode(mode)
        return CommandResult.ok()

    def set_mode(self, mode: FlightMode) -> CommandResult:
        """A ground station's mode switch (PX4's rules, as far as this vehicle has them)."""
        if mode is self._st.mode and mode is not FlightMode.TAKEOFF:
            return CommandResult.ok()
        if mode is FlightMode.HOLD or mode is FlightMode.POSCTL:
            res = self.hold()
            self.switch_mode(mode)
            return res
        if mode is FlightMode.TAKEOFF:
            if not self._st.armed:  # PX4 takes off once armed in Takeoff mode
                self._pending_takeoff_alt_m = None
                self.switch_mode(FlightMode.TAKEOFF)
                return CommandResult.ok()
            return self.takeoff(None)
        if mode is FlightMode.LAND:
            return self.land()
        if mode is FlightMode.RTL:
            return self.return_to_launch()
        return self.enter_mode(mode)   # mission, offboard, and any other registered mode

    # ------------------------------------------------------------------- arming, disarming
    def arm(self, force: bool = False) -> CommandResult:
        """Arm on the ground when the pre-arm checks pass (force: anywhere, unchecked)."""
        st = self._st
        if st.armed:
            return CommandResult.ok()
        if not st.landed and not force:
            return self.refuse(Refusal.TEMPORARILY_REJECTED, "Arming denied: not landed")
        blocker = None if force else self._failsafe.arming_blocker() or \
            self._throttle_blocker()   # 21196 overrides
        if blocker is not None:
            return self.refuse(Refusal.TEMPORARILY_REJECTED, blocker)
        st.armed = True
        self._armed_at_s = st.t_s
        self._has_flown = False
        if st.est is not None and not st.home_manual:  # PX4 sets home where it arms
            st.home_ned_m = np.array([st.est[POS][0], st.est[POS][1], st.ground_d_m])
        self.notice("Armed")
        if st.mode is FlightMode.TAKEOFF:  # armed in Takeoff mode: go
            self.takeoff(self._pending_takeoff_alt_m)
        return CommandResult.ok()

    def _throttle_blocker(self) -> str | None:
        """PX4's arming rule for the stick modes: the throttle must be centred (or lower) when
        it asks for a climb rate, low when it is the thrust."""
        man = self._st.manual
        if not man.alive:
            return None
        throttle = man.sticks.throttle
        if self._st.mode in _CLIMB_RATE_STICKS and throttle > THROTTLE_ABOVE_CENTRE:
            return "Arming denied: throttle above center"
        if self._st.mode in _THRUST_STICKS and throttle > THROTTLE_LOW:
            return "Arming denied: high throttle"
        return None

    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm on the ground (force: anywhere)."""
        if not self._st.armed:
            return CommandResult.ok()
        if not self._st.landed and not force:
            return self.refuse(Refusal.TEMPORARILY_REJECTED,
                               "Disarming denied: not landed (force with 21196)")
        self._disarm("Disarmed")
        return CommandResult.ok()

    def _disarm(self, text: str) -> None:
        self._st.armed = False
        self._offboard.release()
        self.notice(text)

    def terminate(self) -> CommandResult:
        """Flight termination: rotors off at once, wherever the vehicle is."""
        if not self._st.armed:
            return self.refuse(Refusal.DENIED, "Termination denied: not armed")
        self._disarm("Flight termination: rotors stopped")
        return CommandResult.ok()

    def start_in_air(self) -> None:
        """Count as armed and flown (a vehicle that starts airborne)."""
        self._st.armed = True
        self._has_flown = True

    def landing_changed(self, landed: bool) -> None:
        """The land detector changed its mind (at the current tick)."""
        if landed:
            self._landed_at_s = self._st.t_s
            self.notice("Landing detected")
        else:
            self._has_flown = True

    def auto_disarm(self) -> None:
        """Disarm after COM_DISARM_LAND on the ground after a flight, or COM_DISARM_PRFLT
        after arming without taking off (negative: never)."""
        st = self._st
        assert st.nav is not None
        if not (st.armed and st.landed) or st.nav.taking_off:
            return
        p = st.params
        if self._has_flown:
            limit, since, why = p["COM_DISARM_LAND"], self._landed_at_s, "after landing"
        else:
            limit, since, why = p["COM_DISARM_PRFLT"], self._armed_at_s, "no takeoff"
        if limit >= 0.0 and st.t_s - since >= limit:
            self._disarm(f"Auto-disarmed ({why})")

    # -------------------------------------------------------------------- flight commands
    def takeoff(self, altitude_m: float | None = None) -> CommandResult:
        """Climb to altitude_m above home (NaN/None: MIS_TAKEOFF_ALT), then hold."""
        if not self._st.armed:
            return self.refuse(Refusal.TEMPORARILY_REJECTED, "Takeoff denied: not armed")
        self._guidance.speed_xy_mps = None   # (before the altitude check, as ever)
        alt = self._st.params["MIS_TAKEOFF_ALT"] if altitude_m is None or \
            math.isnan(altitude_m) else float(altitude_m)
        if not math.isfinite(alt) or alt <= 0.0:
            return self.refuse(Refusal.DENIED, f"Takeoff denied: bad altitude {alt!r}")
        self._takeoff.enter(alt)
        self.switch_mode(FlightMode.TAKEOFF)
        return CommandResult.ok()

    def hold(self) -> CommandResult:
        """Stop and hold position and heading."""
        self.switch_mode(FlightMode.HOLD)
        self._hold.enter()
        return CommandResult.ok()

    def goto(self, pos_ned_m: Sequence[float], speed_mps: float | None = None,
             yaw_rad: float | None = None) -> CommandResult:
        """Fly to a point (NED m) in Hold, at speed_mps (None: MPC_XY_CRUISE), then hold."""
        if not self._st.armed or self._st.landed:
            return self.refuse(Refusal.TEMPORARILY_REJECTED, "Reposition denied: not in air")
        target = np.array(pos_ned_m, dtype=float)
        if not np.all(np.isfinite(target)):
            return self.refuse(Refusal.DENIED, "Reposition denied: target not finite")
        if speed_mps is not None and not (math.isfinite(speed_mps) and speed_mps > 0.0):
            return self.refuse(Refusal.DENIED, f"Reposition denied: bad speed {speed_mps!r}")
        self.switch_mode(FlightMode.HOLD)
        self._hold.enter(target, speed_mps, yaw_rad)
        return CommandResult.ok()

    def land(self) -> CommandResult:
        """Descend where the vehicle is, detect touchdown, then auto-disarm."""
        self.switch_mode(FlightMode.LAND)
        self._modes[FlightMode.LAND].enter()
        return CommandResult.ok()

    def return_to_launch(self) -> CommandResult:
        """Climb to RTL_RETURN_ALT (or stay higher), fly home, land."""
        if not self._st.armed or self._st.landed:
            return self.refuse(Refusal.TEMPORARILY_REJECTED, "Return denied: not in air")
        self._modes[FlightMode.RTL].enter()
        self.switch_mode(FlightMode.RTL)
        return CommandResult.ok()

    def orbit(self, centre_n_m: float | None, centre_e_m: float | None,
              centre_d_m: float | None, radius_m: float | None, speed_mps: float | None,
              yaw_behaviour: int | None) -> CommandResult:
        """MAV_CMD_DO_ORBIT: circle a centre (None fields: the current value, see OrbitMode)."""
        nav = _flown_by(self._modes, FlightMode.ORBIT, OrbitMode)
        reason = nav.denied()
        if reason is not None:
            return self.refuse(Refusal.TEMPORARILY_REJECTED, reason)
        nav.enter(centre_n_m, centre_e_m, centre_d_m, radius_m, speed_mps, yaw_behaviour)
        self.switch_mode(FlightMode.ORBIT)
        return CommandResult.ok()

    def manual_signal(self, alive: bool) -> None:
        """The manual control stream became alive or was lost (COM_RC_LOSS_T): say so, and
        when lost while armed carry out NAV_RCL_ACT."""
        st = self._st
        if alive:
            self.notice("Manual control regained")
            return
        p = st.params
        d = loss_decision(int(p["NAV_RCL_ACT"]), st.mode, int(p["COM_RCL_EXCEPT"]))
        if not st.armed:
            for notice in d.notices:
                st.outbox.post(notice)
            return
        self.apply_failsafe(d)

    def track_direct(self, row: np.ndarray) -> CommandResult:
        """Track a raw setpoint row in Offboard (no stream needed)."""
        self._offboard.enter(row)
        self.switch_mode(FlightMode.OFFBOARD)
        return CommandResult.ok()

    def change_speed(self, speed_mps: float) -> CommandResult:
        """Set the horizontal speed of autonomous moves (DO_CHANGE_SPEED)."""
        if not (math.isfinite(speed_mps) and speed_mps > 0.0):
            return self.refuse(Refusal.DENIED, f"Speed change denied: bad speed {speed_mps!r}")
        self._guidance.speed_xy_mps = min(speed_mps, self._st.params["MPC_XY_VEL_MAX"])
        return CommandResult.ok()

    def set_home(self, home_ned_m: Sequence[float] | None) -> CommandResult:
        """Move home (None: to the current position, on the ground plane)."""
        if home_ned_m is None:
            pos, _ = self._guidance.est_pos_vel()
            home = np.array([pos[0], pos[1], self._st.ground_d_m])
        else:
            home = np.array(home_ned_m, dtype=float)
        if not np.all(np.isfinite(home)):
            return self.refuse(Refusal.DENIED, "Set home denied: position not finite")
        self._st.home_ned_m = home
        self._st.home_manual = home_ned_m is not None
        self.notice("Home position set")
        return CommandResult.ok()

    # ----------------------------------------------------------------------- failsafes
    def offboard_lost(self) -> None:
        """The offboard stream died: carry out COM_OBL_RC_ACT."""
        act = int(self._st.params["COM_OBL_RC_ACT"])
        self._offboard.drop()
        self.apply_failsafe(offboard_loss(act, self._st.landed))

    def apply_failsafe(self, d: Decision) -> None:
        """Carry out a failsafe decision: post its notices, then (weighed against the action
        in progress unless forced) its action."""
        st = self._st
        for notice in d.notices:
            st.outbox.post(notice)
        action = d.action
        if action <= Action.WARN:
            return
        if d.forced:
            self._carry_out(action, d.disarm_text)
            return
        fs = self._failsafe
        action, notice = fs.arbitrate(action, d.cause, st.mode is FlightMode.LAND)
        st.outbox.post(notice)
        if action is Action.NONE:
            return
        self._carry_out(action, d.disarm_text)
        fs.engaged(action, st.mode if st.armed else None)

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
        elif action is Action.DISARM and self._st.armed:
            self._disarm(disarm_text)
