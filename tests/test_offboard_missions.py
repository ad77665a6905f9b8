"""Offboard control and missions, as MAVSDK and pymavlink scripts drive them (real clients)."""

from __future__ import annotations

import asyncio
import math
import time

import mavsdk_mission
import mavsdk_offboard_attitude
import mavsdk_offboard_velocity_body
import pymavlink_mission_upload as pmu
from _mavsdk_common import connect
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, OffboardError, PositionNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from mavsdk.logging import log_subscribe
from pymavlink import mavutil

from conftest import (
    HOLD, LAND, MISSION, OFFBOARD, Item, armed, deg_e7, download, upload, wire,
)
from live_vehicle import live_vehicle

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


POSITION_YAW = 0b110111111000          # SET_POSITION_TARGET type_mask: position + yaw


def test_offboard_needs_a_live_stream_and_loss_triggers_the_failsafe(mavlink):
    with live_vehicle(speed_factor=2.0) as v:
        c = mavlink(v.pymavlink_address)
        assert c.set_param("COM_OBL_RC_ACT", 4).param_value != 0          # 4 = Land
        c.set_param("COM_OF_LOSS_T", 3.0)   # (PX4's 1 s: a loaded machine may stall seconds)
        ack = c.command(M.MAV_CMD_DO_SET_MODE, 1, 6)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED            # no stream yet
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        start = time.monotonic()
        accepted = None
        while time.monotonic() - start < 6.0:
            last_sent = time.monotonic()          # (before it leaves: the vehicle sees it later)
            c.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED,
                                                     POSITION_YAW, 0, 0, -5.0, 0, 0, 0, 0, 0,
                                                     0, 0.0, 0)
            if accepted is None and last_sent - start > 0.5:
                accepted = c.command(M.MAV_CMD_DO_SET_MODE, 1, 6).result
                assert accepted == M.MAV_RESULT_ACCEPTED
            time.sleep(0.05)                                              # 20 Hz wall clock
        stopped = c.mark()                                                # the stream dies
        went = c.heartbeat(lambda m: m.custom_mode == OFFBOARD, since=0)
        assert {m.custom_mode for m in c.messages("HEARTBEAT", since=c.index_of(went),
                                                  until=stopped)} == {OFFBOARD}   # stayed
        pos = c.messages("LOCAL_POSITION_NED", until=stopped)[-1]
        assert abs(pos.z + 5.0) < 0.5                                     # flew the setpoint
        rx = c.wait_rx("STATUSTEXT", lambda m: m.text.startswith("Failsafe"), 10.0, stopped)
        assert rx is not None, c.texts(stopped)
        assert rx.msg.text == "Failsafe: offboard signal lost, landing"
        # COM_OF_LOSS_T = 3 s on the client's clock (wall time, whatever the speed factor):
        # never before 3 s after the last setpoint left (its receipt is later still), and
        # soon after: the vehicle judges the stream every control period (2 ms of wall time
        # at 2x); 1 s more leaves room for a loaded machine, not for a watch on another clock
        # (sim time at 2x would fire at 1.5 s)
        assert 3.0 <= rx.t - last_sent <= 4.0, rx.t - last_sent
        hb = c.heartbeat(lambda m: m.custom_mode == LAND, 5.0, c.index_of(rx.msg))
        assert armed(hb)                                                  # AUTO.LAND


def _mission_items() -> list[MissionItem]:
    """Every MissionItem field MAVSDK carries through the mission protocol, varied."""
    cam = MissionItem.CameraAction
    act = MissionItem.VehicleAction
    return [
        MissionItem(latitude_deg=47.3978, longitude_deg=8.5456, relative_altitude_m=10.0,
                    speed_m_s=4.0, is_fly_through=False, gimbal_pitch_deg=-30.0,
                    gimbal_yaw_deg=15.0, camera_action=cam.TAKE_PHOTO, loiter_time_s=2.0,
                    camera_photo_interval_s=1.0, acceptance_radius_m=1.5, yaw_deg=90.0,
                    camera_photo_distance_m=math.nan, vehicle_action=act.NONE),
        MissionItem(latitude_deg=47.3979, longitude_deg=8.5457, relative_altitude_m=11.5,
                    speed_m_s=2.5, is_fly_through=True, gimbal_pitch_deg=-45.0,
                    gimbal_yaw_deg=0.0, camera_action=cam.START_PHOTO_INTERVAL,
                    loiter_time_s=math.nan, camera_photo_interval_s=2.5,
                    acceptance_radius_m=3.0, yaw_deg=-45.0, camera_photo_distance_m=math.nan,
                    vehicle_action=act.NONE),
        MissionItem(latitude_deg=47.398, longitude_deg=8.5455, relative_altitude_m=12.0,
                    speed_m_s=6.0, is_fly_through=False, gimbal_pitch_deg=-10.0,
                    gimbal_yaw_deg=-20.0, camera_action=cam.STOP_PHOTO_INTERVAL,
                    loiter_time_s=math.nan, camera_photo_interval_s=1.0,
                    acceptance_radius_m=0.5, yaw_deg=180.0, camera_photo_distance_m=math.nan,
                    vehicle_action=act.LAND),
    ]


FIELDS = ("latitude_deg", "longitude_deg", "relative_altitude_m", "speed_m_s", "is_fly_through",
          "gimbal_pitch_deg", "gimbal_yaw_deg", "camera_action", "loiter_time_s",
          "camera_photo_interval_s", "acceptance_radius_m", "yaw_deg",
          "camera_photo_distance_m", "vehicle_action")


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-6 * max(1.0, abs(a))
    return a == b


def test_mavsdk_mission_upload_download_fly_pause_resume_and_clear(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        gcs = mavlink(v.pymavlink_address)          # a ground station watching on the side
        watch = gcs.mark()
        progress = mavsdk_mission.run(v.mavsdk_address, 120.0)
        currents = [cur for cur, _ in progress]
        assert currents == sorted(currents) and currents[-1] == 4 and progress[-1] == (4, 4)
        assert len(set(currents)) >= 3

        # the pause, as the ground station saw it: Mission -> Hold (mission PAUSED, the vehicle
        # stops and stays) -> Mission again from the same item
        beats = [m for m in gcs.messages("HEARTBEAT", since=watch) if m.get_srcComponent() == 1]
        modes = [m.custom_mode for k, m in enumerate(beats)
                 if k == 0 or m.custom_mode != beats[k - 1].custom_mode]
        # (the return after the mission is a mission item: it flies in Mission mode)
        assert modes[modes.index(MISSION):] == [MISSION, HOLD, MISSION], modes
        first_mission = next(m for m in beats if m.custom_mode == MISSION)
        paused = next(m for m in beats[beats.index(first_mission):] if m.custom_mode == HOLD)
        resumed = next(m for m in beats[beats.index(paused):] if m.custom_mode == MISSION)
        p, r = gcs.index_of(paused), gcs.index_of(resumed)
        # MISSION_CURRENT says PAUSED all along (the mode heartbeat may trail a mode change by
        # one 50 Hz stream period, 20 ms of sim time, so the edges get 0.1 s); the vehicle
        # pauses on its item, not on the next one
        t_pause, t_resume = gcs.sim_s(paused), gcs.sim_s(resumed)
        during = [m for m in gcs.messages("MISSION_CURRENT", since=p, until=r)
                  if t_pause + 0.1 <= gcs.sim_s(m) <= t_resume - 0.1]
        assert during and all(m.mission_state == 4 for m in during), [
            (m.seq, m.mission_state, gcs.sim_s(m)) for m in during]      # MISSION_STATE_PAUSED
        seq_at_pause = gcs.messages("MISSION_CURRENT", since=watch, until=p)[-1].seq
        assert {m.seq for m in during} == {seq_at_pause}
        assert gcs.messages("MISSION_ITEM_REACHED", since=p, until=r) == []
        again = next(m for m in gcs.messages("MISSION_CURRENT", since=p) if m.mission_state == 3)
        assert again.seq == seq_at_pause                                  # ACTIVE, same item
        # and it stops where it is: it never speeds up again while paused (it was leaving a
        # waypoint, so unpaused it would accelerate at MPC_ACC_HOR, 3 m/s^2, towards the next)
        # and gets no further than its braking distance from there
        pos = gcs.messages("LOCAL_POSITION_NED", since=p, until=r)
        speed = [math.hypot(m.vx, m.vy) for m in pos]
        assert len(pos) > 20 and all(b <= a + 0.1 for a, b in zip(speed, speed[1:])), speed
        reach = speed[0] ** 2 / (2 * 3.0) + 0.3
        assert max(math.hypot(m.x - pos[0].x, m.y - pos[0].y) for m in pos) < reach
        moving = gcs.messages("LOCAL_POSITION_NED", since=r)
        assert max(math.hypot(m.vx, m.vy) for m in moving) > 3.0          # and on it went

        async def roundtrip() -> tuple[list, int]:
            mavsdk, system = await connect(v.mavsdk_address, 20.0)
            mis = MissionAsync(system)
            await mis.set_return_to_launch_after_mission(True)
            await mis.upload_mission(MissionPlan(_mission_items()))
            back = (await mis.download_mission()).mission_items
            rtl = await mis.get_return_to_launch_after_mission()
            await mis.clear_mission()
            after = (await mis.download_mission()).mission_items
            del mavsdk
            return back, rtl, after

        back, rtl, after = asyncio.run(asyncio.wait_for(roundtrip(), 60))
        assert rtl is True and after == []
        sent = _mission_items()
        assert len(back) == len(sent)
        for k, (a, b) in enumerate(zip(sent, back)):
            diff = [(f, getattr(a, f), getattr(b, f)) for f in FIELDS
                    if not _same(getattr(a, f), getattr(b, f))]
            assert diff == [], (k, diff)


def test_pymavlink_do_jump_mission_and_invalid_upload_keeps_old_mission(mavlink):
    with live_vehicle(speed_factor=10.0) as v:
        c = mavlink(v.pymavlink_address)
        raw = pmu.build_items(jump_to=1, repeats=2)
        items = [Item(f, cmd, p1, p2, p3, p4, x, y, z, current=int(k == 0))
                 for k, (f, cmd, p1, p2, p3, p4, x, y, z) in enumerate(raw)]
        assert len(items) == 20 and upload(c, items).type == M.MAV_MISSION_ACCEPTED
        assert [wire(i) for i in download(c)] == [wire(i) for i in items]   # field by field
        bad = [items[0], Item(M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_CMD_NAV_WAYPOINT, x=5, y=5,
                              z=-3.0)]
        assert upload(c, bad).type == M.MAV_MISSION_UNSUPPORTED_FRAME
        assert [wire(i) for i in download(c)] == [wire(i) for i in items]   # the old one stays
        start = c.mark()
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED
        last = c.expect("MISSION_ITEM_REACHED", lambda m: m.seq == 19, 90.0, start)
        c.heartbeat(lambda m: not armed(m), 30.0, c.index_of(last))          # landed home
        reached = [m.seq for m in c.messages("MISSION_ITEM_REACHED", since=start)]
        # takeoff, the circle once, then twice more from item 1 (the jump), then return
        assert reached == [0] + list(range(1, 19)) + list(range(1, 19)) * 2 + [19], reached
        cur = c.expect("MISSION_CURRENT", since=c.mark())
        assert cur.mission_state == 5                                        # COMPLETE


def test_fence_and_rally_are_stored_and_returned_exactly_and_set_current_is_answered(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        fence = [Item(M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4.0,
                      x=473970000 + k * 1000, y=85450000 + (k % 2) * 1000)
                 for k in range(4)] + [
            Item(M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 7.5,
                 x=473975000, y=85452000)]
        rally = [Item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_RALLY_POINT,
                      x=x, y=y, z=z) for x, y, z in ((*deg_e7(30.0, -10.0), 15.0),
                                                     (*deg_e7(-20.0, 25.0), 22.5))]
        mission = [Item(f, cmd, p1, p2, p3, p4, x, y, z) for f, cmd, p1, p2, p3, p4, x, y, z
                   in pmu.build_items()]
        for mtype, items in ((M.MAV_MISSION_TYPE_FENCE, fence), (M.MAV_MISSION_TYPE_RALLY, rally),
                             (M.MAV_MISSION_TYPE_MISSION, mission)):
            ack = upload(c, items, mtype)
            assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, mtype)
        for mtype, items in ((M.MAV_MISSION_TYPE_FENCE, fence), (M.MAV_MISSION_TYPE_RALLY, rally),
                             (M.MAV_MISSION_TYPE_MISSION, mission)):
            assert [wire(i) for i in download(c, mtype)] == [wire(i) for i in items], mtype
        mark = c.mark()
        c.mav.mission_set_current_send(1, 1, 7)
        cur = c.expect("MISSION_CURRENT", lambda m: m.seq == 7, 3.0, mark)
        assert cur.total == 20
        assert all(m.seq == 7 for m in c.messages("MISSION_CURRENT", since=c.index_of(cur)))
