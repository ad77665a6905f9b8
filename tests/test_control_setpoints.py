"""Every setpoint kind the cascade accepts drives the vehicle the way it says."""

from __future__ import annotations

import math

import numpy as np

from flight_helpers import fly, make_sim, model
from sitl.autopilot import commands as cmd
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.setpoint import SetpointKind
from sitl.physics.rotation import euler_to_quat


def _hovering():
    return make_sim(pos_ned_m=(0.0, 0.0, -20.0), armed_in_air=True)


def _offboard(sim, kind: SetpointKind, **fields) -> None:
    """Fly one raw setpoint, as a scenario's timeline entry does (no stream to keep alive:
    these tests are about the control cascade, not the offboard protocol)."""
    v = sim.vehicle(0)
    assert v.command(cmd.Direct(kind, fields)).accepted
    assert v.mode is FlightMode.OFFBOARD


def _hover_thrust() -> float:
    m = model()
    return m.mass_kg * m.gravity_mps2 / m.max_thrust_n


def test_velocity_setpoint_with_yaw():
    sim = _hovering()
    fly(sim, 0.5)
    _offboard(sim, SetpointKind.TRAJECTORY, pos=(math.nan, math.nan, -20.0),
              vel=(2.0, -1.0, math.nan), yaw=0.5)
    fly(sim, 6.0)
    x = sim.vehicle(0).truth
    np.testing.assert_allclose(x.vel_ned_mps[:2], (2.0, -1.0), atol=0.02)
    assert abs(x.pos_ned_m[2] + 20.0) < 0.1
    assert abs(x.euler_rad[2] - 0.5) < 0.01


def test_acceleration_setpoint():
    sim = _hovering()
    fly(sim, 0.5)
    _offboard(sim, SetpointKind.TRAJECTORY, acc=(1.0, 0.0, 0.0), pos=(math.nan, math.nan, -20.0))
    r = fly(sim, 2.0)
    vn = r["vel"][:, 0]
    accel = (vn[-1] - vn[len(vn) // 2]) / (r["t"][-1] - r["t"][len(vn) // 2])
    assert 0.8 < accel < 1.2


def test_attitude_setpoint_and_yaw_rate():
    sim = _hovering()
    fly(sim, 0.5)
    _offboard(sim, SetpointKind.ATTITUDE, q=euler_to_quat(0.2, 0.0, 0.0),
              thrust=_hover_thrust() / math.cos(0.2))
    r = fly(sim, 1.5)
    assert abs(r["euler"][-1, 0] - 0.2) < 0.01
    assert r["vel"][-1, 1] > 1.0         # rolled right: accelerates east
    assert abs(r["vel"][-1, 2]) < 0.2    # tilt-compensated thrust holds altitude


def test_body_rate_setpoint():
    sim = _hovering()
    fly(sim, 0.5)
    _offboard(sim, SetpointKind.RATES, rates=(0.0, 0.0, 1.0), thrust=_hover_thrust())
    fly(sim, 2.0)
    np.testing.assert_allclose(sim.vehicle(0).truth.omega_frd_radps, (0.0, 0.0, 1.0), atol=0.02)


def test_direct_rotor_speeds_are_clipped_to_limits():
    sim = _hovering()
    _offboard(sim, SetpointKind.ROTORS, rotor_speeds=(300.0, 400.0, 2000.0, -5.0))
    sim.run_for(0.004)
    np.testing.assert_array_equal(sim.vehicle(0).rotor_speeds_radps,
                                  (300.0, 400.0, model().max_speed_radps, 0.0))


def test_gain_parameter_change_takes_effect_at_run_time():
    slow = _hovering()
    fast = _hovering()
    for sim in (slow, fast):
        fly(sim, 0.2)
    params = slow.simulation.params[0]    # what PARAM_SET changes, while flying
    params.set("MPC_XY_VEL_P_ACC", 0.5)
    params.set("MPC_XY_P", 0.3)
    for sim in (slow, fast):
        _offboard(sim, SetpointKind.TRAJECTORY, pos=(5.0, 0.0, -20.0))
    r_slow, r_fast = fly(slow, 2.0), fly(fast, 2.0)
    assert r_fast["pos"][-1, 0] > r_slow["pos"][-1, 0] + 0.5
