"""Forwarding between the links of one vehicle, as PX4 SITL's links started with ``-f``.

A message received on one link that is not for this vehicle's autopilot alone (a broadcast,
or addressed to another system or component) is passed on, bytes unchanged, to the vehicle's
other links, never back where it came from.  As PX4 (``Mavlink::forward_message``,
``MavlinkReceiver::component_was_seen``):

- the target is the message's ``target_system`` / ``target_component`` fields (0 when it has
  none: a broadcast); a message for (our system, component 1) is kept;
- a link passes on a broadcast only once it has heard some component, and a message for a
  system (and component) only once it has heard that one;
- heartbeats are forwarded too (``MAV_HB_FORW_EN`` is on by default in PX4).

So a STATUSTEXT a MAVSDK script sends on the API link reaches a ground station on the GCS
link.  Messages the parser does not know, bad frames, and (with signing on) messages that
fail the signature check are not forwarded.  Runs on the network thread.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

AUTOPILOT_COMPONENT = 1
MAX_SEEN = 64                # components remembered per link (PX4 keeps 16); more: start afresh

_TARGETS: dict[int, tuple[bool, bool]] = {}   # msg id -> has target_system, target_component


def target_of(msg: mav.MAVLink_message) -> tuple[int, int]:
    """(target system, target component) of a message; 0 for a field it does not have."""
    mid = msg.get_msgId()
    has = _TARGETS.get(mid)
    if has is None:
        fields = mav.mavlink_map[mid].fieldnames
        has = _TARGETS[mid] = ("target_system" in fields, "target_component" in fields)
    return (msg.target_system if has[0] else 0, msg.target_component if has[1] else 0)


def join(links: Sequence["MavlinkLink"]) -> None:
    """Make the links of one vehicle forward to each other."""
    for link in links:
        link.forward_to = tuple(other for other in links if other is not link)


def has_seen(link: "MavlinkLink", system: int, component: int) -> bool:
    """Has link heard a component this target reaches (PX4's component_was_seen)?"""
    seen = link.seen
    if system == 0:
        return bool(seen)
    if component == 0:
        return any(s == system for s, _ in seen)
    return (system, component) in seen


def forward(link: "MavlinkLink", msg: mav.MAVLink_message) -> None:
    """Pass a message link received on to its sibling links that should hear it."""
    system, component = target_of(msg)
    if system == link.sysid and component == AUTOPILOT_COMPONENT:
        return   # ours alone
    buf = None
    for other in link.forward_to:
        if has_seen(other, system, component):
            if buf is None:
                buf = bytes(msg.get_msgbuf())
            other.pass_through(buf)


def saw(link: "MavlinkLink", msg: mav.MAVLink_message) -> None:
    """Remember the component that sent msg on link."""
    key = (msg.get_srcSystem(), msg.get_srcComponent())
    seen = link.seen
    if key not in seen:
        if len(seen) >= MAX_SEEN:
            seen.clear()
        seen.add(key)
