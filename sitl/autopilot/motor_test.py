"""A motor test on the ground, as PX4's commander runs MAV_CMD_DO_MOTOR_TEST and
MAV_CMD_ACTUATOR_TEST: only while disarmed (and COM_MOT_TEST_EN), one rotor at a fraction of
its maximum speed for at most MAX_DURATION_S of sim time, the others stopped; arming ends it.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.modes import CommandResult, Notice, Refusal, Severity
from sitl.autopilot.setpoint import SP_KIND, SP_ROTORS, SetpointKind

MAX_DURATION_S = 3.0      # PX4 caps a test's timeout at 3 s (and uses 3 s for 0)
_KIND_ROTORS = float(SetpointKind.ROTORS)


class MotorTest:
    """The motor test of one vehicle (none running until ``start``)."""

    def __init__(self, n_rotors: int, max_speed_radps: float) -> None:
        self._n_rotors = n_rotors
        self._max_speed_radps = max_speed_radps
        self._run: tuple[int, float, float] | None = None   # rotor, speed, end (sim s)

    @property
    def running(self) -> bool:
        """Is a rotor being tested?"""
        return self._run is not None

    def start(self, rotor: int, fraction: float, duration_s: float, now_s: float,
              armed: bool, enabled: bool) -> CommandResult | Notice:
        """Begin (fraction > 0) or stop (fraction 0) a test; a refusal says why.  Returns
        the notice to post when accepted."""
        if armed:
            return CommandResult.refuse(Refusal.DENIED, "Motor test denied: vehicle armed")
        if not enabled:
            return CommandResult.refuse(Refusal.DENIED,
                                        "Motor test denied: COM_MOT_TEST_EN is 0")
        if not 0 <= rotor < self._n_rotors:
            return CommandResult.refuse(Refusal.DENIED, "Motor test denied: no such rotor")
        if not (math.isfinite(fraction) and math.isfinite(duration_s)):
            return CommandResult.refuse(Refusal.DENIED, "Motor test denied: bad value")
        fraction = min(1.0, max(0.0, fraction))
        if fraction == 0.0:
            self._run = None
            return Notice(Severity.INFO, "Motor test stopped")
        duration = MAX_DURATION_S if not 0.0 < duration_s <= MAX_DURATION_S else duration_s
        self._run = (rotor, fraction * self._max_speed_radps, now_s + duration)
        return Notice(Severity.INFO, f"Motor test: {fraction:.0%} for {duration:g} s")

    def stop(self) -> None:
        """End any test (the vehicle arms, reboots)."""
        self._run = None

    def write(self, now_s: float, sp: np.ndarray) -> None:
        """Disarmed tick: the tested rotor's speed into the setpoint row (others stopped),
        until the test's time is up."""
        run = self._run
        if run is None:
            return
        rotor, speed, end_s = run
        if now_s >= end_s:
            self._run = None
            return
        sp[SP_KIND] = _KIND_ROTORS
        start = SP_ROTORS.start
        sp[start:start + self._n_rotors] = 0.0
        sp[start + rotor] = speed
