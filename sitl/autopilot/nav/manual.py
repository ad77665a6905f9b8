"""The modes flown with sticks (sitl.autopilot.manual): Position (POSCTL), Altitude (ALTCTL),
Stabilized and Acro, with PX4's stick mapping.

- Position: the pitch/roll sticks (deadzone MPC_HOLD_DZ, expo MPC_XY_MAN_EXPO) ask for a
  horizontal velocity up to MPC_VEL_MANUAL in the heading frame, reached at MPC_ACC_HOR_MAX;
  centred sticks brake and lock the position.  Without any manual control stream the mode holds
  position, as before a stick was ever seen.
- Altitude: the sticks ask for a horizontal acceleration of tan(MPC_MAN_TILT_MAX) g at full
  deflection (PX4's FlightTaskManualAltitude): nothing holds the position.
- Both: the throttle asks for a climb (MPC_Z_VEL_MAX_UP) or descent (MPC_Z_VEL_MAX_DN) with
  MPC_Z_MAN_EXPO, centred it locks the altitude; the yaw stick turns at up to MPC_MAN_Y_MAX.
- Stabilized: the sticks are the tilt (MPC_MAN_TILT_MAX), the yaw stick the yaw rate, the
  throttle the collective thrust through PX4's curve (MPC_MANTHR_MIN, hover, MPC_THR_MAX).
- Acro: the sticks are body rates (MC_ACRO_*_MAX with MC_ACRO_EXPO / SUPEXPO), the throttle the
  thrust from 0 to 1.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.manual import CENTRED, THROTTLE_LOW, Sticks, expo_deadzone, superexpo
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.nav.base import NavContext, NavMode
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.setpoint import (
    SP_ACC, SP_KIND, SP_POS, SP_Q, SP_RATES, SP_THRUST, SP_VEL, SP_YAW, SP_YAWRATE,
    SetpointKind,
)
from sitl.physics.rotation import euler_to_quat
from sitl.physics.state import POS, VEL, YAW

_G = 9.80665
_TAKEOFF_CLIMB_MPS = 0.3    # a climb request this fast leaves the ground (PX4's takeoff check)


class StickMode(NavMode):
    """What the stick modes share: the live sticks and the yaw setpoint."""

    needs_manual = True    # a switch into the mode needs a live manual control stream

    def __init__(self, ctx: NavContext, mode: FlightMode) -> None:
        super().__init__(ctx, mode)
        self._yaw_rad: float | None = None

    def denied(self) -> str | None:
        """Without manual control input the stick modes cannot start."""
        if self.needs_manual and not self.ctx.state.manual.alive:
            return f"Mode {self.mode.value} denied: no manual control input"
        return None

    def enter(self) -> None:
        """Start from the vehicle's state at the next tick."""
        self._yaw_rad = None

    def idle_on_ground(self, s: Sticks, sp: np.ndarray) -> bool:
        """Landed with the throttle low: rotors at idle (an IDLE setpoint), as PX4 keeps a
        landed vehicle in a stick mode; True when so."""
        if self.ctx.state.land_detector.landed and s.throttle <= THROTTLE_LOW:
            sp[SP_KIND] = SetpointKind.IDLE
            return True
        return False

    def sticks(self) -> Sticks:
        """The sticks now (centred once the stream is lost)."""
        man = self.ctx.state.manual
        return man.sticks if man.alive else CENTRED

    def turn(self, dt_s: float, yaw_stick: float) -> float:
        """Integrate the yaw stick into the heading setpoint; returns the yaw rate (rad/s)."""
        est = self.ctx.state.est
        if self._yaw_rad is None:
            self._yaw_rad = float(est[YAW]) if est is not None else 0.0
        rate = yaw_stick * math.radians(self.ctx.state.params["MPC_MAN_Y_MAX"])
        self._yaw_rad = math.remainder(self._yaw_rad + rate * dt_s, 2.0 * math.pi)
        return rate


class PositionMode(StickMode):
    """POSCTL: velocity from the sticks, position and altitude locked when they are centred."""

    needs_manual = False   # (without sticks it holds position)

    def __init__(self, ctx: NavContext, mode: FlightMode) -> None:
        super().__init__(ctx, mode)
        self._vel_xy = (0.0, 0.0)
        self._lock_xy: tuple[float, float] | None = None
        self._lock_d: float | None = None
        self._flying_sticks = False

    def enter(self) -> None:
        """Start from the vehicle's state at the next tick."""
        super().enter()
        self._flying_sticks = False

    def exit(self) -> None:
        """The next entry starts afresh."""
        self._flying_sticks = False

    def _start(self) -> None:
        est = self.ctx.state.est
        assert est is not None
        v = est[VEL]
        self._vel_xy = (float(v[0]), float(v[1]))
        self._lock_xy = None
        self._lock_d = None
        self._yaw_rad = float(est[YAW])
        self._flying_sticks = True

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """Stick flight once a manual control stream has been seen; else hold."""
        st = self.ctx.state
        if not st.manual.seen or st.est is None:
            self.ctx.guidance.track(dt_s, height_m, sp)
            return
        if not self._flying_sticks:
            self._start()
        s = self.sticks()
        p = st.params
        vd = self._vertical(s, p)
        if st.land_detector.landed and not vd < -_TAKEOFF_CLIMB_MPS:
            sp[SP_KIND] = SetpointKind.IDLE
            self._start()
            return
        est = st.est
        pos = est[POS]
        yaw_rate = self.turn(dt_s, expo_deadzone(s.yaw, p["MPC_YAW_EXPO"], p["MPC_HOLD_DZ"]))
        sp[SP_KIND] = SetpointKind.TRAJECTORY
        self._horizontal(dt_s, s, sp)
        if vd != 0.0:
            self._lock_d = None
            sp[SP_VEL.start + 2] = vd
        else:
            if self._lock_d is None:
                vz = float(est[VEL][2])
                acc = p["MPC_ACC_DOWN_MAX"] if vz > 0 else p["MPC_ACC_UP_MAX"]
                self._lock_d = float(pos[2]) + vz * abs(vz) / (2.0 * acc)
            sp[SP_POS.start + 2] = self._lock_d
        sp[SP_YAW] = self._yaw_rad
        sp[SP_YAWRATE] = yaw_rate
        # keep the shared line at the vehicle: a mode entered next starts from here
        self.ctx.guidance.hold_at(est)

    def _vertical(self, s: Sticks, p: Parameters) -> float:
        """The climb (-) / descent (+) rate the throttle asks for (0: hold the altitude)."""
        z = expo_deadzone(-s.throttle, p["MPC_Z_MAN_EXPO"], p["MPC_HOLD_DZ"])
        return z * (p["MPC_Z_VEL_MAX_DN"] if z > 0 else p["MPC_Z_VEL_MAX_UP"])

    def _horizontal(self, dt_s: float, s: Sticks, sp: np.ndarray) -> None:
        """Velocity from the sticks, slewed at MPC_ACC_HOR_MAX; braked and locked at centre."""
        st = self.ctx.state
        p = st.params
        e, dz = p["MPC_XY_MAN_EXPO"], p["MPC_HOLD_DZ"]
        fwd, right = expo_deadzone(s.pitch, e, dz), expo_deadzone(s.roll, e, dz)
        norm = math.hypot(fwd, right)
        if norm > 1.0:
            fwd, right = fwd / norm, right / norm
        est = st.est
        assert est is not None
        yaw = float(est[YAW])
        c, sn = math.cos(yaw), math.sin(yaw)
        v_max = min(p["MPC_VEL_MANUAL"], p["MPC_XY_VEL_MAX"])
        want = ((c * fwd - sn * right) * v_max, (sn * fwd + c * right) * v_max)
        vn, ve = self._vel_xy
        dn, de = want[0] - vn, want[1] - ve
        step = p["MPC_ACC_HOR_MAX"] * dt_s
        dist = math.hypot(dn, de)
        if dist > step:
            dn, de = dn * step / dist, de * step / dist
        self._vel_xy = (vn + dn, ve + de)
        if norm > 0.0:
            self._lock_xy = None
        elif self._lock_xy is None and math.hypot(*self._vel_xy) < 1e-6:
            self._lock_xy = (float(est[POS][0]), float(est[POS][1]))
        if self._lock_xy is not None:
            sp[SP_POS.start], sp[SP_POS.start + 1] = self._lock_xy
            sp[SP_VEL.start] = sp[SP_VEL.start + 1] = 0.0
            return
        sp[SP_VEL.start], sp[SP_VEL.start + 1] = self._vel_xy
        if dt_s > 0.0:
            sp[SP_ACC.start], sp[SP_ACC.start + 1] = dn / dt_s, de / dt_s


class AltitudeMode(PositionMode):
    """ALTCTL: the sticks tilt the vehicle (an acceleration), the throttle holds or changes the
    altitude."""

    needs_manual = True
    needs_position = False

    def _horizontal(self, dt_s: float, s: Sticks, sp: np.ndarray) -> None:
        st = self.ctx.state
        est = st.est
        assert est is not None
        fwd, right = s.pitch, s.roll
        norm = math.hypot(fwd, right)
        if norm > 1.0:
            fwd, right = fwd / norm, right / norm
        yaw = float(est[YAW])
        c, sn = math.cos(yaw), math.sin(yaw)
        a = math.tan(math.radians(st.params["MPC_MAN_TILT_MAX"])) * _G
        sp[SP_ACC.start] = (c * fwd - sn * right) * a
        sp[SP_ACC.start + 1] = (sn * fwd + c * right) * a


class StabilizedMode(StickMode):
    """STABILIZED: tilt from the sticks, yaw rate from the yaw stick, thrust from the throttle."""

    needs_position = False

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """An attitude setpoint with collective thrust (idle on the ground at low throttle)."""
        st = self.ctx.state
        s = self.sticks()
        p = st.params
        if self.idle_on_ground(s, sp):
            self._yaw_rad = None
            return
        tilt_max = math.radians(p["MPC_MAN_TILT_MAX"])
        roll, pitch = s.roll * tilt_max, -s.pitch * tilt_max
        tilt = math.hypot(roll, pitch)
        if tilt > tilt_max:
            roll, pitch = roll * tilt_max / tilt, pitch * tilt_max / tilt
        rate = self.turn(dt_s, s.yaw)
        assert self._yaw_rad is not None
        sp[SP_KIND] = SetpointKind.ATTITUDE
        sp[SP_Q] = euler_to_quat(roll, pitch, self._yaw_rad)
        sp[SP_YAWRATE] = rate
        sp[SP_THRUST] = self._throttle_curve(s.throttle)

    def _throttle_curve(self, throttle: float) -> float:
        """PX4's: lowest stick MPC_MANTHR_MIN, centre the hover thrust, top MPC_THR_MAX."""
        p = self.ctx.state.params
        hover = self.ctx.state.hover_thrust
        if throttle < 0.0:
            lo = p["MPC_MANTHR_MIN"]
            return hover + (hover - lo) * throttle
        return hover + (p["MPC_THR_MAX"] - hover) * throttle


class AcroMode(StickMode):
    """ACRO: body rates from the sticks, thrust 0..1 from the throttle."""

    needs_position = False

    def update(self, dt_s: float, height_m: float, sp: np.ndarray) -> None:
        """A body-rate setpoint with collective thrust (idle on the ground at low throttle)."""
        st = self.ctx.state
        s = self.sticks()
        p = st.params
        if self.idle_on_ground(s, sp):
            return
        e, g = p["MC_ACRO_EXPO"], p["MC_ACRO_SUPEXPO"]
        sp[SP_KIND] = SetpointKind.RATES
        sp[SP_RATES] = (superexpo(s.roll, e, g) * math.radians(p["MC_ACRO_R_MAX"]),
                        superexpo(-s.pitch, e, g) * math.radians(p["MC_ACRO_P_MAX"]),
                        superexpo(s.yaw, p["MC_ACRO_EXPO_Y"], p["MC_ACRO_SUPEXPOY"])
                        * math.radians(p["MC_ACRO_Y_MAX"]))
        sp[SP_THRUST] = 0.5 * (s.throttle + 1.0)
