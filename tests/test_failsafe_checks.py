"""Each failsafe check at its edges (no simulation): the thresholds are strict or inclusive as
PX4's are, each warning is said once with its words and severity, each action is taken once
per event, and the parameters are read as their units say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.autopilot.failsafe_checks import (
    BatteryCheck, CrashCheck, GcsLinkCheck, GeofenceCheck, PositionCheck,
)
from sitl.autopilot.failsafe_decision import Action, BatteryLevel, FailsafeInputs, FailsafeParams
from sitl.autopilot.geofence import Circle, Fence
from sitl.autopilot.modes import Severity
from sitl.autopilot.parameters import Parameters
from sitl.physics.state import PITCH, ROLL, STATE_DIM


def _inputs(t_s: float = 0.0, pos=(0.0, 0.0, -10.0), *, remaining: float | None = 1.0,
            wall_s: float = 0.0, fix: int | None = 3, roll: float = 0.0, pitch: float = 0.0,
            height_m: float | None = None, home=(0.0, 0.0, 0.0), **params: float
            ) -> FailsafeInputs:
    est = [0.0] * STATE_DIM
    est[0:3] = pos
    est[ROLL], est[PITCH] = roll, pitch
    return FailsafeInputs(t_s, est, -pos[2] if height_m is None else height_m, wall_s,
                          remaining, fix, np.array(home, dtype=float),
                          FailsafeParams.of(Parameters(params)))


def _said(d) -> list[tuple[Severity, str]]:
    return [] if d is None else [(n.severity, n.text) for n in d.notices]


def test_failsafe_params_read_every_parameter_in_its_unit():
    p = Parameters({"FD_CRASH_VZ": 4.5, "FD_FAIL_R": 70, "FD_FAIL_P": 85, "FD_FAIL_R_TTRI": 0.4,
                    "FD_FAIL_P_TTRI": 0.6, "COM_DL_LOSS_T": 7.0, "NAV_DLL_ACT": 2,
                    "BAT_LOW_THR": 0.2, "BAT_CRIT_THR": 0.1, "BAT_EMERGEN_THR": 0.04,
                    "COM_LOW_BAT_ACT": 3, "COM_POS_FS_DELAY": 2.0, "GF_ACTION": 5,
                    "GF_MAX_HOR_DIST": 80.0, "GF_MAX_VER_DIST": 40.0})
    f = FailsafeParams.of(p)
    assert f == FailsafeParams(p.version, 4.5, math.radians(70), math.radians(85), 0.4, 0.6,
                               7.0, 2, (0.2, 0.1, 0.04), 3, 2.0, 5, 80.0, 40.0)
    assert math.isinf(FailsafeParams.of(Parameters({"FD_CRASH_VZ": 0.0})).crash_vd_mps)


# ------------------------------------------------------------------------------- crashes
def test_an_impact_is_a_fast_descent_ending_at_the_ground_within_a_quarter_second():
    c = CrashCheck()
    assert c.impact(0.0, 3.0, 5.0, True, 3.0) is None            # = FD_CRASH_VZ: not fast
    assert c.impact(0.05, 3.0, 0.1, True, 3.0) is None           # so no impact either
    assert c.impact(1.0, 3.5, 5.0, True, 3.0) is None
    assert c.impact(1.1, 4.2, 3.0, True, 3.0) is None
    assert c.impact(1.2, 3.1, 2.0, True, 3.0) is None
    assert c.impact(1.3, 0.5, 0.2, True, 3.0) is None            # 0.2 m: not at the ground
    assert not c.crashed
    d = c.impact(1.45, 0.5, 0.19, True, 3.0)                     # 0.25 s after the last fast
    assert _said(d) == [(Severity.CRITICAL, "Crash detected: impact at 4.2 m/s, disarming")]
    assert d.action is Action.DISARM and d.forced and c.crashed
    late = CrashCheck()
    late.impact(0.0, 5.0, 3.0, True, 3.0)
    assert late.impact(0.26, 0.5, 0.1, True, 3.0) is None        # too long after
    assert late.impact(0.5, 0.5, 0.1, False, 3.0) is None        # disarmed: never
    late.impact(2.0, 3.3, 1.0, True, 3.0)                        # a new window: 3.3, not 5
    assert "impact at 3.3 m/s" in _said(late.impact(2.1, 0.0, 0.0, True, 3.0))[0][1]


def test_an_attitude_failure_is_a_crash_near_the_ground_and_a_warning_in_the_air():
    c = CrashCheck()
    limit = math.radians(60)
    assert c.attitude(_inputs(0.0, roll=limit)) is None          # at the limit: fine
    assert c.attitude(_inputs(0.0, roll=-limit - 0.01)) is None  # beyond, not for 0.3 s yet
    assert c.attitude(_inputs(0.29, roll=-limit - 0.01)) is None
    d = c.attitude(_inputs(0.3, roll=-limit - 0.01))
    assert _said(d) == [(Severity.CRITICAL, "Critical failure detected: attitude")]
    assert d.action is Action.NONE and not c.crashed
    assert c.attitude(_inputs(0.4, roll=-limit - 0.01)) is None  # said once
    assert c.attitude(_inputs(0.5)) is None                      # level again: re-armed
    assert c.attitude(_inputs(0.6, pitch=1.2)) is None
    d = c.attitude(_inputs(0.9, pitch=1.2, roll=0.3, height_m=0.99))
    assert _said(d) == [(Severity.CRITICAL, "Crash detected: tilt 69 deg, disarming")]
    assert d.action is Action.DISARM and d.forced and c.crashed


def test_roll_and_pitch_each_keep_their_own_trigger_time():
    c = CrashCheck()
    p = {"FD_FAIL_R_TTRI": 0.5, "FD_FAIL_P_TTRI": 0.2}
    assert c.attitude(_inputs(0.0, roll=1.2, **p)) is None
    assert c.attitude(_inputs(0.3, pitch=1.2, **p)) is None      # roll fine again: restarts
    assert c.attitude(_inputs(0.45, roll=1.2, pitch=1.2, **p)) is None   # pitch 0.15 s
    assert _said(c.attitude(_inputs(0.5, roll=1.2, pitch=1.2, **p)))     # pitch 0.2 s
    r = CrashCheck()
    assert r.attitude(_inputs(0.0, roll=1.2, **p)) is None
    assert r.attitude(_inputs(0.2, roll=1.2, pitch=0.1, **p)) is None    # roll: 0.5 s
    assert _said(r.attitude(_inputs(0.5, roll=1.2, **p)))


# ------------------------------------------------------------------------------ GCS link
def test_gcs_link_loss_is_strictly_longer_than_com_dl_loss_t_and_acts_once_per_loss():
    g = GcsLinkCheck()
    g.heartbeat(0.0, None)                                       # an API client: sim time only
    p = {"NAV_DLL_ACT": 3.0, "COM_DL_LOSS_T": 5.0}
    assert g.decide(_inputs(5.0, wall_s=1e6, **p), airborne=True) is None
    d = g.decide(_inputs(5.01, **p), airborne=True)
    assert _said(d) == [(Severity.WARNING, "Connection to ground station lost")]
    assert d.action is Action.LAND and d.cause == "no GCS connection" and g.lost
    assert g.decide(_inputs(6.0, **p), airborne=True) is None
    g.heartbeat(7.0, 50.0)
    d = g.decide(_inputs(7.0, wall_s=50.0, **p), airborne=True)
    assert _said(d) == [(Severity.INFO, "GCS connection regained")] and d.action is Action.NONE
    assert g.decide(_inputs(12.5, wall_s=55.0, **p), airborne=True) is None   # wall: 5 s
    d = g.decide(_inputs(12.5, wall_s=55.01, **p), airborne=True)
    assert d.action is Action.LAND                               # a new loss acts again


def test_gcs_link_loss_on_the_ground_or_without_an_action_only_tells():
    g = GcsLinkCheck()
    g.heartbeat(0.0, None)
    d = g.decide(_inputs(11.0), airborne=False)                  # NAV_DLL_ACT 0: no action
    assert _said(d) == [(Severity.WARNING, "Connection to ground station lost")]
    assert d.action is Action.NONE
    assert g.decide(_inputs(12.0), airborne=True) is None
    h = GcsLinkCheck()
    h.heartbeat(0.0, None)
    assert h.decide(_inputs(11.0, NAV_DLL_ACT=2.0), airborne=False).action is Action.NONE
    d = h.decide(_inputs(12.0, NAV_DLL_ACT=2.0), airborne=True)  # took off meanwhile
    assert _said(d) == [] and d.action is Action.RTL


# ------------------------------------------------------------------------------- battery
@pytest.mark.parametrize("remaining,level,said", [
    (0.16, BatteryLevel.OK, []),
    (0.15, BatteryLevel.LOW, [(Severity.WARNING, "Low battery level! Return advised (15%)")]),
    (0.07, BatteryLevel.CRITICAL, [(Severity.CRITICAL, "Critical battery level! Land now (7%)")]),
    (0.05, BatteryLevel.EMERGENCY,
     [(Severity.CRITICAL, "Emergency battery level! Land now (5%)")]),
    (-0.2, BatteryLevel.EMERGENCY,
     [(Severity.CRITICAL, "Emergency battery level! Land now (0%)")]),
])
def test_battery_levels_are_inclusive_thresholds_each_said_once(remaining, level, said):
    b = BatteryCheck()
    d = b.decide(_inputs(remaining=remaining), airborne=False)
    assert _said(d) == said and b.level is level
    assert d is None or d.action is Action.NONE                  # on the ground: no action
    assert b.decide(_inputs(remaining=remaining), airborne=False) is None


def test_battery_acts_at_critical_then_emergency_and_a_fresh_battery_rearms():
    b = BatteryCheck()
    p = {"COM_LOW_BAT_ACT": 3.0}
    assert b.decide(_inputs(remaining=0.06, **p), airborne=False).action is Action.NONE
    d = b.decide(_inputs(remaining=0.06, **p), airborne=True)    # airborne later: acts now
    assert _said(d) == [] and d.action is Action.RTL and d.cause == "battery critical"
    assert b.decide(_inputs(remaining=0.06, **p), airborne=True) is None
    d = b.decide(_inputs(remaining=0.03, **p), airborne=True)
    assert d.action is Action.LAND and d.cause == "battery emergency"
    assert b.decide(_inputs(remaining=1.0, **p), airborne=True) is None   # fresh: quiet
    assert b.level is BatteryLevel.OK
    d = b.decide(_inputs(remaining=0.06, **p), airborne=True)
    assert d.action is Action.RTL and len(d.notices) == 1        # re-armed: warns and acts
    c = BatteryCheck()
    d = c.decide(_inputs(remaining=0.04, COM_LOW_BAT_ACT=2.0), airborne=True)
    assert [t for _, t in _said(d)] == ["Emergency battery level! Land now (4%)"]
    assert d.action is Action.LAND                                # straight to emergency
    w = BatteryCheck()
    d = w.decide(_inputs(remaining=0.04), airborne=True)          # COM_LOW_BAT_ACT 0: warn
    assert d.action is Action.WARN


# ------------------------------------------------------------------------------ position
def test_position_is_lost_after_com_pos_fs_delay_without_a_3d_fix_and_regained():
    pc = PositionCheck()
    assert pc.decide(_inputs(0.0, fix=3), airborne=True, needs_position=True) is None
    assert pc.decide(_inputs(1.0, fix=2), airborne=True, needs_position=True) is None
    assert pc.decide(_inputs(1.99, fix=2), airborne=True, needs_position=True) is None
    d = pc.decide(_inputs(2.0, fix=2), airborne=True, needs_position=True)
    assert _said(d) == [(Severity.CRITICAL, "GPS lost: no position estimate")]
    assert d.action is Action.DESCEND and d.cause == "no position" and not pc.gps_ok
    assert pc.decide(_inputs(2.1, fix=0), airborne=True, needs_position=False) is None
    pc.blind_descent = True
    assert pc.decide(_inputs(2.2, fix=0), airborne=True, needs_position=True) is None
    d = pc.decide(_inputs(3.0, fix=4), airborne=True, needs_position=True)
    assert _said(d) == [(Severity.INFO, "GPS fix regained: position valid")]
    assert pc.gps_ok and not pc.blind_descent
    assert pc.decide(_inputs(3.1, fix=3), airborne=True, needs_position=True) is None
    q = PositionCheck()
    q.decide(_inputs(0.0, fix=1), airborne=False, needs_position=True)
    d = q.decide(_inputs(1.0, fix=1), airborne=False, needs_position=True)
    assert d.action is Action.NONE and _said(d)                 # on the ground: told only
    assert q.decide(_inputs(1.5, fix=1), airborne=True, needs_position=True).action is \
        Action.DESCEND


# ------------------------------------------------------------------------------ geofence
def test_geofence_distances_are_about_home_and_strict():
    g = GeofenceCheck()
    p = {"GF_MAX_HOR_DIST": 10.0, "GF_MAX_VER_DIST": 20.0, "GF_ACTION": 5.0}
    home = (3.0, 4.0, -2.0)
    assert g.decide(_inputs(pos=(9.0, 12.0, -21.0), home=home, **p)) is None   # 10 m, 19 m
    d = g.decide(_inputs(pos=(9.0, 12.1, -5.0), home=home, **p))
    assert _said(d) == [(Severity.CRITICAL, "Geofence breached: 10 m from home (max 10)")]
    assert d.action is Action.LAND and d.cause == "geofence"
    v = GeofenceCheck()
    d = v.decide(_inputs(pos=(3.0, 4.0, -22.5), home=home, **p))
    assert _said(d) == [(Severity.CRITICAL, "Geofence breached: 20 m above home (max 20)")]
    off = GeofenceCheck()                                        # 0: that limit is off
    assert off.decide(_inputs(pos=(500.0, 0.0, -500.0), GF_MAX_HOR_DIST=0.0,
                              GF_MAX_VER_DIST=0.0)) is None
    unknown = GeofenceCheck()
    assert unknown.decide(_inputs(pos=(50.0, 0.0, -5.0), GF_MAX_HOR_DIST=10.0,
                                  GF_ACTION=0.0)).action is Action.WARN


def test_the_uploaded_fence_and_rearming_after_a_second_back_inside():
    g = GeofenceCheck()
    g.set_fence(Fence((Circle((0.0, 0.0), 20.0, True),)))
    assert g.decide(_inputs(0.0, pos=(19.0, 0.0, -5.0))) is None
    d = g.decide(_inputs(0.1, pos=(21.0, 0.0, -5.0)))
    assert _said(d) == [(Severity.CRITICAL, "Geofence breached: outside the fence")]
    assert d.action is Action.HOLD and g.breached                # GF_ACTION 2: PX4's default
    assert g.decide(_inputs(0.2, pos=(22.0, 0.0, -5.0))) is None
    assert g.decide(_inputs(0.3, pos=(10.0, 0.0, -5.0))) is None
    assert g.decide(_inputs(1.29, pos=(10.0, 0.0, -5.0))) is None
    d = g.decide(_inputs(1.3, pos=(10.0, 0.0, -5.0)))
    assert _said(d) == [(Severity.INFO, "Geofence: back inside")] and not g.breached
    assert g.decide(_inputs(1.4, pos=(21.0, 0.0, -5.0))) is not None   # a new breach
    assert g.decide(_inputs(1.5, pos=(10.0, 0.0, -5.0))) is None
    assert g.decide(_inputs(1.6, pos=(21.0, 0.0, -5.0))) is None       # inside only 0.1 s
    assert g.decide(_inputs(1.7, pos=(10.0, 0.0, -5.0))) is None       # the second restarts
    assert g.decide(_inputs(2.6, pos=(10.0, 0.0, -5.0))) is None
    assert g.decide(_inputs(2.7, pos=(10.0, 0.0, -5.0))) is not None
    g.decide(_inputs(3.0, pos=(25.0, 0.0, -5.0)))
    g.set_fence(Fence())                                         # a new fence: not breached
    assert not g.breached and g.decide(_inputs(3.1, pos=(25.0, 0.0, -5.0))) is None


def test_the_edges_the_other_tests_leave_open():
    assert FailsafeParams.of(Parameters({"FD_CRASH_VZ": 0.5})).crash_vd_mps == 0.5
    c = CrashCheck()                                   # two fast samples 0.25 s apart: one window
    c.impact(1.0, 5.0, 3.0, True, 3.0)
    c.impact(1.25, 3.5, 2.0, True, 3.0)
    assert "impact at 5.0 m/s" in _said(c.impact(1.3, 0.0, 0.1, True, 3.0))[0][1]
    limit = math.radians(60)
    at = CrashCheck()                                  # exactly at the limit, for long: fine
    assert at.attitude(_inputs(0.0, roll=limit, pitch=limit)) is None
    assert at.attitude(_inputs(0.5, roll=limit, pitch=limit)) is None
    first = CrashCheck()                               # pitch first, on a fresh check
    assert first.attitude(_inputs(0.0, pitch=1.2)) is None
    d = first.attitude(_inputs(0.3, pitch=1.2, height_m=1.0))      # 1 m: in the air
    assert _said(d) == [(Severity.CRITICAL, "Critical failure detected: attitude")]
    g = GcsLinkCheck()
    g.heartbeat(0.0, None)
    d = g.decide(_inputs(11.0), airborne=True)         # NAV_DLL_ACT 0: told, no action
    assert d.action is Action.NONE and _said(d)
    b = BatteryCheck()
    d = b.decide(_inputs(remaining=0.5, BAT_LOW_THR=0.5), airborne=False)
    assert _said(d) == [(Severity.WARNING, "Low battery level! Return advised (50%)")]
    b = BatteryCheck()
    d = b.decide(_inputs(remaining=0.403, BAT_LOW_THR=0.5), airborne=False)
    assert _said(d)[0][1].endswith("(40%)")            # 40.3 % said as 40 %
    pc = PositionCheck()
    pc.decide(_inputs(0.0, fix=0), airborne=True, needs_position=True)
    pc.decide(_inputs(1.0, fix=0), airborne=True, needs_position=True)
    d = pc.decide(_inputs(1.1, fix=0), airborne=True, needs_position=True)
    assert _said(d) == [] and d.action is Action.DESCEND   # still descending, said once
    near = GeofenceCheck()
    d = near.decide(_inputs(pos=(0.6, 0.0, -5.0), GF_MAX_HOR_DIST=0.5, GF_MAX_VER_DIST=0.0))
    assert _said(d) == [(Severity.CRITICAL, "Geofence breached: 1 m from home (max 0.5)")]
    low = GeofenceCheck()
    d = low.decide(_inputs(pos=(0.0, 0.0, -0.6), GF_MAX_HOR_DIST=0.0, GF_MAX_VER_DIST=0.5))
    assert _said(d) == [(Severity.CRITICAL, "Geofence breached: 1 m above home (max 0.5)")]
    level = GeofenceCheck()                            # exactly at the height limit: inside
    assert level.decide(_inputs(pos=(0.0, 0.0, -20.0), GF_MAX_HOR_DIST=0.0,
                                GF_MAX_VER_DIST=20.0)) is None
