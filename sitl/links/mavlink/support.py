"""docs/mavlink-support.md, generated from the link's service registry.

Every message a client may send and every command of the common dialect, with what the vehicle
does with it: handled (by which service), accepted and ignored, or refused; then the messages
the vehicle streams.  The tables come from the services themselves (a link is built with no
socket and no vehicle behind it, which services allow: they only keep references when made),
so a new service or command shows up here by being registered.  Regenerate with
``python -m sitl.links.mavlink.support > docs/mavlink-support.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from queue import SimpleQueue
from typing import Any

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import mission as ms
from sitl.links.mavlink.link import MavlinkLink
from sitl.links.mavlink.messages import BUILDERS, DEFAULT_RATES_HZ, LinkContext, LinkProfile
from sitl.links.mavlink.services import SERVICES, ServiceFactory
from sitl.links.mavlink.services.commands import REQUESTS


class _NoEndpoint:
    """An endpoint that sends nowhere: enough to build a link's services."""

    def sockets(self) -> list[Any]:
        return []

    def send(self, data: bytes) -> None:
        """Nothing is sent."""


def doc_link(services: Sequence[ServiceFactory] = SERVICES) -> MavlinkLink:
    """A link with no endpoint and no vehicle behind it, to read its services from."""
    ctx = LinkContext(sysid=1, motor_order=[0, 1, 2, 3], wall_epoch_us=0, home_alt_m=0.0,
                      home_lat_deg=0.0, home_lon_deg=0.0)
    endpoint: Any = _NoEndpoint()
    return MavlinkLink(endpoint, "doc", 0, 1, LinkProfile.NORMAL, ctx, SimpleQueue(),
                       None, services=services)  # type: ignore[arg-type]


def _command_names() -> dict[int, str]:
    return {cid: entry.name for cid, entry in mav.enums["MAV_CMD"].items()
            if entry.name != "MAV_CMD_ENUM_END"}


def _rate(hz: float | None) -> str:
    return "on request" if not hz else f"{hz:g}"


def _received(link: MavlinkLink) -> list[str]:
    lines = ["## Messages a client sends", "",
             "| message | id | service | the vehicle |", "| --- | --- | --- | --- |"]
    for service in link.services.every():
        ignored = getattr(service, "ignored", frozenset())
        for mid in service.messages:
            what = "accepts and ignores it" if mid in ignored else "handles it"
            lines.append(f"| {mav.mavlink_map[mid].msgname} | {mid} | {service.name} | "
                         f"{what} |")
    lines += ["", "Every other message is not acted on; like every message that is not for "
              "this vehicle's autopilot alone, it is forwarded to the vehicle's other links "
              "([mavlink.md](mavlink.md#forwarding)).", ""]
    return lines


def _commands(link: MavlinkLink) -> list[str]:
    names = _command_names()
    owner = {cid: s for s in link.services.every() for cid in getattr(s, "commands", {})}
    lines = ["## Commands (COMMAND_LONG and COMMAND_INT)", "",
             "One COMMAND_ACK per command received.  A request for data is answered (and the "
             "data sent) every time; a command with effects repeated byte for byte within 3 s "
             "is a retry: answered again, acted on once.", "",
             "| command | id | service | the vehicle |", "| --- | --- | --- | --- |"]
    for cid in sorted(owner):
        service = owner[cid]
        if cid in getattr(service, "ignored", frozenset()):
            what = "accepts and ignores it"
        elif cid in REQUESTS:
            what = "answers every request"
        else:
            what = "acts on it (refusals say why in a STATUSTEXT)"
        lines.append(f"| {names.get(cid, str(cid))} | {cid} | {service.name} | {what} |")
    refused = [f"{names[cid]} ({cid})" for cid in sorted(names) if cid not in owner]
    lines += ["", "Refused with MAV_RESULT_UNSUPPORTED: every other command, that is "
              + ", ".join(refused) + ".", ""]
    return lines


def _streams() -> list[str]:
    api, gcs = DEFAULT_RATES_HZ[LinkProfile.ONBOARD], DEFAULT_RATES_HZ[LinkProfile.NORMAL]
    lines = ["## Messages the vehicle streams", "",
             "Rates in Hz of sim time on the API and GCS links (MAV_CMD_SET_MESSAGE_INTERVAL "
             "changes them; MAV_CMD_REQUEST_MESSAGE sends any of them once).  HEARTBEAT: once "
             "a second of sim time and at least once a second of wall time.", "",
             "| message | id | API | GCS |", "| --- | --- | --- | --- |"]
    for mid in BUILDERS:
        if mid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            continue
        lines.append(f"| {mav.mavlink_map[mid].msgname} | {mid} | {_rate(api.get(mid))} | "
                     f"{_rate(gcs.get(mid))} |")
    return lines + [""]


def _mission_items() -> list[str]:
    names = _command_names()
    flown = sorted(ms.NAV_COMMANDS | {ms.DO_JUMP, ms.DO_CHANGE_SPEED, ms.DO_SET_HOME,
                                      ms.DO_SET_ROI_LOCATION, ms.DO_SET_ROI_NONE, ms.DO_SET_ROI})
    lines = ["## Mission items", "",
             "Flown (AUTO.MISSION): " + ", ".join(names[c] for c in flown) + ".  "
             "Skipped with one STATUSTEXT each (camera, gimbal and payload items a bare "
             "quadcopter cannot act on): "
             + ", ".join(names.get(c, str(c)) for c in sorted(ms.PAYLOAD_COMMANDS)) + ".  "
             "Any other item is stepped over.  Rally points (MAV_CMD_NAV_RALLY_POINT, mission "
             "type 2) are where Return may land, by `RTL_TYPE`.", ""]
    return lines


def mavlink_support(services: Sequence[ServiceFactory] = SERVICES) -> str:
    """docs/mavlink-support.md: what the vehicle does with each message and command."""
    link = doc_link(services)
    lines = ["# MAVLink support", "",
             "Generated by `python -m sitl.links.mavlink.support` from the link's service "
             "registry; do not edit by hand.  [mavlink.md](mavlink.md) tells how each service "
             "behaves.", ""]
    return "\n".join(lines + _received(link) + _commands(link) + _mission_items() + _streams())


if __name__ == "__main__":
    print(mavlink_support(), end="")
