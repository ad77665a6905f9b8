"""docs/mavlink-support.md is the link's service registry, as generated."""

from __future__ import annotations

from pymavlink import mavutil

from live_vehicle import ROOT
from sitl.links.mavlink.services import SERVICES
from sitl.links.mavlink.services.tunes import TuneService
from sitl.links.mavlink.support import mavlink_support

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
    without = mavlink_support([s for s in SERVICES if s is not TuneService])
    assert "PLAY_TUNE" not in without
    missions_gone = mavlink_support([s for s in SERVICES if s.__name__ != "MissionService"])
    assert "MAV_CMD_MISSION_START (300)" in missions_gone.split("UNSUPPORTED")[1]
    assert "MAV_CMD_MISSION_START (300)" not in page.split("UNSUPPORTED")[1]
