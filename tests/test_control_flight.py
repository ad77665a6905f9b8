"""Closed-loop acceptance of the onboard flight control on the Python API, free run, no sockets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight_helpers import VEHICLES, fly, make_sim, model, settle_time, take_off
from sitl.autopilot import commands as cmd
from sitl.autopilot.modes import FlightMode, LandedState


def test_takeoff_to_10m_reaches_settles_without_overshoot():
    sim = make_sim()
    v = sim.vehicle(0)
    assert v.command(cmd.Arm()).accepted
    sim.run_until(0.1)
    t0 = sim.t_s
    assert v.command(cmd.Takeoff(10.0)).accepted
    assert v.mode is FlightMode.TAKEOFF
    r = fly(sim, 12.0)
    alt = -r["pos"][:, 2]
    t = r["t"] - t0
    t_95 = t[np.argmax(alt >= 9.5)]
    assert alt.max() >= 9.5 and t_95 <= 6.0
    assert alt.max() - 10.0 <= 0.3
    assert settle_time(t, alt - 10.0, 0.1) <= 8.0
    assert v.mode is FlightMode.HOLD and v.landed_state is LandedState.IN_AIR


@pytest.mark.parametrize("noise, limit_m", [(False, 0.05), (True, 0.3)])
def test_hold_at_10m_for_60s_drift(noise, limit_m):
    sim = make_sim(noise=noise, seed=7)
    take_off(sim, 10.0)
    start = sim.vehicle(0).truth.pos_ned_m[:2]
    r = fly(sim, 60.0)
    drift = np.hypot(r["pos"][:, 0] - start[0], r["pos"][:, 1] - start[1])
    assert drift.max() <= limit_m
    assert np.abs(-r["pos"][:, 2] - 10.0).max() < 0.3
    if noise:  # the noise really reaches the controller
        assert drift.max() > 1e-4


def test_horizontal_10m_step():
    sim = make_sim()
    take_off(sim, 10.0)
    t0 = sim.t_s
    assert sim.vehicle(0).command(cmd.Reposition(10.0, 0.0, -10.0)).accepted
    r = fly(sim, 12.0)
    x = r["pos"][:, 0]
    assert settle_time(r["t"] - t0, x - 10.0, 0.2) <= 8.0
    assert x.max() - 10.0 <= 0.5
    assert np.abs(-r["pos"][:, 2] - 10.0).max() <= 0.3
    assert np.abs(r["pos"][:, 1]).max() < 0.05


def test_yaw_step_90deg():
    sim = make_sim()
    take_off(sim, 10.0)
    t0 = sim.t_s
    n, e, d = sim.vehicle(0).truth.pos_ned_m
    assert sim.vehicle(0).command(cmd.Reposition(n, e, d, yaw_rad=math.pi / 2)).accepted
    r = fly(sim, 6.0)
    yaw_deg = np.degrees(r["euler"][:, 2])
    assert settle_time(r["t"] - t0, yaw_deg - 90.0, 2.0) <= 3.0
    assert np.abs(-r["pos"][:, 2] - 10.0).max() <= 0.1


def test_recovers_from_30deg_tilt_and_1rads_rates_without_touching_ground():
    sim = make_sim(pos_ned_m=(0.0, 0.0, -5.0), euler_rad=(math.radians(30), 0.0, 0.0),
                   omega_frd_radps=(1.0, 1.0, 1.0), armed_in_air=True)
    r = fly(sim, 10.0)
    assert (r["pos"][:, 2] < -0.5).all()                 # never near the ground
    assert abs(r["euler"][0, 0] - math.radians(30)) < 0.01   # it did start tilted
    assert abs(r["pos"][-1, 2] + 5.0) < 0.2              # back at its altitude, level
    assert np.abs(r["euler"][-1, :2]).max() < 0.01
    assert np.abs(r["omega"][-1]).max() < 0.01


def test_rejects_constant_2N_external_force_and_returns():
    sim = make_sim(pos_ned_m=(0.0, 0.0, -10.0), armed_in_air=True)
    v = sim.vehicle(0)
    fly(sim, 1.0)
    v.push(force_frd_n=(2.0, 0.0, 0.0))                  # the model's external force r, body frame
    r = fly(sim, 20.0)
    off = np.hypot(r["pos"][:, 0], r["pos"][:, 1])
    assert off.max() <= 1.0
    assert off.max() > 0.05                                # the force really pushed it
    v.push(force_frd_n=(0.0, 0.0, 0.0))
    r = fly(sim, 20.0)
    assert np.hypot(r["pos"][-1, 0], r["pos"][-1, 1]) <= 0.2


def test_land_from_10m_soft_touchdown_disarms_rotors_stop():
    sim = make_sim()
    take_off(sim, 10.0)
    v = sim.vehicle(0)
    assert v.command(cmd.Land()).accepted
    touchdown_vz = None
    prev_vz = 0.0
    end = sim.t_s + 40.0
    while sim.t_s < end and touchdown_vz is None:
        sim.run_for(0.004)
        if v.truth.pos_ned_m[2] >= 0.0:                  # on the ground plane (D = 0)
            touchdown_vz = prev_vz
        prev_vz = v.truth.vel_ned_mps[2]
    assert touchdown_vz is not None and touchdown_vz <= 0.7
    r = fly(sim, 5.0)
    assert not v.armed and v.landed_state is LandedState.ON_GROUND
    assert (v.rotor_speeds_radps == 0.0).all()
    assert np.abs(r["vel"][-1]).max() == 0.0 and r["pos"][-1, 2] == 0.0


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_every_layout_flies_takeoff_hold_land(vehicle):
    sim = make_sim(vehicle)
    v = sim.vehicle(0)
    take_off(sim, 5.0)
    assert abs(-v.truth.pos_ned_m[2] - 5.0) < 0.1
    r = fly(sim, 5.0)
    assert np.hypot(r["pos"][:, 0], r["pos"][:, 1]).max() < 0.05
    assert v.command(cmd.Land()).accepted
    fly(sim, 25.0)
    assert not v.armed
    assert v.truth.pos_ned_m[2] == 0.0


def test_auto_disarm_when_armed_without_takeoff():
    sim = make_sim(params={"COM_DISARM_PRFLT": 2.0})
    v = sim.vehicle(0)
    assert v.command(cmd.Arm()).accepted
    r = fly(sim, 1.5)
    assert r["armed"].all() and (r["rotors"][-1] == model().idle_speed_radps).all()
    fly(sim, 1.0)
    assert not v.armed and "Auto-disarmed (no takeoff)" in [n.text for n in v.events()]


def test_refusals_are_explained():
    sim = make_sim()
    v = sim.vehicle(0)
    res = v.command(cmd.Takeoff(10.0))
    assert not res.accepted and "not armed" in res.reason
    take_off(sim, 5.0)
    res = v.command(cmd.Disarm())
    assert not res.accepted and "not landed" in res.reason
    assert v.armed
    assert v.command(cmd.Disarm(force=True)).accepted and not v.armed


def test_return_to_launch_climbs_returns_and_lands_home():
    """Away from home at 5 m: RTL climbs to RTL_RETURN_ALT (8 m) there, flies home at that
    altitude, and only then descends and lands on the spot."""
    sim = make_sim(params={"RTL_RETURN_ALT": 8.0})
    v = sim.vehicle(0)
    take_off(sim, 5.0)
    assert v.command(cmd.Reposition(15.0, -5.0, -5.0)).accepted
    fly(sim, 8.0)
    away = v.truth.pos_ned_m
    assert np.hypot(away[0] - 15.0, away[1] + 5.0) < 0.3 and abs(away[2] + 5.0) < 0.3
    assert v.command(cmd.ReturnToLaunch()).accepted
    r = fly(sim, 40.0)
    alt = -r["pos"][:, 2]
    from_home = np.hypot(r["pos"][:, 0], r["pos"][:, 1])
    from_away = np.hypot(r["pos"][:, 0] - away[0], r["pos"][:, 1] - away[1])
    climbed = np.argmax(alt > 7.8)
    assert alt[climbed] > 7.8 and alt.max() < 8.3                # climbed to RTL_RETURN_ALT
    assert from_away[climbed] < 1.0                              # ... before leaving
    left = np.argmax(from_away > 1.0)
    assert left >= climbed and (alt[left:np.argmax(from_home < 0.5)] > 7.5).all()  # at height
    descending = climbed + np.argmax(alt[climbed:] < 7.5)
    assert from_home[descending] < 0.5                           # home before descending
    assert from_home[descending:].max() < 0.5
    assert not v.armed and v.truth.pos_ned_m[2] == 0.0
    assert np.hypot(*v.truth.pos_ned_m[:2]) < 0.3
