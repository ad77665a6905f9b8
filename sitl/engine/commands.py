"""Carry out a typed command on vehicle i of a Simulation (always on the simulation thread)."""

from __future__ import annotations

from sitl.autopilot import commands as c
from sitl.autopilot.modes import CommandResult, FlightMode, Refusal
from sitl.autopilot.parameters import ParamError
from sitl.engine.faults import inject_failure
from sitl.engine.simulation import Simulation


def execute(sim: Simulation, i: int, cmd: c.Command) -> CommandResult:
    """Apply cmd to vehicle i; the result says whether it was accepted and why not."""
    ap = sim.autopilots[i]
    match cmd:
        case c.Arm(force=force):
            return ap.arm(force)
        case c.Disarm(force=force):
            return ap.disarm(force)
        case c.Takeoff(altitude_m=alt):
            return ap.takeoff(alt)
        case c.Land():
            return ap.land()
        case c.ReturnToLaunch():
            return ap.return_to_launch()
        case c.SetMode(mode=mode):
            return ap.set_mode(mode)
        case c.Reposition(north_m=n, east_m=e, down_m=d, speed_mps=v, yaw_rad=yaw):
            est = sim.estimator.estimate[i]
            target = (est[0] if n is None else n, est[1] if e is None else e,
                      est[2] if d is None else d)
            return ap.goto(target, v, yaw)
        case c.ChangeSpeed(speed_mps=v):
            return ap.change_speed(v)
        case c.SetHome(north_m=n, east_m=e, down_m=d):
            return ap.set_home(None if n is None or e is None or d is None else (n, e, d))
        case c.Terminate():
            return ap.terminate()
        case c.Reboot():
            if ap.armed:
                return ap.refuse(Refusal.DENIED, "Reboot denied: vehicle armed")
            sim.reset_vehicle(i)
            return CommandResult.ok()
        case c.InjectFailure(unit=unit, type=ftype, instance=inst, value=value):
            if int(sim.params[i]["SYS_FAILURE_EN"]) != 1:  # PX4's mavlink receiver: DENIED
                return ap.refuse(Refusal.DENIED,
                                 "Failure injection disabled: set SYS_FAILURE_EN 1")
            res = inject_failure(sim, i, unit, ftype, inst, value)
            return res if res.accepted else ap.refuse(res.refusal or Refusal.DENIED, res.reason)
        case c.Hold():
            return ap.hold()
        case c.Direct(kind=kind, fields=fields):
            return ap.set_direct(kind, **fields)
        case c.SetParam(name=name, value=value):
            return _set_param(sim, i, name, value)
        case c.ResetParams():
            if ap.armed:
                return ap.refuse(Refusal.DENIED, "Parameter reset denied: vehicle armed")
            sim.params[i].reset(keep=("MAV_SYS_ID",))
            return CommandResult.ok()
        case c.SetMissionCurrent(seq=seq):
            return ap.set_mission_current(seq)
        case c.StartMission(first=first):
            if ap.plan.items[0] and 0 < first < len(ap.plan.items[0]):
                ap.set_mission_current(first)
            return ap.set_mode(FlightMode.MISSION)
        case c.SetRoi(north_m=n, east_m=e):
            return ap.set_roi(None if n is None or e is None else (n, e))
        case c.MotorTest(rotor=rotor, fraction=fraction, duration_s=duration):
            return ap.motor_test(rotor, fraction, duration)
        case c.Orbit(north_m=n, east_m=e, down_m=d, radius_m=r, speed_mps=v, yaw_behaviour=y):
            return ap.orbit(n, e, d, r, v, y)
    return CommandResult.refuse(Refusal.UNSUPPORTED, f"unsupported command {cmd!r}")


def _set_param(sim: Simulation, i: int, name: str, value: float) -> CommandResult:
    params = sim.params[i]
    ap = sim.autopilots[i]
    if name not in params:
        return ap.refuse(Refusal.DENIED, f"Param set denied: unknown parameter {name}")
    try:
        params.set(name, value)
    except ParamError as exc:
        return ap.refuse(Refusal.DENIED, str(exc))
    return CommandResult.ok()
