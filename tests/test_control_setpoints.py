"""Every setpoint kind the cascade accepts drives the vehicle the way it says."""

from __future__ import annotations

import math

import numpy as np

from flight_helpers import fly, make_sim, period
from sitl.autopilot.setpoint import SetpointKind
from sitl.physics.rotation import euler_to_quat
from sitl.physics.state import OMEGA, POS_D, VEL, ROLL, YAW


def _hovering():
    return make_sim(pos_ned_m=(0.0, 0.0, -20.0), armed_in_air=True)


def test_velocity_setpoint_with_yaw():
    sim = _hovering()
    fly(sim, 0.5)
    sim.autopilots[0].set_direct(SetpointKind.TRAJECTORY, pos=(math.nan, math.nan, -20.0),
                                 vel=(2.0, -1.0, math.nan), yaw=0.5)
    fly(sim, 6.0)
    np.testing.assert_allclose(sim.truth[0, VEL][:2], (2.0, -1.0), atol=0.02)
    assert abs(sim.truth[0, POS_D] + 20.0) < 0.1
    assert abs(sim.truth[0, YAW] - 0.5) < 0.01


def test_acceleration_setpoint():
    sim = _hovering()
    fly(sim, 0.5)
    sim.autopilots[0].set_direct(SetpointKind.TRAJECTORY, acc=(1.0, 0.0, 0.0),
                                 pos=(math.nan, math.nan, -20.0))
    r = fly(sim, 2.0)
    vn = r["x"][:, VEL.start]
    accel = (vn[-1] - vn[len(vn) // 2]) / (r["t"][-1] - r["t"][len(vn) // 2])
    assert 0.8 < accel < 1.2


def test_attitude_setpoint_and_yaw_rate():
    sim = _hovering()
    fly(sim, 0.5)
    hover = sim.models[0].mass_kg * sim.models[0].gravity_mps2 / sim.models[0].max_thrust_n
    sim.autopilots[0].set_direct(SetpointKind.ATTITUDE, q=euler_to_quat(0.2, 0.0, 0.0),
                                 thrust=hover / math.cos(0.2))
    r = fly(sim, 1.5)
    assert abs(r["x"][-1, ROLL] - 0.2) < 0.01
    assert r["x"][-1, VEL.start + 1] > 1.0         # rolled right: accelerates east
    assert abs(r["x"][-1, VEL.start + 2]) < 0.2    # tilt-compensated thrust holds altitude


def test_body_rate_setpoint():
    sim = _hovering()
    fly(sim, 0.5)
    hover = sim.models[0].mass_kg * sim.models[0].gravity_mps2 / sim.models[0].max_thrust_n
    sim.autopilots[0].set_direct(SetpointKind.RATES, rates=(0.0, 0.0, 1.0), thrust=hover)
    fly(sim, 2.0)
    np.testing.assert_allclose(sim.truth[0, OMEGA], (0.0, 0.0, 1.0), atol=0.02)


def test_direct_rotor_speeds_are_clipped_to_limits():
    sim = _hovering()
    m = sim.models[0]
    sim.autopilots[0].set_direct(SetpointKind.ROTORS, rotor_speeds=(300.0, 400.0, 2000.0, -5.0))
    period(sim)
    np.testing.assert_array_equal(sim.bodies.rotor_speed_radps[0],
                                  (300.0, 400.0, m.max_speed_radps, 0.0))


def test_gain_parameter_change_takes_effect_at_run_time():
    slow = _hovering()
    fast = _hovering()
    for sim in (slow, fast):
        fly(sim, 0.2)
    slow.params[0].set("MPC_XY_VEL_P_ACC", 0.5)
    slow.params[0].set("MPC_XY_P", 0.3)
    for sim in (slow, fast):
        sim.autopilots[0].set_direct(SetpointKind.TRAJECTORY, pos=(5.0, 0.0, -20.0))
    r_slow, r_fast = fly(slow, 2.0), fly(fast, 2.0)
    assert r_fast["x"][-1, 0] > r_slow["x"][-1, 0] + 0.5
