"""Sensors sample the true state: IMU specific force, baro, mag, GPS about home; seeded noise."""

from __future__ import annotations

import math

import numpy as np

from flight_helpers import fly, make_sim
from sitl.autopilot import commands as cmd
from sitl.config.schema import HomeConfig, SensorNoiseConfig
from sitl.physics.state import STATE_DIM, empty_state
from sitl.sensors.geo import geodetic_to_ned, ned_to_geodetic
from sitl.sensors.suite import MAG_FIELD_NED_GAUSS, SensorSuite, pressure_pa


def test_accelerometer_reads_minus_g_at_rest_and_zero_in_free_fall():
    sim = make_sim()                       # disarmed on the ground
    fly(sim, 0.1)
    np.testing.assert_allclose(sim.simulation.sensors.accel_frd_mps2[0], (0.0, 0.0, -9.8),
                               atol=1e-9)
    sim = make_sim(pos_ned_m=(0.0, 0.0, -50.0))  # disarmed in the air: falls
    fly(sim, 0.5)
    assert sim.vehicle(0).truth.vel_ned_mps[2] > 4.0     # it is falling
    np.testing.assert_allclose(sim.simulation.sensors.accel_frd_mps2[0], 0.0, atol=1e-6)


def test_gps_and_baro_follow_the_vehicle_about_home():
    sim = make_sim()
    v = sim.vehicle(0)
    assert v.command(cmd.Arm()).accepted
    fly(sim, 0.1)
    assert v.command(cmd.Takeoff(10.0)).accepted
    fly(sim, 8.0)
    assert v.command(cmd.Reposition(30.0, -20.0, -10.0)).accepted
    fly(sim, 15.0)
    s = sim.simulation.sensors
    h = s.home
    n, e, d = geodetic_to_ned(s.gps_lat_deg[0], s.gps_lon_deg[0], s.gps_alt_m[0],
                              h.latitude, h.longitude, h.altitude)
    truth = v.truth.pos_ned_m
    np.testing.assert_allclose(truth, (30.0, -20.0, -10.0), atol=0.3)   # it went there
    np.testing.assert_allclose((n, e, d), truth, atol=0.05)
    assert abs(s.baro_alt_m[0] - (h.altitude + 10.0)) < 0.2
    assert s.baro_pressure_pa[0] < pressure_pa(np.array([h.altitude]))[0]


def test_geodetic_round_trip_and_scale():
    lat, lon, alt = ned_to_geodetic(1000.0, 0.0, -5.0, 47.397742, 8.545594, 488.0)
    assert abs((lat - 47.397742) * math.pi / 180 * 6371000.0 - 1000.0) < 0.01
    assert alt == 493.0 and lon == 8.545594
    back = geodetic_to_ned(*ned_to_geodetic(123.0, -456.0, 7.0, 47.4, 8.5, 488.0), 47.4, 8.5, 488.0)
    np.testing.assert_allclose(back, (123.0, -456.0, 7.0), atol=1e-6)


def test_magnetometer_rotates_with_heading():
    truth = empty_state(1)
    yaw = math.pi / 2
    truth[0, 6:10] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    s = SensorSuite(1, SensorNoiseConfig(), HomeConfig(), seed=0)
    s.sample(0, truth, np.zeros((1, 3)), np.array([9.8]))
    n, e, d = MAG_FIELD_NED_GAUSS
    np.testing.assert_allclose(s.mag_frd_gauss[0], (e, -n, d), atol=1e-12)


def test_noise_is_seeded_and_independent_per_seed():
    def gyro_samples(seed: int) -> np.ndarray:
        s = SensorSuite(1, SensorNoiseConfig(noise=True, gyro_bias=0.01), HomeConfig(), seed)
        truth = empty_state(1)
        out = []
        for k in range(50):
            s.sample(k * 4000, truth, np.zeros((1, 3)), np.array([9.8]))
            out.append(s.gyro_frd_radps[0].copy())
        return np.array(out)

    a, b, c = gyro_samples(1), gyro_samples(1), gyro_samples(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert 0.001 < a.std() < 0.02          # configured sigma 0.003 rad/s plus bias
    assert STATE_DIM == 16
