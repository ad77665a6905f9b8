"""PLAY_TUNE: accepted and not played (a simulated vehicle has no buzzer).

PX4 sends no reply to PLAY_TUNE either; the message is taken so that a ground station's tune
is not counted as something the vehicle does not understand.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink


class TuneService:
    """PLAY_TUNE of one link."""

    name = "tunes"
    messages = (mav.MAVLINK_MSG_ID_PLAY_TUNE,)
    ignored = frozenset(messages)     # accepted, no effect (docs/mavlink-support.md says so)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link

    def handle(self, msg: mav.MAVLink_message) -> None:
        """A tune: accepted, nothing to play."""
