"""Small services of the MAVLink link, with real clients over loopback: requests for data
answered every time, TIMESYNC, PLAY_TUNE, and forwarding between a vehicle's links (PX4's -f).
"""

from __future__ import annotations

import asyncio

import pytest
from mavsdk.asyncio.plugins.info import InfoAsync
from mavsdk.asyncio.plugins.server_utility import ServerUtilityAsync, StatusTextType
from pymavlink import mavutil

from async_helpers import connect_autopilot
from live_vehicle import live_vehicle

M = mavutil.mavlink
VERSION = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION


@pytest.fixture(scope="module")
def vehicle():
    with live_vehicle(speed_factor=5.0) as v:
        yield v


def _answers(c, kind: str, n: int, since: int, timeout: float = 5.0) -> list:
    c.until(lambda: len(c.messages(kind, since=since)) >= n, timeout, f"{n} {kind}")
    return c.messages(kind, since=since)


def test_ten_identical_requests_in_a_second_give_ten_answers(vehicle, mavlink):
    c = mavlink(vehicle.pymavlink_address)
    mark = c.mark()
    for _ in range(10):   # byte-identical: a client asking again, not a retry to ignore
        c.mav.command_long_send(*c.target, M.MAV_CMD_REQUEST_MESSAGE, 0, VERSION, 0, 0, 0, 0,
                                0, 0)
    acks = _answers(c, "COMMAND_ACK", 10, mark)
    assert [a.result for a in acks] == [M.MAV_RESULT_ACCEPTED] * 10
    versions = _answers(c, "AUTOPILOT_VERSION", 10, mark)
    assert len(versions) == 10 and len({v.capabilities for v in versions}) == 1
    # the same for the older requests, and GET_HOME_POSITION (HOME_POSITION's stream off)
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HOME_POSITION,
                     -1).result == M.MAV_RESULT_ACCEPTED
    mark = c.mark()
    for command in (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, M.MAV_CMD_GET_HOME_POSITION) * 3:
        c.mav.command_long_send(*c.target, command, 0, 1, 0, 0, 0, 0, 0, 0)
    assert len(_answers(c, "AUTOPILOT_VERSION", 3, mark)) == 3
    assert len(_answers(c, "HOME_POSITION", 3, mark)) == 3
    # GET_MESSAGE_INTERVAL tells the rate, off (-1) and not a message sent here (0)
    for msg_id, interval_us in ((M.MAVLINK_MSG_ID_ATTITUDE, 20000),
                                (M.MAVLINK_MSG_ID_HOME_POSITION, -1),
                                (M.MAVLINK_MSG_ID_MANUAL_CONTROL, 0)):
        mark = c.mark()
        assert c.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, msg_id).result == \
            M.MAV_RESULT_ACCEPTED
        got = c.expect("MESSAGE_INTERVAL", lambda m, i=msg_id: m.message_id == i, 3.0, mark)
        assert got.interval_us == interval_us
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HOME_POSITION,
                     0).result == M.MAV_RESULT_ACCEPTED
    # a command with effects is still acted on once when repeated byte for byte
    mark = c.mark()
    for _ in range(2):
        c.mav.command_long_send(*c.target, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0)
    assert len(_answers(c, "COMMAND_ACK", 2, mark)) == 2
    c.expect("HEARTBEAT", since=c.mark())
    assert sum(t.startswith("Takeoff denied") for t in c.texts(mark)) == 1, c.texts(mark)


def test_timesync_is_answered_on_sim_time_and_a_tune_is_taken(vehicle, mavlink):
    c = mavlink(vehicle.pymavlink_address)
    refused = c.latest("SYS_STATUS").errors_count1
    before = c.latest("ATTITUDE")
    mark = c.mark()
    c.mav.timesync_send(0, 123456789)
    reply = c.expect("TIMESYNC", lambda m: m.ts1 == 123456789, 3.0, mark)
    after = c.expect("ATTITUDE", since=c.index_of(reply))
    # the vehicle's boot clock in ns: sim time, between the telemetry around the answer
    assert before.time_boot_ms * 1e6 <= reply.tc1 <= after.time_boot_ms * 1e6, \
        (before.time_boot_ms, reply.tc1, after.time_boot_ms)
    c.mav.timesync_send(5, 6)     # someone's answer: not ours to answer
    mark = c.mark()
    c.mav.play_tune_send(*c.target, b"MFT240L8 O4aO5dc", b"")
    c.expect("HEARTBEAT", since=mark)
    c.expect("HEARTBEAT", since=c.mark())
    assert not c.messages("TIMESYNC", since=mark)
    mark = c.mark()
    c.mav.command_long_send(*c.target, M.MAV_CMD_REQUEST_MESSAGE, 0, VERSION, 0, 0, 0, 0, 0, 0)
    c.expect("AUTOPILOT_VERSION", since=mark)
    status = c.expect("SYS_STATUS", since=c.mark())
    assert status.errors_count1 == refused        # neither was refused


def test_broadcasts_cross_to_the_other_link_and_targeted_messages_do_not(vehicle, mavlink):
    gcs = mavlink(vehicle.pymavlink_address)
    api = mavlink(f"udpin:127.0.0.1:{vehicle.api_port}", source_system=245)
    # both beat as real clients do (a link forwards broadcasts only once it heard a client:
    # a single heartbeat each could reach the vehicle in either order)
    gcs.gcs_heartbeats(period_s=0.2)
    api.gcs_heartbeats(period_s=0.2)
    gcs.expect("HEARTBEAT", lambda m: m.get_srcSystem() == 245, 3.0, 0)   # heartbeats too
    api.expect("HEARTBEAT", lambda m: m.get_srcSystem() == 255, 3.0, 0)
    g0, a0 = gcs.mark(), api.mark()
    api.mav.statustext_send(M.MAV_SEVERITY_INFO, b"from the companion")
    text = gcs.expect("STATUSTEXT", lambda m: m.text == "from the companion", 3.0, g0)
    assert (text.get_srcSystem(), text.get_srcComponent()) == (245, 190)   # bytes unchanged
    # a command for the autopilot stays here; one for a system the GCS link heard crosses
    api.command(M.MAV_CMD_REQUEST_MESSAGE, VERSION)
    api.mav.command_long_send(255, 190, M.MAV_CMD_USER_1, 0, 7, 0, 0, 0, 0, 0, 0)
    crossed = gcs.expect("COMMAND_LONG", lambda m: m.command == M.MAV_CMD_USER_1, 3.0, g0)
    assert crossed.get_srcSystem() == 245 and crossed.param1 == 7
    assert [m.command for m in gcs.messages("COMMAND_LONG", since=g0)] == [M.MAV_CMD_USER_1]
    # for a system nobody on the GCS link spoke as: kept
    api.mav.command_long_send(77, 1, M.MAV_CMD_USER_2, 0, 0, 0, 0, 0, 0, 0, 0)
    api.mav.statustext_send(M.MAV_SEVERITY_INFO, b"after")
    gcs.expect("STATUSTEXT", lambda m: m.text == "after", 3.0, g0)
    assert not gcs.messages("COMMAND_LONG", lambda m: m.command == M.MAV_CMD_USER_2, since=g0)
    # never back where it came from
    assert not [m for m in api.messages(("STATUSTEXT", "COMMAND_LONG"), since=a0)
                if m.get_srcSystem() == 245]


async def _mavsdk_version_twice_and_a_text(address: str) -> list:
    mavsdk, system = await connect_autopilot(address)
    info, util = InfoAsync(system), ServerUtilityAsync(system)
    try:
        versions = [await info.get_version(), await info.get_version()]
        await util.send_status_text(StatusTextType.INFO, "hello from MAVSDK")
        return [(v.flight_sw_major, v.flight_sw_minor, v.flight_sw_patch) for v in versions]
    finally:   # now, on this thread: left to the garbage collector it may run on any thread
        info.destroy()
        util.destroy()
        mavsdk.destroy()


def test_mavsdk_get_version_twice_and_its_statustext_reaches_the_gcs(vehicle, mavlink):
    gcs = mavlink(vehicle.pymavlink_address)
    gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    mark = gcs.mark()
    fields = asyncio.run(asyncio.wait_for(
        _mavsdk_version_twice_and_a_text(vehicle.mavsdk_address), 60.0))
    assert len(fields) == 2 and fields[0] == fields[1] and fields[0][0] > 0, fields
    gcs.expect("STATUSTEXT", lambda m: m.text == "hello from MAVSDK", 5.0, mark)
