"""The reference hover case (configs/scenarios/seed_hover.toml, docs/model.md): hover while
yawing at 0.5 rad/s."""

from __future__ import annotations

import numpy as np
import pytest

from reference_model import HOVER_SPEED, SEED_HOVER
from sitl.config import load_scenario
from sitl.physics.bodies import Integrator
from sitl.physics.state import EULER, OMEGA, POS, QUAT, VEL
from sitl.engine.openloop import CSV_COLUMNS, run_open_loop
from sitl_helpers import bodies, model

COL = {c: i for i, c in enumerate(CSV_COLUMNS)}
INTEGRATORS = [Integrator.DOCUMENT, Integrator.RK4]


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SEED_HOVER)


def test_scenario_is_the_reference_case(scenario):
    cfg = scenario.config
    assert cfg.initial.position == [0.0, 0.0, -1.0]
    assert cfg.initial.velocity == [0.0, 0.0, 0.0]
    assert cfg.initial.euler == [0.0, 0.0, 0.0]
    assert cfg.initial.body_rates == [0.0, 0.0, 0.5]
    assert cfg.input.rotor_speeds == [557.142] * 4
    assert (cfg.run.duration, cfg.run.dt, cfg.run.integrator, cfg.run.ground) == (
        10.0, 0.001, "document", False)
    assert scenario.vehicle_path.name == "seed_x.toml"
    # the model's rounded 557.142 is the hover speed sqrt(m g / (4 cT)) to 1e-3 rad/s
    assert abs(model("seed_x").hover_speed_radps - HOVER_SPEED) < 1e-12
    assert abs(HOVER_SPEED - 557.142) < 1e-3


@pytest.mark.parametrize("integrator", INTEGRATORS, ids=lambda i: i.value)
def test_documented_case_holds_position_and_yaws(scenario, integrator):
    rows = run_open_loop(scenario, integrator)
    assert rows.shape == (10001, len(CSV_COLUMNS))
    t = rows[:, COL["t"]]
    assert t[0] == 0.0 and abs(t[-1] - 10.0) < 1e-12
    pos = rows[:, [COL["x"], COL["y"], COL["z"]]]
    # 557.142 is rounded: thrust is a little short of the weight and it sinks by about 5e-5 m
    assert np.abs(pos - [0.0, 0.0, -1.0]).max() < 1e-4
    assert abs(pos[-1, 2] - (-1.0)) > 1e-5          # ... it does sink: the input is really used
    assert pos[-1, 2] > -1.0                        # downwards is +z (NED)
    np.testing.assert_allclose(rows[:, COL["yaw"]], 0.5 * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rows[:, COL["wz"]], 0.5, rtol=0, atol=1e-12)
    for c in ("roll", "pitch", "wx", "wy", "x", "y", "vx", "vy"):
        assert np.abs(rows[:, COL[c]]).max() < 1e-15, c


@pytest.mark.parametrize("integrator", INTEGRATORS, ids=lambda i: i.value)
def test_exact_hover_speed_holds_position_to_1e9(integrator):
    speed = HOVER_SPEED
    b = bodies("seed_x", integrator, (speed,) * 4, pos=(0.0, 0.0, -1.0), w=(0.0, 0.0, 0.5))
    dt, n = 1e-3, 10000
    yaw_err = 0.0
    tilt = 0.0
    pos_err = 0.0
    for k in range(1, n + 1):
        b.step(dt, 1)
        x = b.state[0]
        yaw_err = max(yaw_err, abs(x[EULER][2] - 0.5 * k * dt))
        tilt = max(tilt, abs(x[EULER][0]), abs(x[EULER][1]), abs(x[OMEGA][0]), abs(x[OMEGA][1]))
        pos_err = max(pos_err, float(np.abs(x[POS] - [0.0, 0.0, -1.0]).max()))
    x = b.state[0]
    assert pos_err < 1e-9
    assert np.abs(x[VEL]).max() < 1e-9
    assert yaw_err < 1e-9
    assert tilt < 1e-15
    # the attitude quaternion says the same: a rotation of 5 rad about the vertical
    np.testing.assert_allclose(x[QUAT], [np.cos(2.5), 0.0, 0.0, np.sin(2.5)], atol=1e-9)


@pytest.mark.parametrize("integrator", INTEGRATORS, ids=lambda i: i.value)
def test_hover_is_batched_identically(integrator):
    """One call of n steps and n calls of one step give the same state (same kernel)."""
    a = bodies("seed_x", integrator, (557.142,) * 4, pos=(0.0, 0.0, -1.0), w=(0.1, -0.2, 0.5))
    b = bodies("seed_x", integrator, (557.142,) * 4, pos=(0.0, 0.0, -1.0), w=(0.1, -0.2, 0.5))
    a.step(1e-3, 500)
    for _ in range(500):
        b.step(1e-3, 1)
    np.testing.assert_array_equal(a.state, b.state)
