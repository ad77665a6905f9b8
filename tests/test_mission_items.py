"""Mission items as flown, over pymavlink (the Python API has no mission transfer): a
waypoint's hold time, acceptance radius and yaw; DO_CHANGE_SPEED; NAV_LOITER_TIME, NAV_DELAY
and NAV_LOITER_UNLIM; DO_SET_HOME and NAV_RETURN_TO_LAUNCH; NAV_LAND at a position.

Durations are measured on sim time (time_boot_ms of the vehicle's telemetry; sim_s() of a
message without one), so the speed factor changes nothing but the wall time.
"""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

from conftest import Item, armed, deg_e7, quiet, reset_vehicle, upload

M = mavutil.mavlink
NAN = math.nan
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
TICK_S = 0.02 + 0.02     # one 50 Hz stream period, plus sim_s()'s lag behind a message


def _takeoff(alt_m: float = 5.0) -> Item:
    return Item(REL, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, alt_m)


def _wp(n: float, e: float, alt_m: float = 5.0, hold_s: float = 0.0, radius_m: float = 0.5,
        yaw_deg: float = NAN) -> Item:
    return Item(REL, M.MAV_CMD_NAV_WAYPOINT, hold_s, radius_m, 0, yaw_deg, *deg_e7(n, e), alt_m)


def _speed(mps: float) -> Item:
    return Item(M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, mps, -1, 0)


SPEED_FACTOR = 8.0   # the module's shared vehicle (conftest `vehicle`)


@pytest.fixture
def gcs(vehicle, mavlink):
    c = mavlink(vehicle.pymavlink_address)
    reset_vehicle(c)
    quiet(c, (M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
              M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW))
    return c


def _fly(c, items: list[Item], until, timeout_s: float = 60.0) -> int:
    """Upload, arm, start; wait until until(m) for a MISSION_CURRENT; returns the log index
    where the mission started."""
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    start = c.mark()
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED
    c.expect(("MISSION_CURRENT", "HEARTBEAT"), until, timeout_s, start)
    return start


def _first_current(c, seq: int, since: int):
    """The first MISSION_CURRENT that names seq."""
    return c.expect("MISSION_CURRENT", lambda m: m.seq == seq, 1.0, since)


def _near(c, n: float, e: float, radius_m: float, since: int, until: int | None = None):
    return [m for m in c.messages("LOCAL_POSITION_NED", since=since, until=until)
            if math.hypot(m.x - n, m.y - e) < radius_m]


def test_waypoint_hold_yaw_radius_and_change_speed_are_flown(gcs):
    c = gcs
    items = [_takeoff(), _speed(2.0), _wp(20.0, 0.0, hold_s=3.0, radius_m=0.5, yaw_deg=90.0),
             _speed(6.0), _wp(20.0, 40.0)]
    start = _fly(c, items, lambda m: m.get_type() == "MISSION_CURRENT" and m.mission_state == 5)
    track = c.messages("LOCAL_POSITION_NED", since=start)
    # the first leg at DO_CHANGE_SPEED's 2 m/s (past the acceleration, before braking)
    leg1 = [math.hypot(m.vx, m.vy) for m in track if 4.0 < m.x < 16.0 and abs(m.y) < 0.5]
    assert len(leg1) > 100 and all(1.9 < s < 2.1 for s in leg1), (min(leg1), max(leg1))
    # at item 2: inside its 0.5 m acceptance radius, then held there for 3 s of sim time,
    # turned to its yaw (90 deg: east) meanwhile
    arrived = _near(c, 20.0, 0.0, 0.5, start)[0]
    left = c.expect("MISSION_ITEM_REACHED", lambda m: m.seq == 2, 1.0, c.index_of(arrived))
    hold = c.sim_s(left) - arrived.time_boot_ms / 1e3
    assert 3.0 - TICK_S <= hold <= 3.0 + TICK_S, hold
    k0, k1 = c.index_of(arrived), c.index_of(left)
    assert all(math.hypot(m.x - 20.0, m.y) < 0.5 for m in c.messages("LOCAL_POSITION_NED",
                                                                       since=k0, until=k1))
    yaws = [m.yaw for m in c.messages("ATTITUDE", since=k0, until=k1)]
    assert abs(yaws[-1] - math.pi / 2) < 0.05, yaws[-1]
    # the second leg at 6 m/s
    leg2 = [math.hypot(m.vx, m.vy) for m in track if 10.0 < m.y < 30.0]
    assert len(leg2) > 30 and all(5.8 < s < 6.2 for s in leg2), (min(leg2), max(leg2))
    assert [m.seq for m in c.messages("MISSION_ITEM_REACHED", since=start)] == [0, 1, 2, 3, 4]


def test_loiter_time_delay_and_unlimited_loiter(gcs):
    c = gcs
    items = [_takeoff(),
             Item(REL, M.MAV_CMD_NAV_LOITER_TIME, 4.0, 0, 0, 0, *deg_e7(10.0, 0.0), 5.0),
             Item(M.MAV_FRAME_MISSION, M.MAV_CMD_NAV_DELAY, 2.5, -1, -1, -1),
             Item(REL, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, NAN, *deg_e7(10.0, 10.0), 5.0),
             _wp(0.0, 10.0)]
    start = _fly(c, items, lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == 3)
    # LOITER_TIME: 4 s at its position (from its arrival, within NAV_ACC_RAD 2 m)
    arrived = _near(c, 10.0, 0.0, 2.0, start)[0]
    delay = _first_current(c, 2, c.index_of(arrived))
    loiter = c.sim_s(delay) - arrived.time_boot_ms / 1e3
    assert 4.0 - TICK_S <= loiter <= 4.0 + TICK_S, loiter
    # NAV_DELAY: 2.5 s where it is
    unlim = _first_current(c, 3, c.index_of(delay))
    assert 2.5 - TICK_S <= c.sim_s(unlim) - c.sim_s(delay) <= 2.5 + TICK_S
    still = c.messages("LOCAL_POSITION_NED", since=c.index_of(delay), until=c.index_of(unlim))
    assert max(math.hypot(m.x - still[0].x, m.y - still[0].y) for m in still) < 0.3
    # LOITER_UNLIM: there, and there it stays (reached once), until told to go on
    there = c.expect("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 10.0, m.y - 10.0) < 0.3
                     and math.hypot(m.vx, m.vy) < 0.1, 20.0, c.index_of(unlim))
    c.expect("LOCAL_POSITION_NED", lambda m: m.time_boot_ms > there.time_boot_ms + 10_000,
             10.0, c.index_of(there))                      # 10 s of sim time later ...
    k = c.index_of(there)
    assert all(math.hypot(m.x - 10.0, m.y - 10.0) < 0.3 for m in c.messages(
        "LOCAL_POSITION_NED", since=k))                    # ... still there
    assert {m.seq for m in c.messages("MISSION_CURRENT", since=k)} == {3}
    assert [m.seq for m in c.messages("MISSION_ITEM_REACHED", since=start)] == [0, 1, 2, 3]
    mark = c.mark()
    c.mav.mission_set_current_send(*c.target, 4)
    done = c.expect("MISSION_CURRENT", lambda m: m.mission_state == 5, 30.0, mark)
    last = c.messages("LOCAL_POSITION_NED", until=c.index_of(done))[-1]
    assert math.hypot(last.x, last.y - 10.0) < 1.0                    # flew on to item 4


def test_set_home_item_moves_where_the_mission_returns(gcs):
    c = gcs
    c.set_param("RTL_RETURN_ALT", 5.0)
    lat, lon = deg_e7(15.0, 5.0)
    items = [_takeoff(),
             Item(M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, 488.0),
             _wp(0.0, 10.0),
             Item(M.MAV_FRAME_MISSION, M.MAV_CMD_NAV_RETURN_TO_LAUNCH)]
    start = _fly(c, items, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1
                 and not armed(m) and c.messages("MISSION_ITEM_REACHED", since=0))
    home = c.expect("HOME_POSITION", lambda m: (m.latitude, m.longitude) == (lat, lon), 5.0,
                    start)
    assert abs(home.x - 15.0) < 0.01 and abs(home.y - 5.0) < 0.01
    assert _near(c, 0.0, 10.0, 0.5, start)                   # it went to item 2 first
    last = c.messages("LOCAL_POSITION_NED")[-1]
    assert math.hypot(last.x - 15.0, last.y - 5.0) < 0.3 and abs(last.z) < 0.05


def test_land_item_lands_at_its_position(gcs):
    c = gcs
    items = [_takeoff(), Item(REL, M.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, *deg_e7(-8.0, 6.0), 0.0)]
    start = _fly(c, items, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1
                 and not armed(m) and c.messages("MISSION_ITEM_REACHED", since=0))
    track = c.messages("LOCAL_POSITION_NED", since=start)
    last = track[-1]
    assert math.hypot(last.x + 8.0, last.y - 6.0) < 0.3 and abs(last.z) < 0.05
    # flown there at altitude first, then straight down
    over = next(m for m in track if math.hypot(m.x + 8.0, m.y - 6.0) < 0.5)
    assert over.z < -4.5
    assert [m.seq for m in c.messages("MISSION_ITEM_REACHED", since=start)] == [0, 1]
