"""The mission upload micro-service as PX4 runs it, driven item by item with pymavlink: refused
items (non-finite altitude, coordinates out of range, too many items) keep the old plan;
a silent ground station is asked again every 250 ms and given up on after 5 s (PX4's
MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT and _PROTOCOL_TIMEOUT_DEFAULT, wall time); items out
of order or repeated are not stored; a repeated last item (its ACK was lost) is acknowledged
again.  One live vehicle for the module: each test uploads its own plan first.
"""

from __future__ import annotations

import math
import statistics
import time

import pytest
from pymavlink import mavutil

from conftest import Item, deg_e7, download, quiet, send_item, upload, wire

M = mavutil.mavlink
NAN = math.nan
RETRY_S = 0.25
GIVE_UP_S = 5.0


def _waypoints(n: int, alt_m: float = 10.0) -> list[Item]:
    return [Item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0.0, 1.0, 0.0,
                 NAN, *deg_e7(10.0 * k, 5.0), alt_m + k) for k in range(n)]


SPEED_FACTOR = 2.0   # the module's shared vehicle (conftest `vehicle`)


@pytest.fixture
def gcs(vehicle, mavlink):
    """A ground station with a three-waypoint mission already on the vehicle."""
    c = mavlink(vehicle.pymavlink_address)
    quiet(c)
    c.plan = _waypoints(3)
    assert upload(c, c.plan).type == M.MAV_MISSION_ACCEPTED
    return c


def _refused(c, bad: Item, at: int, error: int, reason: str) -> None:
    """An upload whose item `at` is bad: refused with error, said why, old plan kept."""
    items = _waypoints(4, 20.0)
    items[at] = bad
    mark = c.mark()
    ack = upload(c, items)
    assert ack.type == error, ack
    requested = [m.seq for m in c.messages("MISSION_REQUEST_INT", since=mark)]
    # nothing asked after the bad one (on a loaded machine our answer may come after the
    # vehicle's 250 ms retry, so an item can be asked for twice)
    assert sorted(set(requested)) == list(range(at + 1)) and requested[-1] == at
    c.expect_text(f"Mission item {at}: {reason}; old plan kept", 3.0, mark)
    assert [wire(i) for i in download(c)] == [wire(i) for i in c.plan]


@pytest.mark.parametrize("z", [NAN, math.inf, -math.inf, 2e5], ids=["nan", "inf", "-inf", "2e5"])
def test_an_item_without_a_finite_altitude_is_refused(gcs, z):
    _refused(gcs, _waypoints(2)[1]._replace(z=z), 1, M.MAV_MISSION_INVALID_PARAM7,
             "INVALID_PARAM7")


@pytest.mark.parametrize("field,value,error,reason", [
    ("x", 900_000_001, M.MAV_MISSION_INVALID_PARAM5_X, "INVALID_PARAM5_X"),
    ("x", -900_000_001, M.MAV_MISSION_INVALID_PARAM5_X, "INVALID_PARAM5_X"),
    ("y", 1_800_000_001, M.MAV_MISSION_INVALID_PARAM6_Y, "INVALID_PARAM6_Y"),
    ("y", -1_800_000_001, M.MAV_MISSION_INVALID_PARAM6_Y, "INVALID_PARAM6_Y"),
], ids=["lat>90", "lat<-90", "lon>180", "lon<-180"])
def test_an_item_with_coordinates_out_of_range_is_refused(gcs, field, value, error, reason):
    _refused(gcs, _waypoints(3)[2]._replace(**{field: value}), 2, error, reason)


def test_the_largest_mission_is_500_items_and_501_are_refused_at_once(gcs):
    c = gcs
    mark = c.mark()
    c.mav.mission_count_send(*c.target, 501, 0)
    ack = c.expect("MISSION_ACK", since=mark)
    assert ack.type == M.MAV_MISSION_NO_SPACE
    c.expect_text("Mission denied: 501 items > 500", 3.0, mark)
    assert c.messages("MISSION_REQUEST_INT", since=mark) == []   # not one item asked for
    assert [wire(i) for i in download(c)] == [wire(i) for i in c.plan]
    big = [Item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0.0, 1.0, 0.0,
                NAN, *deg_e7(k % 50, k // 50), 10.0) for k in range(500)]
    assert upload(c, big, timeout=30.0).type == M.MAV_MISSION_ACCEPTED
    back = download(c, timeout=5.0)
    assert len(back) == 500 and wire(back[-1]) == wire(big[-1])


def test_a_silent_ground_station_is_asked_again_every_250_ms_then_given_up_on(gcs):
    c = gcs
    items = _waypoints(3, 30.0)
    mark = c.mark()
    c.mav.mission_count_send(*c.target, 3, 0)
    c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 0, 3.0, mark)
    sent = time.monotonic()          # (stamped before it leaves: the vehicle sees it later)
    send_item(c, 0, items[0])
    ack = c.wait_rx("MISSION_ACK", None, GIVE_UP_S + 3.0, mark)
    assert ack is not None and ack.msg.type == M.MAV_MISSION_OPERATION_CANCELLED
    requests = [rx for rx in c.rx("MISSION_REQUEST_INT", since=mark) if rx.msg.seq == 1]
    times = [rx.t for rx in requests]
    gaps = [b - a for a, b in zip(times, times[1:])]
    # asked again only after 250 ms of silence, and without fail: the check runs every control
    # period (2 ms of wall time here); a loaded machine may delay a request's arrival by up to
    # a few hundred ms, never by a whole retry period, and a late one shortens the next gap by
    # as much (our stamps are arrival times): 100 ms of slack below, 250 ms above; most come
    # on time
    assert len(gaps) >= 12 and min(gaps) >= RETRY_S - 0.1 and max(gaps) < 2 * RETRY_S + 0.25
    assert statistics.median(gaps) <= RETRY_S + 0.05, gaps
    # given up 5 s after the last item arrived: not before (our stamp precedes its receipt),
    # and within a second of it
    assert GIVE_UP_S <= ack.t - sent <= GIVE_UP_S + 1.0, ack.t - sent
    time.sleep(1.0)
    k = c.index_of(ack.msg)
    assert c.messages("MISSION_REQUEST_INT", since=k + 1) == []    # and never asked again
    assert [wire(i) for i in download(c)] == [wire(i) for i in c.plan]   # the old plan


def test_items_out_of_order_or_repeated_are_not_stored(gcs):
    c = gcs
    items = _waypoints(3, 40.0)
    mark = c.mark()
    c.mav.mission_count_send(*c.target, 3, 0)
    c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 0, 3.0, mark)
    send_item(c, 0, items[0])
    first = c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 1, 3.0, mark)
    k = c.index_of(first)
    send_item(c, 2, items[2]._replace(z=77.0))         # out of order: 1 is due
    again = c.expect("MISSION_REQUEST_INT", since=k + 1)
    assert again.seq == 1                               # still asks for 1
    k = c.index_of(again)
    send_item(c, 0, items[0]._replace(z=99.0))         # item 0 again, with other contents
    again = c.expect("MISSION_REQUEST_INT", since=k + 1)
    assert again.seq == 1
    send_item(c, 1, items[1])
    c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 2, 3.0, c.index_of(again) + 1)
    send_item(c, 2, items[2])
    ack = c.expect("MISSION_ACK", since=mark)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert [wire(i) for i in download(c)] == [wire(i) for i in items]   # neither stray one


def test_the_last_item_repeated_after_the_ack_is_acknowledged_again(gcs):
    """The ground station missed the MISSION_ACK and sends its last item again: PX4 answers
    ACCEPTED once more (mavlink_mission.cpp, IDLE state, seq = the transfer's last) instead
    of leaving the ground station to time out."""
    c = gcs
    items = _waypoints(2, 50.0)
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    mark = c.mark()
    send_item(c, 1, items[1])
    ack = c.expect("MISSION_ACK", since=mark)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert [wire(i) for i in download(c)] == [wire(i) for i in items]
