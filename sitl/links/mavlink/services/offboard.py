"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT and SET_ATTITUDE_TARGET
decoded into setpoint rows for ``port.offboard`` (which clamps them and watches the stream on
this client's clock); a message that cannot be used is refused and told once per reason.

SET_POSITION_TARGET_LOCAL_NED (frames LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED: velocity and
acceleration rotated by yaw, position offsets too), SET_POSITION_TARGET_GLOBAL_INT (GLOBAL_INT
is AMSL; RELATIVE_ALT_INT and TERRAIN_ALT_INT are above home, the ground being flat), and
SET_ATTITUDE_TARGET (attitude or body rates with collective thrust 0..1).  Ignored fields
(type_mask bits) become NaN: "not controlled".
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.setpoint import (
    SP_ACC, SP_DIM, SP_KIND, SP_POS, SP_Q, SP_RATES, SP_THRUST, SP_VEL, SP_YAW, SP_YAWRATE,
    SetpointKind,
)
from sitl.engine.snapshot import VehicleSnapshot
from sitl.physics.state import POS, YAW
from sitl.sensors.geo import geodetic_to_ned

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

IGNORE_POS = 0b111
IGNORE_VEL = 0b111000
IGNORE_ACC = 0b111000000
FORCE = 512
IGNORE_YAW = 1024
IGNORE_YAW_RATE = 2048
ATT_IGNORE_RATES = 0b111
ATT_IGNORE_THRUST = 64
ATT_IGNORE_ATTITUDE = 128


def _vec(values: tuple[float, float, float], mask: int, first_bit: int) -> list[float]:
    return [math.nan if mask & (first_bit << k) else float(v) for k, v in enumerate(values)]


def _rotate_yaw(v: list[float], yaw: float) -> list[float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]


def _row(pos: list[float], vel: list[float], acc: list[float], yaw: float,
         yaw_rate: float) -> np.ndarray | str:
    row = np.full(SP_DIM, np.nan)
    if all(math.isnan(v) for v in pos + vel + acc):
        return "no position, velocity or acceleration set"
    for v in pos + vel + acc + [yaw, yaw_rate]:
        if math.isinf(v):
            return "infinite value"
    row[SP_KIND] = SetpointKind.TRAJECTORY
    row[SP_POS] = pos
    row[SP_VEL] = vel
    row[SP_ACC] = acc
    row[SP_YAW] = yaw
    row[SP_YAWRATE] = yaw_rate
    return row


def decode_local(msg: mav.MAVLink_message, snap: VehicleSnapshot) -> np.ndarray | str:
    """A setpoint row, or why the message cannot be used."""
    mask = msg.type_mask
    if mask & FORCE:
        return "force setpoints are not supported"
    pos = _vec((msg.x, msg.y, msg.z), mask, 1)
    vel = _vec((msg.vx, msg.vy, msg.vz), mask, 8)
    acc = _vec((msg.afx, msg.afy, msg.afz), mask, 64)
    yaw = math.nan if mask & IGNORE_YAW else float(msg.yaw)
    yaw_rate = math.nan if mask & IGNORE_YAW_RATE else float(msg.yaw_rate)
    frame = msg.coordinate_frame
    here = snap.estimate[POS]
    if frame == mav.MAV_FRAME_LOCAL_NED:
        pass
    elif frame == mav.MAV_FRAME_LOCAL_OFFSET_NED:
        pos = [p + h for p, h in zip(pos, here)]
    elif frame == mav.MAV_FRAME_BODY_NED:
        heading = float(snap.estimate[YAW])
        pos = [p + h for p, h in zip(_rotate_yaw(pos, heading), here)]
        vel = _rotate_yaw(vel, heading)
        acc = _rotate_yaw(acc, heading)
    else:
        return f"coordinate frame {frame} is not supported (use LOCAL_NED or BODY_NED)"
    return _row(pos, vel, acc, yaw, yaw_rate)


def decode_global(msg: mav.MAVLink_message, snap: VehicleSnapshot, origin: tuple[float, float, float]
                  ) -> np.ndarray | str:
    """A setpoint row (NED about origin: lat deg, lon deg, alt m AMSL), or why not."""
    mask = msg.type_mask
    if mask & FORCE:
        return "force setpoints are not supported"
    frame = msg.coordinate_frame
    if frame not in (mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                     mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT):
        return f"coordinate frame {frame} is not supported (use GLOBAL_INT or GLOBAL_RELATIVE_ALT_INT)"
    lat0, lon0, alt0 = origin
    pos = [math.nan] * 3
    if not mask & 0b11:
        lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
            return "latitude/longitude out of range"
        pos[0], pos[1], _ = geodetic_to_ned(lat, lon, alt0, lat0, lon0, alt0)
    if not mask & 0b100:
        alt = float(msg.alt)
        amsl = alt if frame == mav.MAV_FRAME_GLOBAL_INT else alt + snap.home_alt_m
        pos[2] = alt0 - amsl
    vel = _vec((msg.vx, msg.vy, msg.vz), mask, 8)
    acc = _vec((msg.afx, msg.afy, msg.afz), mask, 64)
    yaw = math.nan if mask & IGNORE_YAW else float(msg.yaw)
    yaw_rate = math.nan if mask & IGNORE_YAW_RATE else float(msg.yaw_rate)
    return _row(pos, vel, acc, yaw, yaw_rate)


def decode_attitude(msg: mav.MAVLink_message) -> np.ndarray | str:
    """An attitude or body-rate setpoint row with collective thrust, or why not."""
    mask = msg.type_mask
    row = np.full(SP_DIM, np.nan)
    thrust = float(msg.thrust)
    if mask & ATT_IGNORE_THRUST or not math.isfinite(thrust):
        return "collective thrust missing"
    row[SP_THRUST] = thrust   # the link's guard clamps it to 0..1 (and says so)
    rates = [float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate)]
    if not mask & ATT_IGNORE_ATTITUDE:
        q = np.array(msg.q, dtype=float)
        n = math.sqrt(float(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]))
        if not math.isfinite(n) or n < 1e-6:
            return "attitude quaternion not valid"
        row[SP_KIND] = SetpointKind.ATTITUDE
        row[SP_Q] = q / n
        if not mask & 0b100 and math.isfinite(rates[2]):
            row[SP_YAWRATE] = rates[2]
        return row
    if mask & 0b011:
        return "body rate setpoints need roll and pitch rates"
    if not all(math.isfinite(r) for r in rates):
        return "body rates not finite"
    row[SP_KIND] = SetpointKind.RATES
    row[SP_RATES] = [r if not mask & (1 << k) else 0.0 for k, r in enumerate(rates)]
    return row


class OffboardService:
    """Offboard setpoints over one link (the link is the stream's source)."""

    name = "offboard"
    messages = (mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
                mav.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Decode a setpoint and hand it to the port (counting clamps), or refuse it."""
        link = self.link
        snap = self.port.snapshot()   # now: body offsets are from where it is
        mid = msg.get_msgId()
        if mid == mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
            row = decode_local(msg, snap)
        elif mid == mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT:
            c = link.ctx
            row = decode_global(msg, snap, (c.home_lat_deg, c.home_lon_deg, c.home_alt_m))
        else:
            row = decode_attitude(msg)
        if isinstance(row, str):
            link.refused()
            self.port.offboard_ignored(f"Offboard {msg.get_type()} ignored: {row}")
            return
        if self.port.offboard(row, link.name):   # something was clamped
            link.stats["sp_clamped"] += 1
            link.ctx.sp_clamped += 1
