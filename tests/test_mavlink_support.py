"""docs/mavlink-support.md is the link's service registry, as generated."""

from __future__ import annotations

from pymavlink import mavutil

from live_vehicle import ROOT
from sitl.links.mavlink.service_table import ENTRY_POINTS
from sitl.links.mavlink.services import SERVICES, Deferred
from sitl.links.mavlink.support import doc_link, mavlink_support

M = mavutil.mavlink


def test_the_support_page_is_what_the_registry_generates():
    text = (ROOT / "docs" / "mavlink-support.md").read_text()
    assert text == mavlink_support(), \
        "docs/mavlink-support.md is stale: python -m sitl.links.mavlink.support > it"


def test_the_page_follows_the_registry():
    page = mavlink_support()
    assert "| PLAY_TUNE | 258 | tunes | accepts and ignores it |" in page
    assert "| MAV_CMD_REQUEST_MESSAGE | 512 | streams | answers every request |" in page
    assert "| MAV_CMD_NAV_TAKEOFF | 22 | action | acts on it" in page
    # a service taken out of the registry: its message and commands move to the refused
    without = mavlink_support([s for s in SERVICES if s.__name__ != "TuneService"])
    assert "PLAY_TUNE" not in without
    missions_gone = mavlink_support([s for s in SERVICES if s.__name__ != "MissionService"])
    assert "MAV_CMD_MISSION_START (300)" in missions_gone.split("UNSUPPORTED")[1]
    assert "MAV_CMD_MISSION_START (300)" not in page.split("UNSUPPORTED")[1]


def test_a_deferred_service_declares_what_it_handles():
    """A Deferred entry stands in for its service in the link's tables until first use: its
    name, messages and command ids must be the service's own, and the service keeps no hook
    (a deferred one would never be called)."""
    deferred = [d for d in SERVICES if isinstance(d, Deferred)]
    assert {d.name for d in deferred} >= {"ftp", "logs", "tunes", "manual_control"}
    link = doc_link()
    for entry in deferred:
        service = link.services[entry.name]
        assert type(service).__name__ == entry.cls == entry.__name__
        assert service.name == entry.name
        assert tuple(service.messages) == entry.messages, entry.name
        assert sorted(getattr(service, "commands", {})) == sorted(entry.commands), entry.name
        assert entry.name not in ENTRY_POINTS
        assert not hasattr(service, "on_events") and not hasattr(service, "on_wall")


def test_a_link_builds_a_deferred_service_on_its_first_message_or_command():
    """A new link has no deferred service built; its first message, or the first look-up of
    one of its commands, builds that one service and no other."""
    link = doc_link()
    deferred = {d.name for d in SERVICES if isinstance(d, Deferred)}
    assert not deferred & set(link.services)
    link.handle(M.MAVLink_play_tune_message(1, 1, b"MFT240L8 O4aO5dc", b""))
    assert deferred & set(link.services) == {"tunes"}
    assert link.command_handler(M.MAV_CMD_DO_SET_ROI_NONE) is not None
    assert deferred & set(link.services) == {"tunes", "roi"}
