"""What every MAVLink service of a link is.

A service is one microservice of one link (heartbeat, parameters, missions, offboard, ...),
made per link: ``Service(link)``.  The link hands it the messages it handles; services talk
to the vehicle only through ``link.port`` (a VehiclePort) and read snapshots.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

from pymavlink.dialects.v20 import common as mav

from sitl.engine.snapshot import VehicleSnapshot

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink


class Service(Protocol):
    """One microservice of one link, made by ``factory(link)`` (simulation thread unless
    said otherwise).

    ``name``: what it is called; ``messages``: the message ids it handles;
    ``handle(msg)``: act on one received message addressed to this vehicle.
    """

    name: str
    messages: tuple[int, ...]

    def handle(self, msg: mav.MAVLink_message) -> None: ...


ServiceFactory = Callable[["MavlinkLink"], Service]
SnapshotFn = Callable[[], VehicleSnapshot]
