"""Commands and what they do: DO_CHANGE_SPEED, DO_SET_HOME, DO_FLIGHTTERMINATION,
PREFLIGHT_REBOOT_SHUTDOWN and DO_SET_MISSION_CURRENT.

Their effect on the flight is checked on the Python API (sim time, no sockets); the MAVLink side
(the translation, the ACK, what telemetry then shows) with pymavlink against one live `sitl
run`, put back in its start state before every test (forced disarm, parameters to their
defaults, reboot).  Times are sim times (time_boot_ms) wherever the behaviour runs on them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink import mavutil

from conftest import HOLD, MISSION, Item, armed, deg_e7, reset_vehicle, upload
from flight_helpers import fly, make_sim, take_off
from sitl.autopilot import commands as cmd
from sitl.autopilot.modes import FlightMode, LandedState

M = mavutil.mavlink
NAN = math.nan


# ------------------------------------------------------------------------ effects, on the API
def _speeds(r) -> np.ndarray:
    return np.hypot(r["vel"][:, 0], r["vel"][:, 1])


def test_change_speed_sets_the_horizontal_speed_of_moves_at_once_and_within_limits():
    sim = make_sim()
    v = sim.vehicle(0)
    take_off(sim, 5.0)
    assert v.command(cmd.ChangeSpeed(2.0)).accepted
    assert v.command(cmd.Reposition(40.0, 0.0, -5.0)).accepted
    r = fly(sim, 10.0)
    cruise = _speeds(r)[r["t"] - r["t"][0] > 3.0]        # accelerated (3 m/s^2) by then
    assert abs(cruise.max() - 2.0) < 0.05 and abs(np.median(cruise) - 2.0) < 0.02
    assert v.command(cmd.ChangeSpeed(4.0)).accepted       # mid-move: the move speeds up
    r = fly(sim, 4.0)
    assert abs(np.median(_speeds(r)[r["t"] - r["t"][0] > 2.0]) - 4.0) < 0.05
    fly(sim, 10.0)
    assert np.hypot(*(v.truth.pos_ned_m[:2] - (40.0, 0.0))) < 0.3   # and it got there
    # more than MPC_XY_VEL_MAX (12 m/s) is clamped to it; nonsense is refused with a reason
    assert v.command(cmd.ChangeSpeed(100.0)).accepted
    assert v.command(cmd.Reposition(-80.0, 0.0, -5.0)).accepted
    r = fly(sim, 20.0)
    assert 11.5 < _speeds(r).max() <= 12.0 * 1.05      # (the tracking overshoots a little)
    for bad in (0.0, -3.0, NAN, math.inf):
        res = v.command(cmd.ChangeSpeed(bad))
        assert not res.accepted and "Speed change denied" in res.reason


def test_default_cruise_speed_without_change_speed():
    """The control run of the test above: MPC_XY_CRUISE (5 m/s) when nothing was changed."""
    sim = make_sim()
    take_off(sim, 5.0)
    assert sim.vehicle(0).command(cmd.Reposition(40.0, 0.0, -5.0)).accepted
    r = fly(sim, 8.0)
    assert abs(np.median(_speeds(r)[r["t"] - r["t"][0] > 3.0]) - 5.0) < 0.05


def _land_at(sim, north_m: float, east_m: float) -> None:
    v = sim.vehicle(0)
    assert v.command(cmd.ReturnToLaunch()).accepted
    fly(sim, 30.0)
    assert not v.armed, "still flying"
    assert np.hypot(*(v.truth.pos_ned_m[:2] - (north_m, east_m))) < 0.3, v.truth.pos_ned_m


def test_set_home_moves_where_return_to_launch_lands():
    """PX4's rules: home is where the vehicle arms, unless it was set to a position by hand
    (DO_SET_HOME with coordinates: manual home, kept when arming); "home = here" in flight
    moves it under the vehicle and hands it back to arming."""
    sim = make_sim(params={"RTL_RETURN_ALT": 5.0})
    v = sim.vehicle(0)
    sim.run_for(0.5)                                      # (the estimate is up)
    assert v.command(cmd.SetHome(-10.0, 10.0, 0.0)).accepted   # on the ground, by hand
    assert "Home position set" in [n.text for n in v.events()]
    take_off(sim, 5.0)
    _land_at(sim, -10.0, 10.0)
    take_off(sim, 5.0)                                    # armed at (-10, 10): home stays put
    assert v.command(cmd.Reposition(0.0, 15.0, -5.0)).accepted
    fly(sim, 10.0)
    assert v.command(cmd.SetHome()).accepted              # home = here (the ground below)
    assert v.command(cmd.Reposition(20.0, 0.0, -5.0)).accepted
    fly(sim, 10.0)
    _land_at(sim, 0.0, 15.0)
    take_off(sim, 5.0)                                    # arming sets home again: here
    assert v.command(cmd.Reposition(5.0, 5.0, -5.0)).accepted
    fly(sim, 8.0)
    _land_at(sim, 0.0, 15.0)
    res = v.command(cmd.SetHome(NAN, 0.0, 0.0))
    assert not res.accepted and "not finite" in res.reason


def test_termination_stops_the_rotors_at_once_and_the_vehicle_falls():
    sim = make_sim(pos_ned_m=(0.0, 0.0, -10.0), armed_in_air=True)
    v = sim.vehicle(0)
    fly(sim, 1.0)
    t0 = sim.t_s
    assert v.command(cmd.Terminate()).accepted
    sim.run_for(0.004)                                    # the next control period
    assert not v.armed and (v.rotor_speeds_radps == 0.0).all()
    while v.truth.pos_ned_m[2] < 0.0:
        sim.run_for(0.004)
        assert sim.t_s - t0 < 3.0, "it never came down"
    # free fall (drag aside) from 10 m: sqrt(2 h / g) = 1.43 s of sim time
    assert 1.40 <= sim.t_s - t0 <= 1.60, sim.t_s - t0
    assert (v.rotor_speeds_radps == 0.0).all()
    res = v.command(cmd.Terminate())
    assert not res.accepted and "not armed" in res.reason


def test_reboot_restarts_the_vehicle_and_keeps_its_parameters():
    sim = make_sim(params={"MIS_TAKEOFF_ALT": 4.0})
    v = sim.vehicle(0)
    take_off(sim, 3.0)
    res = v.command(cmd.Reboot())
    assert not res.accepted and "armed" in res.reason     # never in flight
    assert v.command(cmd.Reposition(6.0, 0.0, -3.0)).accepted
    fly(sim, 5.0)
    assert v.command(cmd.Land()).accepted
    fly(sim, 15.0)
    assert not v.armed and v.truth.pos_ned_m[0] > 5.5     # landed 6 m from the start
    assert v.command(cmd.Reboot()).accepted
    sim.run_for(0.1)
    assert np.allclose(v.truth.pos_ned_m, 0.0) and v.mode is FlightMode.HOLD
    assert v.landed_state is LandedState.ON_GROUND
    assert v.command(cmd.Arm()).accepted and v.command(cmd.Takeoff()).accepted
    fly(sim, 8.0)
    assert abs(v.truth.pos_ned_m[2] + 4.0) < 0.1          # MIS_TAKEOFF_ALT survived


# ---------------------------------------------------------------------- MAVLink, one vehicle
SPEED_FACTOR = 8.0   # the module's shared vehicle (conftest `vehicle`)


@pytest.fixture
def gcs(vehicle, mavlink):
    """A ground station on the vehicle, put back in its start state first."""
    c = mavlink(vehicle.pymavlink_address)
    reset_vehicle(c)
    return c


def _take_off(c) -> None:
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    mark = c.mark()
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN,
                     NAN).result == M.MAV_RESULT_ACCEPTED
    c.expect_text("Takeoff complete", 10.0, mark)


def _reposition(c, north_m: float, east_m: float):
    lat, lon = deg_e7(north_m, east_m)
    return c.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, (-1, 1, 0, NAN),
                         lat, lon, NAN)


def test_mavlink_change_speed_is_flown_by_the_next_reposition(gcs):
    c = gcs
    _take_off(c)
    assert c.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0, -1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, -1, -1).result == M.MAV_RESULT_ACCEPTED
    start = c.mark()                                      # (-1: "no change", PX4's meaning)
    assert _reposition(c, 20.0, 0.0).result == M.MAV_RESULT_ACCEPTED
    c.expect("LOCAL_POSITION_NED", lambda m: m.x > 19.7 and math.hypot(m.vx, m.vy) < 0.1,
             20.0, start)
    track = c.messages("LOCAL_POSITION_NED", since=start)
    t0 = track[0].time_boot_ms / 1e3
    cruise = [math.hypot(m.vx, m.vy) for m in track if m.time_boot_ms / 1e3 - t0 > 3.0
              and m.x < 18.0]                             # past the acceleration, not braking
    assert len(cruise) > 100 and all(1.9 < s < 2.1 for s in cruise), (min(cruise), max(cruise))
    arrived = next(m for m in track if m.x > 19.7).time_boot_ms / 1e3
    assert 10.0 < arrived - t0 < 12.5                     # 20 m at 2 m/s, not at the default 5


def test_mavlink_set_home_is_reported_and_return_lands_there(gcs):
    c = gcs
    c.set_param("RTL_RETURN_ALT", 3.0)
    lat, lon = deg_e7(10.0, -5.0)
    mark = c.mark()
    ack = c.command_int(M.MAV_CMD_DO_SET_HOME, M.MAV_FRAME_GLOBAL_INT, (0,), lat, lon, 488.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    c.expect_text("Home position set", 3.0, mark)
    home = c.expect("HOME_POSITION", since=c.index_of(ack), timeout=5.0)   # 0.5 Hz of sim time
    assert (home.latitude, home.longitude, home.altitude) == (lat, lon, 488000)
    assert abs(home.x - 10.0) < 0.01 and abs(home.y + 5.0) < 0.01 and abs(home.z) < 0.01
    mark = c.mark()
    bad = c.command_int(M.MAV_CMD_DO_SET_HOME, M.MAV_FRAME_GLOBAL_INT, (0,), 910_000_000, lon,
                        488.0)
    assert bad.result == M.MAV_RESULT_DENIED
    c.expect_text("Set home denied", 3.0, mark)
    _take_off(c)
    mark = c.mark()
    assert c.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
    landed = c.heartbeat(lambda m: not armed(m), 30.0, mark)
    pos = c.messages("LOCAL_POSITION_NED", until=c.index_of(landed))[-1]
    assert math.hypot(pos.x - 10.0, pos.y + 5.0) < 0.3 and abs(pos.z) < 0.05
    # param1 = 1: home is where the vehicle is now
    mark = c.mark()
    assert c.command(M.MAV_CMD_DO_SET_HOME, 1).result == M.MAV_RESULT_ACCEPTED
    home = c.expect("HOME_POSITION", lambda m: abs(m.x - pos.x) < 0.05, 5.0, mark)
    assert abs(home.y - pos.y) < 0.05


def test_mavlink_flight_termination_stops_the_rotors_and_the_vehicle_falls(gcs):
    c = gcs
    ack = c.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1)
    assert ack.result == M.MAV_RESULT_DENIED                          # not armed: nothing to end
    _take_off(c)                                                      # MIS_TAKEOFF_ALT 2.5 m
    assert c.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 0).result == M.MAV_RESULT_ACCEPTED
    assert armed(c.heartbeat(since=c.mark()))                         # 0: no termination
    mark = c.mark()
    ack = c.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    c.expect_text("Flight termination: rotors stopped", 3.0, mark)
    assert not armed(c.heartbeat(since=mark))
    t0 = c.sim_s(ack)
    stopped = c.expect("SERVO_OUTPUT_RAW", lambda m: max(m.servo1_raw, m.servo2_raw,
                                                         m.servo3_raw, m.servo4_raw) <= 1000,
                       3.0, mark)
    assert c.sim_s(stopped) - t0 <= 0.02 + 0.02 + 0.004   # at once: the next 50 Hz sample
    down = c.expect("GLOBAL_POSITION_INT", lambda m: m.relative_alt <= 10, 5.0, mark)
    # free fall from 2.5 m: 0.71 s of sim time (sim_s of the ACK trails it by <= 20 ms)
    assert 0.65 <= down.time_boot_ms / 1e3 - t0 <= 0.85, down.time_boot_ms / 1e3 - t0


def test_mavlink_reboot_keeps_parameters_and_restarts_the_vehicle(gcs):
    c = gcs
    assert c.set_param("MIS_TAKEOFF_ALT", 4.0).param_value == 4.0
    _take_off(c)
    mark = c.mark()
    ack = c.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    assert ack.result == M.MAV_RESULT_DENIED                          # never in flight
    c.expect_text("Reboot denied: vehicle armed", 3.0, mark)
    assert _reposition(c, 6.0, 0.0).result == M.MAV_RESULT_ACCEPTED
    c.expect("LOCAL_POSITION_NED", lambda m: m.x > 5.8, 10.0, mark)
    mark = c.mark()
    assert c.command(M.MAV_CMD_NAV_LAND).result == M.MAV_RESULT_ACCEPTED
    landed = c.heartbeat(lambda m: not armed(m), 30.0, mark)
    assert c.messages("LOCAL_POSITION_NED", until=c.index_of(landed))[-1].x > 5.8
    assert c.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 2).result == \
        M.MAV_RESULT_UNSUPPORTED                                      # shutdown: no
    mark = c.mark()
    ack = c.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    back = c.expect("LOCAL_POSITION_NED", since=c.index_of(ack) + 1)
    assert max(abs(back.x), abs(back.y), abs(back.z)) < 0.01          # at its start again
    hb = c.heartbeat(since=c.index_of(ack))
    assert hb.custom_mode == HOLD and not armed(hb)
    assert c.get_param("MIS_TAKEOFF_ALT") == 4.0                       # kept
    mark = c.mark()
    _take_off(c)
    top = c.messages("LOCAL_POSITION_NED", since=mark)[-1]
    assert abs(top.z + 4.0) < 0.15                                    # and used


def test_mavlink_set_mission_current_starts_the_mission_there(gcs):
    c = gcs
    corners = [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0)]
    items = [Item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 1.0, 0, NAN,
                  *deg_e7(n, e), 5.0) for n, e in corners]
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    mark = c.mark()
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2).result == M.MAV_RESULT_ACCEPTED
    cur = c.expect("MISSION_CURRENT", lambda m: m.seq == 2, 3.0, mark)
    assert cur.total == 3
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 3).result == M.MAV_RESULT_DENIED
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, -1).result == M.MAV_RESULT_DENIED
    start = c.mark()
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED
    c.heartbeat(lambda m: m.custom_mode == MISSION, 3.0, start)
    done = c.expect("MISSION_CURRENT", lambda m: m.mission_state == 5, 30.0, start)  # COMPLETE
    assert [m.seq for m in c.messages("MISSION_ITEM_REACHED", since=start)] == [2]
    track = c.messages("LOCAL_POSITION_NED", since=start, until=c.index_of(done))
    assert math.hypot(track[-1].x, track[-1].y - 20.0) < 2.0          # at item 2 (1 m radius)
    assert min(math.hypot(m.x - 20.0, m.y) for m in track) > 10.0     # never near item 0
