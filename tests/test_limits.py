"""The vehicle's limits on what a client may ask (sitl.engine.limits, the one implementation
every transport calls): each kind of value clamped to its parameter, exactly to the limit and
only past it, NaN left unset, and the kinds clamped named; targets that cannot be flown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.autopilot.setpoint import (
    SP_ACC, SP_POS, SP_Q, SP_RATES, SP_THRUST, SP_VEL, SP_YAW, SP_YAWRATE, SetpointKind,
    setpoint_row,
)
from sitl.engine.limits import (
    GRAVITY_MPS2, MAX_ALTITUDE_M, MAX_DEPTH_M, MAX_HORIZONTAL_M, clamp_setpoint,
    position_problem,
)
from sitl.physics.rotation import euler_to_quat

PARAMS = {"MPC_XY_VEL_MAX": 12.0, "MPC_Z_VEL_MAX_UP": 3.0, "MPC_Z_VEL_MAX_DN": 1.5,
          "MPC_TILTMAX_AIR": 35.0, "MPC_ACC_UP_MAX": 4.0, "MPC_ACC_DOWN_MAX": 3.0,
          "MC_ROLLRATE_MAX": 220.0, "MC_PITCHRATE_MAX": 200.0, "MC_YAWRATE_MAX": 200.0}
ACC_XY = GRAVITY_MPS2 * math.tan(math.radians(35.0))   # (tan 45 deg = 1: no test of it)


def _clamped(kind: SetpointKind, **fields) -> tuple[np.ndarray, list[str]]:
    row = setpoint_row(kind, **fields)
    return row, clamp_setpoint(row, PARAMS)


@pytest.mark.parametrize("ned,problem", [
    ((0.0, 0.0, 0.0), None),
    ((math.nan, math.nan, math.nan), None),                      # unset components
    ((MAX_HORIZONTAL_M, -MAX_HORIZONTAL_M, -MAX_ALTITUDE_M), None),
    ((0.0, 0.0, MAX_DEPTH_M), None),
    ((math.inf, 0.0, 0.0), "not finite"),
    ((0.0, -math.inf, 0.0), "not finite"),
    ((0.0, 0.0, math.inf), "not finite"),
    ((MAX_HORIZONTAL_M + 1, 0.0, 0.0), "more than 100000 m from the origin"),
    ((-MAX_HORIZONTAL_M - 1, 0.0, 0.0), "more than 100000 m from the origin"),
    ((0.0, MAX_HORIZONTAL_M + 1, 0.0), "more than 100000 m from the origin"),
    ((0.0, -MAX_HORIZONTAL_M - 1, 0.0), "more than 100000 m from the origin"),
    ((0.0, 0.0, -MAX_ALTITUDE_M - 1), "altitude outside -1000..10000 m"),
    ((0.0, 0.0, MAX_DEPTH_M + 1), "altitude outside -1000..10000 m"),
])
def test_position_problem_names_what_cannot_be_flown(ned, problem):
    assert position_problem(*ned) == problem


def test_values_within_the_limits_are_left_exactly_as_they_are():
    fields = dict(pos=(5.0, -MAX_HORIZONTAL_M, -MAX_ALTITUDE_M), vel=(12.0, 0.0, 1.5),
                  acc=(0.0, -ACC_XY, -4.0), yaw=1.0, yaw_rate=math.radians(200.0))
    row, clamped = _clamped(SetpointKind.TRAJECTORY, **fields)
    assert clamped == []
    assert np.array_equal(row, setpoint_row(SetpointKind.TRAJECTORY, **fields), equal_nan=True)


def test_trajectory_values_are_clamped_each_to_its_limit_and_named():
    row, clamped = _clamped(SetpointKind.TRAJECTORY, pos=(2e5, -2e5, 5e3), vel=(30.0, 40.0, 9.0),
                            acc=(0.0, 30.0, -9.0), yaw=7.0, yaw_rate=-10.0)
    assert clamped == ["position", "horizontal velocity (MPC_XY_VEL_MAX)",
                       "vertical velocity (MPC_Z_VEL_MAX_UP/DN)",
                       "horizontal acceleration (MPC_TILTMAX_AIR)",
                       "vertical acceleration (MPC_ACC_UP/DOWN_MAX)", "yaw rate (MC_YAWRATE_MAX)"]
    assert list(row[SP_POS]) == [MAX_HORIZONTAL_M, -MAX_HORIZONTAL_M, MAX_DEPTH_M]
    assert np.allclose(row[SP_VEL], (12.0 * 0.6, 12.0 * 0.8, 1.5))   # direction kept
    assert np.allclose(row[SP_ACC], (0.0, ACC_XY, -4.0))
    assert row[SP_YAW] == pytest.approx(7.0 - 2 * math.pi)            # the same angle
    assert row[SP_YAWRATE] == pytest.approx(-math.radians(200.0))
    row, clamped = _clamped(SetpointKind.TRAJECTORY, pos=(0.0, 0.0, -2e4), vel=(0.0, 0.0, -9.0),
                            acc=(0.0, 0.0, 9.0))
    assert clamped == ["position", "vertical velocity (MPC_Z_VEL_MAX_UP/DN)",
                       "vertical acceleration (MPC_ACC_UP/DOWN_MAX)"]
    assert (row[SP_POS][2], row[SP_VEL][2], row[SP_ACC][2]) == (-MAX_ALTITUDE_M, -3.0, 3.0)
    row, clamped = _clamped(SetpointKind.TRAJECTORY, pos=(0.0, 3e5, 0.0))
    assert clamped == ["position"] and row[SP_POS][1] == MAX_HORIZONTAL_M


def test_an_unset_horizontal_axis_clips_the_other_on_its_own():
    row, clamped = _clamped(SetpointKind.TRAJECTORY, vel=(math.nan, -20.0, math.nan))
    assert clamped == ["horizontal velocity (MPC_XY_VEL_MAX)"]
    assert math.isnan(row[SP_VEL][0]) and row[SP_VEL][1] == -12.0
    row, clamped = _clamped(SetpointKind.TRAJECTORY, vel=(20.0, math.nan, math.nan))
    assert clamped == ["horizontal velocity (MPC_XY_VEL_MAX)"] and row[SP_VEL][0] == 12.0
    row, clamped = _clamped(SetpointKind.TRAJECTORY, vel=(5.0, math.nan, math.nan),
                            acc=(math.nan, 3.0, math.nan))
    assert clamped == [] and row[SP_VEL][0] == 5.0 and row[SP_ACC][1] == 3.0
    row, clamped = _clamped(SetpointKind.TRAJECTORY, vel=(8.0, 9.0, 0.0))   # 12.04 m/s
    assert clamped == ["horizontal velocity (MPC_XY_VEL_MAX)"]
    assert math.hypot(*row[SP_VEL][:2]) == pytest.approx(12.0)


def test_thrust_and_body_rates_are_clamped_per_axis():
    row, clamped = _clamped(SetpointKind.RATES, rates=(-5.0, 5.0, 0.5), thrust=1.5)
    assert clamped == ["thrust (0..1)", "body rates (MC_*RATE_MAX)"]
    assert row[SP_THRUST] == 1.0
    assert np.allclose(row[SP_RATES], (-math.radians(220.0), math.radians(200.0), 0.5))
    row, clamped = _clamped(SetpointKind.RATES, rates=(0.0, 0.0, 4.0), thrust=-0.5)
    assert clamped == ["thrust (0..1)", "body rates (MC_*RATE_MAX)"]
    assert row[SP_THRUST] == 0.0 and row[SP_RATES][2] == pytest.approx(math.radians(200.0))
    row, clamped = _clamped(SetpointKind.RATES, rates=(3.8, -3.4, -3.4), thrust=0.5)
    assert clamped == [] and list(row[SP_RATES]) == [3.8, -3.4, -3.4]


@pytest.mark.parametrize("roll_deg,pitch_deg,yaw_deg", [
    (60.0, 0.0, 30.0), (0.0, -80.0, -120.0), (50.0, 50.0, 170.0), (-40.0, 40.0, -60.0),
])
def test_attitude_tilt_is_limited_and_the_heading_kept(roll_deg, pitch_deg, yaw_deg):
    q = euler_to_quat(*np.radians((roll_deg, pitch_deg, yaw_deg)))
    row, clamped = _clamped(SetpointKind.ATTITUDE, q=q, thrust=0.5)
    out = row[SP_Q]
    assert clamped == ["tilt (MPC_TILTMAX_AIR)"]
    assert _tilt_deg(out) == pytest.approx(35.0, abs=1e-6)
    assert abs(np.linalg.norm(out) - 1.0) < 1e-9
    # the nose points the same way, tipped back toward level about the same horizontal axis
    assert _heading_deg(out) == pytest.approx(_heading_deg(q), abs=1e-6)
    assert np.allclose(_tilt_axis(out), _tilt_axis(q), atol=1e-6)


def test_attitude_within_the_limit_is_kept_and_upside_down_becomes_the_limit_tilt():
    for euler_deg in ((0.0, 0.0, 0.0), (25.0, -15.0, 100.0), (0.0, 34.9, -170.0)):
        q = euler_to_quat(*np.radians(euler_deg))
        row, clamped = _clamped(SetpointKind.ATTITUDE, q=q, thrust=0.5)
        assert clamped == [] and np.array_equal(row[SP_Q], q)
    flipped = euler_to_quat(math.pi, 0.0, 0.0)                   # no heading to keep
    row, clamped = _clamped(SetpointKind.ATTITUDE, q=flipped, thrust=0.5)
    assert clamped == ["tilt (MPC_TILTMAX_AIR)"]
    assert _tilt_deg(row[SP_Q]) == pytest.approx(35.0, abs=1e-6)
    assert _heading_deg(row[SP_Q]) == pytest.approx(0.0, abs=1e-6)
    rolled = euler_to_quat(math.radians(35.0), 0.0, 0.0)         # tipped back about its roll
    assert np.allclose(row[SP_Q], rolled, atol=1e-9)
    # just past 180 deg the other way round (w < 0): tipped back the other way
    for w, roll_deg in ((-1e-10, -35.0), (0.0, 35.0)):
        q = np.array([w, 1.0, 0.0, 0.0]) / math.hypot(w, 1.0)
        row, _ = _clamped(SetpointKind.ATTITUDE, q=q, thrust=0.5)
        want = euler_to_quat(math.radians(roll_deg), 0.0, 0.0)
        assert np.allclose(row[SP_Q], want, atol=1e-9), (w, row[SP_Q])


def _rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _tilt_deg(q: np.ndarray) -> float:
    """Angle between the body's down axis and the world's down."""
    return math.degrees(math.acos(max(-1.0, min(1.0, _rot(q)[2, 2]))))


def _tilt_axis(q: np.ndarray) -> np.ndarray:
    """Horizontal direction the body's down axis leans toward (unit)."""
    d = _rot(q)[:2, 2]
    return d / np.linalg.norm(d)


def _heading_deg(q: np.ndarray) -> float:
    """Yaw of the swing-free part (the twist about the vertical)."""
    w, _, _, z = q
    return math.degrees(2.0 * math.atan2(z, w))
