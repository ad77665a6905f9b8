"""Vehicles whose next control tick would repeat their last one exactly: hovering in Hold, or
disarmed on the ground.

A vehicle holding position (Hold, the line setpoint at rest on its target, the heading on its
target, no region of interest) writes the same setpoint row tick after tick, and its land
detector, failsafes and modes change nothing, as long as three inputs stay inside bounds: the
failsafes' next check is not due, the estimate does not descend faster than the crash
detector's limit, and the vehicle is above the land detector's ground band.  A landed,
disarmed vehicle with no motor test is the same, at any height.  A big swarm spends most of
its control tick on those repeats, one Python call per vehicle; the simulation instead checks
the three bounds for every vehicle in one numpy pass and writes the repeated rows at once
(docs/performance.md).

A full tick decides again whether the vehicle is steady.  Anything else that could change the
next tick drops the vehicle first: every Autopilot method that changes state (see
`STATE_CHANGING`), every parameter change, a reboot.  A steady vehicle's clock
(`AutopilotState.t_s`) is brought up to the last tick's time when it is dropped: only its
update and those methods read it.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.land_detector import GROUND_ALT_M
from sitl.autopilot.state import AutopilotState
from sitl.physics.state import POS_D, VEL_D

MIN_VEHICLES = 16   # below this many vehicles, a numpy pass costs more than the calls it saves

# The Autopilot methods that change what its next tick does (all but its reads): each one
# drops the vehicle from the steady set before it runs.
STATE_CHANGING = (
    "gcs_heartbeat", "offboard_setpoint", "set_offboard_signal", "manual_control",
    "set_manual_signal", "follow_target", "set_plan", "arm", "disarm", "takeoff", "set_mode",
    "hold", "goto", "land", "return_to_launch", "start_mission", "set_mission_current",
    "change_speed", "set_home", "set_roi", "motor_test", "terminate", "orbit", "set_direct",
    "start_in_air",
)


class SteadySet:
    """Which vehicles are steady, their repeated setpoint rows and the bounds of their inputs."""

    def __init__(self, n: int, sp_dim: int) -> None:
        self.on = np.zeros(n, dtype=bool)
        self.rows = np.full((n, sp_dim), math.nan)
        self.next_check_s = np.zeros(n)
        self.crash_vd_mps = np.zeros(n)
        self.ground_d_m = np.zeros(n)
        self.count = 0               # vehicles on (a plain int: tested every tick)
        self.t_s = 0.0               # the time of the last tick (set by the simulation)
        self.enabled = n >= MIN_VEHICLES

    def slot(self, i: int, state: AutopilotState) -> "SteadySlot | None":
        """Vehicle i's handle on the set (None when the set is not used)."""
        return SteadySlot(self, i, state) if self.enabled else None

    def quiet(self, t_s: float, est: np.ndarray) -> np.ndarray:
        """A bool per vehicle: is its tick at t_s with estimate est a repeat of its last?
        (The autopilot's own tests, negated: a failsafe check is due at t_s >= next_check_s
        or a descent faster than crash_vd_mps; the land detector looks at heights below
        GROUND_ALT_M.  NaN fails the height bound, so a NaN estimate takes the full tick.)"""
        ok = self.on & (t_s < self.next_check_s)
        ok &= ~(est[:, VEL_D] > self.crash_vd_mps)
        ok &= self.ground_d_m - est[:, POS_D] >= GROUND_ALT_M
        return ok


class SteadySlot:
    """One vehicle's entry in a SteadySet."""

    __slots__ = ("_set", "_i", "_state", "on")

    def __init__(self, steady: SteadySet, i: int, state: AutopilotState) -> None:
        self._set, self._i, self._state = steady, i, state
        self.on = False   # = the set's on[i], as a plain bool: the autopilot tests it per tick

    def hold(self, sp_row: np.ndarray, next_check_s: float, crash_vd_mps: float,
             ground_d_m: float) -> None:
        """The vehicle is steady: its ticks repeat sp_row while its inputs stay in bounds."""
        s, i = self._set, self._i
        s.rows[i] = sp_row
        s.next_check_s[i], s.crash_vd_mps[i], s.ground_d_m[i] = \
            next_check_s, crash_vd_mps, ground_d_m
        if not self.on:
            self.on = True
            s.on[i] = True
            s.count += 1

    def drop(self) -> None:
        """The vehicle's next tick is a full one (its clock brought up to the last tick)."""
        if self.on:
            self.on = False
            s = self._set
            s.on[self._i] = False
            s.count -= 1
            self._state.t_s = s.t_s
