"""The installed pytest plugin, used the way a user would (pytester runs each user test file
with pytest in a temporary directory): mission tests with the ground truth, STATUSTEXTs, fault
injection and lockstep; a failing test's report; the shared vehicle's reset."""

from __future__ import annotations

import os
import time

from live_vehicle import ROOT, live_vehicle

EXAMPLE = ROOT / "examples" / "test_my_mission.py"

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
    truth = sitl_vehicle.truth()               # the simulator's own state, not telemetry
    assert abs(truth.pos_ned_m[0] - 16.0) < 1.5 and abs(truth.altitude_m - 5.0) < 0.5
    assert truth.t_s > 5.0 and truth.speed_mps < 1.0
    texts = sitl_vehicle.statustexts()
    assert texts.index("Armed") < texts.index("Mode: AUTO.MISSION") < \
        texts.index("Mission finished"), texts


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


def test_the_documented_user_mission_test_passes_in_lockstep(pytester):
    """examples/test_my_mission.py (the test docs/testing.md shows) in a directory of its own:
    a mission, truth and STATUSTEXTs, a motor failure and the crash, on a stepped clock."""
    pytester.makepyfile(test_my_mission=EXAMPLE.read_text())
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--sitl-lockstep", "-v")
    result.assert_outcomes(passed=1)


ENV_TESTS = '''
import os


def test_no_fixture_no_environment():
    assert "MAVLINK20" not in os.environ
    assert not any(k.startswith("PX4_") for k in os.environ)


def test_the_fixture_changes_nothing_either(sitl_vehicle):
    assert "MAVLINK20" not in os.environ
    sitl_vehicle.inject_failure("gps", "off")           # the harness's own link at work
    assert sitl_vehicle.wait_for_statustext("Failure injected: gps off").sysid == 1
    assert "MAVLINK20" not in os.environ
'''


def test_the_plugin_sets_nothing_in_the_environment(pytester, monkeypatch):
    monkeypatch.delenv("MAVLINK20", raising=False)
    pytester.makepyfile(test_env=ENV_TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=2)


def test_a_chatty_vehicle_never_blocks_on_its_output(tmp_path):
    """5000 refused parameter sets are 5000 console lines (far more than a pipe holds): the
    harness reads them as they come, so the vehicle keeps answering and nothing is lost."""
    with live_vehicle(instrumented=True, speed_factor=5.0, log_dir=tmp_path) as v:
        link = v.command_link()
        msg = link.M.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0,
                                                link.M.MAV_PARAM_TYPE_REAL32)
        for k in range(5000):
            link._send(msg)
            if k % 200 == 0:
                time.sleep(0.01)   # the vehicle's inbox holds 4096 messages
        deadline = time.monotonic() + 30
        while v.statustexts().count("Param set denied: unknown parameter NO_SUCH_PARAM") < 5000:
            assert time.monotonic() < deadline, len(v.statustexts())
            time.sleep(0.1)
        assert link.set_param("SYS_FAILURE_EN", 1) == 1   # still answering at once
        assert v.proc.poll() is None
        t0 = v.sim_time_s
        time.sleep(0.5)
        assert v.sim_time_s > t0 + 1.0                      # and still flying at x5
    assert "Traceback" not in v.stderr


def test_the_harness_link_silences_every_stream_of_its_link():
    from sitl.links.mavlink.messages import DEFAULT_RATES_HZ, LinkProfile
    from sitl.testing.command_link import STREAMS
    from pymavlink.dialects.v20 import common as mav

    streamed = {mav.mavlink_map[i].msgname for i in DEFAULT_RATES_HZ[LinkProfile.NORMAL]}
    assert set(STREAMS) == streamed - {"HEARTBEAT"}


MISSION_TESTS = '''
import os
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
M = mavutil.mavlink


def test_starts_with_the_plan_loaded_and_flies_it(sitl_vehicle):
    c = mavutil.mavlink_connection(sitl_vehicle.pymavlink_address, source_system=255,
                                   source_component=190)
    assert c.wait_heartbeat(timeout=10)
    for mtype, n in ((0, 7), (1, 4), (2, 2)):
        c.mav.mission_request_list_send(1, 1, mtype)
        m = c.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
        assert (m.mission_type, m.count) == (mtype, n)
    c.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    c.mav.command_long_send(1, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    assert sitl_vehicle.wait_for_statustext("Mission finished", timeout_s=60).sysid == 1
    assert sitl_vehicle.truth().t_s > 30.0     # the whole plan, not a shortcut
    c.close()
'''


def test_plugin_mission_option_starts_the_vehicle_with_a_plan(pytester):
    pytester.makepyfile(test_plan=MISSION_TESTS)
    result = pytester.runpytest_subprocess(
        "-p", "no:cacheprovider", "--sitl-speed-factor", "10",
        "--sitl-mission", str(ROOT / "configs" / "missions" / "five_waypoints.plan"))
    result.assert_outcomes(passed=1)


SHARDED_TESTS = '''
from pymavlink import mavutil
M = mavutil.mavlink


def test_vehicle_4_of_a_sharded_swarm_takes_off_and_the_others_wait(sitl_vehicle):
    assert sitl_vehicle.count == 4
    assert sitl_vehicle.run_until(1.0) == 1.0               # the clock over both processes
    c = sitl_vehicle.command_link(3)                        # vehicle 4: the second worker's
    c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    c.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 2)               # Auto: Takeoff (MIS_TAKEOFF_ALT)
    t = sitl_vehicle.run_for(6.0)
    assert abs(t - 7.0) < 0.01
    assert sitl_vehicle.truth(3).altitude_m > 2.0           # truth, merged as it grows
    assert all(sitl_vehicle.truth(k).altitude_m < 0.1 for k in range(3))
    assert abs(sitl_vehicle.truth(0).t_s - sitl_vehicle.truth(3).t_s) < 0.03
'''


def test_plugin_count_works_across_processes_in_lockstep(pytester):
    pytester.makepyfile(test_sharded=SHARDED_TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--sitl-count", "4",
                                           "--sitl-processes", "2", "--sitl-lockstep")
    result.assert_outcomes(passed=1)
