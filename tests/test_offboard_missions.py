"""Offboard control and missions, as MAVSDK and pymavlink scripts drive them (real clients)."""

from __future__ import annotations

import asyncio
import math
import os
import struct
import sys
import time

os.environ["MAVLINK20"] = "1"
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan  # noqa: E402
from mavsdk.asyncio.plugins.offboard import (  # noqa: E402
    OffboardAsync, OffboardError, PositionNedYaw,
)
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync  # noqa: E402
from mavsdk.logging import log_subscribe  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from live_vehicle import ROOT, live_vehicle  # noqa: E402

sys.path.insert(0, str(ROOT / "gcs_scripts"))
import mavsdk_mission  # noqa: E402
import mavsdk_offboard_attitude  # noqa: E402
import mavsdk_offboard_velocity_body  # noqa: E402
import pymavlink_mission_upload as pmu  # noqa: E402
from _mavsdk_common import connect  # noqa: E402

log_subscribe(lambda *a: True)
M = mavutil.mavlink


async def _square(address: str) -> tuple[list, set]:
    mavsdk, system = await connect(address, 20.0)
    from mavsdk.asyncio.plugins.action import ActionAsync

    action, off, tel = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
    await action.arm()
    try:
        await off.start()
        raise AssertionError("offboard.start() without a setpoint must fail")
    except OffboardError as e:
        assert e.result.name == "NO_SETPOINT_SET"
    await off.set_position_ned(PositionNedYaw(0.0, 0.0, -10.0, 0.0))
    await off.start()
    modes: set = set()
    corners = []
    for n, e in [(0, 0), (10, 0), (10, 10), (0, 10), (0, 0)]:
        await off.set_position_ned(PositionNedYaw(float(n), float(e), -10.0, 0.0))
        deadline = time.monotonic() + 30
        while True:
            p = (await tel.position_velocity_ned()).position
            modes.add(await tel.flight_mode())
            if math.hypot(p.north_m - n, p.east_m - e) < 0.5 and abs(p.down_m + 10) < 0.5:
                corners.append((p.north_m, p.east_m, p.down_m))
                break
            assert time.monotonic() < deadline, f"corner {n},{e} not reached"
            await asyncio.sleep(0.05)
    await off.stop()
    deadline = time.monotonic() + 5
    while await tel.flight_mode() != FlightMode.HOLD:
        assert time.monotonic() < deadline, "offboard.stop() did not give Hold"
        await asyncio.sleep(0.1)
    del mavsdk
    return corners, modes


def test_mavsdk_offboard_square_at_speed_factor_10_without_failsafe():
    with live_vehicle(speed_factor=10.0) as v:
        corners, modes = asyncio.run(asyncio.wait_for(_square(v.mavsdk_address), 120))
        assert len(corners) == 5
        # the 20 Hz wall-clock stream is alive at 10x: offboard was never dropped mid-square
        flying = modes - {FlightMode.HOLD}
        assert flying == {FlightMode.OFFBOARD}


def test_mavsdk_velocity_body_and_attitude_move_the_right_way():
    with live_vehicle(speed_factor=5.0) as v:
        forward = mavsdk_offboard_velocity_body.run(v.mavsdk_address, 60.0)
        assert abs(forward["north_m_s"] - 3.0) < 0.3 and abs(forward["east_m_s"]) < 0.3
    with live_vehicle(speed_factor=5.0) as v:
        att = mavsdk_offboard_attitude.run(v.mavsdk_address, 60.0)
        assert abs(att["roll_deg"] - 10.0) < 1.0
        assert att["east_m_s"] > 0.3             # rolled right: accelerates to the right (east)
        assert abs(att["yaw_rate_deg_s"] - 30.0) < 3.0


def _pm(address: str):
    c = mavutil.mavlink_connection(address, source_system=255, source_component=190)
    hb = c.wait_heartbeat(timeout=10)
    assert hb is not None
    c.target_component = 1
    return c


def _wait(c, types, pred, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = c.recv_match(type=types, blocking=True, timeout=0.5)
        if m is not None and pred(m):
            return m
    return None


def _latest(c, msg_type: str, seconds: float):
    """The newest message of a type after reading for a while (skips what was queued)."""
    last, end = None, time.monotonic() + seconds
    while time.monotonic() < end:
        m = c.recv_match(type=msg_type, blocking=True, timeout=0.2)
        last = m or last
    return last


def test_offboard_needs_a_live_stream_and_loss_triggers_the_failsafe():
    with live_vehicle(speed_factor=2.0) as v:
        c = _pm(v.pymavlink_address)
        land = struct.unpack("<f", struct.pack("<i", 4))[0]            # INT32 4 = Land, bytewise
        c.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", land, M.MAV_PARAM_TYPE_INT32)
        assert _wait(c, "PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT", 3)
        c.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        ack = _wait(c, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE, 3)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED        # no stream yet
        c.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        mask = 0b110111111000                                          # position + yaw
        start = time.monotonic()
        accepted = False
        while time.monotonic() - start < 6.0:
            c.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask,
                                                     0, 0, -5.0, 0, 0, 0, 0, 0, 0, 0.0, 0)
            if not accepted and time.monotonic() - start > 0.5:
                c.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
                ack = _wait(c, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE, 1)
                accepted = ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
                assert accepted
            time.sleep(0.05)                                            # 20 Hz wall clock
        stopped = time.monotonic()                                      # the stream dies
        hb = _wait(c, "HEARTBEAT", lambda m: m.get_srcComponent() == 1, 3)
        assert hb.custom_mode == 6 << 16                                # OFFBOARD
        pos = _latest(c, "LOCAL_POSITION_NED", 0.5)
        assert abs(pos.z + 5.0) < 0.5                                   # flew the setpoint
        text = _wait(c, "STATUSTEXT", lambda m: "Failsafe" in m.text, 10)
        assert text is not None and "landing" in text.text
        assert time.monotonic() - stopped >= 0.9                        # COM_OF_LOSS_T = 1 s
        hb = _wait(c, "HEARTBEAT", lambda m: m.custom_mode == (4 << 16) | (6 << 24), 5)
        assert hb is not None                                           # AUTO.LAND
        c.close()


def test_mavsdk_mission_upload_download_fly_pause_resume_and_clear():
    with live_vehicle(speed_factor=5.0) as v:
        progress = mavsdk_mission.run(v.mavsdk_address, 120.0)
        currents = [cur for cur, _ in progress]
        assert currents == sorted(currents) and currents[-1] == 4 and progress[-1] == (4, 4)
        assert len(set(currents)) >= 3

        async def roundtrip() -> tuple[list, int]:
            mavsdk, system = await connect(v.mavsdk_address, 20.0)
            mis = MissionAsync(system)
            items = [MissionItem(latitude_deg=47.3978 + k * 1e-4, longitude_deg=8.5456,
                                 relative_altitude_m=10.0 + k, speed_m_s=4.0,
                                 is_fly_through=False, acceptance_radius_m=1.5) for k in range(4)]
            await mis.upload_mission(MissionPlan(items))
            back = (await mis.download_mission()).mission_items
            await mis.clear_mission()
            after = (await mis.download_mission()).mission_items
            del mavsdk
            return [(i, b) for i, b in zip(items, back)], len(back), len(after)

        pairs, n_back, n_after = asyncio.run(asyncio.wait_for(roundtrip(), 60))
        assert n_back == 4 and n_after == 0
        for a, b in pairs:
            assert abs(a.latitude_deg - b.latitude_deg) < 1e-7
            assert abs(a.relative_altitude_m - b.relative_altitude_m) < 1e-3
            assert abs(a.speed_m_s - b.speed_m_s) < 1e-3


def test_pymavlink_do_jump_mission_and_invalid_upload_keeps_old_mission():
    with live_vehicle(speed_factor=10.0) as v:
        c = _pm(v.pymavlink_address)
        items = pmu.build_items(jump_to=1, repeats=2)
        items = [(f, cmd, p1, p2, p3, p4, x, y, z) for f, cmd, p1, p2, p3, p4, x, y, z in items]
        assert len(items) == 20 and pmu.upload(c, items) == M.MAV_MISSION_ACCEPTED
        bad = [items[0], (M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 5, 5,
                          -3.0)]
        assert pmu.upload(c, bad) == M.MAV_MISSION_UNSUPPORTED_FRAME
        assert len(pmu.download(c)) == 20                                # the old one survives
        c.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        c.mav.command_long_send(1, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
        reached = []
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            m = c.recv_match(type=["MISSION_ITEM_REACHED", "HEARTBEAT"], blocking=True,
                             timeout=1)
            if m is None:
                continue
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
            elif reached and reached[-1] == 19 and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
                break
        laps = [s for s in reached if s == 17]
        assert len(laps) == 3                       # the circle flown once plus 2 jumps
        assert reached.count(18) == 3 and reached[-1] == 19
        assert reached[:2] == [0, 1]
        cur = _wait(c, "MISSION_CURRENT", lambda m: True, 3)
        assert cur.mission_state == 5               # COMPLETE
        c.close()


def test_fence_and_rally_are_stored_and_set_current_is_answered():
    with live_vehicle(speed_factor=5.0) as v:
        c = _pm(v.pymavlink_address)
        fence = [(M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4, 0, 0, 0,
                  473970000 + k * 1000, 85450000 + (k % 2) * 1000, 0.0) for k in range(4)]
        for mtype, items in ((1, fence), (0, pmu.build_items())):
            c.mav.mission_count_send(1, 1, len(items), mtype)
            while True:
                m = c.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True,
                                 timeout=3)
                assert m is not None
                if m.get_type() == "MISSION_ACK":
                    assert m.type == M.MAV_MISSION_ACCEPTED and m.mission_type == mtype
                    break
                f, cmd, p1, p2, p3, p4, x, y, z = items[m.seq]
                c.mav.mission_item_int_send(1, 1, m.seq, f, cmd, 0, 1, p1, p2, p3, p4, x, y, z,
                                            mtype)
        c.mav.mission_request_list_send(1, 1, 1)
        assert c.recv_match(type="MISSION_COUNT", blocking=True, timeout=3).count == 4
        c.mav.mission_request_int_send(1, 1, 2, 1)
        item = c.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=3)
        assert (item.command, item.x, item.y, item.mission_type) == (fence[2][1], fence[2][6],
                                                                     fence[2][7], 1)
        c.mav.mission_set_current_send(1, 1, 7)
        cur = _wait(c, "MISSION_CURRENT", lambda m: m.seq == 7, 3)
        assert cur is not None and cur.total == 20
        c.close()
