"""Failure injection on a Simulation: the one implementation behind MAV_CMD_INJECT_FAILURE, the
scenario's [[faults]] timeline and the Python API.

Semantics follow PX4 (failureInjection.cpp, FailureInjector) where PX4 has them:
- SYSTEM_MOTOR, instance = motor number (1-based, the vehicle file's numbering here; MAVLink
  uses PX4's motor order and the link translates), 0 = all motors.  OFF stops the rotor (no
  thrust, no torque); WRONG and SLOW degrade it: it spins at `value` (default
  DEGRADED_MOTOR_FACTOR) times its command, so it gives value^2 of the thrust.  OK heals.
- SYSTEM_BATTERY: OFF = the pack is empty (PX4's battery simulator: "battery empty"), WRONG =
  it behaves as if only `value` (default LOW_BATTERY_FRACTION) of its charge were left: low
  voltage under load and low remaining in BATTERY_STATUS and SYS_STATUS.  OK heals.
- SENSOR_GYRO/ACCEL/MAG/BARO/GPS: see sitl.sensors.faults (reported values) and
  sitl.autopilot.estimator (what the estimate makes of them).  The instance is ignored: each
  simulated vehicle has one sensor of each kind.
Anything else (other units, DELAYED, INTERMITTENT, ...) is refused as UNSUPPORTED.
"""

from __future__ import annotations

import math

from sitl.autopilot.modes import CommandResult, Notice, Refusal, Severity
from sitl.sensors.faults import SENSOR_NAMES, SUPPORTED, FailureType, FailureUnit
from sitl.engine.simulation import Simulation

DEGRADED_MOTOR_FACTOR = 0.5
LOW_BATTERY_FRACTION = 0.1


def _names(unit: int, ftype: int) -> tuple[str, str]:
    u = FailureUnit(unit).name.lower() if unit in FailureUnit._value2member_map_ else str(unit)
    t = FailureType(ftype).name.lower() if ftype in FailureType._value2member_map_ else str(ftype)
    return u, t


def inject_failure(sim: Simulation, i: int, unit: int, ftype: int, instance: int = 0,
                   value: float | None = None) -> CommandResult:
    """Make vehicle i's `unit` fail as `ftype` (FailureType.OK heals it); the result says why
    not when refused.  An accepted failure is announced as a STATUSTEXT warning."""
    u_name, t_name = _names(unit, ftype)
    if unit not in FailureUnit._value2member_map_ or ftype not in FailureType._value2member_map_ \
            or FailureType(ftype) not in SUPPORTED.get(FailureUnit(unit), ()):
        return CommandResult.refuse(Refusal.UNSUPPORTED,
                                    f"Failure {u_name} {t_name} not supported")
    if value is not None and not (math.isfinite(value) and (0.0 <= value <= 1.0 or unit not in (
            FailureUnit.SYSTEM_MOTOR, FailureUnit.SYSTEM_BATTERY))):
        return CommandResult.refuse(Refusal.DENIED, f"Failure {u_name}: bad value {value}")
    unit, ftype = FailureUnit(unit), FailureType(ftype)
    what = f"{u_name.removeprefix('sensor_').removeprefix('system_')}"
    if unit is FailureUnit.SYSTEM_MOTOR:
        n = int(sim.n_rotors[i])
        if not 0 <= instance <= n:
            return CommandResult.refuse(Refusal.DENIED,
                                        f"Failure motor: instance {instance} not in 0..{n}")
        factor = {FailureType.OK: 1.0, FailureType.OFF: 0.0}.get(
            ftype, DEGRADED_MOTOR_FACTOR if value is None else value)
        for rotor in (range(n) if instance == 0 else (instance - 1,)):
            sim.set_rotor_health(i, rotor, factor)
        what = f"motor {instance or 'all'}"
    elif unit is FailureUnit.SYSTEM_BATTERY:
        sim.battery.soc_fault[i] = {FailureType.OK: math.nan, FailureType.OFF: 0.0}.get(
            ftype, LOW_BATTERY_FRACTION if value is None else value)
    else:
        sim.sensors.set_fault(SENSOR_NAMES[unit], i, ftype, value)
    sim.autopilots[i].outbox.post(Notice(
        Severity.INFO if ftype is FailureType.OK else Severity.WARNING,
        f"Failure injected: {what} {t_name}"))
    return CommandResult.ok()
