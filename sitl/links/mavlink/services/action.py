"""Vehicle actions: arm/disarm, modes (SET_MODE, MAV_CMD_DO_SET_MODE), takeoff, land, return,
reposition, speed, home, reboot, failure injection and flight termination, each decoded from
its command's parameters into a typed command for the port (or refused, saying why).

Positions arrive geodetic (degrees, altitude AMSL or above home by frame) and go to the port
as NED metres about the vehicle's origin.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import commands as cmds
from sitl.autopilot.modes import CommandResult, Refusal
from sitl.engine import limits
from sitl.links.mavlink import px4
from sitl.links.mavlink.services.base import CommandArgs, as_int, run
from sitl.sensors.geo import geodetic_to_ned

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

FORCE_MAGIC = 21196.0        # ARM_DISARM param2: arm/disarm even if checks fail


def mode_command(base: float, main: int, sub: int) -> cmds.Command | CommandResult:
    """A mode change from a base mode and PX4's custom main/sub mode, or why not."""
    if not as_int(base, 0) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return CommandResult.refuse(Refusal.UNSUPPORTED, "Set mode denied: only PX4 custom modes")
    mode = px4.mode_from_px4(main, sub)
    if isinstance(mode, str):
        return CommandResult.refuse(Refusal.TEMPORARILY_REJECTED, mode)
    return cmds.SetMode(mode)


def _valid_lat_lon(lat: float, lon: float) -> bool:
    return math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180


class ActionService:
    """The vehicle's actions over one link."""

    name = "action"
    messages = (mav.MAVLINK_MSG_ID_SET_MODE,)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self.commands = {
            mav.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mav.MAV_CMD_DO_SET_MODE: self._set_mode,
            mav.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mav.MAV_CMD_NAV_LAND: lambda args: run(self.port, cmds.Land()),
            mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda args: run(self.port, cmds.ReturnToLaunch()),
            mav.MAV_CMD_DO_REPOSITION: self._reposition,
            mav.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            mav.MAV_CMD_DO_SET_HOME: self._set_home,
            mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot_shutdown,
            mav.MAV_CMD_INJECT_FAILURE: self._inject_failure,
            mav.MAV_CMD_DO_FLIGHTTERMINATION: self._terminate,
        }

    def handle(self, msg: mav.MAVLink_message) -> None:
        """SET_MODE (no ACK: the HEARTBEAT tells the mode)."""
        main, sub = (msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF
        run(self.port, mode_command(float(msg.base_mode), main, sub))

    def _arm_disarm(self, args: CommandArgs) -> int:
        p = args.p
        force = abs(p[1] - FORCE_MAGIC) < 0.5 if math.isfinite(p[1]) else False
        return run(self.port, cmds.Arm(force) if p[0] == p[0] and p[0] > 0.5
                   else cmds.Disarm(force))

    def _set_mode(self, args: CommandArgs) -> int:
        p = args.p
        return run(self.port, mode_command(p[0] if p[0] == p[0] else 0.0, as_int(p[1]),
                                           as_int(p[2], 0)))

    def _takeoff(self, args: CommandArgs) -> int:
        """param7 / z: altitude AMSL (NaN: the vehicle's takeoff altitude)."""
        z, snap = args.z, self.port.snapshot()
        alt = None
        if z == z and snap is not None:
            alt = float(z) - snap.home_alt_m
            if not math.isfinite(alt) or alt <= 0.0:
                return run(self.port, CommandResult.refuse(
                    Refusal.DENIED, f"Takeoff denied: altitude {z:g} m AMSL is not above home"))
            if alt > limits.MAX_ALTITUDE_M:
                return run(self.port, CommandResult.refuse(
                    Refusal.DENIED, f"Takeoff denied: {alt:.3g} m above home is too high"))
        return run(self.port, cmds.Takeoff(alt))

    def _reposition(self, args: CommandArgs) -> int:
        if not as_int(args.p[1], 0) & 1:
            return mav.MAV_RESULT_UNSUPPORTED  # PX4: needs MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        return run(self.port, self._reposition_command(args, self.port.params["MPC_XY_VEL_MAX"]))

    def _reposition_command(self, args: CommandArgs, speed_max_mps: float = math.inf
                            ) -> cmds.Command | CommandResult:
        p, lat, lon, z, frame = args.p, args.lat_deg, args.lon_deg, args.z, args.frame
        n = e = d = None
        if lat is not None and lon is not None:
            if not _valid_lat_lon(lat, lon):
                return CommandResult.refuse(Refusal.DENIED, "Reposition denied: bad coordinates")
            n, e, dd = self._to_ned(lat, lon, z, frame)
            d = None if dd != dd else dd
        elif z == z:
            _, _, dd = self._to_ned(self.link.ctx.home_lat_deg, self.link.ctx.home_lon_deg, z,
                                    frame)
            d = dd
        problem = limits.position_problem(*(math.nan if v is None else v for v in (n, e, d)))
        if problem is not None:
            return CommandResult.refuse(Refusal.DENIED, f"Reposition denied: target {problem}")
        speed = p[0] if p[0] == p[0] and p[0] > 0 else None
        if speed is not None:
            speed = min(speed, speed_max_mps)   # a silly speed is clamped, as PX4 does
        yaw = p[3] if math.isfinite(p[3]) else None
        return cmds.Reposition(n, e, d, speed, yaw)

    def _change_speed(self, args: CommandArgs) -> int:
        p = args.p
        if not (p[1] == p[1] and p[1] > 0):
            return mav.MAV_RESULT_ACCEPTED  # -1 / NaN: no change
        return run(self.port, cmds.ChangeSpeed(float(p[1])))

    def _set_home(self, args: CommandArgs) -> int:
        """param1 > 0.5 (or no position): here; else the given position."""
        p, lat, lon = args.p, args.lat_deg, args.lon_deg
        if (p[0] == p[0] and p[0] > 0.5) or lat is None or lon is None:
            return run(self.port, cmds.SetHome())
        if not _valid_lat_lon(lat, lon):
            return run(self.port, CommandResult.refuse(Refusal.DENIED,
                                                       "Set home denied: bad coordinates"))
        n, e, d = self._to_ned(lat, lon, args.z, args.frame)
        problem = limits.position_problem(n, e, d)
        if problem is not None:
            return run(self.port, CommandResult.refuse(Refusal.DENIED,
                                                       f"Set home denied: {problem}"))
        return run(self.port, cmds.SetHome(n, e, d))

    def _reboot_shutdown(self, args: CommandArgs) -> int:
        """param1: 1 reboot the autopilot, 0 nothing, anything else (shutdown) refused."""
        what = args.p[0]
        if as_int(what) == 1:
            return run(self.port, cmds.Reboot())
        if as_int(what, 0) == 0:
            return mav.MAV_RESULT_ACCEPTED
        return run(self.port, CommandResult.refuse(
            Refusal.UNSUPPORTED, "Shutdown not supported: stop the simulator instead"))

    def _inject_failure(self, args: CommandArgs) -> int:
        """MAV_CMD_INJECT_FAILURE: param1 unit, param2 type, param3 instance (PX4's motor
        number for motors, translated to the vehicle file's numbering)."""
        p = args.p
        unit, ftype, inst = as_int(p[0]), as_int(p[1]), as_int(p[2], 0)
        order = self.link.ctx.motor_order
        if unit == mav.FAILURE_UNIT_SYSTEM_MOTOR and 1 <= inst <= len(order):
            inst = order[inst - 1] + 1
        return run(self.port, cmds.InjectFailure(unit, ftype, inst))

    def _terminate(self, args: CommandArgs) -> int:
        p = args.p
        if p[0] == p[0] and p[0] > 0.5:
            return run(self.port, cmds.Terminate())
        return mav.MAV_RESULT_ACCEPTED

    def _to_ned(self, lat: float, lon: float, alt: float, frame: int
                ) -> tuple[float, float, float]:
        """NED metres about the origin of a geodetic point (alt in `frame`; NaN: d NaN)."""
        c = self.link.ctx
        snap = self.port.snapshot()
        if alt != alt:
            alt_amsl = math.nan
        elif frame in (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            alt_amsl = alt + (snap.home_alt_m if snap else c.home_alt_m)
        else:
            alt_amsl = alt
        n, e, d = geodetic_to_ned(lat, lon, 0.0 if alt_amsl != alt_amsl else alt_amsl,
                                  c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
        return n, e, (math.nan if alt_amsl != alt_amsl else d)
