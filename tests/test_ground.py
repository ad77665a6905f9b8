"""The ground plane: land, rest without sinking, jitter or drift; lift off when thrust wins."""

from __future__ import annotations

import numpy as np
import pytest

from reference_model import HOVER_SPEED, SEED_HOVER
from sitl.config import load_scenario
from sitl.physics.bodies import Integrator, RigidBodies
from sitl.physics.state import EULER, OMEGA, POS_D, QUAT, VEL
from sitl.engine.openloop import CSV_COLUMNS, run_open_loop
from sitl_helpers import bodies, model

INTEGRATORS = ["document", "rk4"]
IDLE = 100.0                                 # rad/s: the vehicle files' idle speed


def _drop(integrator, speeds, ground_d=0.0, height=0.5, vel=(0.0, 0.0, 0.0),
          euler=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), seconds=10.0, dt=1e-3):
    """Release a vehicle `height` above its ground; every step's state and contact flag."""
    b = bodies("seed_x", integrator, speeds, pos=(0.3, -0.2, ground_d - height), vel=vel,
               euler=euler, w=w)
    b.ground_d_m[0] = ground_d
    n = int(round(seconds / dt))
    states = np.empty((n, b.state.shape[1]))
    contact = np.empty(n, dtype=bool)
    for k in range(n):
        b.step(dt, 1)
        states[k] = b.state[0]
        contact[k] = b.contact[0]
    return b, states, contact


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_idle_vehicle_lands_and_rests_without_drift(integrator):
    _b, s, contact = _drop(integrator, (IDLE,) * 4)
    assert np.all(s[:, POS_D] <= 0.0)                        # never below the ground
    landed = int(np.argmax(contact))
    # a fall of 0.5 m with almost no thrust takes about sqrt(2 h / g) = 0.32 s
    assert contact[landed] and 0.30 < (landed + 1) * 1e-3 < 0.36
    assert np.all(contact[landed:])
    np.testing.assert_array_equal(s[landed:, POS_D], 0.0)
    # dropped straight down, equal rotors: not a trace of horizontal motion, ever
    np.testing.assert_array_equal(s[:, 0:2], np.tile([0.3, -0.2], (len(s), 1)))
    np.testing.assert_array_equal(s[landed:, 3:6], 0.0)
    np.testing.assert_array_equal(s[landed:, OMEGA], 0.0)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_resting_vehicle_does_not_jitter_or_creep(integrator):
    """Unequal idle speeds (rotor torques on every axis), a sideways velocity, a yaw rate and a
    tilt at release: once down it stays put, level, to the last bit for the remaining ~9.7 s."""
    _b, s, contact = _drop(integrator, (100.0, 120.0, 90.0, 110.0), vel=(0.4, -0.3, 0.0),
                           euler=(0.05, -0.03, 0.7), w=(0.2, -0.1, 0.4))
    assert np.all(s[:, POS_D] <= 0.0)
    landed = int(np.argmax(contact))
    assert 0 < landed < 400 and np.all(contact[landed:])
    rest = s[landed:]
    assert np.abs(rest - rest[0]).max() <= 1e-12           # position, attitude, all of it
    np.testing.assert_array_equal(rest[:, VEL], 0.0)
    np.testing.assert_array_equal(rest[:, OMEGA], 0.0)
    np.testing.assert_array_equal(rest[:, EULER][:, :2], 0.0)  # level on the ground
    q = rest[0][QUAT]
    yaw = rest[0][EULER][2]
    np.testing.assert_allclose(q, [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)], atol=1e-15)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("ground_d", [0.0, -2.0, 3.5])
def test_ground_at_any_height(integrator, ground_d):
    b, s, contact = _drop(integrator, (0.0,) * 4, ground_d=ground_d, seconds=1.0)
    assert np.all(s[:, POS_D] <= ground_d) and contact[-1]
    assert b.state[0][POS_D] == ground_d


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_thrust_above_weight_lifts_off(integrator):
    b, _s, contact = _drop(integrator, (IDLE,) * 4, seconds=1.0)
    assert contact[-1]
    # exactly the weight: still resting
    b.rotor_speed_radps[0, :] = HOVER_SPEED
    b.step(1e-3, 1000)
    assert b.contact[0] and b.state[0][POS_D] == 0.0
    # 10 % more rotor speed = 21 % more thrust than weight: up with a = 0.21 g
    b.rotor_speed_radps[0, :] = 1.1 * HOVER_SPEED
    b.step(1e-3, 1)
    assert b.state[0][POS_D] < 0.0 and not b.contact[0]
    b.step(1e-3, 999)
    a = (1.1 ** 2 - 1.0) * 9.8
    assert not b.contact[0]
    assert abs(b.state[0][POS_D] - (-0.5 * a * 1.0 ** 2)) < 5e-3
    assert b.state[0][VEL][2] < -0.9 * a
    # and back down onto it when the rotors idle again
    b.rotor_speed_radps[0, :] = IDLE
    b.step(1e-3, 2000)
    assert b.contact[0] and b.state[0][POS_D] == 0.0


def test_ground_is_per_vehicle_in_a_batch():
    """NaN disables the ground: of two identical vehicles only the one with a ground stops."""
    m = model("seed_x")
    b = RigidBodies([m, m], Integrator.RK4)
    for i in range(2):
        b.set_state(i, (0.0, 0.0, -0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    b.ground_d_m[0] = 0.0
    b.step(1e-3, 1000)
    assert b.contact[0] and not b.contact[1]
    assert b.state[0][POS_D] == 0.0
    assert abs(b.state[1][POS_D] - (-0.5 + 0.5 * 9.8)) < 1e-9


def test_scenario_ground_switch(tmp_path):
    """`ground = true` in [run] puts the ground at home (z = 0); the reference case has none."""
    text = SEED_HOVER.read_text()
    text = text.replace('"../vehicles/seed_x.toml"', f'"{SEED_HOVER.parent.parent}/vehicles/seed_x.toml"')
    text = text.replace("[557.142, 557.142, 557.142, 557.142]", "[100.0, 100.0, 100.0, 100.0]")
    text = text.replace("[0.0, 0.0, -1.0]", "[0.0, 0.0, -0.5]")
    text = text.replace("duration = 10.0", "duration = 2.0")
    path = tmp_path / "drop.toml"
    z = CSV_COLUMNS.index("z")
    path.write_text(text)
    free = run_open_loop(load_scenario(path))
    assert free[-1, z] > 10.0                                # no ground: falls through
    path.write_text(text.replace("ground = false", "ground = true"))
    rows = run_open_loop(load_scenario(path))
    assert rows[:, z].max() <= 0.0 and rows[-1, z] == 0.0
