"""TIMESYNC: a client's clock-offset request answered with the vehicle's boot clock.

As PX4: a TIMESYNC with tc1 == 0 is a request; the answer echoes its ts1 and puts the
vehicle's time since boot in tc1 (nanoseconds).  The vehicle's clock is sim time, as PX4's in
lockstep, so a client's offset estimate follows the simulation at any speed factor.  A
TIMESYNC with tc1 != 0 is someone's answer and is not ours to act on.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink


class TimesyncService:
    """TIMESYNC of one link."""

    name = "timesync"
    messages = (mav.MAVLINK_MSG_ID_TIMESYNC,)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Answer a request (tc1 == 0) with tc1 = sim time in ns, ts1 echoed."""
        if msg.tc1 == 0:
            self.link.send(mav.MAVLink_timesync_message(self.port.t_us * 1000, msg.ts1))
