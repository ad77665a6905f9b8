"""Region of interest, camera items, rally points and motor tests over pymavlink, as a
ground station uses them: the vehicle faces the ROI flying past it, a mission with a camera
item completes with one STATUSTEXT about it, Return lands at the closer rally point, and a
motor test spins only the named rotor for the given sim time."""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

from conftest import Item, api_sim, deg_e7, quiet, reset_vehicle, upload
from live_vehicle import live_vehicle
from sitl.autopilot import commands as cmd
from sitl.autopilot.mission import MissionItem
from sitl.autopilot.modes import FlightMode

M = mavutil.mavlink
NAN = math.nan
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
COMPLETE = 5


@pytest.fixture(scope="module")
def vehicle():
    with live_vehicle(speed_factor=8.0) as v:
        yield v


@pytest.fixture
def gcs(vehicle, mavlink):
    c = mavlink(vehicle.pymavlink_address)
    reset_vehicle(c)
    quiet(c, (M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
              M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED))
    return c


def _wp(n: float, e: float, alt_m: float = 5.0) -> Item:
    return Item(REL, M.MAV_CMD_NAV_WAYPOINT, 0, 0.5, 0, NAN, *deg_e7(n, e), alt_m)


def test_the_vehicle_faces_the_roi_flying_past_and_a_camera_item_is_skipped_once(gcs):
    c = gcs
    items = [Item(REL, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, 5.0),
             Item(REL, M.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, *deg_e7(20.0, 15.0), 0.0),
             _wp(40.0, 0.0),
             Item(M.MAV_FRAME_MISSION, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1, 0),
             Item(REL, M.MAV_CMD_DO_SET_ROI_NONE, 0, 0, 0, 0),
             _wp(40.0, 10.0)]
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    start = c.mark()
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED
    c.expect("MISSION_CURRENT", lambda m: m.mission_state == COMPLETE, 90.0, start)
    # along the first leg, past the ROI 15 m to its side: yaw = bearing to the ROI
    errors, pos = [], None
    for m in c.messages(("LOCAL_POSITION_NED", "ATTITUDE", "MISSION_ITEM_REACHED"),
                        since=start):
        if m.get_type() == "MISSION_ITEM_REACHED" and m.seq == 2:
            break
        if m.get_type() == "LOCAL_POSITION_NED":
            pos = m
        elif pos is not None and 5.0 < pos.x < 38.0:
            bearing = math.atan2(15.0 - pos.y, 20.0 - pos.x)
            errors.append(abs(math.degrees(math.remainder(m.yaw - bearing, 2 * math.pi))))
    assert len(errors) > 100 and max(errors) < 5.0, (len(errors), max(errors))
    texts = c.texts(start)
    assert texts.count("Item 3: IMAGE_START_CAPTURE skipped") == 1, texts
    assert [m.seq for m in c.messages("MISSION_ITEM_REACHED", since=start)] == \
        [0, 1, 2, 3, 4, 5]
    # after DO_SET_ROI_NONE the heading is kept: at the last waypoint (40, 10) it does not
    # face the ROI (166 deg from there) but still where it last looked (143 deg)
    last = c.latest("ATTITUDE")
    assert abs(math.degrees(math.remainder(last.yaw - math.atan2(15 - 10, 20 - 40),
                                           2 * math.pi))) > 10.0


def test_roi_commands_are_checked(gcs):
    c = gcs
    mark = c.mark()
    ack = c.command_int(M.MAV_CMD_DO_SET_ROI_LOCATION, REL, (0, 0, 0, 0), 2**31 - 1, 0, 0)
    assert ack.result == M.MAV_RESULT_DENIED
    c.expect_text("ROI denied", since=mark)
    x, y = deg_e7(10.0, 10.0)
    assert c.command_int(M.MAV_CMD_DO_SET_ROI_LOCATION, REL, (0, 0, 0, 0), x, y,
                         0).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_DO_SET_ROI, M.MAV_ROI_WPNEXT).result == \
        M.MAV_RESULT_UNSUPPORTED
    assert c.command(M.MAV_CMD_DO_SET_ROI_NONE).result == M.MAV_RESULT_ACCEPTED


def test_return_lands_at_the_closer_rally_point(gcs):
    c = gcs
    assert c.set_param("RTL_RETURN_ALT", 8.0).param_value == 8.0
    rally = [Item(REL, M.MAV_CMD_NAV_RALLY_POINT, 0, 0, 0, 0, *deg_e7(30.0, 0.0), 0.0),
             Item(REL, M.MAV_CMD_NAV_RALLY_POINT, 0, 0, 0, 0, *deg_e7(-40.0, 60.0), 0.0)]
    assert upload(c, rally, M.MAV_MISSION_TYPE_RALLY).type == M.MAV_MISSION_ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN).result == \
        M.MAV_RESULT_ACCEPTED
    c.expect("LOCAL_POSITION_NED", lambda m: m.z < -2.0, 30.0, c.mark())
    x, y = deg_e7(40.0, 40.0)
    assert c.command_int(M.MAV_CMD_DO_REPOSITION, REL, (-1, 1, 0, NAN), x, y,
                         8.0).result == M.MAV_RESULT_ACCEPTED
    c.expect("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 40, m.y - 40) < 1.0, 60.0)
    mark = c.mark()
    # home 56.6 m away, the first rally point 41.2 m, the second 113 m: RTL_TYPE 0 takes
    # the first
    assert c.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
    c.expect_text("Return: landing at rally point", 60.0, mark)
    c.expect("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 60.0,
             mark)
    pos = c.latest("LOCAL_POSITION_NED")
    assert math.hypot(pos.x - 30.0, pos.y) < 1.0 and abs(pos.z) < 0.3, (pos.x, pos.y, pos.z)


def _rally(n: float, e: float) -> MissionItem:
    x, y = deg_e7(n, e)
    return MissionItem(0, REL, M.MAV_CMD_NAV_RALLY_POINT, 0, 1, 0, 0, 0, 0, x, y, 0.0, 2)


@pytest.mark.parametrize("rtl_type,dest", [(0, (0.0, 0.0)), (1, (-30.0, 0.0)),
                                           (2, (0.0, 0.0)), (3, (0.0, 0.0))])
def test_rtl_type_chooses_home_or_the_closest_rally_point(rtl_type, dest):
    sim = api_sim(params={"RTL_TYPE": rtl_type, "RTL_RETURN_ALT": 5.0})
    v = sim.vehicle(0)
    sim.simulation.autopilots[0].set_plan(2, [_rally(-30.0, 0.0), _rally(-60.0, 0.0)])
    assert v.command(cmd.Arm()).accepted and v.command(cmd.Takeoff(5.0)).accepted
    sim.run_for(6.0)
    assert v.command(cmd.Reposition(north_m=10.0)).accepted   # home 10 m, rally 40 m away
    sim.run_for(6.0)
    assert v.command(cmd.ReturnToLaunch()).accepted and v.mode is FlightMode.RTL
    sim.run_for(30.0)
    assert not v.armed
    n, e, _ = v.truth.pos_ned_m
    assert math.hypot(n - dest[0], e - dest[1]) < 1.0, (rtl_type, n, e)


def test_motor_test_spins_only_the_named_rotor_for_the_given_time(gcs):
    c = gcs
    mark = c.mark()
    # PX4 motor 3 at 40 % for 1.5 s of sim time
    assert c.command(M.MAV_CMD_DO_MOTOR_TEST, 3, M.MOTOR_TEST_THROTTLE_PERCENT, 40, 1.5,
                     0).result == M.MAV_RESULT_ACCEPTED
    c.expect("SERVO_OUTPUT_RAW", lambda m: m.servo3_raw == 1000 and m.time_usec > 0, 10.0,
             c.mark())
    c.until(lambda: any(m.servo3_raw == 1000 for m in c.messages(
        "SERVO_OUTPUT_RAW", since=c.index_of(_first_spinning(c, mark)))), 10.0, "stopped")
    outs = c.messages("SERVO_OUTPUT_RAW", since=mark)
    spinning = [m for m in outs if m.servo3_raw > 1010]
    assert spinning, "motor 3 never spun"
    span_s = (spinning[-1].time_usec - spinning[0].time_usec) / 1e6
    assert 1.4 <= span_s <= 1.55, span_s
    assert max(m.servo3_raw for m in spinning) in range(1390, 1411)
    assert all(m.servo1_raw == m.servo2_raw == m.servo4_raw == 1000 for m in outs)
    # ACTUATOR_TEST: motor function 1 at 0.25 for 0.5 s
    mark = c.mark()
    assert c.command(M.MAV_CMD_ACTUATOR_TEST, 0.25, 0.5, 0, 0, 1).result == \
        M.MAV_RESULT_ACCEPTED
    first = c.expect("SERVO_OUTPUT_RAW", lambda m: m.servo1_raw > 1010, 5.0, mark)
    c.expect("SERVO_OUTPUT_RAW", lambda m: m.servo1_raw == 1000, 5.0, c.index_of(first))
    outs = c.messages("SERVO_OUTPUT_RAW", since=mark)
    assert max(m.servo1_raw for m in outs) in range(1240, 1261)
    assert all(m.servo3_raw == 1000 for m in outs)
    # refused: armed, no such motor, a throttle type other than percent
    assert c.command(M.MAV_CMD_DO_MOTOR_TEST, 9, 0, 40, 1).result == M.MAV_RESULT_DENIED
    assert c.command(M.MAV_CMD_DO_MOTOR_TEST, 1, M.MOTOR_TEST_THROTTLE_PWM, 1500,
                     1).result == M.MAV_RESULT_UNSUPPORTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    mark = c.mark()
    assert c.command(M.MAV_CMD_DO_MOTOR_TEST, 1, 0, 40, 1).result == M.MAV_RESULT_DENIED
    c.expect_text("Motor test denied: vehicle armed", since=mark)


def _first_spinning(c, since: int):
    return c.expect("SERVO_OUTPUT_RAW", lambda m: m.servo3_raw > 1010, 5.0, since)
