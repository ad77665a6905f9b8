"""Closed-loop acceptance of the onboard flight control, free run, no sockets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight_helpers import VEHICLES, fly, make_sim, period, settle_time, take_off
from sitl.autopilot.modes import FlightMode, LandedState
from sitl.physics.state import POS_D, POS_E, POS_N, VEL_D, YAW


def test_takeoff_to_10m_reaches_settles_without_overshoot():
    sim = make_sim()
    ap = sim.autopilots[0]
    assert ap.arm().accepted
    sim.step(100)
    t0 = sim.t_s
    assert ap.takeoff(10.0).accepted
    assert ap.mode is FlightMode.TAKEOFF
    r = fly(sim, 12.0)
    alt = -r["x"][:, POS_D]
    t = r["t"] - t0
    t_95 = t[np.argmax(alt >= 9.5)]
    assert alt.max() >= 9.5 and t_95 <= 6.0
    assert alt.max() - 10.0 <= 0.3
    assert settle_time(t, alt - 10.0, 0.1) <= 8.0
    assert ap.mode is FlightMode.HOLD and ap.landed_state is LandedState.IN_AIR


@pytest.mark.parametrize("noise, limit_m", [(False, 0.05), (True, 0.3)])
def test_hold_at_10m_for_60s_drift(noise, limit_m):
    sim = make_sim(noise=noise, seed=7)
    take_off(sim, 10.0)
    start = sim.truth[0, [POS_N, POS_E]].copy()
    r = fly(sim, 60.0)
    drift = np.hypot(r["x"][:, POS_N] - start[0], r["x"][:, POS_E] - start[1])
    assert drift.max() <= limit_m
    assert np.abs(-r["x"][:, POS_D] - 10.0).max() < 0.3
    if noise:  # the noise really reaches the controller
        assert drift.max() > 1e-4


def test_horizontal_10m_step():
    sim = make_sim()
    take_off(sim, 10.0)
    ap = sim.autopilots[0]
    t0 = sim.t_s
    assert ap.goto((10.0, 0.0, -10.0)).accepted
    r = fly(sim, 12.0)
    x = r["x"][:, POS_N]
    assert settle_time(r["t"] - t0, x - 10.0, 0.2) <= 8.0
    assert x.max() - 10.0 <= 0.5
    assert np.abs(-r["x"][:, POS_D] - 10.0).max() <= 0.3
    assert np.abs(r["x"][:, POS_E]).max() < 0.05


def test_yaw_step_90deg():
    sim = make_sim()
    take_off(sim, 10.0)
    ap = sim.autopilots[0]
    t0 = sim.t_s
    assert ap.goto(tuple(sim.truth[0, [POS_N, POS_E, POS_D]]), yaw_rad=math.pi / 2).accepted
    r = fly(sim, 6.0)
    yaw_deg = np.degrees(r["x"][:, YAW])
    assert settle_time(r["t"] - t0, yaw_deg - 90.0, 2.0) <= 3.0
    assert np.abs(-r["x"][:, POS_D] - 10.0).max() <= 0.1


def test_recovers_from_30deg_tilt_and_1rads_rates_without_touching_ground():
    sim = make_sim(pos_ned_m=(0.0, 0.0, -5.0), euler_rad=(math.radians(30), 0.0, 0.0),
                   omega_frd_radps=(1.0, 1.0, 1.0), armed_in_air=True)
    r = fly(sim, 10.0)
    assert (r["x"][:, POS_D] < -0.5).all()             # never near the ground
    assert not sim.bodies.contact[0]
    final = r["x"][-1]
    assert abs(final[POS_D] + 5.0) < 0.2                 # back at its altitude, level
    assert abs(final[10]) < 0.01 and abs(final[11]) < 0.01
    assert np.abs(final[13:16]).max() < 0.01


def test_rejects_constant_2N_external_force_and_returns():
    sim = make_sim(pos_ned_m=(0.0, 0.0, -10.0), armed_in_air=True)
    fly(sim, 1.0)
    sim.bodies.ext_force_frd_n[0] = (2.0, 0.0, 0.0)      # the model's external force r, body frame
    r = fly(sim, 20.0)
    off = np.hypot(r["x"][:, POS_N], r["x"][:, POS_E])
    assert off.max() <= 1.0
    assert off.max() > 0.05                                # the force really pushed it
    sim.bodies.ext_force_frd_n[0] = 0.0
    r = fly(sim, 20.0)
    assert np.hypot(r["x"][-1, POS_N], r["x"][-1, POS_E]) <= 0.2


def test_land_from_10m_soft_touchdown_disarms_rotors_stop():
    sim = make_sim()
    take_off(sim, 10.0)
    ap = sim.autopilots[0]
    assert ap.land().accepted
    touchdown_vz = None
    prev_vz = 0.0
    end = sim.t_us + 40_000_000
    while sim.t_us < end and touchdown_vz is None:
        period(sim)
        if sim.bodies.contact[0]:
            touchdown_vz = prev_vz
        prev_vz = sim.truth[0, VEL_D]
    assert touchdown_vz is not None and touchdown_vz <= 0.7
    r = fly(sim, 5.0)
    assert not ap.armed and ap.landed_state is LandedState.ON_GROUND
    assert (sim.bodies.rotor_speed_radps[0] == 0.0).all()
    assert np.abs(r["x"][-1, 3:6]).max() == 0.0 and r["x"][-1, POS_D] == 0.0


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_every_layout_flies_takeoff_hold_land(vehicle):
    sim = make_sim(vehicle)
    take_off(sim, 5.0)
    assert abs(-sim.truth[0, POS_D] - 5.0) < 0.1
    r = fly(sim, 5.0)
    assert np.hypot(r["x"][:, POS_N], r["x"][:, POS_E]).max() < 0.05
    assert sim.autopilots[0].land().accepted
    fly(sim, 25.0)
    assert not sim.autopilots[0].armed
    assert sim.truth[0, POS_D] == 0.0


def test_auto_disarm_when_armed_without_takeoff():
    sim = make_sim()
    ap = sim.autopilots[0]
    ap.params.set("COM_DISARM_PRFLT", 2.0)
    assert ap.arm().accepted
    r = fly(sim, 1.5)
    assert r["armed"].all() and (r["rotors"][-1] == sim.models[0].idle_speed_radps).all()
    fly(sim, 1.0)
    assert not ap.armed and "Auto-disarmed (no takeoff)" in [n.text for n in sim.outboxes[0].reader().notices()]


def test_refusals_are_explained():
    sim = make_sim()
    ap = sim.autopilots[0]
    res = ap.takeoff(10.0)
    assert not res.accepted and "not armed" in res.reason
    take_off(sim, 5.0)
    res = ap.disarm()
    assert not res.accepted and "not landed" in res.reason
    assert ap.armed
    assert ap.disarm(force=True).accepted and not ap.armed


def test_return_to_launch_climbs_returns_and_lands_home():
    sim = make_sim(params={"RTL_RETURN_ALT": 8.0})
    take_off(sim, 5.0)
    ap = sim.autopilots[0]
    ap.goto((15.0, -5.0, -5.0))
    fly(sim, 8.0)
    assert ap.return_to_launch().accepted
    r = fly(sim, 40.0)
    assert (-r["x"][:, POS_D]).max() > 7.8                      # climbed to RTL_RETURN_ALT
    assert np.hypot(*sim.truth[0, [POS_N, POS_E]]) < 0.3
    assert not ap.armed and sim.truth[0, POS_D] == 0.0
