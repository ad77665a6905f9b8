"""Property tests of the mixer: limits always hold, feasible demands are met exactly, and yaw
gives way before roll/pitch."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from flight_helpers import VEHICLES, model
from sitl.autopilot.mixer import mix

MODELS = {name: model(name) for name in VEHICLES}

demand = st.tuples(
    st.sampled_from(VEHICLES),
    st.floats(0.0, 40.0),     # thrust N (the seed vehicle's maximum is 2 x 13.72 N)
    st.floats(-4.0, 4.0),     # tau_x N m
    st.floats(-4.0, 4.0),     # tau_y
    st.floats(-0.5, 0.5),     # tau_z
)


def _run(name, thrust, tx, ty, tz):
    m = MODELS[name]
    out = np.zeros(m.n_rotors)
    sat_rp, sat_yaw = mix(m.mix, m.n_rotors, thrust, tx, ty, tz, m.idle_speed_radps,
                          m.max_speed_radps, out)
    wrench = m.alloc @ (out ** 2)
    return m, out, wrench, sat_rp, sat_yaw


def _feasible(m, thrust, tx, ty, tz):
    s = m.mix @ np.array([thrust, tx, ty, tz])
    return bool(np.all(s >= m.idle_speed_radps ** 2 - 1e-9) and
                np.all(s <= m.max_speed_radps ** 2 + 1e-9))


@settings(max_examples=400, deadline=None)
@given(demand)
def test_rotor_speeds_always_within_limits(d):
    m, out, _, _, _ = _run(*d)
    assert np.all(out >= m.idle_speed_radps - 1e-9)
    assert np.all(out <= m.max_speed_radps + 1e-9)


@settings(max_examples=400, deadline=None)
@given(demand)
def test_feasible_demand_is_reproduced_exactly(d):
    name, thrust, tx, ty, tz = d
    m = MODELS[name]
    if not _feasible(m, thrust, tx, ty, tz):
        return
    _, _, wrench, sat_rp, sat_yaw = _run(*d)
    np.testing.assert_allclose(wrench, [thrust, tx, ty, tz], rtol=1e-9, atol=1e-9)
    assert not sat_rp and not sat_yaw


@settings(max_examples=400, deadline=None)
@given(demand)
def test_yaw_is_sacrificed_before_roll_pitch(d):
    name, thrust, tx, ty, tz = d
    m = MODELS[name]
    if _feasible(m, thrust, tx, ty, tz) or not _feasible(m, thrust, tx, ty, 0.0):
        return
    _, _, wrench, sat_rp, sat_yaw = _run(*d)
    # thrust and roll/pitch exactly as demanded, only yaw reduced (same sign, smaller)
    np.testing.assert_allclose(wrench[:3], [thrust, tx, ty], rtol=1e-9, atol=1e-9)
    assert sat_yaw and not sat_rp
    assert abs(wrench[3]) < abs(tz) and wrench[3] * tz >= 0.0


def test_infeasible_roll_pitch_keeps_the_direction_and_reports_saturation():
    m, out, wrench, sat_rp, _ = _run("seed_x", 13.72, 8.0, 0.0, 0.0)
    assert sat_rp
    assert wrench[1] > 1.0 and abs(wrench[2]) < 1e-9   # still rolling the demanded way
