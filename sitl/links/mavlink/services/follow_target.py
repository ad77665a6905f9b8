"""FOLLOW_TARGET (MAVSDK's follow_me, a ground station's own position) into the target of the
Follow Target mode: lat/lon (degE7) and altitude AMSL to NED about the vehicle's origin, the
velocity when est_capabilities says it carries one (bit 1), else the vehicle estimates it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl.engine import limits
from sitl.sensors.geo import geodetic_to_ned

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

CAP_POS = 1
CAP_VEL = 2


class FollowTargetService:
    """Target positions over one link."""

    name = "follow_target"
    messages = (mav.MAVLINK_MSG_ID_FOLLOW_TARGET,)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Decode and hand the target to the port; a target that cannot be used is refused
        and told once."""
        lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, float(msg.alt)
        c = self.link.ctx
        why = None
        if not msg.est_capabilities & CAP_POS:
            why = "no position"
        elif not (abs(lat) <= 90.0 and abs(lon) <= 180.0 and math.isfinite(alt)):
            why = "bad coordinates"
        if why is None:
            pos = np.array(geodetic_to_ned(lat, lon, alt, c.home_lat_deg, c.home_lon_deg,
                                           c.home_alt_m))
            why = limits.position_problem(*pos.tolist())
        if why is not None:
            self.link.refused()
            self.port.offboard_ignored(f"FOLLOW_TARGET ignored: {why}")
            return
        vel = None
        if msg.est_capabilities & CAP_VEL:
            v = np.array(msg.vel, dtype=float)
            vel = v if np.all(np.isfinite(v)) else None
        self.port.follow_target(pos, vel)
