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
    assert sat_rp is False and not sat_yaw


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


def _shift_range(m, s, lo, hi) -> tuple[float, float]:
    """Thrust changes k (N) that keep every rotor of squared speeds s + k mix[:, 0] inside."""
    b0 = m.mix[:, 0]
    return float(np.max((lo - s) / b0)), float(np.min((hi - s) / b0))


def _limits(m) -> tuple[float, float]:
    return m.idle_speed_radps ** 2, m.max_speed_radps ** 2


@st.composite
def thrust_out_of_reach(draw):
    """(vehicle, thrust, tau_x, tau_y, tau_z, the nearest thrust that fits): roll/pitch fit at
    some thrust, the thrust demanded is 0.01..10 N beyond that range, yaw is none or some."""
    name, s0 = draw(feasible())
    m = MODELS[name]
    thrust, tx, ty, _ = m.alloc @ s0
    k_lo, k_hi = _shift_range(m, m.mix @ np.array([thrust, tx, ty, 0.0]), *_limits(m))
    excess = draw(st.floats(0.01, 10.0))
    nearest = thrust + (k_hi if draw(st.booleans()) else k_lo)
    demand = nearest + excess if nearest == thrust + k_hi else nearest - excess
    tz = draw(st.sampled_from((0.0, 0.0, 0.05, -0.05, 0.3)))
    return name, demand, tx, ty, tz, nearest


@settings(max_examples=300, deadline=None)
@given(thrust_out_of_reach())
def test_thrust_out_of_reach_moves_only_as_far_as_roll_pitch_allow(case):
    name, thrust, tx, ty, tz, nearest = case
    m, out, wrench, sat_rp, sat_yaw = _run(name, thrust, tx, ty, tz)
    scale = 1.0 + abs(thrust)
    np.testing.assert_allclose(wrench[1:3], [tx, ty], rtol=1e-7, atol=1e-7 * scale)
    if tz == 0.0:
        assert sat_rp is True
        np.testing.assert_allclose(wrench[0], nearest, rtol=1e-7, atol=1e-7 * scale)
    else:   # yaw may make room for some of the thrust: never beyond the demand, nor short
        assert abs(wrench[0] - thrust) <= abs(nearest - thrust) + 1e-7 * scale
        assert (wrench[0] - nearest) * (thrust - nearest) >= -1e-7 * scale
    # a rotor is at its limit now: what yaw still fits, of the same sign, no more (none asked:
    # none made; sat_yaw then only says whether a rotor sits a rounding error past a limit)
    assert wrench[3] * tz >= -1e-9 and abs(wrench[3]) <= abs(tz) + 1e-6 * scale
    if tz != 0.0:
        assert bool(sat_yaw) == bool(abs(wrench[3]) < abs(tz) - 1e-9)


def _fits(m, s, rp, lam: float) -> bool:
    k_lo, k_hi = _shift_range(m, s + lam * rp, *_limits(m))
    return k_lo <= k_hi


@st.composite
def roll_pitch_out_of_reach(draw):
    """(vehicle, thrust, tau_x, tau_y, tau_z, the largest fraction of roll/pitch that fits at
    any thrust): roll/pitch 1.2..6 x a feasible one, too much for every thrust."""
    name, s0 = draw(feasible())
    m = MODELS[name]
    thrust, tx, ty, _ = m.alloc @ s0
    grow = draw(st.floats(1.2, 6.0))
    tx, ty = tx * grow, ty * grow
    s = m.mix @ np.array([thrust, 0.0, 0.0, 0.0])
    rp = m.mix @ np.array([0.0, tx, ty, 0.0])
    assume(_fits(m, s, rp, 0.0) and not _fits(m, s, rp, 1.0))
    a, b = 0.0, 1.0                      # the boundary, to 1e-12 (the mixer stops at 1e-9)
    while b - a > 1e-12:
        a, b = ((a + b) / 2, b) if _fits(m, s, rp, (a + b) / 2) else (a, (a + b) / 2)
    tz = draw(st.sampled_from((0.0, 0.2, -0.2)))
    return name, thrust, tx, ty, tz, a


@settings(max_examples=300, deadline=None)
@given(roll_pitch_out_of_reach())
def test_roll_pitch_out_of_reach_keep_their_direction_at_the_largest_fraction_that_fits(case):
    name, thrust, tx, ty, tz, lam = case
    m, out, wrench, sat_rp, sat_yaw = _run(name, thrust, tx, ty, tz)
    assert sat_rp is True
    size = np.hypot(tx, ty)
    np.testing.assert_allclose(wrench[1:3], [lam * tx, lam * ty], rtol=0, atol=1e-6 * size)
    # at that fraction only one thrust fits, and yaw has no room left at all
    s = out ** 2
    lo, hi = _limits(m)
    assert np.all(s >= lo * (1 - 1e-9)) and np.all(s <= hi * (1 + 1e-9))
    assert abs(wrench[3]) < 1e-6 * (1.0 + abs(tz)) and (sat_yaw or tz == 0.0)
