"""The failsafe checks as decisions (no simulation): inputs in, notices and an action out; and
the navigator-mode registry."""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.failsafe import Action, Decision, Failsafes, offboard_loss
from sitl.autopilot.failsafe_checks import BatteryCheck, GcsLinkCheck, GeofenceCheck
from sitl.autopilot.failsafe_decision import FailsafeInputs, FailsafeParams
from sitl.autopilot.modes import FlightMode, Severity
from sitl.autopilot.nav.base import NavMode
from sitl.autopilot.nav.registry import MODES
from sitl.autopilot.parameters import Parameters


def _inputs(t_s: float = 0.0, pos=(0.0, 0.0, -10.0), remaining: float | None = 1.0,
            wall_s: float = 0.0, **params: float) -> FailsafeInputs:
    est = [0.0] * 20
    est[0:3] = pos
    return FailsafeInputs(t_s, est, -pos[2], wall_s, remaining, 3, np.zeros(3),
                          FailsafeParams.of(Parameters(params)))


def _texts(d: Decision | None) -> list[str]:
    return [] if d is None else [n.text for n in d.notices]


def test_offboard_loss_maps_com_obl_rc_act_and_is_carried_out_as_it_is():
    expected = {0: Action.HOLD, 1: Action.HOLD, 2: Action.LAND, 3: Action.RTL,
                4: Action.LAND, 5: Action.HOLD, 6: Action.TERMINATE, 7: Action.DISARM}
    for act, action in expected.items():
        d = offboard_loss(act, landed=False)
        assert d.action is action and d.forced
        assert d.notices[0].severity is Severity.CRITICAL
    assert offboard_loss(3, landed=True).action is Action.HOLD     # no return from the ground
    assert offboard_loss(7, landed=False).disarm_text == "Disarmed by failsafe"


def test_arbitration_never_downgrades_and_needs_position():
    fs = Failsafes(Parameters())
    action, notice = fs.arbitrate(Action.RTL, "battery critical", landing=False)
    assert action is Action.RTL and notice.text == "Failsafe: battery critical, returning"
    fs.engaged(Action.LAND, FlightMode.LAND)
    action, notice = fs.arbitrate(Action.RTL, "geofence", landing=True)
    assert action is Action.NONE and notice.text == "Failsafe: geofence"
    assert notice.severity is Severity.WARNING
    assert fs.arbitrate(Action.TERMINATE, "geofence", landing=True)[0] is Action.TERMINATE
    fs.position.gps_ok = False
    fs.engaged(Action.NONE, None)
    assert fs.arbitrate(Action.HOLD, "no GCS connection", landing=False)[0] is Action.DESCEND


def test_battery_warns_once_per_level_and_acts_when_airborne():
    check = BatteryCheck()
    assert check.decide(_inputs(remaining=0.5), airborne=True) is None
    d = check.decide(_inputs(remaining=0.14), airborne=True)
    assert _texts(d) == ["Low battery level! Return advised (14%)"] and d.action is Action.NONE
    assert check.decide(_inputs(remaining=0.13), airborne=True) is None
    d = check.decide(_inputs(remaining=0.06, COM_LOW_BAT_ACT=3), airborne=True)
    assert d is not None and d.action is Action.RTL and d.cause == "battery critical"
    d = check.decide(_inputs(remaining=0.04, COM_LOW_BAT_ACT=3), airborne=True)
    assert d is not None and d.action is Action.LAND and d.cause == "battery emergency"


def test_gcs_link_needs_sim_and_wall_silence_when_wall_stamped():
    check = GcsLinkCheck()
    check.heartbeat(0.0, wall_s=100.0)
    p = {"NAV_DLL_ACT": 2.0}
    assert check.decide(_inputs(t_s=30.0, wall_s=101.0, **p), airborne=True) is None
    d = check.decide(_inputs(t_s=30.0, wall_s=111.0, **p), airborne=True)
    assert _texts(d) == ["Connection to ground station lost"] and d.action is Action.RTL
    assert check.decide(_inputs(t_s=31.0, wall_s=112.0, **p), airborne=True) is None  # once
    check.heartbeat(32.0, None)
    assert _texts(check.decide(_inputs(t_s=32.0, **p), airborne=True)) == \
        ["GCS connection regained"]


def test_geofence_breach_is_reported_once_and_rearms_after_a_second_inside():
    check = GeofenceCheck()
    p = {"GF_MAX_HOR_DIST": 15.0, "GF_ACTION": 3.0}
    d = check.decide(_inputs(pos=(16.0, 0.0, -5.0), **p))
    assert _texts(d) == ["Geofence breached: 16 m from home (max 15)"] and d.action is Action.RTL
    assert check.decide(_inputs(t_s=0.1, pos=(17.0, 0.0, -5.0), **p)) is None
    assert check.decide(_inputs(t_s=0.2, pos=(10.0, 0.0, -5.0), **p)) is None
    assert _texts(check.decide(_inputs(t_s=1.2, pos=(10.0, 0.0, -5.0), **p))) == \
        ["Geofence: back inside"]


def test_every_flight_mode_has_a_navigator_mode():
    assert set(MODES) == set(FlightMode)
    assert all(issubclass(cls, NavMode) for cls in MODES.values())
    assert math.isinf(FailsafeParams.of(Parameters({"FD_CRASH_VZ": 0.0})).crash_vd_mps)
