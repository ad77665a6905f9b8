"""Manual control input (MAVLink MANUAL_CONTROL: a joystick, QGroundControl's virtual sticks,
MAVSDK's manual_control plugin) as PX4 reads it, PX4's stick shaping, and what losing it does.

Sticks follow PX4's manual_control_setpoint: pitch (forward +), roll (right +), yaw (right +),
all -1..1, and throttle -1..1 (centre 0: hover / hold altitude).  MANUAL_CONTROL's z is
0..1000, so throttle = 2 z / 1000 - 1 (PX4's mavlink receiver).

Once a stream has been seen, it is lost after COM_RC_LOSS_T without a sample, judged on the
sender's clock (a speed factor must not trip it); the reaction is NAV_RCL_ACT, except in the
modes COM_RCL_EXCEPT exempts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.autopilot.failsafe_decision import Action, Decision
from sitl.autopilot.modes import FlightMode, Notice, Severity

RCL_ACTIONS = {1: Action.HOLD, 2: Action.RTL, 3: Action.LAND, 4: Action.HOLD,
               5: Action.TERMINATE, 6: Action.DISARM}                    # NAV_RCL_ACT
_RCL_EXCEPT_BITS = {FlightMode.MISSION: 1, FlightMode.HOLD: 2, FlightMode.OFFBOARD: 4}

THROTTLE_ABOVE_CENTRE = 0.2    # PX4 commander: "throttle above center" refuses arming
THROTTLE_LOW = -0.8            # below this the throttle counts as low (Stabilized, Acro arming)


@dataclass(frozen=True, slots=True)
class Sticks:
    """One manual control sample (PX4's ranges, see the module doc)."""

    pitch: float
    roll: float
    throttle: float
    yaw: float

    @staticmethod
    def from_mavlink(x: int, y: int, z: int, r: int) -> "Sticks":
        """MANUAL_CONTROL's x, y, z, r (x, y, r -1000..1000, z 0..1000), clamped to range."""
        def unit(v: int) -> float:
            return min(1.0, max(-1.0, v / 1000.0))
        return Sticks(unit(x), unit(y), min(1.0, max(-1.0, 2.0 * z / 1000.0 - 1.0)), unit(r))


CENTRED = Sticks(0.0, 0.0, 0.0, 0.0)


class ManualInput:
    """The latest sticks of one vehicle and whether their stream is alive (sim thread)."""

    def __init__(self) -> None:
        self.sticks = CENTRED
        self.seen = False       # a stream has been received since boot
        self.alive = False      # ... and its last sample is younger than COM_RC_LOSS_T

    def update(self, sticks: Sticks) -> None:
        """A sample arrived (liveness is the port's to judge: Autopilot.set_manual_signal)."""
        self.sticks = sticks


def deadzone(x: float, dz: float) -> float:
    """PX4's math::deadzone: 0 inside +-dz, rescaled to reach +-1 at the ends."""
    if abs(x) <= dz or dz >= 1.0:
        return 0.0
    return (x - math.copysign(dz, x)) / (1.0 - dz)


def expo(x: float, e: float) -> float:
    """PX4's math::expo: (1 - e) x + e x^3 on x clamped to -1..1."""
    x = min(1.0, max(-1.0, x))
    return (1.0 - e) * x + e * x * x * x


def expo_deadzone(x: float, e: float, dz: float) -> float:
    """PX4's math::expo_deadzone: the deadzone first, then the expo."""
    return expo(deadzone(x, dz), e)


def superexpo(x: float, e: float, g: float) -> float:
    """PX4's math::superexpo (the Acro stick curve)."""
    x = min(1.0, max(-1.0, x))
    g = min(0.99, max(0.0, g))
    return expo(x, e) * (1.0 - g) / (1.0 - abs(x) * g)


def loss_decision(act: int, mode: FlightMode, except_bits: int) -> Decision:
    """The reaction to losing manual control in `mode` (NAV_RCL_ACT = act)."""
    lost = Notice(Severity.CRITICAL, "Manual control lost")
    action = RCL_ACTIONS.get(act, Action.NONE)
    if action is Action.NONE or except_bits & _RCL_EXCEPT_BITS.get(mode, 0):
        return Decision((lost,))
    return Decision((lost,), action, cause="manual control lost",
                    disarm_text="Disarmed by failsafe")
