"""Region of interest: MAV_CMD_DO_SET_ROI_LOCATION, DO_SET_ROI_NONE and DO_SET_ROI (its
MAV_ROI_LOCATION and MAV_ROI_NONE modes) as commands; in Mission and Hold the vehicle then
yaws to face the point (the autopilot's guidance).  The same items in a mission are the
mission executor's."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import commands as cmds
from sitl.autopilot.modes import CommandResult, Refusal
from sitl.links.mavlink.services.base import CommandArgs, as_int, run
from sitl.sensors.geo import geodetic_to_ned

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink


class RoiService:
    """Region-of-interest commands of one link."""

    name = "roi"
    messages: tuple[int, ...] = ()

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self.commands = {
            mav.MAV_CMD_DO_SET_ROI_LOCATION: self._location,
            mav.MAV_CMD_DO_SET_ROI_NONE: lambda args: run(self.port, cmds.SetRoi()),
            mav.MAV_CMD_DO_SET_ROI: self._set_roi,
        }

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Only commands (through the command service)."""

    def _location(self, args: CommandArgs) -> int:
        """Latitude and longitude (params 5, 6 or x, y); the altitude does not steer yaw."""
        lat, lon = args.lat_deg, args.lon_deg
        if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)
                                              and abs(lat) <= 90 and abs(lon) <= 180):
            return run(self.port, CommandResult.refuse(
                Refusal.DENIED, "ROI denied: bad or missing coordinates"))
        c = self.link.ctx
        n, e, _ = geodetic_to_ned(lat, lon, c.home_alt_m, c.home_lat_deg, c.home_lon_deg,
                                  c.home_alt_m)
        return run(self.port, cmds.SetRoi(float(n), float(e)))

    def _set_roi(self, args: CommandArgs) -> int:
        """The older DO_SET_ROI: param1 MAV_ROI mode (location or none; others refused)."""
        mode = as_int(args.p[0])
        if mode == mav.MAV_ROI_LOCATION:
            return self._location(args)
        if mode == mav.MAV_ROI_NONE:
            return run(self.port, cmds.SetRoi())
        return run(self.port, CommandResult.refuse(
            Refusal.UNSUPPORTED, f"ROI mode {mode} not supported (location or none)"))
