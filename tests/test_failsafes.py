"""Failsafes (sitl.autopilot.failsafe): each one triggered, its reaction and its STATUSTEXT.

Most run in-process on the Python API (sim time, deterministic); two run end to end against a
live `sitl run` with a pymavlink ground station: a fence uploaded over the mission protocol and
breached, and the GCS link lost when the ground station stops its heartbeats.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink import mavutil

from conftest import HOLD, HOME, LAND, RTL, api_sim, armed, deg_e7, quiet
from live_vehicle import live_vehicle
from sitl.api import Sim, Vehicle
from sitl.autopilot import commands as cmd
from sitl.autopilot import geofence as gf
from sitl.autopilot.mission import MissionItem
from sitl.autopilot.modes import FlightMode, Severity
from sitl.autopilot.setpoint import SP_POS, SP_VEL, SetpointKind
from sitl.physics.rotation import euler_to_quat
from sitl.sensors.geo import ned_to_geodetic

M = mavutil.mavlink
STATUSTEXT_MAX = 50                      # characters a STATUSTEXT carries


def _fly(alt_m: float = 10.0, **params: float) -> tuple[Sim, Vehicle]:
    """One vehicle hovering at alt_m in Hold, parameters set, events drained."""
    sim = api_sim(params=params)
    v = sim.vehicle(0)
    assert v.command(cmd.Arm()).accepted and v.command(cmd.Takeoff(alt_m)).accepted
    sim.run_until(4.0 + alt_m / 1.5)
    assert v.mode is FlightMode.HOLD and abs(v.truth.pos_ned_m[2] + alt_m) < 0.2
    v.events()
    return sim, v


def _texts(v: Vehicle) -> list[str]:
    out = []
    for n in v.events():
        assert len(n.text) <= STATUSTEXT_MAX, f"STATUSTEXT would be cut: {n.text!r}"
        out.append(n.text)
    return out


def _run_collect(sim: Sim, v: Vehicle, seconds: float, step_s: float = 0.1) -> list[str]:
    texts: list[str] = []
    for _ in range(int(round(seconds / step_s))):
        sim.run_for(step_s)
        texts += _texts(v)
    return texts


# --------------------------------------------------------------------------- crash detection
def test_motor_failure_in_hover_falls_as_physics_says_and_reports_a_crash():
    sim, v = _fly(10.0)
    v.fail_motor(0)
    t0 = sim.t_s
    heights, speeds, texts = [], [], []
    while v.armed and sim.t_s - t0 < 5.0:
        sim.run_for(0.02)
        heights.append(-v.truth.pos_ned_m[2])
        speeds.append(v.truth.vel_ned_mps[2])
        texts += _texts(v)
    # no magic recovery: down it goes, far faster than any landing, and hits the ground
    assert max(speeds) > 6.0
    assert heights[-1] < 0.05
    assert 1.0 < sim.t_s - t0 < 3.0     # 10 m with 3 of 4 rotors: about a free fall
    crash = [t for t in texts if t.startswith("Crash detected: impact at")]
    assert len(crash) == 1 and "Disarmed" in texts
    speed_said = float(crash[0].split("at ")[1].split(" m/s")[0])
    assert abs(speed_said - max(speeds)) < 1.5
    assert not v.armed and v.crashed
    sim.run_for(1.0)
    res = v.command(cmd.Arm())
    assert not res.accepted and "crash" in res.reason
    assert v.command(cmd.Reboot()).accepted          # a reboot clears the crashed state
    assert not v.crashed and v.command(cmd.Arm()).accepted


def test_tilt_near_the_ground_is_a_crash_and_in_the_air_a_warning():
    # impact detection off: only the attitude check may fire
    # (a 75 deg attitude setpoint needs the tilt limit raised: offboard setpoints are clamped)
    sim, v = _fly(2.0, FD_CRASH_VZ=0.0, MPC_TILTMAX_AIR=80.0)
    q = euler_to_quat(math.radians(75.0), 0.0, 0.0)
    v.offboard(SetpointKind.ATTITUDE, q=q, thrust=0.6)
    assert v.command(cmd.SetMode(FlightMode.OFFBOARD)).accepted
    texts = []
    t0 = sim.t_s
    while v.armed and sim.t_s - t0 < 3.0:
        v.offboard(SetpointKind.ATTITUDE, q=q, thrust=0.6)   # a 20 Hz stream
        sim.run_for(0.05)
        texts += _texts(v)
    assert "Critical failure detected: attitude" in texts   # beyond FD_FAIL_R above 1 m
    assert any(t.startswith("Crash detected: tilt 7") for t in texts), texts
    assert not v.armed and v.crashed
    assert sim.t_s - t0 < 2.0


def test_tilt_below_the_limit_and_a_normal_landing_are_not_crashes():
    sim, v = _fly(3.0)
    v.offboard(SetpointKind.ATTITUDE, q=euler_to_quat(math.radians(45.0), 0.0, 0.0), thrust=0.75)
    assert v.command(cmd.SetMode(FlightMode.OFFBOARD)).accepted
    texts = _run_collect(sim, v, 0.6)
    assert v.armed and not any("failure" in t or "Crash" in t for t in texts)
    assert v.command(cmd.Land()).accepted
    texts = _run_collect(sim, v, 12.0)
    assert "Landing detected" in texts and not any("Crash" in t for t in texts)
    assert not v.crashed


# -------------------------------------------------------------------------------- battery
def _set_remaining(sim: Sim, fraction: float) -> None:
    b = sim.simulation.battery
    b.consumed_mah[0] = (1.0 - fraction) * b.capacity_mah[0]


def test_battery_levels_warn_once_each_and_act_return_at_critical_land_at_emergency():
    sim, v = _fly(10.0, COM_LOW_BAT_ACT=3, RTL_RETURN_ALT=10.0)
    assert v.command(cmd.Reposition(north_m=15.0)).accepted
    sim.run_for(5.0)
    _texts(v)
    _set_remaining(sim, 0.14)
    texts = _run_collect(sim, v, 1.0)
    assert texts == ["Low battery level! Return advised (14%)"]
    assert v.mode is FlightMode.HOLD                        # low: a warning only
    _set_remaining(sim, 0.06)
    texts = _run_collect(sim, v, 1.0)
    assert texts[:3] == ["Critical battery level! Land now (6%)",
                         "Failsafe: battery critical, returning", "Mode: AUTO.RTL"]
    assert v.mode is FlightMode.RTL
    _set_remaining(sim, 0.04)
    texts = _run_collect(sim, v, 1.0)
    assert texts[:3] == ["Emergency battery level! Land now (4%)",
                         "Failsafe: battery emergency, landing", "Mode: AUTO.LAND"]
    assert v.mode is FlightMode.LAND
    texts = _run_collect(sim, v, 20.0)
    assert not any("battery" in t for t in texts)            # each level said once
    assert "Landing detected" in texts and not v.armed
    assert v.truth.pos_ned_m[0] > 1.0   # landed where it was, not back at home


@pytest.mark.parametrize("action,critical_mode", [(0, FlightMode.HOLD), (1, FlightMode.RTL),
                                                  (2, FlightMode.LAND)])
def test_battery_action_parameter_and_a_draining_battery(action, critical_mode):
    sim, v = _fly(5.0, COM_LOW_BAT_ACT=action)
    b = sim.simulation.battery
    b.capacity_mah[0] = 400.0          # a small battery: hovering drains ~1.5 %/s
    _set_remaining(sim, 0.2)
    texts, t0 = [], sim.t_s
    while v.mode is FlightMode.HOLD and sim.t_s - t0 < 15.0:
        texts += _run_collect(sim, v, 0.1)
    assert any(t.startswith("Low battery level!") for t in texts)
    assert any(t.startswith("Critical battery level!") for t in texts) or action == 0
    assert v.mode is critical_mode
    rem = 1.0 - b.consumed_mah[0] / b.capacity_mah[0]
    if action:
        assert 0.05 < rem <= 0.07           # acted right at BAT_CRIT_THR
    else:
        assert rem < 0.05                   # warnings only, down to the emergency level
        assert any(t.startswith("Emergency battery level!") for t in texts)


# ------------------------------------------------------------------------------ GCS link
def test_gcs_link_loss_on_sim_time_returns_and_regain_is_reported():
    sim, v = _fly(10.0, NAV_DLL_ACT=2, COM_DL_LOSS_T=5.0, RTL_RETURN_ALT=10.0)
    texts = []
    for _ in range(10):                         # a GCS heartbeat every second: all fine
        v.gcs_heartbeat()
        silent_from = sim.t_s
        texts += _run_collect(sim, v, 1.0)
    assert texts == [] and v.mode is FlightMode.HOLD
    while "Connection to ground station lost" not in texts:
        texts += _run_collect(sim, v, 0.1)
        assert sim.t_s - silent_from < 6.0
    assert 5.0 <= sim.t_s - silent_from <= 5.25   # COM_DL_LOSS_T of sim time
    texts += _run_collect(sim, v, 0.2)
    assert "Failsafe: no GCS connection, returning" in texts and v.mode is FlightMode.RTL
    v.gcs_heartbeat()
    assert _run_collect(sim, v, 0.3) == ["GCS connection regained"]
    assert v.mode is FlightMode.RTL               # the failsafe action is not undone


def test_gcs_link_loss_disabled_by_default_and_never_without_a_first_heartbeat():
    sim, v = _fly(5.0)                                  # NAV_DLL_ACT = 0 (PX4's default)
    assert _run_collect(sim, v, 20.0) == []             # no GCS ever: nothing to lose
    v.gcs_heartbeat()
    texts = _run_collect(sim, v, 12.0)
    assert texts == ["Connection to ground station lost"]   # COM_DL_LOSS_T = 10 s
    assert v.mode is FlightMode.HOLD


# ------------------------------------------------------------------------------ GPS loss
def test_gps_loss_descends_without_position_and_blocks_arming_until_regained():
    sim, v = _fly(10.0, COM_POS_FS_DELAY=1.0)
    sensors = sim.simulation.sensors
    sensors.gps_fix_type[0] = 0                # what fault injection sets: no fix
    texts = _run_collect(sim, v, 0.8)
    assert texts == [] and v.mode is FlightMode.HOLD     # shorter than COM_POS_FS_DELAY
    texts = _run_collect(sim, v, 0.4)
    assert texts[:3] == ["GPS lost: no position estimate", "Failsafe: no position, descending",
                         "Mode: AUTO.LAND"]
    sp = sim.simulation.setpoints[0]
    assert np.isnan(sp[SP_POS][:2]).all() and np.isnan(sp[SP_VEL][:2]).all()
    assert sp[SP_VEL][2] > 0.5                              # descending
    # a mode switch does not bring the position back: the failsafe takes over again
    assert v.command(cmd.SetMode(FlightMode.HOLD)).accepted
    texts = _run_collect(sim, v, 0.3)
    assert "Failsafe: no position, descending" in texts and v.mode is FlightMode.LAND
    # without position nothing holds it against a side force: it drifts while descending
    east0 = v.truth.pos_ned_m[1]
    v.push(force_frd_n=(0.0, 1.0, 0.0))
    texts = _run_collect(sim, v, 25.0)
    assert "Landing detected" in texts and not v.armed
    assert v.truth.pos_ned_m[1] - east0 > 2.0
    res = v.command(cmd.Arm())
    assert not res.accepted and "no position" in res.reason
    assert _texts(v) == ["Arming denied: no position (GPS)"]
    sensors.gps_fix_type[0] = 3
    assert _run_collect(sim, v, 0.3) == ["GPS fix regained: position valid"]
    assert v.command(cmd.Arm()).accepted


def test_land_with_position_holds_against_the_same_side_force():
    """The control run of the GPS test: with position, Land keeps its spot."""
    sim, v = _fly(10.0)
    assert v.command(cmd.Land()).accepted
    east0 = v.truth.pos_ned_m[1]
    v.push(force_frd_n=(0.0, 1.0, 0.0))
    _run_collect(sim, v, 25.0)
    assert not v.armed and abs(v.truth.pos_ned_m[1] - east0) < 0.5


# ------------------------------------------------------------------------------ geofence
@pytest.mark.parametrize("action,mode,armed", [
    (1, FlightMode.HOLD, True),    # warning: keeps going where it was sent
    (2, FlightMode.HOLD, True),
    (3, FlightMode.RTL, True),
    (4, FlightMode.HOLD, False),   # terminate: rotors off
    (5, FlightMode.LAND, True),
])
def test_geofence_max_distance_each_action(action, mode, armed):
    sim, v = _fly(10.0, GF_ACTION=action, GF_MAX_HOR_DIST=15.0, RTL_RETURN_ALT=10.0)
    assert v.command(cmd.Reposition(north_m=30.0)).accepted
    texts, t0 = [], sim.t_s
    while not any(t.startswith("Geofence breached") for t in texts):
        texts += _run_collect(sim, v, 0.1)
        assert sim.t_s - t0 < 10.0
    north = v.truth.pos_ned_m[0]
    assert 15.0 < north < 16.5                     # caught within one check of the line
    breach = [t for t in texts if t.startswith("Geofence breached")]
    assert breach == [f"Geofence breached: {north:.0f} m from home (max 15)"] or \
        breach[0].endswith("m from home (max 15)")
    texts += _run_collect(sim, v, 0.3)
    assert v.mode is mode and v.armed is armed
    verb = {1: None, 2: "holding position", 3: "returning", 4: "terminating", 5: "landing"}
    if verb[action]:
        assert f"Failsafe: geofence, {verb[action]}" in texts
    else:
        assert not any(t.startswith("Failsafe") for t in texts)
    texts += _run_collect(sim, v, 12.0)
    north = v.truth.pos_ned_m[0]
    if action == 1:
        assert north > 29.0                        # it was only warned
    elif action == 3:
        assert abs(north) < 1.0 and "Geofence: back inside" in texts
    elif action in (2, 5):
        assert 15.0 < north < 20.0
    assert texts.count(breach[0]) <= 1              # said once per breach


def test_geofence_max_height_holds():
    sim, v = _fly(8.0, GF_MAX_VER_DIST=12.0)       # GF_ACTION = 2 (hold), PX4's default
    assert v.command(cmd.Reposition(down_m=-25.0)).accepted
    texts = _run_collect(sim, v, 12.0)
    assert any(t.startswith("Geofence breached: 12 m above home") or
               t.startswith("Geofence breached: 13 m above home") for t in texts), texts
    assert "Failsafe: geofence, holding position" in texts and v.mode is FlightMode.HOLD
    assert 12.0 < -v.truth.pos_ned_m[2] < 14.0


def _fence_item(seq: int, command: int, north_m: float, east_m: float,
                param1: float) -> MissionItem:
    x, y = deg_e7(north_m, east_m)
    return MissionItem(seq, 5, command, 0, 1, param1, 0.0, 0.0, 0.0, x, y, 0.0, 1)


def _polygon(first_seq: int, command: int, corners: list[tuple[float, float]]) -> list[MissionItem]:
    return [_fence_item(first_seq + k, command, n, e, len(corners))
            for k, (n, e) in enumerate(corners)]


def test_fence_geometry_inclusion_exclusion_and_bad_items():
    box = [(-50.0, -50.0), (-50.0, 50.0), (50.0, 50.0), (50.0, -50.0)]
    hole = [(10.0, -5.0), (10.0, 5.0), (20.0, 5.0), (20.0, -5.0)]
    items = _polygon(0, gf.FENCE_POLYGON_INCLUSION, box) + \
        _polygon(4, gf.FENCE_POLYGON_EXCLUSION, hole) + \
        [_fence_item(8, gf.FENCE_CIRCLE_EXCLUSION, -30.0, 0.0, 5.0),
         _fence_item(9, gf.FENCE_CIRCLE_INCLUSION, 0.0, 100.0, 10.0)]
    fence = gf.build_fence(items, HOME)
    assert len(fence.areas) == 4 and fence.problems == ()
    for (n, e), inside in {(0.0, 0.0): True, (15.0, 0.0): False, (15.0, 8.0): True,
                           (-30.0, 3.0): False, (-30.0, 6.0): True, (60.0, 0.0): False,
                           (0.0, 105.0): True, (0.0, 115.0): False}.items():
        assert fence.contains(n, e) is inside, (n, e)
    assert gf.Fence().contains(1e6, 1e6)              # no fence: everywhere is inside
    bad = _polygon(0, gf.FENCE_POLYGON_INCLUSION, box[:2]) + \
        [_fence_item(2, gf.FENCE_CIRCLE_INCLUSION, 0.0, 0.0, -1.0),
         _fence_item(3, 16, 0.0, 0.0, 0.0)] + _polygon(4, gf.FENCE_POLYGON_EXCLUSION, hole)
    fence = gf.build_fence(bad, HOME)
    assert len(fence.areas) == 1 and len(fence.problems) == 3
    assert "polygon at item 0 (2 vertices)" in fence.problems[0]


def test_uploaded_exclusion_polygon_breach_lands():
    sim, v = _fly(10.0, GF_ACTION=5)
    # (the API has no mission transfer: the items go where the mission protocol puts them;
    # test_fence_uploaded_over_the_mission_protocol_and_breached_returns does it over MAVLink)
    sim.simulation.autopilots[0].set_plan(1, _polygon(0, gf.FENCE_POLYGON_EXCLUSION,
                            [(10.0, -10.0), (10.0, 10.0), (20.0, 10.0), (20.0, -10.0)]))
    assert _texts(v) == ["Geofence uploaded: 1 areas"]
    assert v.command(cmd.Reposition(north_m=30.0)).accepted
    texts = _run_collect(sim, v, 6.0)
    assert "Geofence breached: outside the fence" in texts
    assert "Failsafe: geofence, landing" in texts and v.mode is FlightMode.LAND
    assert 10.0 < v.truth.pos_ned_m[0] < 16.0        # braked from 5 m/s


# ----------------------------------------------------------------- end to end, pymavlink
def _takeoff(c) -> None:
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    mark = c.mark()
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
                     math.nan).result == M.MAV_RESULT_ACCEPTED
    c.expect_text("Takeoff complete", 15.0, mark)


def test_fence_uploaded_over_the_mission_protocol_and_breached_returns(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        c.gcs_heartbeats()
        c.set_param("GF_ACTION", 3)
        c.set_param("RTL_RETURN_ALT", 5.0)
        lat, lon = deg_e7(0.0, 0.0)
        mark = c.mark()
        c.mav.mission_count_send(1, 1, 1, M.MAV_MISSION_TYPE_FENCE)
        req = c.expect(("MISSION_REQUEST_INT", "MISSION_REQUEST"),
                       lambda m: m.mission_type == M.MAV_MISSION_TYPE_FENCE, 3.0, mark)
        assert req.seq == 0
        c.mav.mission_item_int_send(1, 1, 0, M.MAV_FRAME_GLOBAL_INT,
                                    M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0, 1, 12.0, 0, 0, 0,
                                    lat, lon, 0.0, M.MAV_MISSION_TYPE_FENCE)
        ack = c.expect("MISSION_ACK", lambda m: m.mission_type == M.MAV_MISSION_TYPE_FENCE, 3.0,
                       mark)
        assert ack.type == M.MAV_MISSION_ACCEPTED
        c.expect_text("Geofence uploaded: 1 areas", 3.0, mark)
        mark = c.mark()
        c.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_FENCE)   # it is stored
        count = c.expect("MISSION_COUNT", lambda m: m.mission_type == 1, 3.0, mark)
        assert count.count == 1
        _takeoff(c)
        north_lat, north_lon, _ = ned_to_geodetic(40.0, 0.0, 0.0, *HOME)
        mark = c.mark()
        assert c.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, north_lat, north_lon,
                         math.nan).result == M.MAV_RESULT_ACCEPTED
        breach = c.expect_text("Geofence breached", 15.0, mark)
        assert breach.text == "Geofence breached: outside the fence"
        assert breach.severity == Severity.CRITICAL
        k = c.index_of(breach)
        c.expect_text("Failsafe: geofence, returning", 2.0, k)
        c.heartbeat(lambda m: m.custom_mode == RTL, 3.0, mark)
        pos = c.expect("LOCAL_POSITION_NED", since=k)
        assert 12.0 < pos.x < 18.0                               # caught at the circle
        c.expect_text("Geofence: back inside", 15.0, k)          # flying home


def test_gcs_heartbeats_stop_and_the_vehicle_lands_and_says_so(mavlink):
    # speed factor 6: the GCS's 1 Hz heartbeats are 6 s of sim time apart, more than
    # COM_DL_LOSS_T; the link must still count as alive while they keep coming
    with live_vehicle(speed_factor=6.0) as v:
        c = mavlink(v.pymavlink_address)
        quiet(c)
        c.gcs_heartbeats()
        c.set_param("NAV_DLL_ACT", 3)
        c.set_param("COM_DL_LOSS_T", 5.0)
        _takeoff(c)
        mark = c.mark()
        time.sleep(3.0)                                 # 18 s of sim time with heartbeats
        assert not any("ground station" in t or "Failsafe" in t for t in c.texts(0))
        assert {m.custom_mode for m in c.messages("HEARTBEAT", since=mark)} == {HOLD}
        c.gcs_heartbeats(False)
        last = c.last_gcs_heartbeat
        stopped = c.mark()
        lost = c.wait_rx("STATUSTEXT", lambda m: m.text == "Connection to ground station lost",
                         10.0, stopped)
        assert lost is not None, c.texts(stopped)
        # COM_DL_LOSS_T = 5 s of silence on the link's wall clock (and on sim time, which at
        # 6x is long past): not before 5 s after the last heartbeat left; the vehicle checks
        # at 10 Hz of sim time (17 ms of wall time here), so 1 s more is a loaded machine's
        # slack, not a second clock
        assert 5.0 <= lost.t - last <= 6.0, lost.t - last
        k = c.index_of(lost.msg)
        c.expect_text("Failsafe: no GCS connection, landing", 2.0, k)
        # (the mode's HEARTBEAT leaves in the same tick, just before the texts)
        assert armed(c.heartbeat(lambda m: m.custom_mode == LAND, 3.0, stopped))
        c.gcs_heartbeats()
        c.expect_text("GCS connection regained", 3.0, k)
