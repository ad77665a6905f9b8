"""The mission upload micro-service as PX4 runs it, driven item by item with pymavlink: refused
items (non-finite altitude, coordinates out of range, too many items) keep the old plan;
a silent ground station is asked again every 250 ms and given up on after 5 s (PX4's
MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT and _PROTOCOL_TIMEOUT_DEFAULT, wall time); items out
of order or repeated are not stored; a repeated last item (its ACK was lost) is acknowledged
again.  One vehicle for the module, `sitl run`'s runtime in the test's own process (real UDP
sockets, a real pymavlink ground station; the mutation tests see its code run): each test
uploads its own plan first.
"""

from __future__ import annotations

import math
import statistics
import struct
import time
from types import SimpleNamespace

import pytest
from pymavlink import mavutil

from conftest import Item, deg_e7, download, item_of, quiet, send_item, upload, wire
from inprocess_vehicle import inprocess_vehicle
from sitl.autopilot import mission as ms
from sitl.autopilot.commands import SetMissionCurrent, StartMission
from sitl.autopilot.mission import MissionState
from sitl.autopilot.modes import CommandResult, FlightMode
from sitl.autopilot.notices import MISSION_CHANGED, MissionChanged, MissionReached
from sitl.links.mavlink.services.base import CommandArgs
from sitl.links.mavlink.services.missions import MissionService, item_from_msg, msg_from_item

M = mavutil.mavlink
NAN = math.nan
RETRY_S = 0.25
GIVE_UP_S = 5.0


def _waypoints(n: int, alt_m: float = 10.0) -> list[Item]:
    return [Item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0.0, 1.0, 0.0,
                 NAN, *deg_e7(10.0 * k, 5.0), alt_m + k) for k in range(n)]


@pytest.fixture(scope="module")
def vehicle():
    with inprocess_vehicle(speed_factor=2.0) as (_, address):
        yield address


@pytest.fixture
def gcs(vehicle, mavlink):
    """A ground station with a three-waypoint mission already on the vehicle."""
    c = mavlink(vehicle)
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
    # in order, nothing asked after the bad one (a slow machine may see a request repeated)
    assert sorted(set(requested)) == list(range(at + 1)) and requested == sorted(requested)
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
    # asked again after 250 ms of silence, and without fail: the check runs every control
    # period (2 ms of wall time here).  These are arrival times at our end, and the vehicle
    # shares our process: a loaded machine may hold one back, even for a whole period (two
    # then arrive together), so single gaps prove nothing; the count over the 5 s and the
    # median gap do: one request per 250 ms, never more often
    assert int(GIVE_UP_S / RETRY_S) - 5 <= len(requests) <= int(GIVE_UP_S / RETRY_S) + 1, gaps
    assert RETRY_S - 0.01 <= statistics.median(gaps) <= RETRY_S + 0.05, gaps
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


# ------------------------------------------------------- the rest of the micro-service
def test_every_request_and_ack_is_addressed_to_the_ground_station_that_asked(gcs):
    c = gcs
    items = _waypoints(2, 60.0)
    mark = c.mark()
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    sent = c.messages(("MISSION_REQUEST_INT", "MISSION_ACK"), since=mark)
    assert [m.get_type() for m in sent] == ["MISSION_REQUEST_INT"] * 2 + ["MISSION_ACK"]
    assert all((m.target_system, m.target_component, m.mission_type) == (255, 190, 0)
               for m in sent)
    c.expect_text("Mission uploaded: 2 items", 3.0, mark)


def test_fence_and_rally_items_are_stored_as_sent_without_the_mission_checks(gcs):
    c = gcs
    fence = [Item(M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 50.0, 0.0, 0.0,
                  0.0, *deg_e7(0.0, 0.0), NAN)]          # NaN altitude: fine for a fence
    rally = [Item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_RALLY_POINT, 0, 0, 0, 0,
                  *deg_e7(5.0, 5.0), 12.0)]
    c.expect_text("Mission uploaded: 3 items", 3.0, 0)      # the fixture's plan, said
    mark = c.mark()
    ack = upload(c, fence, mission_type=1)
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, 1)
    assert upload(c, rally, mission_type=2).type == M.MAV_MISSION_ACCEPTED
    assert [wire(i) for i in download(c, 1)] == [wire(i) for i in fence]
    assert [wire(i) for i in download(c, 2)] == [wire(i) for i in rally]
    assert [wire(i) for i in download(c)] == [wire(i) for i in c.plan]      # untouched
    assert not [t for t in c.texts(mark) if t.startswith("Mission uploaded")]
    ack = _send_and_ack(c, lambda: c.mav.mission_clear_all_send(*c.target, 1))
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, 1)
    assert download(c, 1) == [] and len(download(c, 2)) == 1


def _send_and_ack(c, send):
    mark = c.mark()
    send()
    return c.expect("MISSION_ACK", since=mark)


def test_an_unknown_mission_type_a_zero_count_and_a_request_past_the_end(gcs):
    c = gcs
    ack = _send_and_ack(c, lambda: c.mav.mission_count_send(*c.target, 2, 3))
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_UNSUPPORTED, 3)
    mark = c.mark()
    c.mav.mission_request_int_send(*c.target, 3, 0)     # three items: 0..2
    ack = c.expect("MISSION_ACK", since=mark)
    assert ack.type == M.MAV_MISSION_INVALID_SEQUENCE
    c.mav.mission_request_send(*c.target, 2, 0)         # the float request: an INT answer
    item = c.expect("MISSION_ITEM_INT", since=mark)
    assert item.seq == 2 and wire(item_of(item)) == wire(c.plan[2])
    ack = _send_and_ack(c, lambda: c.mav.mission_count_send(*c.target, 0, 0))
    assert ack.type == M.MAV_MISSION_ACCEPTED and download(c) == []
    mark = c.mark()
    c.mav.mission_request_list_send(*c.target, 0)
    assert c.expect("MISSION_COUNT", since=mark).count == 0


def test_float_mission_items_are_stored_in_deg_e7_and_out_of_range_ones_refused(gcs):
    c = gcs
    mark = c.mark()
    c.mav.mission_count_send(*c.target, 2, 0)
    c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 0, 3.0, mark)
    c.mav.mission_item_send(*c.target, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                            M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 1, 0, NAN, 47.3977421, 8.5455942,
                            15.0)
    c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 1, 3.0, mark)
    c.mav.mission_item_send(*c.target, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                            M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 1, 0, NAN, 47.3977, -8.5455, 20.0)
    assert c.expect("MISSION_ACK", since=mark).type == M.MAV_MISSION_ACCEPTED
    back = download(c)
    f32 = [struct.unpack("<f", struct.pack("<f", v))[0]        # as they travel: float32
           for v in (47.3977421, 8.5455942, 47.3977, -8.5455)]
    assert [(i.x, i.y) for i in back] == [(round(f32[0] * 1e7), round(f32[1] * 1e7)),
                                          (round(f32[2] * 1e7), round(f32[3] * 1e7))]
    assert [i.z for i in back] == [15.0, 20.0]
    for lat in (95.0, math.inf, NAN):                 # out of range: INT32_MAX, refused
        mark = c.mark()
        c.mav.mission_count_send(*c.target, 1, 0)
        c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 0, 3.0, mark)
        c.mav.mission_item_send(*c.target, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 1, 0, NAN, lat, 8.5, 20.0)
        assert c.expect("MISSION_ACK", since=mark).type == M.MAV_MISSION_INVALID_PARAM5_X
    assert [wire(i) for i in download(c)] == [wire(i) for i in back]


def test_items_from_another_peer_or_of_another_type_do_not_join_an_upload(gcs):
    c = gcs
    items = _waypoints(2, 70.0)
    fence = download(c, 1)
    mark = c.mark()
    c.mav.mission_count_send(*c.target, 2, 0)
    c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 0, 3.0, mark)
    c.mav.srcComponent = 191                             # another program on the same host
    try:
        send_item(c, 0, items[0])
    finally:
        c.mav.srcComponent = 190
    send_item(c, 0, items[0], mission_type=1)            # the fence: not the one uploading
    send_item(c, 0, items[0])
    c.expect("MISSION_REQUEST_INT", lambda m: m.seq == 1, 3.0, mark)
    send_item(c, 1, items[1])
    assert c.expect("MISSION_ACK", since=mark).type == M.MAV_MISSION_ACCEPTED
    assert [wire(i) for i in download(c)] == [wire(i) for i in items]
    assert download(c, 1) == fence
    # after a new upload starts, the old last item is no longer answered
    mark = c.mark()
    c.mav.mission_count_send(*c.target, 1, 1)
    c.expect("MISSION_REQUEST_INT", since=mark)
    send_item(c, 1, items[1])
    time.sleep(0.3)
    assert c.messages("MISSION_ACK", since=mark) == []


def test_set_current_and_mission_start_commands(gcs):
    c = gcs
    mark = c.mark()
    c.mav.mission_set_current_send(*c.target, 2)
    assert c.expect("MISSION_CURRENT", lambda m: m.seq == 2, 3.0, mark).total == 3
    ack = c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert c.expect("MISSION_CURRENT", lambda m: m.seq == 1, 3.0, mark)
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 7).result == M.MAV_RESULT_DENIED
    c.expect_text("Mission: no item 7", 3.0, mark)
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    mark = c.mark()
    assert c.command(M.MAV_CMD_MISSION_START, 2).result == M.MAV_RESULT_ACCEPTED
    cur = c.expect("MISSION_CURRENT", lambda m: m.mission_state == M.MISSION_STATE_ACTIVE,
                   3.0, mark)
    assert cur.seq == 2
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196.0).result == M.MAV_RESULT_ACCEPTED


# ------------------------------------- the conversions and the service alone (no vehicle)
INT32_MAX = 2**31 - 1


class _Port:
    """The vehicle port as the service sees it: a plan, the commands (each accepted) and
    the events posted, recorded."""

    def __init__(self) -> None:
        self.plan = ms.Plan()
        self.commands: list[object] = []
        self.posted: list[object] = []

    def command(self, cmd: object) -> CommandResult:
        self.commands.append(cmd)
        return CommandResult.ok()

    def set_plan(self, mission_type: int, items: list) -> None:
        self.plan.set(mission_type, items)

    def post(self, event: object) -> None:
        self.posted.append(event)


class _Link:
    """A link with nothing behind it: what the service sends is kept in `sent`, the tick
    hooks it asked for in `hooks` (as MavlinkLink.ticking keeps them)."""

    def __init__(self) -> None:
        self.port = _Port()
        self.sent: list = []
        self.hooks: list = []
        self.ctx = None

    def send(self, msg) -> None:
        self.sent.append(msg)

    def ticking(self, hook, on: bool = True) -> None:
        self.hooks = [h for h in self.hooks if h != hook] + ([hook] if on else [])

    def refused(self) -> None:
        pass


GCS = (255, 190)


def _from(msg, peer: tuple[int, int] = GCS):
    """msg as received from peer (system, component)."""
    msg._header = M.MAVLink_header(msg.id, srcSystem=peer[0], srcComponent=peer[1])
    return msg


def _int_item(seq: int, z: float = 10.0, mission_type: int = 0,
              command: int = M.MAV_CMD_NAV_WAYPOINT):
    return M.MAVLink_mission_item_int_message(1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                              command, 0, 1, 0, 0, 0, NAN,
                                              *deg_e7(seq, 0.0), z, mission_type)


def _float_item(lat_deg: float, lon_deg: float, mission_type: int = 1):
    return M.MAVLink_mission_item_message(1, 1, 0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT,
                                          0, 1, 0.0, 0.0, 0.0, NAN, lat_deg, lon_deg, 5.0,
                                          mission_type)


@pytest.mark.parametrize("v", [NAN, math.inf, -math.inf, 1e300, 360.5, -400.0, 360.0, -300.0,
                               214.7483648, -214.7483649])
def test_a_float_coordinate_out_of_range_is_stored_as_int32_max_for_any_mission_type(v):
    # (fence and rally items are stored without the mission checks: what is stored must
    # still travel in MISSION_ITEM_INT's int32 fields)
    item = item_from_msg(_float_item(v, v))
    assert (item.x, item.y) == (INT32_MAX, INT32_MAX)
    back = msg_from_item(item, (255, 190))
    assert (back.x, back.y) == (INT32_MAX, INT32_MAX)
    back.pack(M.MAVLink(None, 1, 1))                    # fits its int32 fields


@pytest.mark.parametrize("v", [214.7483647, -214.7483647, 180.0, -90.0, 0.0])
def test_a_float_coordinate_that_fits_int32_is_kept(v):
    item = item_from_msg(_float_item(v, v))
    assert item.x == item.y == int(round(v * 1e7))
    msg_from_item(item, (255, 190)).pack(M.MAVLink(None, 1, 1))


def test_an_item_sent_back_is_addressed_to_the_system_and_component_that_asked():
    item = item_from_msg(_float_item(47.5, 8.5, mission_type=0))
    back = msg_from_item(item, (255, 190))
    assert (back.target_system, back.target_component) == (255, 190)
    assert (back.x, back.y, back.z, back.mission_type) == (475_000_000, 85_000_000, 5.0, 0)


def test_a_new_service_has_no_upload_and_ignores_a_stray_item():
    link = _Link()
    service = MissionService(link)
    assert not service.busy
    service.handle(_from(_int_item(0)))
    assert link.sent == [] and not service.busy


def test_an_upload_message_by_message_asks_at_once_and_keeps_to_its_peer():
    link = _Link()
    service = MissionService(link)
    service.handle(_from(M.MAVLink_mission_count_message(1, 1, 2, 0)))
    assert service.busy and link.hooks == [service.on_tick]
    asked = link.sent.pop()                            # at once, not after the retry time
    assert (asked.get_type(), asked.seq, asked.target_system, asked.target_component) == \
        ("MISSION_REQUEST_INT", 0, *GCS)
    service.handle(_from(_int_item(1)))                # out of order: item 0 asked again
    assert [(m.get_type(), m.seq) for m in link.sent] == [("MISSION_REQUEST_INT", 0)]
    link.sent.clear()
    service.handle(_from(_int_item(0, z=99.0), (255, 191)))      # another peer's item 0
    service.handle(_from(_int_item(0, z=98.0, mission_type=1)))  # another mission type's
    assert link.sent == []
    service.handle(_from(_int_item(0)))
    service.handle(_from(_int_item(1)))
    assert [(m.get_type(), m.seq if m.get_type() != "MISSION_ACK" else m.type)
            for m in link.sent] == [("MISSION_REQUEST_INT", 1),
                                    ("MISSION_ACK", M.MAV_MISSION_ACCEPTED)]
    assert [(i.seq, i.z) for i in link.port.plan.items[0]] == [(0, 10.0), (1, 10.0)]
    assert not service.busy and link.hooks == []      # done: no more ticks
    link.sent.clear()
    service.handle(_from(M.MAVLink_mission_request_list_message(1, 1, 0)))
    count = link.sent.pop()
    assert (count.count, count.target_system, count.target_component) == (2, *GCS)


def test_fence_items_skip_the_checks_a_mission_item_must_pass():
    link = _Link()
    service = MissionService(link)
    high = _int_item(0, z=2 * ms.MAX_ITEM_ALT_M, mission_type=1)   # a mission refuses it
    service.handle(_from(M.MAVLink_mission_count_message(1, 1, 1, 1)))
    service.handle(_from(high))
    assert link.sent[-1].get_type() == "MISSION_ACK"
    assert link.sent[-1].type == M.MAV_MISSION_ACCEPTED and len(link.port.plan.items[1]) == 1


def test_set_current_is_answered_with_mission_current_and_events_become_messages():
    link = _Link()
    service = MissionService(link)
    service.handle(_from(M.MAVLink_mission_set_current_message(1, 1, 2)))
    assert link.port.commands == [SetMissionCurrent(2)]
    assert link.port.posted == [MISSION_CHANGED]       # MISSION_CURRENT, even if refused
    snapshot = SimpleNamespace(mission_seq=2, mission_total=3, mode=FlightMode.MISSION,
                               mission_state=MissionState.ACTIVE)
    for events, sent in (([MissionReached(1), MissionReached(2)],
                          [("MISSION_ITEM_REACHED", 1), ("MISSION_ITEM_REACHED", 2),
                           ("MISSION_CURRENT", 2)]),
                         ([MissionReached(0)], [("MISSION_ITEM_REACHED", 0),
                                                ("MISSION_CURRENT", 2)]),
                         ([MissionChanged()], [("MISSION_CURRENT", 2)]),
                         ([], [])):
        link.sent.clear()
        service.on_events(events, lambda: snapshot)
        assert [(m.get_type(), m.seq) for m in link.sent] == sent, events


def test_mission_start_without_a_first_item_starts_from_item_0():
    link = _Link()
    service = MissionService(link)
    start = service.commands[M.MAV_CMD_MISSION_START]
    for first in (NAN, math.inf):                       # param1 not given
        assert start(CommandArgs(None, [first, 0.0, 0.0, 0.0], None, None, 0.0, 0)) == \
            M.MAV_RESULT_ACCEPTED
    assert start(CommandArgs(None, [3.0, 0.0, 0.0, 0.0], None, None, 0.0, 0)) == \
        M.MAV_RESULT_ACCEPTED
    assert link.port.commands == [StartMission(0), StartMission(0), StartMission(3)]
