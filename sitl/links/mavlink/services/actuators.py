"""Motor tests: MAV_CMD_DO_MOTOR_TEST and MAV_CMD_ACTUATOR_TEST, decoded as PX4's commander
does and handed to the autopilot (one rotor for a while, disarmed only).

DO_MOTOR_TEST: param1 the motor (PX4's numbering, from 1), param2 the throttle type (only
MOTOR_TEST_THROTTLE_PERCENT; others UNSUPPORTED), param3 the throttle in percent, param4 the
time in s (0 or over 3 s: 3 s), param5 the motor count (more than 1: UNSUPPORTED).
ACTUATOR_TEST: param1 the value 0..1 (NaN or 0: stop), param2 the time in s (0 or less: stop),
param5 the output function (1..: motor 1.., 1000 + n the same; servos: UNSUPPORTED).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import commands as cmds
from sitl.autopilot.modes import CommandResult, Refusal
from sitl.links.mavlink.services.base import CommandArgs, as_int, run

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

FIRST_MOTOR_FUNCTION = 1      # ACTUATOR_OUTPUT_FUNCTION_MOTOR1
MOTOR_FUNCTIONS = 16


class ActuatorTestService:
    """Motor and actuator tests of one link."""

    name = "actuators"
    messages: tuple[int, ...] = ()

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.port = link.port
        self.commands = {mav.MAV_CMD_DO_MOTOR_TEST: self._motor_test,
                         mav.MAV_CMD_ACTUATOR_TEST: self._actuator_test}

    def handle(self, msg: mav.MAVLink_message) -> None:
        """Only commands (through the command service)."""

    def _rotor(self, motor: int) -> int:
        """The vehicle file's rotor index of PX4 motor `motor` (from 1; -1: none)."""
        order = self.link.ctx.motor_order
        return order[motor - 1] if 1 <= motor <= len(order) else -1

    def _motor_test(self, args: CommandArgs) -> int:
        p = args.p
        if as_int(p[1]) != mav.MOTOR_TEST_THROTTLE_PERCENT:
            return run(self.port, CommandResult.refuse(
                Refusal.UNSUPPORTED, "Motor test: only throttle in percent"))
        count = args.msg.param5 if args.msg.get_type() == "COMMAND_LONG" else args.msg.x
        if as_int(count, 0) > 1:
            return run(self.port, CommandResult.refuse(
                Refusal.UNSUPPORTED, "Motor test: one motor at a time"))
        motor = as_int(p[0] + 0.5 if math.isfinite(p[0]) else p[0])
        throttle = p[2] / 100.0 if math.isfinite(p[2]) else math.nan
        return self._test(motor, throttle, p[3])

    def _test(self, motor: int, fraction: float, duration_s: float) -> int:
        rotor = self._rotor(motor)
        if rotor < 0:
            return run(self.port, CommandResult.refuse(
                Refusal.DENIED, f"Motor test denied: no motor {motor}"))
        return run(self.port, cmds.MotorTest(rotor, fraction, duration_s))

    def _actuator_test(self, args: CommandArgs) -> int:
        p = args.p
        raw = args.msg.param5 if args.msg.get_type() == "COMMAND_LONG" else args.msg.x
        function = as_int(raw + 0.5 if math.isfinite(raw) else raw)
        if function >= 1000:
            function -= 1000
        if not FIRST_MOTOR_FUNCTION <= function < FIRST_MOTOR_FUNCTION + MOTOR_FUNCTIONS:
            return run(self.port, CommandResult.refuse(
                Refusal.UNSUPPORTED, f"Actuator test: output {function} is no motor"))
        value = p[0] if math.isfinite(p[0]) else 0.0
        duration = p[1] if math.isfinite(p[1]) else 0.0
        if duration <= 0.0:
            value = 0.0          # PX4: a timeout of 0 or less releases the output
        return self._test(function - FIRST_MOTOR_FUNCTION + 1, value, duration)
