"""AUTO.MISSION's executor: steps through the stored mission (sitl.autopilot.mission) item by
item, steering the shared Guidance, and posts MissionReached / MISSION_CHANGED as it goes.

Position items (waypoint, loiter, takeoff, delay) fly a line to their point and wait there
(acceptance radius, hold time); NAV_LAND and NAV_RETURN_TO_LAUNCH end on the ground; DO_JUMP,
DO_CHANGE_SPEED, DO_SET_HOME and the region-of-interest items (DO_SET_ROI_LOCATION,
DO_SET_ROI_NONE, DO_SET_ROI) take no time, so several of them (up to MAX_INSTANT_ITEMS) run in
one tick.  Camera, gimbal and payload items are stepped over with one notice each; other
unknown commands are stepped over (reported as reached).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from sitl.autopilot import mission as ms
from sitl.autopilot.guidance import ARRIVED_RADIUS_M, Guidance
from sitl.autopilot.modes import CommandResult, FlightMode, Notice, Severity
from sitl.autopilot.nav.rtl import RtlPhase, RtlPhases
from sitl.autopilot.notices import MISSION_CHANGED, MissionReached
from sitl.autopilot.state import AutopilotState
from sitl.physics.state import POS, POS_D

MAX_INSTANT_ITEMS = 16   # mission items without motion processed in one tick (DO_JUMP loops)


class MissionCommands(Protocol):
    """The commands a mission gives the vehicle (the commander's)."""

    def hold(self) -> CommandResult:
        """Stop and hold (AUTO.LOITER)."""
        ...

    def set_home(self, home_ned_m: Sequence[float] | None) -> CommandResult:
        """Move home (None: here)."""
        ...


class MissionExecutor:
    """The stored plans (all mission types) and the progress through the flight mission."""

    def __init__(self, state: AutopilotState, guidance: Guidance, rtl: RtlPhases,
                 commands: MissionCommands) -> None:
        self._st = state
        self._guidance = guidance
        self._rtl = rtl
        self._commands = commands
        self.plan = ms.Plan()
        self.seq = 0                               # the current item
        self.mission_state = ms.MissionState.NO_MISSION
        self._item_started: int | None = None      # the item whose start was done
        self._item_arrived_at_s: float | None = None
        self._unlim_reached: int | None = None     # LOITER_UNLIM item already announced
        self._takeoff_first = False                # climbing before the first item
        self._jumps: dict[int, int] = {}           # DO_JUMP item -> repeats left
        self._land_phase = False
        self._skipped_told: set[int] = set()       # payload items already said skipped
        state.outbox.post(MISSION_CHANGED)         # MISSION_CURRENT is due

    # ------------------------------------------------------------------------ the outside
    @property
    def items(self) -> list[ms.MissionItem]:
        """The flight mission's items."""
        return self.plan.items[0]   # (mission type 0: the flight mission)

    def set_items(self, items: list[ms.MissionItem]) -> None:
        """A new flight mission was stored (plan.items[0]): start over at its current item."""
        current = [k for k, it in enumerate(items) if it.current]
        self.seq = current[0] if current else 0
        self.mission_state = (ms.MissionState.NOT_STARTED if self.items
                              else ms.MissionState.NO_MISSION)
        self._item_started = None
        self._unlim_reached = None
        self._jumps.clear()
        self._skipped_told.clear()
        self._st.outbox.post(MISSION_CHANGED)
        if self._st.mode is FlightMode.MISSION and not self.items:
            self._commands.hold()

    def set_current(self, seq: int) -> bool:
        """Continue from item seq (False, and nothing changed, if there is no such item)."""
        if not 0 <= seq < len(self.items):
            return False
        self.seq = seq
        self._item_started = None
        self._unlim_reached = None
        if self.mission_state is ms.MissionState.COMPLETE:
            self.mission_state = ms.MissionState.NOT_STARTED
        self._st.outbox.post(MISSION_CHANGED)
        return True

    def start(self) -> None:
        """Fly from the current item (from the first once complete), climbing to
        MIS_TAKEOFF_ALT first when on the ground and that item is no takeoff.  The mission
        must not be empty."""
        st, items = self._st, self.items
        if self.mission_state is ms.MissionState.COMPLETE:
            self.seq = 0
            self._jumps.clear()
        self._item_started = None
        self._unlim_reached = None
        self._takeoff_first = st.armed and st.landed and \
            items[self.seq].command != ms.NAV_TAKEOFF
        if self._takeoff_first:
            g = self._guidance
            pos, _ = g.est_pos_vel()
            alt = st.params["MIS_TAKEOFF_ALT"]
            g.start_line(pos, np.zeros(3), np.array([pos[0], pos[1], st.home_ned_m[2] - alt]))
        self.mission_state = ms.MissionState.ACTIVE
        st.outbox.post(MISSION_CHANGED)

    def pause(self) -> None:
        """The vehicle left AUTO.MISSION (an active mission pauses)."""
        if self.mission_state is ms.MissionState.ACTIVE:
            self.mission_state = ms.MissionState.PAUSED
            self._st.outbox.post(MISSION_CHANGED)

    # -------------------------------------------------------------------- what the mode asks
    @property
    def active(self) -> bool:
        """Flying the mission (AUTO.MISSION, not paused or complete)?"""
        return self.mission_state is ms.MissionState.ACTIVE

    @property
    def flying_from_ground(self) -> bool:
        """Climbing first, or an item under way (the vehicle may leave the ground)."""
        return self._takeoff_first or self._item_started is not None

    def waits_on_ground(self) -> bool:
        """On the ground with no item under way and the current one no takeoff: the mission
        does not move on (after a landing item, say)."""
        items = self.items
        return self._st.landed and not self._takeoff_first and self._item_started is None \
            and self.seq < len(items) and items[self.seq].command != ms.NAV_TAKEOFF

    def current_item(self) -> ms.MissionItem | None:
        """The item under way (None unless the mission is active and the item started)."""
        items = self.items
        if self.mission_state is not ms.MissionState.ACTIVE or self._item_started is None \
                or not 0 <= self.seq < len(items):
            return None
        return items[self.seq]

    def returning(self) -> bool:
        """A NAV_RETURN_TO_LAUNCH item under way (its RTL phases run)."""
        it = self.current_item()
        return it is not None and it.command == ms.NAV_RETURN_TO_LAUNCH

    def landing(self) -> bool:
        """A NAV_LAND item descending (after reaching its lat/lon), or an RTL item landing."""
        it = self.current_item()
        if it is None:
            return False
        if it.command == ms.NAV_RETURN_TO_LAUNCH:
            return self._rtl.phase is RtlPhase.LAND
        if it.command != ms.NAV_LAND:
            return False
        traj = self._guidance.traj
        if not self._land_phase and traj is not None and traj.arrived:
            self._land_phase = True
        return self._land_phase

    # ------------------------------------------------------------------------- each tick
    def tick(self, height_m: float) -> None:
        """Run the current item (AUTO.MISSION, armed)."""
        items = self.items
        if self._takeoff_first:
            traj, est = self._guidance.traj, self._st.est
            if traj is not None and traj.arrived and est is not None and \
                    abs(float(est[POS_D]) - traj.target[2]) < ARRIVED_RADIUS_M:
                self._takeoff_first = False
            return
        for _ in range(MAX_INSTANT_ITEMS):
            if self.seq >= len(items):
                if self.mission_state is not ms.MissionState.COMPLETE:
                    self._done()
                return
            it = items[self.seq]
            start = self._item_started != self.seq
            if start:
                self._item_started = self.seq
                self._item_arrived_at_s = None
                self._st.outbox.post(MISSION_CHANGED)
            if not self._run_item(it, start):
                return  # this item takes time: continue next tick

    def item_ned(self, it: ms.MissionItem) -> np.ndarray:
        """NED target of a global-frame item (current position where lat/lon are 0)."""
        pos, _ = self._guidance.est_pos_vel()
        return ms.item_ned(it, pos, self._st.home_ned_m, self._st.origin)

    def _done(self) -> None:
        st = self._st
        self.mission_state = ms.MissionState.COMPLETE
        st.outbox.post(MISSION_CHANGED)
        st.outbox.post(Notice(Severity.INFO, "Mission finished"))
        if st.armed and not st.landed:
            self._commands.hold()   # (in the air: AUTO.LOITER; on the ground it stays)

    def _advance(self) -> None:
        self._st.outbox.post(MissionReached(self.seq))
        self.seq += 1
        self._item_started = None
        self._unlim_reached = None
        self._st.outbox.post(MISSION_CHANGED)

    def _run_item(self, it: ms.MissionItem, start: bool) -> bool:
        """Advance on it; True when it finished in this tick (the next one may start)."""
        cmd = it.command
        if cmd in ms.POSITION_COMMANDS or cmd == ms.NAV_DELAY:
            return self._run_position_item(it, start)
        if cmd == ms.NAV_LAND or cmd == ms.NAV_RETURN_TO_LAUNCH:
            if start:
                self._start_landing_item(it)
            if not self._st.landed:
                return False
            self._advance()
            return True
        return self._run_instant_item(it)

    def _run_position_item(self, it: ms.MissionItem, start: bool) -> bool:
        st, g, cmd = self._st, self._guidance, it.command
        if start:
            pos, vel = g.est_pos_vel()
            target = pos if cmd == ms.NAV_DELAY else self.item_ned(it)
            if cmd == ms.NAV_TAKEOFF:
                target = np.array([pos[0], pos[1], target[2]])
            from_pos = g.traj.pos_ned_m if g.traj is not None else pos
            from_vel = g.traj.vel_ned_mps if g.traj is not None else vel
            g.start_line(from_pos, from_vel, target)
            if cmd == ms.NAV_WAYPOINT and math.isfinite(it.param4) and g.yaw is not None:
                g.yaw.set_target(math.radians(it.param4))
        assert g.traj is not None and st.est is not None
        if self._item_arrived_at_s is None:
            err = st.est[POS] - g.traj.target_ned_m
            radius = it.param2 if cmd == ms.NAV_WAYPOINT and it.param2 > 0 else \
                st.params["NAV_ACC_RAD"]
            if cmd == ms.NAV_TAKEOFF:
                arrived = abs(err[2]) < 0.3 and g.traj.arrived
            elif cmd == ms.NAV_DELAY:
                arrived = True
            else:
                arrived = math.hypot(float(err[0]), float(err[1])) < radius and abs(err[2]) < 1.0
            if not arrived:
                return False
            self._item_arrived_at_s = st.t_s
        wait = 0.0
        if cmd in (ms.NAV_WAYPOINT, ms.NAV_LOITER_TIME, ms.NAV_DELAY):
            wait = it.param1 if math.isfinite(it.param1) and it.param1 > 0 else 0.0
        if cmd == ms.NAV_LOITER_UNLIM:
            if self._unlim_reached != self.seq:   # once per arrival
                self._unlim_reached = self.seq
                st.outbox.post(MissionReached(self.seq))
            return False  # holds until the user moves the mission on
        if st.t_s - self._item_arrived_at_s < wait:
            return False
        self._advance()
        return True

    def _start_landing_item(self, it: ms.MissionItem) -> None:
        if it.command == ms.NAV_RETURN_TO_LAUNCH:
            self._rtl.begin()  # the RTL phases run inside the mission
        else:
            g = self._guidance
            g.enter_hold()
            if it.x or it.y:
                assert g.traj is not None
                target = self.item_ned(it)
                g.traj.set_target(np.array([target[0], target[1], g.traj.target[2]]))
        self._land_phase = it.command == ms.NAV_LAND and not (it.x or it.y)

    def _run_instant_item(self, it: ms.MissionItem) -> bool:
        cmd = it.command
        if cmd == ms.DO_CHANGE_SPEED:
            if math.isfinite(it.param2) and it.param2 > 0:
                self._guidance.speed_xy_mps = min(it.param2, self._st.params["MPC_XY_VEL_MAX"])
        elif cmd == ms.DO_JUMP:
            target = int(it.param1)
            left = self._jumps.get(self.seq, int(it.param2))
            if left != 0 and 0 <= target < len(self.items):
                self._jumps[self.seq] = left - 1 if left > 0 else left
                self._st.outbox.post(MissionReached(self.seq))
                self.seq = target
                self._item_started = None
                self._unlim_reached = None
                self._st.outbox.post(MISSION_CHANGED)
                return True
        elif cmd == ms.DO_SET_HOME:
            if it.param1 > 0.5 or not (it.x or it.y):
                self._commands.set_home(None)
            else:
                self._commands.set_home(self.item_ned(it))
        elif cmd in (ms.DO_SET_ROI_LOCATION, ms.DO_SET_ROI_NONE, ms.DO_SET_ROI):
            self._region_of_interest(it)
        elif cmd in ms.PAYLOAD_COMMANDS and self.seq not in self._skipped_told:
            self._skipped_told.add(self.seq)   # (<= 50 characters: one STATUSTEXT)
            self._st.outbox.post(Notice(Severity.INFO, f"Item {self.seq}: "
                                                       f"{ms.PAYLOAD_COMMANDS[cmd]} skipped"))
        self._advance()
        return True

    def _region_of_interest(self, it: ms.MissionItem) -> None:
        """DO_SET_ROI_LOCATION (a point; none given: no change), DO_SET_ROI_NONE, DO_SET_ROI
        with MAV_ROI_LOCATION or MAV_ROI_NONE (other ROI modes: ignored)."""
        location = it.command == ms.DO_SET_ROI_LOCATION or \
            (it.command == ms.DO_SET_ROI and it.param1 == ms.ROI_LOCATION)
        if location and (it.x or it.y):
            n, e, _ = self.item_ned(it)
            self._guidance.roi_ne_m = (float(n), float(e))
        elif it.command == ms.DO_SET_ROI_NONE or \
                (it.command == ms.DO_SET_ROI and it.param1 == ms.ROI_NONE):
            self._guidance.roi_ne_m = None
