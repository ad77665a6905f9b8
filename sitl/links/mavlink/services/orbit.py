"""Orbit: MAV_CMD_DO_ORBIT decoded into an Orbit command for the port, and
ORBIT_EXECUTION_STATUS at 5 Hz of sim time while the vehicle orbits (PX4's rate).

DO_ORBIT: param1 radius (m, sign: + clockwise; NaN: keep), param2 tangential speed (m/s; NaN:
keep), param3 ORBIT_YAW_BEHAVIOUR (NaN: MC_ORBIT_YAW_MOD), param5/6 centre latitude/longitude
(NaN / INT32_MAX: the current centre, or the vehicle's position), param7 altitude AMSL (PX4 ignores
the frame; NaN: the current one).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import commands as cmds
from sitl.autopilot.modes import CommandResult, FlightMode, Notice, Refusal
from sitl.autopilot.nav.orbit import OrbitStatus
from sitl.autopilot.notices import Event
from sitl.engine import limits
from sitl.links.mavlink.services.base import CommandArgs, SnapshotFn, as_int, nan_to_none, run
from sitl.sensors.geo import geodetic_to_ned, ned_to_geodetic

if TYPE_CHECKING:
    from sitl.engine.snapshot import VehicleSnapshot
    from sitl.links.mavlink.link import MavlinkLink

STATUS_PERIOD_US = 200_000     # ORBIT_EXECUTION_STATUS at 5 Hz
_YAW_BEHAVIOURS = range(5)


class OrbitService:
    """DO_ORBIT in, ORBIT_EXECUTION_STATUS out, over one link."""

    name = "orbit"
    messages: tuple[int, ...] = ()

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self.commands = {mav.MAV_CMD_DO_ORBIT: self._orbit}
        self._next_us = 0
        self._streaming = False

    def handle(self, msg: mav.MAVLink_message) -> None:
        """(no messages: the command comes through the command service)"""

    def orbit_command(self, args: CommandArgs) -> cmds.Orbit | CommandResult:
        """The typed command of a DO_ORBIT, or why it is refused."""
        p = args.p
        for v in p[:3] + [args.z]:
            if math.isinf(v):
                return CommandResult.refuse(Refusal.DENIED, "Orbit denied: infinite parameter")
        yaw = nan_to_none(p[2])
        if yaw is not None and as_int(yaw) not in _YAW_BEHAVIOURS:
            return CommandResult.refuse(Refusal.DENIED, f"Orbit denied: yaw behaviour {yaw:g}")
        radius = nan_to_none(p[0])
        if radius == 0.0:
            radius = None     # no direction: keep the radius
        n = e = d = None
        c = self.link.ctx
        if args.lat_deg is not None and args.lon_deg is not None:
            lat, lon = args.lat_deg, args.lon_deg
            if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
                return CommandResult.refuse(Refusal.DENIED, "Orbit denied: bad coordinates")
            n, e, _ = geodetic_to_ned(lat, lon, c.home_alt_m, c.home_lat_deg, c.home_lon_deg,
                                      c.home_alt_m)
        if args.z == args.z:   # AMSL whatever the frame, as PX4 reads it (MAVSDK sends
            d = c.home_alt_m - args.z   # AMSL in a COMMAND_INT of the default frame)
        problem = limits.position_problem(*(math.nan if v is None else v for v in (n, e, d)))
        if problem is not None:
            return CommandResult.refuse(Refusal.DENIED, f"Orbit denied: centre {problem}")
        speed = nan_to_none(p[1])
        return cmds.Orbit(n, e, d, radius, None if speed is None else abs(speed),
                          None if yaw is None else as_int(yaw))

    def _orbit(self, args: CommandArgs) -> int:
        return run(self.port, self.orbit_command(args))

    def on_events(self, events: list[Event], snapshot: SnapshotFn) -> None:
        """Start (or stop) the status stream when the mode changes to (or from) Orbit."""
        if not any(isinstance(ev, Notice) and ev.text.startswith("Mode: ") for ev in events):
            return
        orbiting = self.port.mode is FlightMode.ORBIT
        if orbiting != self._streaming:
            self._streaming = orbiting
            self._next_us = 0
            self.link.ticking(self._tick, orbiting)

    def _tick(self, t_us: int, snapshot: SnapshotFn) -> None:
        if t_us < self._next_us:
            return
        self._next_us = t_us + STATUS_PERIOD_US
        status = self.port.orbit_status()
        if status is not None:
            self.link.send(self.status_message(status, snapshot()))

    def status_message(self, status: OrbitStatus, snap: "VehicleSnapshot"
                       ) -> mav.MAVLink_message:
        """ORBIT_EXECUTION_STATUS: signed radius, centre (MAV_FRAME_GLOBAL, AMSL)."""
        c = self.link.ctx
        lat, lon, alt = ned_to_geodetic(status.centre_n_m, status.centre_e_m,
                                        status.centre_d_m, c.home_lat_deg, c.home_lon_deg,
                                        c.home_alt_m)
        return mav.MAVLink_orbit_execution_status_message(
            snap.t_us, status.radius_m, mav.MAV_FRAME_GLOBAL, int(round(lat * 1e7)),
            int(round(lon * 1e7)), alt)
