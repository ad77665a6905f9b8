"""The MAVLink microservices of a link, one module each, and their registry.

Every link has one of each, in this order (``MavlinkLink(..., services=SERVICES)``); the
order is also the order of what their hooks send within a tick.  A new service is one module
here and one line below: see ``base.Service`` for what it provides; one without hooks can be
``Deferred`` (imported on first use).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.links.mavlink.services.action import ActionService
from sitl.links.mavlink.services.base import CommandArgs, Reply, Service, ServiceFactory
from sitl.links.mavlink.services.commands import CommandService
from sitl.links.mavlink.services.heartbeat import HeartbeatService
from sitl.links.mavlink.services.missions import MissionService
from sitl.links.mavlink.services.offboard import OffboardService
from sitl.links.mavlink.services.orbit import OrbitService
from sitl.links.mavlink.services.params import ParamService
from sitl.links.mavlink.services.statustext import StatusTextService
from sitl.links.mavlink.services.streams import StreamService

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink


@dataclass(frozen=True)
class Deferred:
    """A service whose module is imported when a link first needs it (its first message or
    command): most runs never see a motor test or an FTP request, and a launch need not load
    them.  Its name, messages and command ids are declared here so that the link's tables are
    known without it (a test checks them against the service itself); such a service keeps
    no hooks."""

    module: str                        # under sitl.links.mavlink.services
    cls: str
    name: str
    messages: tuple[int, ...] = ()
    commands: tuple[int, ...] = ()

    @property
    def __name__(self) -> str:  # noqa: A003 - reads like the class it stands for
        return self.cls

    def __call__(self, link: "MavlinkLink") -> Service:
        """Import the module (once: Python keeps it) and build the service for link."""
        module = importlib.import_module(f"{_PACKAGE}.{self.module}")
        return getattr(module, self.cls)(link)


_PACKAGE = __name__

SERVICES: tuple[ServiceFactory, ...] = (
    HeartbeatService,     # HEARTBEAT in; out each sim second, with a 1 Hz wall floor
    StatusTextService,    # notices as STATUSTEXT (rate-limited), the counters report
    StreamService,        # telemetry at per-message rates; SET_MESSAGE_INTERVAL, REQUEST_MESSAGE
    CommandService,       # COMMAND_LONG / COMMAND_INT: decode, retry dedupe, ACK
    ActionService,        # arm, modes, takeoff, land, RTL, reposition, home, reboot, faults, ...
    ParamService,         # PARAM_*, MAV_CMD_PREFLIGHT_STORAGE
    MissionService,       # MISSION_* (mission, geofence, rally), mission start/current, events
    OffboardService,      # SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET -> port.offboard
    # TIMESYNC requests answered on sim time
    Deferred("timesync", "TimesyncService", "timesync", (mav.MAVLINK_MSG_ID_TIMESYNC,)),
    # PLAY_TUNE accepted (nothing to play)
    Deferred("tunes", "TuneService", "tunes", (mav.MAVLINK_MSG_ID_PLAY_TUNE,)),
    # DO_SET_ROI_LOCATION / _NONE / DO_SET_ROI -> face a point
    Deferred("roi", "RoiService", "roi", commands=(
        mav.MAV_CMD_DO_SET_ROI_LOCATION, mav.MAV_CMD_DO_SET_ROI_NONE, mav.MAV_CMD_DO_SET_ROI)),
    # DO_MOTOR_TEST / ACTUATOR_TEST while disarmed
    Deferred("actuators", "ActuatorTestService", "actuators",
             commands=(mav.MAV_CMD_DO_MOTOR_TEST, mav.MAV_CMD_ACTUATOR_TEST)),
    # LOG_REQUEST_LIST / _DATA / _END, LOG_ERASE: the vehicle's ULogs
    Deferred("logs", "LogService", "logs", (
        mav.MAVLINK_MSG_ID_LOG_REQUEST_LIST, mav.MAVLINK_MSG_ID_LOG_REQUEST_DATA,
        mav.MAVLINK_MSG_ID_LOG_REQUEST_END, mav.MAVLINK_MSG_ID_LOG_ERASE)),
    OrbitService,         # MAV_CMD_DO_ORBIT, ORBIT_EXECUTION_STATUS while orbiting
    # MANUAL_CONTROL -> port.manual_control (the stick modes)
    Deferred("manual_control", "ManualControlService", "manual_control",
             (mav.MAVLINK_MSG_ID_MANUAL_CONTROL,)),
    # FOLLOW_TARGET -> port.follow_target (Follow Target mode)
    Deferred("follow_target", "FollowTargetService", "follow_target",
             (mav.MAVLINK_MSG_ID_FOLLOW_TARGET,)),
    # FILE_TRANSFER_PROTOCOL over the vehicle's sandboxed file root
    Deferred("ftp", "FtpService", "ftp", (mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL,)),
)

__all__ = ["SERVICES", "CommandArgs", "Deferred", "Reply", "Service", "ServiceFactory"]
