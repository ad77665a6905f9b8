"""Property tests of the mixer: limits always hold, feasible demands are met exactly, and yaw
gives way before roll/pitch.

Feasible demands are built, not filtered: rotor speeds are drawn inside [idle, max] and the
demand is the wrench they make (the model's allocation), so every example is checked."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from flight_helpers import VEHICLES, model
from sitl.autopilot.mixer import mix

MODELS = {name: model(name) for name in VEHICLES}
EDGE = 1e-6   # relative margin inside the limits: a demand exactly on one is ill-conditioned

demand = st.tuples(
    st.sampled_from(VEHICLES),
    st.floats(0.0, 40.0),     # thrust N (the seed vehicle's maximum is 2 x 13.72 N)
    st.floats(-4.0, 4.0),     # tau_x N m
    st.floats(-4.0, 4.0),     # tau_y
    st.floats(-0.5, 0.5),     # tau_z
)


@st.composite
def feasible(draw):
    """(vehicle, squared rotor speeds inside the limits): the wrench they make is feasible."""
    name = draw(st.sampled_from(VEHICLES))
    m = MODELS[name]
    lo, hi = m.idle_speed_radps * (1 + EDGE), m.max_speed_radps * (1 - EDGE)
    speeds = draw(st.lists(st.floats(lo, hi), min_size=m.n_rotors, max_size=m.n_rotors))
    return name, np.asarray(speeds) ** 2


def _run(name, thrust, tx, ty, tz):
    m = MODELS[name]
    out = np.zeros(m.n_rotors)
    sat_rp, sat_yaw = mix(m.mix, m.n_rotors, thrust, tx, ty, tz, m.idle_speed_radps,
                          m.max_speed_radps, out)
    wrench = m.alloc @ (out ** 2)
    return m, out, wrench, sat_rp, sat_yaw


def _inside(m, s) -> bool:
    return bool(np.all(s >= m.idle_speed_radps ** 2) and np.all(s <= m.max_speed_radps ** 2))


@settings(max_examples=400, deadline=None)
@given(demand)
def test_rotor_speeds_always_within_limits(d):
    m, out, _, _, _ = _run(*d)
    assert np.all(out >= m.idle_speed_radps - 1e-9)
    assert np.all(out <= m.max_speed_radps + 1e-9)


@settings(max_examples=400, deadline=None)
@given(feasible())
def test_feasible_demand_is_reproduced_exactly(case):
    name, s = case
    m = MODELS[name]
    want = m.alloc @ s
    _, out, wrench, sat_rp, sat_yaw = _run(name, *want)
    np.testing.assert_allclose(wrench, want, rtol=1e-9, atol=1e-9)
    # a quad's allocation is invertible: the only way to make that wrench is those speeds
    np.testing.assert_allclose(out ** 2, s, rtol=1e-9, atol=1e-6)
    assert not sat_rp and not sat_yaw


@st.composite
def too_much_yaw(draw):
    """(vehicle, thrust, tau_x, tau_y, tau_z, the largest feasible tau_z of that sign): thrust and
    roll/pitch are feasible without yaw, the demanded yaw is 1.05..4 x what still fits."""
    name, s0 = draw(feasible())
    m = MODELS[name]
    thrust, tx, ty, _ = m.alloc @ s0
    s_rp = m.mix @ np.array([thrust, tx, ty, 0.0])      # the same demand without yaw
    assume(_inside(m, s_rp))                             # ~3 of 4 draws
    sy = m.mix[:, 3]                                     # squared speeds per N m of yaw
    lo, hi = m.idle_speed_radps ** 2, m.max_speed_radps ** 2
    sign = draw(st.sampled_from((1.0, -1.0)))
    d = sign * sy
    room = np.where(d > 0, (hi - s_rp) / np.where(d > 0, d, 1.0),
                    np.where(d < 0, (lo - s_rp) / np.where(d < 0, d, 1.0), np.inf))
    tz_max = sign * float(room.min())
    assume(abs(tz_max) > 1e-3)
    tz = tz_max * draw(st.floats(1.05, 4.0))
    return name, thrust, tx, ty, tz, tz_max


@settings(max_examples=400, deadline=None)
@given(too_much_yaw())
def test_yaw_is_sacrificed_before_roll_pitch(case):
    name, thrust, tx, ty, tz, tz_max = case
    _, out, wrench, sat_rp, sat_yaw = _run(name, thrust, tx, ty, tz)
    # thrust and roll/pitch exactly as demanded, only yaw reduced (same sign, smaller) ...
    np.testing.assert_allclose(wrench[:3], [thrust, tx, ty], rtol=1e-9, atol=1e-9)
    assert sat_yaw and not sat_rp
    assert abs(wrench[3]) < abs(tz) and wrench[3] * tz >= 0.0
    # ... and only as far as needed: all the yaw that fits is kept
    np.testing.assert_allclose(wrench[3], tz_max, rtol=1e-6, atol=1e-9)


def test_infeasible_roll_pitch_keeps_the_direction_and_reports_saturation():
    m, out, wrench, sat_rp, _ = _run("seed_x", 13.72, 8.0, 0.0, 0.0)
    assert sat_rp
    assert wrench[1] > 1.0 and abs(wrench[2]) < 1e-9   # still rolling the demanded way
