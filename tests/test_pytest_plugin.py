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
