"""HEARTBEAT: a ground station's heartbeats in (GCS link loss), the vehicle's out.

The vehicle's heartbeat goes out from the streams every second of sim time (as PX4's in
lockstep: at a speed factor of 20 a client sees 20 a second) and at once when arming, the mode
or the system status change; and on the network thread at least once per wall-clock second
whatever the simulation does (a paused, slow or lockstep vehicle stays visible).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink.messages import heartbeat

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

# the wall-clock floor: checked after every select of the network thread (<= 50 ms apart), so
# 0.95 s keeps it at one heartbeat per wall second or more
HEARTBEAT_PERIOD_S = 0.95


class HeartbeatService:
    """Heartbeats of one link."""

    name = "heartbeat"
    messages = (mav.MAVLINK_MSG_ID_HEARTBEAT,)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self._last_wall_s = 0.0

    def handle(self, msg: mav.MAVLink_message) -> None:
        """A peer's HEARTBEAT: only a ground station's count (as PX4's GCS link loss)."""
        if msg.type == mav.MAV_TYPE_GCS:
            self.port.gcs_heartbeat(time.monotonic())

    def send(self, snap: VehicleSnapshot) -> None:
        """The vehicle's HEARTBEAT now (any thread)."""
        self.link.send(heartbeat(snap, self.link.ctx))
        self._last_wall_s = time.monotonic()

    def on_wall(self) -> None:
        """Network thread: keep 1 Hz wall-clock heartbeats whatever the simulation does."""
        snap = self.link.last_snapshot
        if snap is not None and time.monotonic() - self._last_wall_s >= HEARTBEAT_PERIOD_S:
            self.send(snap)
