"""MANUAL_CONTROL (a joystick, QGroundControl's virtual sticks, MAVSDK's manual_control) into
sticks for the port; the stream is judged alive on this client's wall clock (COM_RC_LOSS_T).

x pitch and y roll -1000..1000 (forward, right +), z throttle 0..1000, r yaw -1000..1000;
values outside those ranges are clamped (PX4 rescales them the same way).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.manual import Sticks

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink


class ManualControlService:
    """Manual control input over one link (the link is the stream's source)."""

    name = "manual_control"
    messages = (mav.MAVLINK_MSG_ID_MANUAL_CONTROL,)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Hand the sticks to the port."""
        self.port.manual_control(Sticks.from_mavlink(msg.x, msg.y, msg.z, msg.r),
                                 ("manual", self.link.name))
