"""Offboard over pymavlink: SET_POSITION_TARGET_GLOBAL_INT in its three altitude frames,
SET_POSITION_TARGET_LOCAL_NED in LOCAL_OFFSET_NED (and BODY_NED beside it), and every
COM_OBL_RC_ACT reaction to a lost stream.

One live `sitl run`, put back in its start state before every test.  The setpoint streams run
at 20 Hz of wall time, as a companion computer's would; positions and times are read from the
vehicle's telemetry (sim time).
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from conftest import HOLD, HOME, LAND, OFFBOARD, RTL, armed, deg_e7, quiet, reset_vehicle

M = mavutil.mavlink
POS_ONLY = 0b110111111000            # position (+ yaw below)
POS_YAW = 0b100111111000             # position + yaw
VEL_YAW = 0b100111000111             # velocity + yaw
PERIOD_S = 0.05                      # 20 Hz


SPEED_FACTOR = 4.0   # the module's shared vehicle (conftest `vehicle`)


@pytest.fixture
def gcs(vehicle, mavlink):
    c = mavlink(vehicle.pymavlink_address)
    reset_vehicle(c)
    quiet(c)
    return c


def _stream(c, send, until, timeout_s: float = 30.0, what: str = ""):
    """Call send() every PERIOD_S until until() is truthy; return its value."""
    deadline = time.monotonic() + timeout_s
    while True:
        send()
        value = until()
        if value:
            return value
        assert time.monotonic() < deadline, f"not reached while streaming: {what}"
        time.sleep(PERIOD_S)


def _offboard(c, send) -> None:
    """Arm, start the stream, switch to Offboard (accepted once the stream is alive)."""
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    for _ in range(5):
        send()
        time.sleep(PERIOD_S)
    assert c.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                     6).result == M.MAV_RESULT_ACCEPTED


def _at(c, n: float, e: float, d: float, tol_m: float = 0.3):
    """The newest LOCAL_POSITION_NED if it is within tol_m of (n, e, d) and at rest."""
    m = c.newest("LOCAL_POSITION_NED")
    if m is None:
        return None
    close = math.dist((m.x, m.y, m.z), (n, e, d)) < tol_m
    return m if close and math.hypot(m.vx, m.vy, m.vz) < 0.2 else None


def test_global_int_setpoints_in_all_three_altitude_frames(gcs):
    """GLOBAL_INT altitude is AMSL, RELATIVE_ALT_INT above home, TERRAIN_ALT_INT above the
    (flat) ground; latitude/longitude are the same degE7 in all three."""
    c = gcs
    home_alt = HOME[2]

    def target(frame: int, north_m: float, east_m: float, alt: float):
        lat, lon = deg_e7(north_m, east_m)
        return lambda: c.mav.set_position_target_global_int_send(
            0, 1, 1, frame, POS_ONLY, lat, lon, alt, 0, 0, 0, 0, 0, 0, 0, 0)

    c.set_param("COM_OF_LOSS_T", 5.0)     # (a loaded machine may stall the stream a while)
    first = target(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 5.0, 0.0, 6.0)
    start = c.mark()
    _offboard(c, first)
    for send, (n, e, d), what in (
            (first, (5.0, 0.0, -6.0), "RELATIVE_ALT_INT 6 m above home"),
            (target(M.MAV_FRAME_GLOBAL_INT, 5.0, 5.0, home_alt + 8.0), (5.0, 5.0, -8.0),
             "GLOBAL_INT 8 m above home's AMSL altitude"),
            (target(M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 0.0, 5.0, 4.0), (0.0, 5.0, -4.0),
             "TERRAIN_ALT_INT 4 m above the ground")):
        p = _stream(c, send, lambda: _at(c, n, e, d), what=what)
        g = c.messages("GLOBAL_POSITION_INT", until=c.index_of(p))[-1]
        assert abs(g.relative_alt / 1e3 + d) < 0.3 and abs(g.alt / 1e3 - (home_alt - d)) < 0.3
    modes = [m.custom_mode for m in c.messages("HEARTBEAT", since=start)]
    assert modes[-1] == OFFBOARD and set(modes[modes.index(OFFBOARD):]) == {OFFBOARD}


def test_local_offset_ned_is_relative_to_the_vehicle_and_body_ned_turns_with_it(gcs):
    """Facing east: a LOCAL_OFFSET_NED velocity is north-east-down (not turned with the
    heading, as BODY_NED is), and a zero position offset holds the vehicle where it is."""
    c = gcs
    yaw = math.pi / 2

    def local(frame: int, mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0)):
        return lambda: c.mav.set_position_target_local_ned_send(
            0, 1, 1, frame, mask, *pos, *vel, 0, 0, 0, yaw, 0)

    c.set_param("COM_OF_LOSS_T", 5.0)     # (a loaded machine may stall the stream a while)
    climb = local(M.MAV_FRAME_LOCAL_NED, POS_YAW, pos=(0.0, 0.0, -4.0))
    _offboard(c, climb)
    _stream(c, climb, lambda: _at(c, 0.0, 0.0, -4.0) and
            abs(c.newest("ATTITUDE").yaw - yaw) < 0.02, what="up and facing east")
    # velocity in LOCAL_OFFSET_NED: north, whatever the heading
    mark = c.mark()
    north = local(M.MAV_FRAME_LOCAL_OFFSET_NED, VEL_YAW, vel=(1.5, 0.0, 0.0))
    _stream(c, north, lambda: c.newest("LOCAL_POSITION_NED").x > 3.0, what="north")
    moving = [m for m in c.messages("LOCAL_POSITION_NED", since=mark) if m.x > 1.5]
    assert moving and all(abs(m.vx - 1.5) < 0.1 and abs(m.vy) < 0.1 for m in moving)
    # a zero offset from wherever it is: it stops there (within its braking distance)
    switched = c.newest("LOCAL_POSITION_NED")
    here = local(M.MAV_FRAME_LOCAL_OFFSET_NED, POS_YAW)

    def stopped():
        m = c.newest("LOCAL_POSITION_NED")
        return m if math.hypot(m.vx, m.vy) < 0.05 else None

    stop = _stream(c, here, stopped, what="stopped")
    assert switched.x < stop.x < switched.x + 2.0 and abs(stop.y) < 0.3   # braked from 1.5
    assert abs(stop.z - switched.z) < 0.2
    mark = c.mark()
    _stream(c, here, lambda: len(c.messages("LOCAL_POSITION_NED", since=mark)) >= 100,
            what="2 s of hold")
    held = c.messages("LOCAL_POSITION_NED", since=mark)
    assert max(math.hypot(m.x - stop.x, m.y - stop.y) for m in held) < 0.2   # stays there
    # the control: the same velocity in BODY_NED goes the way the nose points, east
    mark = c.mark()
    forward = local(M.MAV_FRAME_BODY_NED, VEL_YAW, vel=(1.5, 0.0, 0.0))
    _stream(c, forward, lambda: c.newest("LOCAL_POSITION_NED").y > 1.5, what="east")
    ahead = [m for m in c.messages("LOCAL_POSITION_NED", since=mark) if m.y > 1.0]
    assert ahead and all(abs(m.vy - 1.5) < 0.15 and abs(m.vx) < 0.15 for m in ahead)
    assert not any(t.startswith("Failsafe") for t in c.texts(0))     # offboard all along


# what each COM_OBL_RC_ACT does once the stream is lost (PX4: 0 Position, 1 Altitude, 2 Manual,
# 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm; without RC the position/altitude/manual
# ones cannot be flown: 0, 1, 5 hold position, 2 lands)
ACTIONS = [(0, "holding position", HOLD), (1, "holding position", HOLD),
           (2, "landing", LAND), (3, "returning", RTL), (5, "holding position", HOLD),
           (6, "terminating", None), (7, "disarming", None)]


@pytest.mark.parametrize("action,verb,mode", ACTIONS, ids=[str(a[0]) for a in ACTIONS])
def test_offboard_loss_takes_the_com_obl_rc_act_action(gcs, action, verb, mode):
    c = gcs
    c.set_param("COM_OBL_RC_ACT", action)
    c.set_param("COM_OF_LOSS_T", 3.0)     # a loaded machine may stall the stream for seconds
    c.set_param("RTL_RETURN_ALT", 3.0)
    sent = []

    def away():
        sent.append(time.monotonic())     # (before it leaves: the vehicle sees it later)
        c.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, POS_ONLY, 4.0,
                                                 0.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)

    _offboard(c, away)
    _stream(c, away, lambda: _at(c, 4.0, 0.0, -3.0), what="at (4, 0, -3)")
    last = sent[-1]                                                  # the stream stops
    lost = c.mark()
    assert not any(t.startswith("Failsafe") for t in c.texts(0))     # not before the end
    rx = c.wait_rx("STATUSTEXT", lambda m: m.text.startswith("Failsafe"), 5.0, lost)
    assert rx is not None, c.texts(lost)
    assert rx.msg.text == f"Failsafe: offboard signal lost, {verb}"
    assert 3.0 <= rx.t - last <= 4.0      # COM_OF_LOSS_T of wall time (see test_offboard_missions)
    k = c.index_of(rx.msg)
    t0 = c.sim_s(rx.msg)
    if mode is None:                      # the rotors stop in the air: it falls
        c.heartbeat(lambda m: not armed(m), 3.0, lost)
        down = c.expect("LOCAL_POSITION_NED", lambda m: m.z > -0.05, 5.0, k)
        assert down.time_boot_ms / 1e3 - t0 < 1.2      # free fall from 3 m: 0.78 s
        assert abs(down.x - 4.0) < 0.5
        assert ("Disarmed by failsafe" if action == 7 else
                "Flight termination: rotors stopped") in c.texts(lost)
    else:
        assert armed(c.heartbeat(lambda m: m.custom_mode == mode, 3.0, lost))
        later = c.expect("LOCAL_POSITION_NED", lambda m: m.time_boot_ms / 1e3 > t0 + 3.0, 10.0,
                         k)
        if mode == HOLD:                  # stays put, in the air
            assert math.dist((later.x, later.y, later.z), (4.0, 0.0, -3.0)) < 0.3
        elif mode == LAND:                # down where it is
            assert later.z > -2.5 and later.vz > 0.3 and abs(later.x - 4.0) < 0.3
        else:                             # on its way home, at RTL_RETURN_ALT
            assert later.x < 2.0 and abs(later.z + 3.0) < 0.5
