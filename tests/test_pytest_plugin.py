"""The installed pytest plugin, used the way a user would: a mission test and a failing test."""

from __future__ import annotations

USER_TESTS = '''
import asyncio
import math

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.logging import log_subscribe

log_subscribe(lambda *a: True)


async def fly_mission(address):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    drone = Mavsdk(cfg)
    await drone.add_any_connection(address)
    system = await drone.first_autopilot(timeout_s=10.0)
    tel, act, mis = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)
    while not await tel.health_all_ok():
        await asyncio.sleep(0.1)
    home = await tel.position()
    while not math.isfinite(home.latitude_deg):
        await asyncio.sleep(0.1)
        home = await tel.position()
    items = [MissionItem(latitude_deg=home.latitude_deg + dn / 111195.0,
                         longitude_deg=home.longitude_deg, relative_altitude_m=5.0,
                         speed_m_s=5.0, is_fly_through=False, acceptance_radius_m=1.0)
             for dn in (8.0, 16.0)]
    await mis.upload_mission(MissionPlan(items))
    await act.arm()
    await mis.start_mission()
    while not await mis.is_mission_finished():
        await asyncio.sleep(0.2)
    north = (await tel.position_velocity_ned()).position.north_m
    del drone, cfg
    return north


def test_my_mission(sitl_vehicle):
    north = asyncio.run(asyncio.wait_for(fly_mission(sitl_vehicle.mavsdk_address), 90))
    assert abs(north - 16.0) < 1.5


def test_deliberately_failing(sitl_vehicle):
    assert sitl_vehicle.mavsdk_address.startswith("udpin://")
    assert False, "this test fails on purpose"
'''


def test_plugin_flies_a_mission_and_reports_the_tlog_of_a_failure(pytester):
    pytester.makepyfile(test_user=USER_TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--sitl-speed-factor", "5")
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(["*vehicle telemetry log (tlog): *vehicle1.tlog*"])
    line = next(ln for ln in result.outlines if "vehicle telemetry log (tlog):" in ln)
    path = line.split("(tlog): ")[1].strip()
    import os

    assert os.path.getsize(path) > 1000      # the failing test's vehicle really logged


SHARED_TESTS = '''
import os, struct, time
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
M = mavutil.mavlink


def _conn(v):
    c = mavutil.mavlink_connection(v.pymavlink_address, source_system=255, source_component=190)
    assert c.wait_heartbeat(timeout=10)
    return c


def test_a_changes_things(sitl_vehicle):
    c = _conn(sitl_vehicle)
    c.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 7.0, M.MAV_PARAM_TYPE_REAL32)
    assert c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3).param_value == 7.0
    c.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    c.mav.command_long_send(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, float("nan"),
                            float("nan"), float("nan"), float("nan"))
    end = time.monotonic() + 20
    while time.monotonic() < end:
        m = c.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1)
        if m and m.relative_alt > 3000:
            break
    assert m.relative_alt > 3000
    c.close()


def test_b_starts_fresh(sitl_vehicle):
    c = _conn(sitl_vehicle)
    c.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
    assert c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3).param_value == 2.5
    hb = c.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    pos = c.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=3)
    assert abs(pos.relative_alt) < 100
    c.close()
'''


def test_shared_vehicle_is_reset_between_tests(pytester):
    pytester.makepyfile(test_shared=SHARED_TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--sitl-shared",
                                           "--sitl-speed-factor", "5")
    result.assert_outcomes(passed=2)


SWARM_TESTS = '''
import os
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
M = mavutil.mavlink


def test_third_vehicle_flies_alone(sitl_vehicle):
    assert sitl_vehicle.count == 3
    c = mavutil.mavlink_connection(sitl_vehicle.mavsdk_address_of(2).replace("udpin://", "udpin:"),
                                   source_system=255, source_component=190)
    hb = c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    assert hb.get_srcSystem() == 3
    c.mav.param_set_send(3, 1, b"MIS_TAKEOFF_ALT", 6.0, M.MAV_PARAM_TYPE_REAL32)
    assert c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3).param_value == 6.0
    c.close()


def test_and_is_reset_afterwards(sitl_vehicle):
    c = mavutil.mavlink_connection(sitl_vehicle.mavsdk_address_of(2).replace("udpin://", "udpin:"),
                                   source_system=255, source_component=190)
    assert c.wait_heartbeat(timeout=10)   # udpin answers whoever spoke last
    c.mav.param_request_read_send(3, 1, b"MIS_TAKEOFF_ALT", -1)
    assert c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3).param_value == 2.5
    c.close()
'''


def test_plugin_count_gives_a_swarm_and_shared_mode_resets_every_vehicle(pytester):
    pytester.makepyfile(test_swarm=SWARM_TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--sitl-shared",
                                           "--sitl-count", "3", "--sitl-speed-factor", "5")
    result.assert_outcomes(passed=2)
