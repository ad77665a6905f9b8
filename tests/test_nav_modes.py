"""Orbit, the stick modes and Follow Target on the Python API (sim time, no sockets): PX4's
geometry, stick mapping, limits, arming rules, manual-control loss and target loss.  The same
flights with MAVSDK over loopback are in test_nav_modes_live.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight_helpers import fly, make_sim, take_off
from sitl.autopilot import commands as cmd
from sitl.autopilot.manual import Sticks, deadzone, expo, expo_deadzone, superexpo
from sitl.autopilot.modes import FlightMode, Refusal
from sitl.autopilot.nav.orbit import limited
from sitl.engine.closedloop import MODE_CODES
from sitl.links.mavlink import px4
from sitl.output.flightlog import CSV_MODE_NAMES, PX4_MODE_NAMES

TICK_S = 0.04    # a ground station's stick rate: 25 Hz


def _texts(v) -> list[str]:
    return [n.text for n in v.events()]


def _in_stick_mode(mode: FlightMode, altitude_m: float, climb_s: float):
    """(sim, vehicle 0) airborne at altitude_m, the sticks centred, switched to mode."""
    sim = make_sim()
    v = sim.vehicle(0)
    take_off(sim, altitude_m, climb_s)
    v.manual_control()
    assert v.command(cmd.SetMode(mode)).accepted
    return sim, v


def _stick_flight(sim, seconds: float, **sticks: float) -> dict[str, np.ndarray]:
    """Fly with the sticks streaming at 25 Hz of sim time; per tick: t, true pos and vel."""
    v = sim.vehicle(0)
    rows: dict[str, list] = {"t": [], "pos": [], "vel": [], "euler": []}
    end = sim.t_s + seconds
    while sim.t_s < end - 1e-9:
        v.manual_control(**sticks)
        sim.run_for(TICK_S)
        x = v.truth
        for key, value in (("t", sim.t_s), ("pos", x.pos_ned_m), ("vel", x.vel_ned_mps),
                           ("euler", x.euler_rad)):
            rows[key].append(value)
    return {k: np.array(val) for k, val in rows.items()}


def _orbit_sweep_deg(r, centre=(50.0, 0.0)) -> float:
    ang = np.unwrap(np.arctan2(r["pos"][:, 1] - centre[1], r["pos"][:, 0] - centre[0]))
    return math.degrees(ang[-1] - ang[0])


# ----------------------------------------------------------------------------------- orbit
def test_orbit_flies_to_the_circle_then_holds_radius_altitude_and_faces_the_centre():
    sim = make_sim()
    v = sim.vehicle(0)
    take_off(sim, 10.0, 6.0)
    assert v.command(cmd.Orbit(50.0, 0.0, -15.0, 10.0, 2.0, None)).accepted
    assert v.mode is FlightMode.ORBIT
    fly(sim, 20.0)                                       # 40 m at MPC_XY_CRUISE, and settle
    r = fly(sim, 25.0)
    radius = np.hypot(r["pos"][:, 0] - 50.0, r["pos"][:, 1])
    assert np.all(np.abs(radius - 10.0) < 0.2)
    assert np.all(np.abs(r["pos"][:, 2] + 15.0) < 0.2)
    assert 2.0 * 25.0 / 10.0 * 0.95 < math.radians(_orbit_sweep_deg(r)) < 2.0 * 25.0 / 10.0 * 1.05
    to_centre = np.arctan2(-r["pos"][:, 1], 50.0 - r["pos"][:, 0])
    yaw_err = np.angle(np.exp(1j * (r["euler"][:, 2] - to_centre)))
    assert np.max(np.abs(np.degrees(yaw_err))) < 2.0     # ORBIT_YAW_BEHAVIOUR 0
    status = v.port.orbit_status()
    assert (status.radius_m, status.centre_n_m, status.centre_d_m) == (10.0, 50.0, -15.0)
    assert v.command(cmd.ReturnToLaunch()).accepted      # another mode ends it
    assert v.mode is FlightMode.RTL and v.port.orbit_status() is None


def test_orbit_negative_radius_turns_counter_clockwise_and_keeps_the_initial_heading():
    sim = make_sim()
    v = sim.vehicle(0)
    take_off(sim, 10.0, 6.0)
    yaw0 = v.truth.euler_rad[2]
    # centre and altitude not given: about the vehicle's position, at its altitude
    assert v.command(cmd.Orbit(None, None, None, -5.0, 1.5, 1)).accepted
    fly(sim, 10.0)
    r = fly(sim, 10.0)
    assert _orbit_sweep_deg(r, (0.0, 0.0)) < -90.0
    assert np.all(np.abs(np.hypot(r["pos"][:, 0], r["pos"][:, 1]) - 5.0) < 0.3)
    assert np.all(np.abs(r["pos"][:, 2] + 10.0) < 0.3)
    assert np.max(np.abs(r["euler"][:, 2] - yaw0)) < math.radians(2.0)


def test_orbit_limits_are_px4s_and_it_needs_the_air():
    assert limited(0.2, 1.0, 1000.0) == (1.0, 1.0)                  # at least 1 m
    assert limited(10.0, 8.0, 1000.0) == (10.0, math.sqrt(20.0))   # v^2 / r <= 2 m/s^2
    assert limited(2000.0, 12.0, 1000.0) == (1000.0, 10.0)          # MC_ORBIT_RAD_MAX, 10 m/s
    assert limited(-7.0, -1.0, 1000.0) == (7.0, -1.0)
    sim = make_sim()
    v = sim.vehicle(0)
    res = v.command(cmd.Orbit(10.0, 0.0, -5.0, 5.0, 1.0, None))
    assert not res.accepted and res.refusal is Refusal.TEMPORARILY_REJECTED
    assert "Orbit denied: not in air" in _texts(v)


# ----------------------------------------------------------------------------- stick modes
def test_stick_shaping_is_px4s():
    assert deadzone(0.05, 0.1) == 0.0 and deadzone(1.0, 0.1) == 1.0
    assert deadzone(-0.55, 0.1) == pytest.approx(-0.5)
    assert expo(0.5, 0.6) == pytest.approx(0.4 * 0.5 + 0.6 * 0.125)
    assert expo_deadzone(1.0, 0.6, 0.1) == 1.0 and expo_deadzone(-1.0, 0.6, 0.1) == -1.0
    assert superexpo(1.0, 0.69, 0.7) == pytest.approx(1.0)
    assert superexpo(0.5, 0.69, 0.7) == pytest.approx(expo(0.5, 0.69) * 0.3 / 0.65)
    s = Sticks.from_mavlink(1000, -500, 500, 2000)        # MANUAL_CONTROL's ranges
    assert (s.pitch, s.roll, s.throttle, s.yaw) == (1.0, -0.5, 0.0, 1.0)
    assert Sticks.from_mavlink(0, 0, 0, 0).throttle == -1.0


def test_position_mode_flies_the_sticks_holds_when_centred_and_climbs_on_throttle():
    sim, v = _in_stick_mode(FlightMode.POSCTL, 10.0, 6.0)
    r = _stick_flight(sim, 10.0)                             # centred: hold
    assert np.max(np.linalg.norm(r["pos"] - r["pos"][0], axis=1)) < 0.1
    r = _stick_flight(sim, 6.0, pitch=1.0)                   # full forward, heading north
    assert r["vel"][:, 0].max() >= 0.8 * 10.0                # MPC_VEL_MANUAL
    assert abs(r["vel"][-1, 0] - 10.0) < 0.3 and np.max(np.abs(r["vel"][:, 1])) < 0.1
    _stick_flight(sim, 4.0)                                  # released: brake ...
    r = _stick_flight(sim, 10.0)                             # ... and hold there
    assert np.max(np.linalg.norm(r["pos"] - r["pos"][0], axis=1)) < 0.3
    r = _stick_flight(sim, 3.0, throttle=1.0)                # throttle up: MPC_Z_VEL_MAX_UP
    assert r["vel"][-1, 2] == pytest.approx(-3.0, abs=0.1)
    r = _stick_flight(sim, 3.0, yaw=1.0)                     # yaw: MPC_MAN_Y_MAX at most
    yaw_rate = np.diff(np.unwrap(r["euler"][-25:, 2])) / TICK_S    # the last second
    assert np.median(yaw_rate) == pytest.approx(math.radians(150.0), rel=0.03)


def test_altitude_mode_tilts_with_the_sticks_and_holds_only_the_altitude():
    sim, v = _in_stick_mode(FlightMode.ALTCTL, 10.0, 6.0)
    r = _stick_flight(sim, 2.0, pitch=1.0)
    accel = (r["vel"][-1, 0] - r["vel"][0, 0]) / (r["t"][-1] - r["t"][0])
    assert accel == pytest.approx(9.81 * math.tan(math.radians(35.0)), rel=0.15)
    assert np.all(np.abs(r["pos"][:, 2] + 10.0) < 0.3)
    r = _stick_flight(sim, 2.0)             # centred: level, and it coasts (no position hold)
    assert r["vel"][-1, 0] > 5.0 and np.all(np.abs(r["euler"][-10:, 1]) < math.radians(3.0))


def test_stabilized_and_acro_map_sticks_to_attitude_and_rates():
    sim, v = _in_stick_mode(FlightMode.STABILIZED, 20.0, 8.0)
    r = _stick_flight(sim, 2.0, roll=0.5)
    assert math.degrees(r["euler"][-1, 0]) == pytest.approx(0.5 * 35.0, abs=1.0)
    r = _stick_flight(sim, 2.0)                              # centred: level, hover thrust
    assert np.all(np.abs(np.degrees(r["euler"][-10:, :2])) < 1.0)
    assert abs(r["vel"][-1, 2] - r["vel"][-25, 2]) < 0.3      # no vertical acceleration
    assert v.command(cmd.SetMode(FlightMode.ACRO)).accepted
    before = v.truth.euler_rad[0]
    r = _stick_flight(sim, 0.2, roll=0.2)                    # a roll rate, held after release
    rate = np.diff(r["euler"][:, 0])[-3:].mean() / TICK_S
    assert rate == pytest.approx(superexpo(0.2, 0.69, 0.7) * math.radians(720.0), rel=0.2)
    r = _stick_flight(sim, 0.5)
    assert abs(r["euler"][-1, 0] - r["euler"][0, 0]) < math.radians(2.0)
    assert r["euler"][-1, 0] - before > math.radians(3.0)


def test_stick_modes_need_sticks_and_the_throttle_must_be_down_to_arm():
    sim = make_sim()
    v = sim.vehicle(0)
    res = v.command(cmd.SetMode(FlightMode.ALTCTL))          # no manual control yet
    assert not res.accepted and res.reason == "Mode ALTCTL denied: no manual control input"
    assert v.command(cmd.SetMode(FlightMode.POSCTL)).accepted   # Position holds without
    v.manual_control(throttle=0.5)
    res = v.command(cmd.Arm())
    assert not res.accepted and res.reason == "Arming denied: throttle above center"
    v.manual_control(throttle=0.0)
    assert v.command(cmd.Arm()).accepted
    assert v.command(cmd.Disarm()).accepted
    v.manual_control(throttle=0.0)
    assert v.command(cmd.SetMode(FlightMode.STABILIZED)).accepted
    res = v.command(cmd.Arm())
    assert not res.accepted and res.reason == "Arming denied: high throttle"
    v.manual_control(throttle=-1.0)
    assert v.command(cmd.Arm()).accepted


def test_position_mode_takes_off_from_the_ground_on_throttle():
    sim = make_sim()
    v = sim.vehicle(0)
    v.manual_control()
    assert v.command(cmd.SetMode(FlightMode.POSCTL)).accepted
    assert v.command(cmd.Arm()).accepted
    r = _stick_flight(sim, 1.0)                              # centred on the ground: idle
    assert np.all(r["pos"][:, 2] > -0.05)
    r = _stick_flight(sim, 3.0, throttle=1.0)
    assert r["pos"][-1, 2] < -4.0


@pytest.mark.parametrize("act, mode", [(1, FlightMode.HOLD), (2, FlightMode.RTL),
                                       (3, FlightMode.LAND)])
def test_losing_the_sticks_carries_out_nav_rcl_act_after_com_rc_loss_t(act, mode):
    sim = make_sim(params={"NAV_RCL_ACT": act, "COM_RC_LOSS_T": 1.0})
    v = sim.vehicle(0)
    take_off(sim, 10.0, 6.0)
    v.manual_control()
    assert v.command(cmd.SetMode(FlightMode.POSCTL)).accepted
    _stick_flight(sim, 2.0)
    v.events()
    stopped = sim.t_s - TICK_S                                # the last sample
    while v.mode is FlightMode.POSCTL and sim.t_s < stopped + 5.0:
        sim.run_for(0.004)
    assert v.mode is mode
    assert 1.0 <= sim.t_s - stopped <= 1.0 + 0.01             # COM_RC_LOSS_T of sim time
    texts = _texts(v)
    assert texts[0] == "Manual control lost" and texts[1].startswith(
        "Failsafe: manual control lost, ")
    v.manual_control()
    sim.run_for(0.1)
    assert "Manual control regained" in _texts(v)


def test_stick_loss_ignored_where_com_rcl_except_says_and_when_disabled():
    sim = make_sim(params={"COM_RCL_EXCEPT": 2})             # bit 1: Hold
    v = sim.vehicle(0)
    take_off(sim, 10.0, 6.0)
    v.manual_control()
    sim.run_for(0.1)
    assert v.mode is FlightMode.HOLD
    fly(sim, 2.0)
    assert v.mode is FlightMode.HOLD and "Manual control lost" in _texts(v)
    sim = make_sim(params={"NAV_RCL_ACT": 0})
    v = sim.vehicle(0)
    take_off(sim, 10.0, 6.0)
    v.manual_control()
    assert v.command(cmd.SetMode(FlightMode.POSCTL)).accepted
    fly(sim, 2.0)
    assert v.mode is FlightMode.POSCTL and "Manual control lost" in _texts(v)


@pytest.mark.parametrize("rc_in_mode", [0, 4])
def test_com_rc_in_mode_rc_only_or_none_ignores_mavlink_sticks(rc_in_mode):
    sim = make_sim(params={"COM_RC_IN_MODE": rc_in_mode})
    v = sim.vehicle(0)
    take_off(sim, 10.0, 6.0)
    v.manual_control(pitch=1.0)
    assert f"Manual control from MAVLink ignored: COM_RC_IN_MODE {rc_in_mode}" in _texts(v)
    res = v.command(cmd.SetMode(FlightMode.ALTCTL))
    assert not res.accepted
    assert v.command(cmd.SetMode(FlightMode.POSCTL)).accepted
    r = _stick_flight(sim, 3.0, pitch=1.0)                   # the sticks do nothing
    assert np.max(np.abs(r["vel"][:, :2])) < 0.1 and v.mode is FlightMode.POSCTL


# --------------------------------------------------------------------------- follow target
def _square(t_s: float, side_m: float = 40.0, speed_mps: float = 3.0) -> np.ndarray:
    s = (speed_mps * t_s) % (4 * side_m)
    k, f = divmod(s, side_m)
    corners = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (0, 0)], dtype=float) * side_m
    a, b = corners[int(k)], corners[int(k) + 1]
    return np.array([10.0, 0.0]) + a + (b - a) * f / side_m


def test_follow_target_keeps_distance_height_and_faces_the_target_then_holds_when_lost():
    sim = make_sim()
    v = sim.vehicle(0)
    take_off(sim, 2.5, 5.0)
    assert v.command(cmd.SetMode(FlightMode.FOLLOW_TARGET)).accepted
    t0 = sim.t_s
    dist, height, facing = [], [], []
    while sim.t_s - t0 < 80.0:
        t = sim.t_s - t0
        v.follow_target((*_square(t), 0.0))                  # 5 Hz, position only
        for _ in range(5):
            sim.run_for(TICK_S)
            if sim.t_s - t0 > 15.0:
                tgt = _square(sim.t_s - t0)
                x = v.truth
                rel = tgt - x.pos_ned_m[:2]
                dist.append(np.hypot(*rel))
                height.append(-x.pos_ned_m[2])
                facing.append(abs(math.remainder(math.atan2(rel[1], rel[0])
                                                 - x.euler_rad[2], 2 * math.pi)))
    assert np.all(np.abs(np.array(dist) - 8.0) <= 1.5)        # FLW_TGT_DST
    assert np.all(np.abs(np.array(height) - 8.0) <= 1.0)      # FLW_TGT_HT above home
    assert np.median(facing) < math.radians(5.0)
    # the target goes silent: after 1.5 s the vehicle stops where it is and hovers
    fly(sim, 4.0)
    r = fly(sim, 5.0)
    assert v.mode is FlightMode.FOLLOW_TARGET
    assert np.max(np.linalg.norm(r["pos"] - r["pos"][0], axis=1)) < 0.1


def test_follow_target_needs_the_air():
    sim = make_sim()
    v = sim.vehicle(0)
    res = v.command(cmd.SetMode(FlightMode.FOLLOW_TARGET))
    assert not res.accepted and res.reason == "Follow target denied: not in air"


def test_every_mode_has_a_name_in_flight_logs_and_a_px4_custom_mode():
    assert len(CSV_MODE_NAMES) == len(MODE_CODES) == len(FlightMode)
    for mode in FlightMode:
        main_sub = px4.MODE_TO_PX4[mode]
        assert main_sub in PX4_MODE_NAMES
        assert px4.mode_from_px4(*main_sub) is mode     # DO_SET_MODE reaches every mode
