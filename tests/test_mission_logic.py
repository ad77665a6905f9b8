"""The mission executor as flown on the Python API (sim time, no sockets): items in order, hold
times, DO_JUMP, DO_CHANGE_SPEED, DO_SET_HOME, landing and return items, loiters, set current,
pause and restart; and what an item means (validate_item, item_ned).

The plan goes where the mission protocol puts it (the vehicle's port, ``set_plan``; the
protocol itself is tests/test_mission_protocol.py); every event the vehicle posts is read
with its sim time from the vehicle's notice outbox.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import HOME, deg_e7
from flight_helpers import make_sim
from sitl.autopilot import commands as cmd
from sitl.autopilot import mission as ms
from sitl.autopilot.mission import MissionItem, MissionState
from sitl.autopilot.modes import FlightMode, Notice, Severity
from sitl.autopilot.notices import MissionChanged, MissionReached
from sitl.sensors.geo import geodetic_to_ned

NAN = math.nan
REL = ms.FRAME_GLOBAL_RELATIVE_ALT_INT
ALT_M = 3.0
STEP_S = 0.02


def _item(seq: int, command: int, p1: float = 0.0, p2: float = 0.0, p4: float = NAN,
          ne: tuple[float, float] | None = None, z: float = ALT_M, frame: int = REL,
          current: int = 0, p3: float = 0.0) -> MissionItem:
    x, y = deg_e7(*ne) if ne is not None else (0, 0)
    return MissionItem(seq, frame, command, current, 1, p1, p2, p3, p4, x, y, z)


def _plan(*specs: tuple) -> list[MissionItem]:
    """Items from (command, keyword arguments) pairs, numbered in order."""
    return [_item(k, c, **kw) for k, (c, kw) in enumerate(specs)]


class Flight:
    """One vehicle on the API with a mission, and everything it posted, with sim times."""

    def __init__(self, items: list[MissionItem], **params: float) -> None:
        self.sim = make_sim(params=params or None)
        self.v = self.sim.vehicle(0)
        self.reader = self.v.port.notices()
        self.events: list[tuple[float, object]] = []
        self.track: list[tuple[float, np.ndarray]] = []
        self.v.port.set_plan(0, items)

    def start(self, first: int = 0) -> None:
        assert self.v.command(cmd.Arm()).accepted
        assert self.v.command(cmd.StartMission(first)).accepted
        assert self.v.mode is FlightMode.MISSION

    def run(self, seconds: float) -> None:
        end = self.sim.t_s + seconds
        while self.sim.t_s < end - 1e-9:
            self.step()

    def step(self) -> None:
        self.sim.run_for(STEP_S)
        self.events += [(self.sim.t_s, e) for e in self.reader.take()]
        self.track.append((self.sim.t_s, self.v.truth.pos_ned_m.copy()))

    def until(self, cond, timeout_s: float, what: str) -> None:
        end = self.sim.t_s + timeout_s
        while not cond():
            assert self.sim.t_s < end, f"{what}: not within {timeout_s} s of sim time"
            self.step()

    @property
    def snap(self):
        return self.v.port.snapshot()

    def reached(self) -> list[int]:
        return [e.seq for _, e in self.events if isinstance(e, MissionReached)]

    def reached_at(self, seq: int, nth: int = 0) -> float:
        return [t for t, e in self.events if isinstance(e, MissionReached) and e.seq == seq][nth]

    def texts(self) -> list[str]:
        return [e.text for _, e in self.events if isinstance(e, Notice)]

    def complete(self) -> bool:
        return self.snap.mission_state == MissionState.COMPLETE

    def at(self, n: float, e: float, tol_m: float) -> float | None:
        """The first sim time the vehicle was within tol_m of (n, e)."""
        return next((t for t, p in self.track if math.hypot(p[0] - n, p[1] - e) < tol_m), None)


def test_items_are_flown_in_order_with_hold_time_radius_and_yaw():
    f = Flight(_plan((ms.NAV_TAKEOFF, {}),
                     (ms.NAV_WAYPOINT, dict(ne=(6.0, 0.0), p1=1.5)),
                     (ms.NAV_WAYPOINT, dict(ne=(6.0, 6.0), p2=0.3, p4=90.0))))
    assert f.snap.mission_state == MissionState.NOT_STARTED and f.snap.mission_total == 3
    f.start()
    f.until(f.complete, 40.0, "the mission finished")
    assert f.reached() == [0, 1, 2]
    assert "Mission finished" in f.texts()
    assert f.v.mode is FlightMode.HOLD and f.v.armed            # held where it ended
    # item 1 held 1.5 s once within NAV_ACC_RAD (2 m) of its point
    arrived = f.at(6.0, 0.0, 2.0)
    assert arrived is not None and 1.5 - 1e-9 <= f.reached_at(1) - arrived <= 1.5 + 2 * STEP_S
    assert min(p[1] for t, p in f.track if arrived <= t <= f.reached_at(1)) > -0.6
    # item 2: reached only inside its own 0.3 m radius, facing east
    pos = f.v.truth.pos_ned_m
    f.run(1.0)
    assert math.hypot(pos[0] - 6.0, pos[1] - 6.0) < 0.6 and abs(pos[2] + ALT_M) < 0.3
    assert abs(f.v.truth.euler_rad[2] - math.pi / 2) < 0.1


def test_a_mission_from_the_ground_climbs_to_mis_takeoff_alt_first():
    f = Flight(_plan((ms.NAV_WAYPOINT, dict(ne=(4.0, 0.0), z=4.0))), MIS_TAKEOFF_ALT=2.5)
    f.start()
    f.until(lambda: f.v.truth.pos_ned_m[2] < -2.3, 15.0, "climbed")
    assert abs(f.v.truth.pos_ned_m[0]) < 0.2 and f.reached() == []   # straight up first
    f.until(f.complete, 30.0, "the mission finished")
    assert f.reached() == [0]


def test_do_jump_repeats_and_change_speed_sets_the_leg_speed():
    f = Flight(_plan((ms.NAV_TAKEOFF, {}),
                     (ms.DO_CHANGE_SPEED, dict(p1=1, p2=2.0, z=0.0)),
                     (ms.NAV_WAYPOINT, dict(ne=(8.0, 0.0))),
                     (ms.NAV_WAYPOINT, dict(ne=(0.0, 0.0))),
                     (ms.DO_JUMP, dict(p1=2, p2=1, z=0.0)),
                     (ms.DO_CHANGE_SPEED, dict(p1=1, p2=-1.0, z=0.0)),     # ignored
                     (ms.DO_CHANGE_SPEED, dict(p1=1, p2=NAN, z=0.0)),      # ignored
                     (ms.NAV_WAYPOINT, dict(ne=(8.0, 0.0)))))
    f.start()
    f.until(f.complete, 80.0, "the mission finished")
    assert f.reached() == [0, 1, 2, 3, 4, 2, 3, 4, 5, 6, 7]      # jumped back once
    first = _speeds(f, 3.0, 5.0, 0.0, f.reached_at(2))
    assert len(first) > 20 and all(1.9 < s < 2.1 for s in first), (min(first), max(first))
    # the last leg: still 2 m/s (the two changes were ignored), after the turn's overshoot
    last = _speeds(f, 3.0, 5.0, f.reached_at(6), math.inf)
    assert len(last) > 20 and all(1.9 < s < 2.3 for s in last), (min(last), max(last))


def _speeds(f: Flight, n_from: float, n_to: float, t_from: float, t_to: float) -> list[float]:
    """Ground speeds flown between two norths within a span of sim time."""
    return [float(np.linalg.norm((b - a)[:2]) / (tb - ta))
            for (ta, a), (tb, b) in zip(f.track, f.track[1:])
            if n_from < a[0] < n_to and t_from <= ta <= t_to]


def test_change_speed_above_the_limit_is_capped_at_mpc_xy_vel_max():
    f = Flight(_plan((ms.NAV_TAKEOFF, {}), (ms.DO_CHANGE_SPEED, dict(p1=1, p2=50.0, z=0.0)),
                     (ms.NAV_WAYPOINT, dict(ne=(40.0, 0.0)))), MPC_XY_VEL_MAX=3.0)
    f.start()
    f.until(f.complete, 60.0, "the mission finished")
    speeds = _speeds(f, 15.0, 25.0, 0.0, math.inf)
    assert len(speeds) > 20 and all(2.8 < s < 3.2 for s in speeds), (min(speeds), max(speeds))


def test_set_home_items_and_the_return_item_land_at_the_new_home():
    f = Flight(_plan((ms.NAV_TAKEOFF, {}),
                     (ms.DO_SET_HOME, dict(ne=(5.0, 3.0), frame=ms.FRAME_GLOBAL_INT, z=488.0)),
                     (ms.NAV_WAYPOINT, dict(ne=(0.0, 4.0))),
                     (ms.NAV_RETURN_TO_LAUNCH, dict(z=0.0))), RTL_RETURN_ALT=3.0)
    f.start()
    f.until(lambda: f.reached()[-1:] == [1], 20.0, "home moved")
    assert np.allclose(f.snap.home_ned_m[:2], (5.0, 3.0), atol=0.01)
    f.until(lambda: not f.v.armed, 60.0, "landed at the new home and disarmed")
    assert f.reached() == [0, 1, 2, 3] and f.at(0.0, 4.0, 0.5) is not None
    pos = f.v.truth.pos_ned_m
    assert math.hypot(pos[0] - 5.0, pos[1] - 3.0) < 0.5 and abs(pos[2]) < 0.1


def test_set_home_here_and_land_items_with_and_without_a_position():
    f = Flight(_plan((ms.NAV_TAKEOFF, {}),
                     (ms.NAV_WAYPOINT, dict(ne=(3.0, 0.0))),
                     (ms.DO_SET_HOME, dict(p1=1.0, ne=(40.0, 40.0), frame=ms.FRAME_GLOBAL_INT)),
                     (ms.NAV_LAND, dict(ne=(-3.0, 2.0), z=0.0))))
    f.start()
    f.until(lambda: f.reached()[-1:] == [2], 20.0, "home set here")
    assert np.allclose(f.snap.home_ned_m[:2], f.v.estimate.pos_ned_m[:2], atol=0.3)
    f.until(lambda: not f.v.armed, 40.0, "landed and disarmed")
    pos = f.v.truth.pos_ned_m
    assert math.hypot(pos[0] + 3.0, pos[1] - 2.0) < 0.4 and abs(pos[2]) < 0.1
    over = next(p for _, p in f.track if math.hypot(p[0] + 3.0, p[1] - 2.0) < 0.5)
    assert over[2] < -ALT_M + 0.5                                # flew there, then down
    assert f.reached() == [0, 1, 2, 3] and f.complete()
    # a land item without a position lands where the vehicle is
    g = Flight(_plan((ms.NAV_TAKEOFF, {}), (ms.NAV_WAYPOINT, dict(ne=(2.0, 2.0), p1=1.0, p2=0.2)),
                     (ms.NAV_LAND, dict(z=0.0))))
    g.start()
    g.until(lambda: not g.v.armed, 40.0, "landed and disarmed")
    pos = g.v.truth.pos_ned_m
    assert math.hypot(pos[0] - 2.0, pos[1] - 2.0) < 0.3 and g.reached() == [0, 1, 2]


def test_loiter_time_delay_and_unlimited_loiter_until_moved_on():
    f = Flight(_plan((ms.NAV_TAKEOFF, {}),
                     (ms.NAV_LOITER_TIME, dict(p1=2.0, ne=(4.0, 0.0))),
                     (ms.NAV_DELAY, dict(p1=1.5, z=0.0)),
                     (ms.NAV_LOITER_UNLIM, dict(ne=(4.0, 4.0))),
                     (ms.NAV_WAYPOINT, dict(ne=(0.0, 4.0)))))
    f.start()
    f.until(lambda: 3 in f.reached(), 40.0, "the unlimited loiter reached")
    arrived = f.at(4.0, 0.0, 2.0)
    assert 2.0 - 1e-9 <= f.reached_at(1) - arrived <= 2.0 + 2 * STEP_S
    assert 1.5 - 1e-9 <= f.reached_at(2) - f.reached_at(1) <= 1.5 + 2 * STEP_S
    f.run(5.0)
    assert f.reached() == [0, 1, 2, 3] and f.snap.mission_seq == 3   # reached once, stays
    pos = f.v.truth.pos_ned_m
    assert math.hypot(pos[0] - 4.0, pos[1] - 4.0) < 0.5
    assert f.v.command(cmd.SetMissionCurrent(4)).accepted
    f.until(f.complete, 30.0, "the mission finished")
    assert f.reached() == [0, 1, 2, 3, 4]


def test_set_current_pause_and_restart_after_complete():
    items = _plan((ms.NAV_TAKEOFF, {}), (ms.NAV_WAYPOINT, dict(ne=(3.0, 0.0))),
                  (ms.NAV_WAYPOINT, dict(ne=(3.0, 3.0))))
    f = Flight(items)
    res = f.v.command(cmd.SetMissionCurrent(3))
    assert not res.accepted and "Mission: no item 3" in res.reason
    assert f.v.command(cmd.SetMissionCurrent(0)).accepted and f.snap.mission_seq == 0
    f.run(0.1)
    f.events.clear()
    assert f.v.command(cmd.SetMissionCurrent(2)).accepted and f.snap.mission_seq == 2
    f.run(0.1)
    assert [e for _, e in f.events if isinstance(e, MissionChanged)]   # MISSION_CURRENT due
    f.start(first=1)                                            # MISSION_START from item 1
    assert f.snap.mission_seq == 1 and f.snap.mission_state == MissionState.ACTIVE
    f.until(lambda: f.reached() == [1], 20.0, "item 1 reached")
    f.run(0.1)
    f.events.clear()
    assert f.v.command(cmd.Hold()).accepted
    assert f.snap.mission_state == MissionState.PAUSED and f.snap.mission_seq == 2
    f.run(0.1)
    assert [e for _, e in f.events if isinstance(e, MissionChanged)]   # MISSION_CURRENT due
    f.run(1.0)
    assert f.reached() == []                                    # paused: nothing moves on
    assert f.v.command(cmd.StartMission()).accepted
    f.until(f.complete, 20.0, "the mission finished")
    assert f.reached() == [2]
    assert f.v.command(cmd.SetMissionCurrent(1)).accepted       # after the end: not started
    assert f.snap.mission_state == MissionState.NOT_STARTED and f.snap.mission_seq == 1
    f.v.port.set_plan(0, items)
    f.run(0.1)
    assert f.snap.mission_seq == 0
    assert f.v.command(cmd.StartMission()).accepted
    f.until(f.complete, 20.0, "flown again")
    assert f.reached() == [2, 0, 1, 2]


def test_a_new_plan_starts_at_its_current_item_and_an_empty_one_holds():
    items = _plan((ms.NAV_TAKEOFF, {}), (ms.NAV_WAYPOINT, dict(ne=(3.0, 0.0), current=1)),
                  (ms.NAV_WAYPOINT, dict(ne=(3.0, 3.0))))
    f = Flight(items)
    assert f.snap.mission_seq == 1 and f.snap.mission_state == MissionState.NOT_STARTED
    f.start()
    f.until(lambda: f.v.truth.pos_ned_m[2] < -1.0, 10.0, "airborne")
    f.v.port.set_plan(0, [])
    f.run(0.1)
    assert f.v.mode is FlightMode.HOLD and f.snap.mission_state == MissionState.NO_MISSION
    assert f.snap.mission_total == 0


def test_unknown_commands_are_stepped_over_and_a_finished_mission_on_the_ground_stays():
    f = Flight(_plan((ms.NAV_TAKEOFF, dict(z=2.0)), (ms.NAV_LAND, dict(z=0.0)),
                     (189, dict(z=0.0))))                       # DO_LAND_START: not flown
    f.start()
    f.until(f.complete, 40.0, "the mission finished")
    assert f.reached() == [0, 1, 2] and "Mission finished" in f.texts()
    assert f.v.mode is FlightMode.MISSION                      # on the ground: no hold
    f.until(lambda: not f.v.armed, 10.0, "disarmed after the landing")


def _yaw_error_deg(f: Flight, toward_ne: tuple[float, float]) -> float:
    """How far the vehicle's heading is from the bearing to a point, in degrees."""
    pos = f.v.truth.pos_ned_m
    bearing = math.atan2(toward_ne[1] - pos[1], toward_ne[0] - pos[0])
    return abs(math.degrees(math.remainder(f.v.truth.euler_rad[2] - bearing, 2 * math.pi)))


def _hold_at(f: Flight, seq: int) -> None:
    f.until(lambda: seq in f.reached(), 40.0, f"item {seq} reached")


def test_roi_items_set_keep_and_clear_the_point_faced_and_payload_items_are_said_once():
    near_a, near_b, near_c = (0.0, 20.0), (16.0, 20.0), (26.0, 20.0)
    # a point on the prime meridian (its longitude is 0: a point all the same), far west
    far = tuple(float(v) for v in geodetic_to_ned(HOME[0], 0.0, HOME[2], *HOME)[:2])
    items = _plan((ms.NAV_TAKEOFF, {}),
                  (ms.DO_SET_ROI, dict(p1=ms.ROI_LOCATION, ne=near_a)),         # 1
                  (ms.DO_SET_ROI_LOCATION, dict(z=0.0)),                        # 2 no point
                  (ms.DO_SET_ROI, dict(p1=1, ne=near_b)),                       # 3 WPNEXT
                  (ms.NAV_WAYPOINT, dict(ne=(6.0, 0.0), p1=2.0)),               # 4
                  (2000, dict(z=0.0)),                                          # 5 camera
                  (ms.DO_JUMP, dict(p1=5, p2=1, z=0.0)),                        # 6
                  (ms.DO_SET_ROI_LOCATION, dict(z=0.0)),                        # 7 far
                  (ms.NAV_WAYPOINT, dict(ne=(6.0, 0.5), p1=6.0)),               # 8
                  (ms.DO_SET_ROI_LOCATION, dict(ne=near_b)),                    # 9
                  (ms.NAV_WAYPOINT, dict(ne=(6.0, 1.0), p1=6.0)),               # 10
                  (ms.DO_SET_ROI_NONE, dict(z=0.0)),                            # 11
                  (ms.NAV_WAYPOINT, dict(ne=(16.0, 0.0), p1=1.0)),              # 12
                  (ms.DO_SET_ROI, dict(p1=ms.ROI_LOCATION, ne=near_c)),         # 13
                  (ms.NAV_WAYPOINT, dict(ne=(16.0, 0.5), p1=6.0)),              # 14
                  (ms.DO_SET_ROI, dict(p1=ms.ROI_NONE, z=0.0)),                 # 15
                  (ms.NAV_WAYPOINT, dict(ne=(26.0, 0.0), p1=1.0)))              # 16
    items[7] = replace(items[7], x=round(HOME[0] * 1e7), y=0)
    f = Flight(items)
    f.start()
    _hold_at(f, 4)
    assert _yaw_error_deg(f, near_a) < 5.0       # item 1's point: 2 and 3 left it alone
    _hold_at(f, 8)
    assert _yaw_error_deg(f, far) < 5.0
    for point, hold, cleared in ((near_b, 10, 12), (near_c, 14, 16)):
        _hold_at(f, hold)
        assert _yaw_error_deg(f, point) < 5.0
        heading = f.v.truth.euler_rad[2]
        _hold_at(f, cleared)                     # DO_SET_ROI_NONE, DO_SET_ROI's ROI_NONE
        assert _yaw_error_deg(f, point) > 15.0   # the point is no longer faced:
        assert abs(math.degrees(math.remainder(f.v.truth.euler_rad[2] - heading,
                                               2 * math.pi))) < 5.0   # the heading is kept
    assert f.reached() == [0, 1, 2, 3, 4, 5, 6, 5, 6, *range(7, 17)]
    assert [e.severity for _, e in f.events if isinstance(e, Notice)
            and e.text == "Item 5: IMAGE_START_CAPTURE skipped"] == [Severity.INFO]


def test_items_that_take_no_time_all_run_in_the_control_period_the_one_before_ends():
    instant = [(ms.DO_CHANGE_SPEED, dict(p1=1, p2=2.0, z=0.0)), (2000, dict(z=0.0)),
               (ms.DO_SET_ROI_NONE, dict(z=0.0)), (ms.DO_CHANGE_SPEED, dict(p1=1, p2=3.0, z=0.0))]
    f = Flight(_plan((ms.NAV_TAKEOFF, {}), *instant, (ms.NAV_WAYPOINT, dict(ne=(3.0, 0.0)))))
    f.start()
    period_us = f.sim.simulation.control_dt_us
    reached: list[int] = []
    while 0 not in reached:                     # one control period at a time
        assert f.sim.t_s < 20.0, "the takeoff did not end"
        f.sim.step(period_us // f.sim.simulation.physics_dt_us)
        reached += [e.seq for e in f.reader.take() if isinstance(e, MissionReached)]
    assert reached == [0, 1, 2, 3, 4]           # the takeoff and the four after it, at once


@pytest.mark.parametrize("item,problem", [
    (_item(0, ms.NAV_WAYPOINT, ne=(1.0, 1.0)), None),
    (_item(0, ms.NAV_WAYPOINT, ne=(1.0, 1.0), frame=ms.FRAME_MISSION), "UNSUPPORTED_FRAME"),
    (_item(0, ms.NAV_LAND, frame=ms.FRAME_MISSION), None),      # no position: any frame
    (_item(0, ms.NAV_LAND, ne=(1.0, 1.0), frame=ms.FRAME_MISSION), "UNSUPPORTED_FRAME"),
    (MissionItem(0, ms.FRAME_MISSION, ms.NAV_LAND, 0, 1, 0, 0, 0, 0, 1, 0, 0.0),
     "UNSUPPORTED_FRAME"),                                      # a latitude alone: a position
    (MissionItem(0, REL, ms.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, -900_000_000, -1_800_000_000, 5.0),
     None),                                                     # the south pole, the date line
    (_item(0, ms.DO_SET_HOME, ne=(1.0, 1.0), frame=1), "UNSUPPORTED_FRAME"),
    (_item(0, ms.NAV_WAYPOINT, ne=(1.0, 1.0), z=NAN), "INVALID_PARAM7"),
    (_item(0, ms.NAV_TAKEOFF, z=NAN), None),                    # takeoff: NaN is "default"
    (_item(0, ms.NAV_TAKEOFF, z=5.0), None),                    # at 0/0: here
    (MissionItem(0, REL, ms.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 900_000_001, 0, 5.0),
     "INVALID_PARAM5_X"),
    (MissionItem(0, REL, ms.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, -900_000_001, 0, 5.0),
     "INVALID_PARAM5_X"),
    (MissionItem(0, REL, ms.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 900_000_000, 1_800_000_000, 5.0),
     None),
    (MissionItem(0, REL, ms.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 1, 1_800_000_001, 5.0),
     "INVALID_PARAM6_Y"),
    (MissionItem(0, REL, ms.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 1, -1_800_000_001, 5.0),
     "INVALID_PARAM6_Y"),
    (MissionItem(0, REL, ms.NAV_TAKEOFF, 0, 1, 0, 0, 0, 0, 0, 1_800_000_001, 5.0),
     "INVALID_PARAM6_Y"),                                       # a takeoff with a position
    (_item(0, ms.DO_JUMP, p1=-1.0, p2=1.0), "INVALID_PARAM1"),
    (_item(0, ms.DO_JUMP, p1=NAN, p2=1.0), "INVALID_PARAM1"),
    (_item(0, ms.DO_JUMP, p1=0.0, p2=NAN), "INVALID_PARAM2"),
    (_item(0, ms.DO_JUMP, p1=0.0, p2=-1.0), None),              # -1: for ever
    (_item(0, ms.DO_CHANGE_SPEED, z=1e5), None),
    (_item(0, ms.DO_CHANGE_SPEED, z=-100_001.0), "INVALID_PARAM7"),
    (_item(0, ms.DO_CHANGE_SPEED, p2=math.inf), "INVALID"),
    (_item(0, ms.DO_CHANGE_SPEED, p3=-math.inf), "INVALID"),
    (_item(0, ms.NAV_WAYPOINT, ne=(1.0, 1.0), p4=math.inf), "INVALID"),
    (_item(0, ms.DO_CHANGE_SPEED, z=math.inf), "INVALID_PARAM7"),
    (_item(0, ms.DO_CHANGE_SPEED, p4=-math.inf), "INVALID"),
    (_item(0, ms.DO_CHANGE_SPEED, p1=math.inf), "INVALID"),
    (MissionItem(0, REL, ms.DO_SET_ROI_LOCATION, 0, 1, 0, 0, 0, 0, 900_000_001, 0, 0.0),
     "INVALID_PARAM5_X"),
    (MissionItem(0, REL, ms.DO_SET_ROI_LOCATION, 0, 1, 0, 0, 0, 0, -900_000_000,
                 1_800_000_000, 0.0), None),                   # the edges: a point
    (MissionItem(0, REL, ms.DO_SET_ROI_LOCATION, 0, 1, 0, 0, 0, 0, 900_000_000,
                 -1_800_000_000, 0.0), None),
    (MissionItem(0, REL, ms.DO_SET_ROI, 0, 1, ms.ROI_LOCATION, 0, 0, 0, *deg_e7(5.0, 5.0),
                 0.0), None),
    (MissionItem(0, REL, ms.DO_SET_ROI_LOCATION, 0, 1, 0, 0, 0, 0, 1, -1_800_000_001, 0.0),
     "INVALID_PARAM6_Y"),
    (MissionItem(0, REL, ms.DO_SET_ROI, 0, 1, ms.ROI_LOCATION, 0, 0, 0, 1, 1_800_000_001,
                 0.0), "INVALID_PARAM6_Y"),
    (MissionItem(0, REL, ms.DO_SET_ROI, 0, 1, ms.ROI_LOCATION, 0, 0, 0, -900_000_001, 1,
                 0.0), "INVALID_PARAM5_X"),
    (MissionItem(0, REL, ms.DO_SET_ROI, 0, 1, ms.ROI_NONE, 0, 0, 0, 900_000_001, 1, 0.0),
     None),                                                     # no point: not checked
])
def test_validate_item_names_what_is_wrong(item, problem):
    assert ms.validate_item(item) == problem


def test_item_ned_frames_and_defaults():
    pos = np.array([1.0, 2.0, -7.0])
    home = np.array([0.5, 0.5, -1.0])
    rel = _item(0, ms.NAV_WAYPOINT, ne=(10.0, -4.0), z=5.0)
    assert np.allclose(ms.item_ned(rel, pos, home, HOME), (10.0, -4.0, -6.0), atol=0.01)
    amsl = _item(0, ms.NAV_WAYPOINT, ne=(10.0, -4.0), z=HOME[2] + 8.0, frame=ms.FRAME_GLOBAL_INT)
    assert np.allclose(ms.item_ned(amsl, pos, home, HOME), (10.0, -4.0, -8.0), atol=0.01)
    here = _item(0, ms.NAV_WAYPOINT, z=NAN)                     # lat/lon 0 and no altitude
    assert np.allclose(ms.item_ned(here, pos, home, HOME), pos)
    north_only = MissionItem(0, REL, ms.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, deg_e7(5.0, 0.0)[0],
                             deg_e7(5.0, 0.0)[1], 2.0)
    assert np.allclose(ms.item_ned(north_only, pos, home, HOME), (5.0, 0.0, -3.0), atol=0.01)
    plan = ms.Plan()
    plan.set(1, [rel])
    assert plan.items == {0: [], 1: [rel], 2: []} and plan.version == 1


def test_rally_points_are_the_rally_items_with_a_position_in_range():
    def rally(x: int, y: int, command: int = ms.NAV_RALLY_POINT) -> MissionItem:
        return MissionItem(0, REL, command, 0, 1, 0, 0, 0, 0, x, y, 10.0, 2)

    near = deg_e7(30.0, -40.0)
    edges = [rally(900_000_000, 1_800_000_000), rally(-900_000_000, -1_800_000_000)]
    refused = [rally(900_000_001, 0), rally(-900_000_001, 0), rally(1, 1_800_000_001),
               rally(1, -1_800_000_001), rally(0, 0), rally(*near, command=ms.NAV_WAYPOINT)]
    points = ms.rally_points([rally(*near), *refused, *edges, rally(near[0], 0),
                              rally(0, near[1])], HOME)
    assert np.allclose(points[0], (30.0, -40.0), atol=0.05)
    expected = [geodetic_to_ned(lat, lon, HOME[2], *HOME)[:2]
                for lat, lon in ((90.0, 180.0), (-90.0, -180.0), (near[0] * 1e-7, 0.0),
                                 (0.0, near[1] * 1e-7))]
    assert len(points) == 5 and np.allclose(points[1:], expected)
