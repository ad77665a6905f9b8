"""The MAVLink microservices of a link, one module each, and their registry.

Every link builds one of each, in this order (``MavlinkLink(..., services=SERVICES)``); the
order is also the order of what their hooks send within a tick.  A new service is one module
here and one line below: see ``base.Service`` for what it provides.
"""

from __future__ import annotations

from sitl.links.mavlink.services.action import ActionService
from sitl.links.mavlink.services.actuators import ActuatorTestService
from sitl.links.mavlink.services.base import CommandArgs, Reply, Service, ServiceFactory
from sitl.links.mavlink.services.commands import CommandService
from sitl.links.mavlink.services.follow_target import FollowTargetService
from sitl.links.mavlink.services.ftp import FtpService
from sitl.links.mavlink.services.heartbeat import HeartbeatService
from sitl.links.mavlink.services.logs import LogService
from sitl.links.mavlink.services.manual_control import ManualControlService
from sitl.links.mavlink.services.missions import MissionService
from sitl.links.mavlink.services.offboard import OffboardService
from sitl.links.mavlink.services.orbit import OrbitService
from sitl.links.mavlink.services.params import ParamService
from sitl.links.mavlink.services.roi import RoiService
from sitl.links.mavlink.services.statustext import StatusTextService
from sitl.links.mavlink.services.streams import StreamService
from sitl.links.mavlink.services.timesync import TimesyncService
from sitl.links.mavlink.services.tunes import TuneService

SERVICES: tuple[ServiceFactory, ...] = (
    HeartbeatService,     # HEARTBEAT in; out each sim second, with a 1 Hz wall floor
    StatusTextService,    # notices as STATUSTEXT (rate-limited), the counters report
    StreamService,        # telemetry at per-message rates; SET_MESSAGE_INTERVAL, REQUEST_MESSAGE
    CommandService,       # COMMAND_LONG / COMMAND_INT: decode, retry dedupe, ACK
    ActionService,        # arm, modes, takeoff, land, RTL, reposition, home, reboot, faults, ...
    ParamService,         # PARAM_*, MAV_CMD_PREFLIGHT_STORAGE
    MissionService,       # MISSION_* (mission, geofence, rally), mission start/current, events
    OffboardService,      # SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET -> port.offboard
    TimesyncService,      # TIMESYNC requests answered on sim time
    TuneService,          # PLAY_TUNE accepted (nothing to play)
    RoiService,           # DO_SET_ROI_LOCATION / _NONE / DO_SET_ROI -> face a point
    ActuatorTestService,  # DO_MOTOR_TEST / ACTUATOR_TEST while disarmed
    LogService,           # LOG_REQUEST_LIST / _DATA / _END, LOG_ERASE: the vehicle's ULogs
    OrbitService,         # MAV_CMD_DO_ORBIT, ORBIT_EXECUTION_STATUS while orbiting
    ManualControlService,  # MANUAL_CONTROL -> port.manual_control (the stick modes)
    FollowTargetService,  # FOLLOW_TARGET -> port.follow_target (Follow Target mode)
    FtpService,           # FILE_TRANSFER_PROTOCOL over the vehicle's sandboxed file root
)

__all__ = ["SERVICES", "CommandArgs", "Reply", "Service", "ServiceFactory"]
