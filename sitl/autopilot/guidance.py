"""The setpoint the autonomous modes fly: a line to a target (sitl.autopilot.trajectory) and a
heading, within the speed and acceleration limits of the parameters, written each control tick
into the controller's setpoint row.  One Guidance per vehicle, shared by every navigator mode,
so that a new target starts from where the setpoint is now."""

from __future__ import annotations

import math
import struct

import numpy as np

from sitl.autopilot.modes import FlightMode
from sitl.autopilot.setpoint import (
    SP_ACC, SP_KIND, SP_POS, SP_VEL, SP_YAW, SP_YAWRATE, SetpointKind,
)
from sitl.autopilot.state import AutopilotState
from sitl.autopilot.trajectory import LineTrajectory, Limits, YawTrajectory
from sitl.physics.state import POS, VEL, YAW

# The per-tick path writes plain floats into the setpoint row.  A trajectory setpoint fills
# columns 0..11 (kind, pos, vel, acc, yaw, yaw rate): one struct.pack_into of the float64 row
# costs less than half of twelve numpy item assignments, and stores the same bits.
_KIND_IDLE = float(SetpointKind.IDLE)
_KIND_TRAJECTORY = float(SetpointKind.TRAJECTORY)
_SP_PD, _SP_VD, _SP_AD = SP_POS.start + 2, SP_VEL.start + 2, SP_ACC.start + 2
assert (SP_KIND, SP_POS.start, SP_VEL.start, SP_ACC.start, SP_YAW, SP_YAWRATE) == \
    (0, 1, 4, 7, 10, 11), "the trajectory setpoint columns moved: update _pack_trajectory"
_pack_trajectory = struct.Struct("@12d").pack_into
_F64 = np.dtype(np.float64)
_NAN = math.nan
_TAKEOFF = FlightMode.TAKEOFF   # (a module name: cheaper than the class attribute per tick)
# the modes whose heading a region of interest takes over (PX4's navigator: mission, loiter)
ROI_MODES = frozenset({FlightMode.MISSION, FlightMode.HOLD})

ARRIVED_RADIUS_M = 0.1  # a climb is complete once the vehicle is this close to its target


class Guidance:
    """The line and heading setpoints of one vehicle (None until a mode first sets them)."""

    def __init__(self, state: AutopilotState) -> None:
        self._st = state
        self._params = state.params
        self._land_detector = state.land_detector
        self.traj: LineTrajectory | None = None
        self.yaw: YawTrajectory | None = None
        self.speed_xy_mps: float | None = None   # horizontal speed (None: MPC_XY_CRUISE)
        self.roi_ne_m: tuple[float, float] | None = None   # region of interest (north, east)
        # per-tick values derived from the parameters, re-read when params.version moves
        self._limits_cache: tuple[int, bool, float | None, Limits] | None = None
        self._param_version = -1
        self._yaw_rate_max_radps = 0.0

    # ------------------------------------------------------------------------ setting up
    def est_pos_vel(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the estimated position and velocity (NED; home at rest before the first
        estimate)."""
        est = self._st.est
        if est is None:
            return self._st.home_ned_m.copy(), np.zeros(3)
        return est[POS].copy(), est[VEL].copy()

    def start_line(self, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray,
                   target_ned_m: np.ndarray) -> None:
        """A new line from pos/vel to target (the heading setpoint is kept)."""
        self.traj = LineTrajectory(pos_ned_m, vel_ned_mps)
        self.traj.set_target(target_ned_m)
        if self.yaw is None:
            est = self._st.est
            self.yaw = YawTrajectory(float(est[YAW]) if est is not None else 0.0)

    def start_line_here(self, target_ned_m: np.ndarray) -> None:
        """A new line to target from the current setpoint (from the estimate if none)."""
        pos, vel = self.est_pos_vel()
        traj = self.traj
        self.start_line(traj.pos_ned_m if traj else pos, traj.vel_ned_mps if traj else vel,
                        target_ned_m)

    def enter_hold(self) -> None:
        """Brake to the stopping point and hold there, keeping the heading."""
        pos, vel = self.est_pos_vel()
        p = self._params
        stop = pos.copy()
        stop[:2] += vel[:2] * np.hypot(*vel[:2]) / (2.0 * p["MPC_ACC_HOR"])
        acc_v = p["MPC_ACC_DOWN_MAX"] if vel[2] > 0 else p["MPC_ACC_UP_MAX"]
        stop[2] += vel[2] * abs(vel[2]) / (2.0 * acc_v)
        self.start_line(pos, vel, stop)
        est = self._st.est
        if est is not None:
            self.yaw = YawTrajectory(float(est[YAW]))

    def hold_at(self, est: np.ndarray) -> None:
        """Hold the estimated position and heading of est (an airborne start)."""
        self.traj = LineTrajectory(est[POS])
        self.yaw = YawTrajectory(float(est[YAW]))

    def limits(self) -> Limits:
        """The speed and acceleration limits now (takeoff climbs at MPC_TKO_SPEED)."""
        p = self._params
        takeoff = self._st.mode is _TAKEOFF
        speed_xy = self.speed_xy_mps
        c = self._limits_cache
        # the limits only change with the parameters, the mode (takeoff or not) and speed_xy
        if c is None or c[0] != p.version or c[1] is not takeoff or c[2] != speed_xy:
            up = p["MPC_TKO_SPEED"] if takeoff else p["MPC_Z_VEL_MAX_UP"]
            lim = Limits(speed_xy or p["MPC_XY_CRUISE"], up, p["MPC_Z_VEL_MAX_DN"],
                         p["MPC_ACC_HOR"], p["MPC_ACC_UP_MAX"], p["MPC_ACC_DOWN_MAX"])
            self._limits_cache = c = (p.version, takeoff, speed_xy, lim)
        return c[3]

    # ------------------------------------------------------------------------- each tick
    def track(self, dt_s: float, height_m: float, sp: np.ndarray,
              idle_on_ground: bool = True) -> bool:
        """Advance line and heading by dt_s and write them as a trajectory setpoint into sp;
        on the ground (unless idle_on_ground is False) write IDLE instead and return False.

        This is Hold's whole NavMode.update (height_m unused): the hover path, kept flat."""
        if idle_on_ground and self._land_detector.landed:
            sp[SP_KIND] = _KIND_IDLE
            return False
        traj, yaw = self.traj, self.yaw
        if traj is None or yaw is None:
            self.enter_hold()
            traj, yaw = self.traj, self.yaw
        assert traj is not None and yaw is not None
        if self._params.version != self._param_version:
            self._param_version = self._params.version
            self._yaw_rate_max_radps = math.radians(self._params["MPC_YAWRAUTO_MAX"])
        if not traj.at_rest:  # (at rest, update neither moves nor reads the limits)
            traj.update(dt_s, self.limits())
        if self.roi_ne_m is not None:
            self._face_roi(self.roi_ne_m, yaw)
        yaw.update(dt_s, self._yaw_rate_max_radps)
        (pn, pe, pd), (vn, ve, vd), (an, ae, ad) = traj.pos, traj.vel, traj.acc
        if sp.dtype is _F64 and sp.flags.c_contiguous:  # (the rows of Simulation.setpoints)
            _pack_trajectory(sp, 0, _KIND_TRAJECTORY, pn, pe, pd, vn, ve, vd, an, ae, ad,
                             yaw.yaw_rad, yaw.rate_radps)
        else:
            sp[:SP_YAWRATE + 1] = (_KIND_TRAJECTORY, pn, pe, pd, vn, ve, vd, an, ae, ad,
                                   yaw.yaw_rad, yaw.rate_radps)
        return True

    def holds_still(self, dt_s: float) -> bool:
        """Would the next track(dt_s) write the same setpoint and change nothing?  (The line
        at rest on its target, the heading at rest on its, no region of interest, the
        parameters as last read.)"""
        traj, yaw = self.traj, self.yaw
        return traj is not None and yaw is not None and traj.at_rest and \
            self.roi_ne_m is None and self._params.version == self._param_version and \
            yaw.at_rest(dt_s, self._yaw_rate_max_radps)

    def _face_roi(self, roi_ne_m: tuple[float, float], yaw: YawTrajectory) -> None:
        """Turn towards the region of interest (in the ROI modes, and further away than
        NAV_ACC_RAD, as PX4's heading update)."""
        est = self._st.est
        if est is None or self._st.mode not in ROI_MODES:
            return
        dn, de = roi_ne_m[0] - float(est[0]), roi_ne_m[1] - float(est[1])
        if math.hypot(dn, de) > self._params["NAV_ACC_RAD"]:
            yaw.set_target(math.atan2(de, dn))

    def descend(self, height_m: float, sp: np.ndarray) -> None:
        """Make the vertical part of the setpoint a descent at the landing speed for height_m
        above the ground (the horizontal part keeps the position)."""
        sp[_SP_PD] = _NAN
        sp[_SP_VD] = self.descent_speed(height_m)
        sp[_SP_AD] = _NAN

    def descent_speed(self, height_m: float) -> float:
        """MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below MPC_LAND_ALT2, a ramp
        between."""
        p = self._params
        fast, slow = p["MPC_Z_VEL_MAX_DN"], p["MPC_LAND_SPEED"]
        alt1, alt2 = p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"]
        if height_m <= alt2:
            return slow
        if height_m >= alt1 or alt1 <= alt2:
            return fast
        return slow + (fast - slow) * (height_m - alt2) / (alt1 - alt2)
