"""The mission executor on its own, one control tick at a time (no physics): what it posts,
which item is under way between ticks, the line each item starts, where an item counts as
reached, how long it holds, and how DO_JUMP, DO_CHANGE_SPEED, DO_SET_HOME and the landing
items act.  The vehicle's estimate and the clock are set by hand, so each threshold is met
exactly; the flown behaviour is tests/test_mission_logic.py.

Home is 3 m below the NED origin (ground_d_m = home down = ALT_M), so an item at ALT_M above
home is at down 0 and every distance to it is computed without rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import HOME, deg_e7
from sitl.autopilot import mission as ms
from sitl.autopilot.guidance import Guidance
from sitl.autopilot.mission import MissionItem, MissionState
from sitl.autopilot.mission_executor import MAX_INSTANT_ITEMS, MissionExecutor
from sitl.autopilot.modes import CommandResult, FlightMode, Notice, Severity
from sitl.autopilot.nav.rtl import RtlPhases
from sitl.autopilot.notices import MISSION_CHANGED, MissionReached, Outbox
from sitl.autopilot.parameters import Parameters
from sitl.autopilot.state import AutopilotState
from sitl.physics.state import POS, STATE_DIM, VEL
from sitl.sensors.geo import geodetic_to_ned

NAN = math.nan
REL = ms.FRAME_GLOBAL_RELATIVE_ALT_INT
ALT_M = 3.0                      # items' altitude above home; home is at down ALT_M
HOME_NED_M = (0.0, 0.0, ALT_M)
CHANGED = MISSION_CHANGED
FINISHED = Notice(Severity.INFO, "Mission finished")
PRIME_MERIDIAN_LAT_E7 = round(HOME[0] * 1e7)   # a point due west of home, at longitude 0


def _item(seq: int, command: int, p1: float = 0.0, p2: float = 0.0,
          ne: tuple[float, float] | None = None, z: float = ALT_M,
          xy: tuple[int, int] | None = None) -> MissionItem:
    """An item at ne (m about home) or at xy (degE7), else at lat/lon 0 (here)."""
    x, y = xy if xy is not None else deg_e7(*ne) if ne is not None else (0, 0)
    return MissionItem(seq, REL, command, 0, 1, p1, p2, 0.0, NAN, x, y, z)


def _plan(*specs: tuple) -> list[MissionItem]:
    """Items from (command, keyword arguments) pairs, numbered in order."""
    return [_item(k, c, **kw) for k, (c, kw) in enumerate(specs)]


def _speed(mps: float) -> tuple:
    """A DO_CHANGE_SPEED spec for _plan (ground speed mps)."""
    return ms.DO_CHANGE_SPEED, dict(p1=1.0, p2=mps, z=0.0)


class Commands:
    """The commander's side of a mission, recorded: hold() and set_home(ned or None)."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def hold(self) -> CommandResult:
        """Stop and hold (recorded)."""
        self.calls.append(("hold",))
        return CommandResult.ok()

    def set_home(self, home_ned_m: np.ndarray | None) -> CommandResult:
        """Move home (recorded as a tuple; None: here)."""
        self.calls.append(("set_home", None if home_ned_m is None else
                           tuple(float(v) for v in home_ned_m)))
        return CommandResult.ok()


class Bench:
    """One executor with a real state, guidance and RTL phases; the estimate, the land
    detector and the clock are whatever the test says."""

    def __init__(self, items: list[MissionItem] | None = None, *, landed: bool = False,
                 armed: bool = True, mode: FlightMode = FlightMode.MISSION,
                 pos_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 **params: float) -> None:
        self.outbox = Outbox()
        st = self.st = AutopilotState(Parameters(params), self.outbox, HOME, ALT_M, HOME_NED_M)
        st.armed, st.mode, st.land_detector.landed = armed, mode, landed
        st.est = np.zeros(STATE_DIM)
        st.est[POS] = pos_ned_m
        self.guidance = Guidance(st)
        self.commands = Commands()
        self.ex = MissionExecutor(st, self.guidance, RtlPhases(st, self.guidance), self.commands)
        self.reader = self.outbox.reader()          # (replays what the executor posted)
        if items is not None:
            self.load(items)

    def load(self, items: list[MissionItem]) -> None:
        """Store a flight mission as Autopilot.set_plan does."""
        self.ex.plan.set(0, items)
        self.ex.set_items(items)

    def events(self) -> list:
        """What the executor posted since the last call."""
        return self.reader.take()

    def reached(self) -> list[int]:
        """The items reached since the last call (the other events are dropped)."""
        return [e.seq for e in self.events() if isinstance(e, MissionReached)]

    def tick(self, t_s: float | None = None) -> None:
        """One control tick at sim time t_s (20 ms after the last one by default)."""
        self.st.t_s = self.st.t_s + 0.02 if t_s is None else t_s
        self.ex.tick(height_m=ALT_M)

    def move(self, pos_ned_m: tuple[float, float, float],
             vel_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Put the estimate there, at that velocity."""
        assert self.st.est is not None
        self.st.est[POS], self.st.est[VEL] = pos_ned_m, vel_ned_mps

    def settle_line(self) -> None:
        """Run the guidance's line until its setpoint rests on the target."""
        traj = self.guidance.traj
        assert traj is not None
        for _ in range(5000):
            if traj.arrived:
                return
            traj.update(0.02, self.guidance.limits())
        raise AssertionError("the line did not reach its target")

    @property
    def target(self) -> tuple[float, ...]:
        """The target of the guidance's line (NED m)."""
        assert self.guidance.traj is not None
        return tuple(float(v) for v in self.guidance.traj.target_ned_m)


def test_a_new_executor_has_no_mission_and_posts_that_mission_current_is_due():
    b = Bench()
    assert b.events() == [CHANGED]
    ex = b.ex
    assert ex.seq == 0 and ex.mission_state is MissionState.NO_MISSION and not ex.active
    assert not ex.flying_from_ground and ex.current_item() is None
    assert ex.plan.version == 0


def test_a_new_plan_waits_on_the_ground_and_only_an_empty_one_in_mission_holds():
    b = Bench(landed=True)
    b.events()
    b.load(_plan((ms.NAV_WAYPOINT, dict(ne=(5.0, 0.0)))))
    assert b.events() == [CHANGED] and b.ex.mission_state is MissionState.NOT_STARTED
    assert b.ex.waits_on_ground() and not b.ex.flying_from_ground
    b.load(_plan((ms.NAV_WAYPOINT, dict(ne=(5.0, 0.0)))))
    assert b.ex.plan.version == 2 and b.commands.calls == []   # a mission in MISSION: flown
    b.load([])
    assert b.ex.mission_state is MissionState.NO_MISSION and b.commands.calls == [("hold",)]
    other = Bench([], mode=FlightMode.HOLD)
    assert other.commands.calls == []                           # not in MISSION: no hold


def test_a_start_in_the_air_flies_the_first_item_and_set_current_waits_for_the_tick():
    items = _plan((ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0))), (ms.NAV_WAYPOINT, dict(ne=(0.0, 10.0))))
    b = Bench(items)
    b.events()
    b.ex.start()
    assert b.events() == [CHANGED] and b.ex.active
    assert b.ex.current_item() is None and not b.ex.flying_from_ground   # not started yet
    b.tick()
    assert b.ex.current_item() == items[0] and b.ex.flying_from_ground   # no climb first
    assert np.allclose(b.target, (10.0, 0.0, 0.0), atol=0.01) and b.events() == [CHANGED]
    assert b.ex.set_current(1) and b.events() == [CHANGED]
    assert b.ex.current_item() is None and not b.ex.flying_from_ground
    b.tick()
    assert b.ex.current_item() == items[1]
    b.ex.pause()
    assert b.ex.mission_state is MissionState.PAUSED and b.ex.current_item() is None


def test_a_mission_from_the_ground_climbs_straight_up_until_setpoint_and_vehicle_are_there():
    b = Bench(_plan((ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))), landed=True,
              pos_ned_m=(3.0, -2.0, ALT_M), MIS_TAKEOFF_ALT=ALT_M)
    b.ex.start()
    assert b.target == (3.0, -2.0, 0.0) and b.ex.flying_from_ground
    b.move((3.0, -2.0, 0.0))                    # the vehicle is there, its setpoint is not
    b.tick()
    b.tick()
    assert b.ex.current_item() is None and b.ex.flying_from_ground
    b.settle_line()
    b.st.land_detector.landed = False
    for down_m in (1.0, 0.1, -0.1):             # the setpoint is there, the vehicle not yet
        b.move((3.0, -2.0, down_m))
        b.tick()
        assert b.ex.current_item() is None and b.ex.flying_from_ground, down_m
    b.move((3.0, -2.0, 0.09))                   # within 0.1 m: the first item starts
    b.tick()
    assert b.ex.current_item() is None and not b.ex.flying_from_ground
    b.tick()
    assert b.ex.current_item() is not None and b.ex.current_item().seq == 0


def test_a_takeoff_item_climbs_where_it_is_and_ends_within_0_3_m_of_its_altitude():
    b = Bench(_plan((ms.NAV_TAKEOFF, {}), (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))),
              pos_ned_m=(3.0, -2.0, 2.0))
    b.ex.start()
    b.tick()
    assert b.target == (3.0, -2.0, 0.0)
    b.move((3.0, -2.0, 0.1))
    b.tick()
    assert b.reached() == []                    # the setpoint is still climbing
    b.settle_line()
    for down_m in (0.5, 0.3, -0.3):
        b.move((3.0, -2.0, down_m))
        b.tick()
        assert b.reached() == [], down_m
    b.move((3.0, -2.0, -0.29))
    b.tick()
    assert b.reached() == [0] and b.ex.current_item().seq == 1   # no hold after a takeoff


def test_a_waypoint_is_reached_inside_its_radius_within_1_m_of_its_altitude_at_once():
    b = Bench(_plan((ms.NAV_WAYPOINT, dict(p2=0.5)), (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))),
              pos_ned_m=(0.0, 0.0, 2.0))          # 2 m below it
    b.ex.start()
    b.tick()
    assert b.target == (0.0, 0.0, 0.0)          # lat/lon 0: here, at its altitude
    for pos in ((0.5, 0.0, 0.0), (0.0, -0.5, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.5)):
        b.move(pos)
        b.tick()
        assert b.reached() == [], pos
    b.move((0.3, 0.0, 0.8))                     # 0.3 m off, 0.8 m low: reached, no hold
    b.tick()
    assert b.reached() == [0] and b.ex.current_item().seq == 1
    c = Bench(_plan((ms.NAV_WAYPOINT, {}), (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))),
              pos_ned_m=(0.0, 0.0, 2.0))
    c.ex.start()
    c.tick()
    for pos, reached in (((2.0, 0.0, 0.0), []), ((1.9, 0.0, 0.0), [0])):   # NAV_ACC_RAD 2 m
        c.move(pos)
        c.tick()
        assert c.reached() == reached, pos


@pytest.mark.parametrize("hold_s,held_s", [(1.5, 1.5), (0.0, 0.0), (-1.0, 0.0), (NAN, 0.0),
                                           (math.inf, 0.0)])
def test_a_waypoint_holds_param1_seconds_from_its_arrival(hold_s, held_s):
    b = Bench(_plan((ms.NAV_WAYPOINT, dict(p1=hold_s)), (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))))
    b.ex.start()
    b.tick(t_s=1.0)                             # on its point at once: arrived at 1 s
    if held_s > 0:
        b.tick(t_s=1.0 + held_s - 0.01)
        assert b.reached() == []
        b.tick(t_s=1.0 + held_s)
    assert b.reached() == [0] and b.ex.current_item().seq == 1


def test_a_new_item_starts_from_the_setpoint_and_a_delay_holds_where_the_vehicle_is():
    b = Bench(_plan((ms.NAV_DELAY, dict(p1=2.0, z=0.0)),
                    (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))), pos_ned_m=(1.0, 2.0, -1.0))
    b.guidance.start_line(np.array([1.5, 2.5, -1.5]), np.array([0.5, -0.5, 0.25]),
                          np.array([4.0, 4.0, -1.0]))     # a line under way before the start
    b.move((1.0, 2.0, -1.0), (0.4, -0.3, 0.2))
    b.ex.start()
    b.tick(t_s=1.0)
    traj = b.guidance.traj
    assert traj is not None and b.target == (1.0, 2.0, -1.0)   # z 0 is not flown to
    assert traj.pos == (1.5, 2.5, -1.5) and traj.vel == (0.5, -0.5, 0.25)
    b.tick(t_s=2.9)
    assert b.reached() == []
    b.tick(t_s=3.0)
    assert b.reached() == [0] and traj is not b.guidance.traj
    assert b.guidance.traj.pos == (1.5, 2.5, -1.5)             # the setpoint, not the estimate


def test_a_finished_mission_posts_its_events_in_order_and_restarts_from_the_first_item():
    b = Bench(_plan((ms.NAV_DELAY, {}), (ms.NAV_DELAY, {})))
    b.ex.start()
    b.events()
    b.tick()
    assert b.events() == [CHANGED, MissionReached(0), CHANGED, CHANGED, MissionReached(1),
                          CHANGED, CHANGED, FINISHED]
    assert b.ex.mission_state is MissionState.COMPLETE and b.commands.calls == [("hold",)]
    assert not b.ex.flying_from_ground and not b.ex.waits_on_ground()
    b.ex.start()
    assert b.ex.seq == 0 and b.ex.active and b.ex.current_item() is None
    assert b.events() == [CHANGED]
    b.tick()
    assert b.reached() == [0, 1]


def test_speed_items_set_positive_speeds_only():
    b = Bench(_plan(_speed(0.5), _speed(0.0), _speed(-1.0), _speed(NAN),
                    (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))))
    b.ex.start()
    b.tick()
    assert b.reached() == [0, 1, 2, 3] and b.guidance.speed_xy_mps == 0.5
    c = Bench(_plan(_speed(30.0), (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))), MPC_XY_VEL_MAX=7.0)
    c.ex.start()
    c.tick()
    assert c.guidance.speed_xy_mps == 7.0


def test_jumps_to_the_first_item_and_what_follows_a_jump_run_in_the_same_tick():
    b = Bench(_plan(_speed(1.0),                                   # 0
                    (ms.DO_JUMP, dict(p1=3, p2=1, z=0.0)),         # 1: over item 2, once
                    _speed(9.0),                                   # 2
                    (ms.DO_JUMP, dict(p1=6, p2=1, z=0.0)),         # 3: no item 6: ignored
                    (ms.DO_JUMP, dict(p1=0, p2=1, z=0.0)),         # 4: back to the first
                    (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))))      # 5
    b.ex.start()
    b.tick()
    assert b.reached() == [0, 1, 3, 4, 0, 1, 2, 3, 4]
    assert b.ex.current_item().seq == 5 and b.guidance.speed_xy_mps == 9.0


def test_a_jump_for_ever_runs_max_instant_items_a_tick_and_starts_nothing_between():
    b = Bench(_plan((ms.DO_JUMP, dict(p1=0, p2=-1, z=0.0))))
    b.ex.start()
    b.events()
    for _ in range(3):
        b.tick()   # each jump: started, reached, and the current item changed
        assert b.events() == [CHANGED, MissionReached(0), CHANGED] * MAX_INSTANT_ITEMS
        assert b.ex.active and b.ex.current_item() is None and not b.ex.flying_from_ground


def test_instant_items_of_a_whole_tick_leave_the_end_to_the_next_tick_on_the_ground():
    b = Bench(_plan(*[_speed(1.0 + k) for k in range(MAX_INSTANT_ITEMS)]), landed=True,
              armed=False)                      # disarmed in AUTO.MISSION: no climb first
    b.ex.start()
    b.tick()
    assert b.reached() == list(range(MAX_INSTANT_ITEMS)) and b.ex.active
    assert not b.ex.flying_from_ground and not b.ex.waits_on_ground()
    b.tick()
    assert b.events() == [CHANGED, FINISHED] and b.commands.calls == []   # on the ground


def test_set_home_items_use_their_point_unless_param1_asks_for_here():
    west = (PRIME_MERIDIAN_LAT_E7, 0)
    b = Bench(_plan((ms.DO_SET_HOME, dict(p1=0.5, ne=(5.0, 3.0), z=10.0)),
                    (ms.DO_SET_HOME, dict(xy=west, z=10.0)),
                    (ms.DO_SET_HOME, dict(p1=0.51, ne=(5.0, 3.0), z=10.0)),
                    (ms.DO_SET_HOME, dict(z=10.0)),
                    (ms.NAV_WAYPOINT, dict(ne=(10.0, 0.0)))), pos_ned_m=(1.0, 1.0, 0.0))
    b.ex.start()
    b.tick()
    (a, point), (c, far), *rest = b.commands.calls
    far_ne = geodetic_to_ned(HOME[0], 0.0, HOME[2], *HOME)[:2]
    assert a == c == "set_home" and np.allclose(point, (5.0, 3.0, ALT_M - 10.0), atol=0.01)
    assert np.allclose(far[:2], far_ne, atol=0.05) and far_ne[1] < -600e3
    assert rest == [("set_home", None), ("set_home", None)]


def test_a_land_item_flies_to_its_point_first_and_lands_at_once_without_one():
    b = Bench(_plan((ms.NAV_LAND, dict(xy=(PRIME_MERIDIAN_LAT_E7, 0), z=0.0))))
    b.ex.start()
    b.tick()
    far_n, far_e, _ = geodetic_to_ned(HOME[0], 0.0, HOME[2], *HOME)
    assert np.allclose(b.target, (far_n, far_e, 0.0), atol=0.05) and not b.ex.landing()
    here = Bench(_plan((ms.NAV_LAND, dict(z=0.0))))
    here.move((0.0, 0.0, 0.0), (2.0, 0.0, 0.0))        # braking from 2 m/s north
    here.ex.start()
    here.tick()
    assert here.target[0] > 0.1 and here.ex.landing()  # descends while it brakes
    here.st.land_detector.landed = True
    here.tick()
    assert here.reached() == [0] and here.ex.mission_state is MissionState.COMPLETE
