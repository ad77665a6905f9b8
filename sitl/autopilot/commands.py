"""Typed commands that links hand to the simulation loop (one dataclass per action)."""

from __future__ import annotations

from dataclasses import dataclass, field

from sitl.autopilot.modes import FlightMode


@dataclass(frozen=True)
class Arm:
    force: bool = False


@dataclass(frozen=True)
class Disarm:
    force: bool = False


@dataclass(frozen=True)
class Takeoff:
    altitude_m: float | None = None   # above home; None: MIS_TAKEOFF_ALT


@dataclass(frozen=True)
class Land:
    pass


@dataclass(frozen=True)
class ReturnToLaunch:
    pass


@dataclass(frozen=True)
class SetMode:
    mode: FlightMode


@dataclass(frozen=True)
class Reposition:
    """Fly to a point and hold there; None fields keep the current value."""

    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    speed_mps: float | None = None
    yaw_rad: float | None = None


@dataclass(frozen=True)
class ChangeSpeed:
    speed_mps: float


@dataclass(frozen=True)
class SetHome:
    """None: use the current position."""

    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None


@dataclass(frozen=True)
class Reboot:
    pass


@dataclass(frozen=True)
class Terminate:
    pass


@dataclass(frozen=True)
class InjectFailure:
    """MAV_CMD_INJECT_FAILURE (needs SYS_FAILURE_EN = 1): unit and type are MAVLink's
    FAILURE_UNIT / FAILURE_TYPE (sitl.sensors.faults); instance 0 = all; motors are numbered
    1.. in the vehicle file's order; value: degrade factor / charge left / offset (optional)."""

    unit: int
    type: int
    instance: int = 0
    value: float | None = None


@dataclass(frozen=True)
class Hold:
    """Stop where you are and hold (a scenario's "hold": re-enters Hold even when in it)."""


@dataclass(frozen=True)
class Direct:
    """Track a raw setpoint in Offboard without a stream (a scenario's position, velocity,
    attitude, rates or rotors entry): kind is a SetpointKind, fields the keyword arguments of
    sitl.autopilot.setpoint.setpoint_row (pos, vel, acc, yaw, yaw_rate, q, rates, thrust,
    rotor_speeds)."""

    kind: object
    fields: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SetParam:
    """PARAM_SET: checked against the parameter's type and range."""

    name: str
    value: float


@dataclass(frozen=True)
class ResetParams:
    """MAV_CMD_PREFLIGHT_STORAGE param1 = 2: every parameter back to its default (not when
    armed; MAV_SYS_ID is kept)."""


@dataclass(frozen=True)
class SetMissionCurrent:
    """MAV_CMD_DO_SET_MISSION_CURRENT / MISSION_SET_CURRENT."""

    seq: int


@dataclass(frozen=True)
class StartMission:
    """MAV_CMD_MISSION_START: Mission mode, from item `first` when it is a later one."""

    first: int = 0


@dataclass(frozen=True)
class SetRoi:
    """MAV_CMD_DO_SET_ROI_LOCATION / DO_SET_ROI_NONE: face a point (NED m about the origin;
    None: no region of interest) in Mission and Hold."""

    north_m: float | None = None
    east_m: float | None = None


@dataclass(frozen=True)
class MotorTest:
    """MAV_CMD_DO_MOTOR_TEST / ACTUATOR_TEST while disarmed: one rotor (the vehicle file's
    numbering, from 0) at a fraction of its maximum speed for duration_s of sim time
    (fraction 0: stop the test)."""

    rotor: int
    fraction: float
    duration_s: float


@dataclass(frozen=True)
class Orbit:
    """MAV_CMD_DO_ORBIT: circle a centre (NED m about the origin); None: the current value
    (centre: the orbit's, else the vehicle's position); radius sign: + clockwise;
    yaw_behaviour: MAVLink ORBIT_YAW_BEHAVIOUR (None: MC_ORBIT_YAW_MOD)."""

    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    radius_m: float | None = None
    speed_mps: float | None = None
    yaw_behaviour: int | None = None


Command = (Arm | Disarm | Takeoff | Land | ReturnToLaunch | SetMode | Reposition | ChangeSpeed |
           SetHome | Reboot | Terminate | InjectFailure | Hold | Direct | SetParam | ResetParams |
           SetMissionCurrent | StartMission | SetRoi | MotorTest | Orbit)
