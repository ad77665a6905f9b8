"""Schemas of the vehicle and scenario files (units: field comments, docs/configuration.md)."""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from sitl.physics.layout import LayoutPreset

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[Finite], Field(min_length=4, max_length=4)]


def _not_inf(v: float) -> float:
    if math.isinf(v):
        raise ValueError("must be a number or nan (not controlled), not infinite")
    return v


# setpoint vectors: nan marks a component as "not controlled" (PX4's trajectory_setpoint)
FiniteOrNan = Annotated[float, Field(allow_inf_nan=True), AfterValidator(_not_inf)]
Vec3OrNan = Annotated[list[FiniteOrNan], Field(min_length=3, max_length=3)]


class _Strict(BaseModel):
    """Frozen, no unknown keys."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)


class CustomRotor(_Strict):
    x: Finite
    y: Finite
    spin: Literal["ccw", "cw"]


class RotorConfig(_Strict):
    layout: Literal["x", "plus", "plus_doc002", "custom"]
    arm_length: PositiveFloat | None = None
    thrust_coefficient: PositiveFloat
    torque_coefficient: PositiveFloat
    gyro_inertia: NonNegFloat = 0.0
    idle_speed: NonNegFloat = 100.0
    thrust_to_weight: Annotated[float, Field(gt=1.0, le=20.0)] = 2.0
    custom: Annotated[list[CustomRotor], Field(min_length=4)] | None = None

    @model_validator(mode="after")
    def _layout_needs(self) -> "RotorConfig":
        if self.layout == "custom":
            if self.custom is None:
                raise ValueError("layout 'custom' needs a 'custom' list of {x, y, spin} rotors")
        elif self.arm_length is None:
            raise ValueError(f"layout '{self.layout}' needs 'arm_length' (m, > 0)")
        return self

    @property
    def preset(self) -> LayoutPreset | None:
        return None if self.layout == "custom" else LayoutPreset(self.layout)


class BatteryConfig(_Strict):
    cells: Annotated[int, Field(ge=1, le=14)] = 4
    capacity_mah: PositiveFloat = 5000.0
    resistance_ohm: NonNegFloat = 0.02


class VehicleConfig(_Strict):
    name: str = "vehicle"
    mass: PositiveFloat
    gravity: PositiveFloat = 9.8
    inertia: Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]
    rotors: RotorConfig
    battery: BatteryConfig = BatteryConfig()
    # aerodynamic drag F = -c |v_air| v_air (N, v_air = velocity relative to the air, m/s),
    # applied when the scenario has a [wind] section; 0.03 ~ 0.5 rho Cd A of a 1.4 kg quad
    drag_coefficient: NonNegFloat = 0.03


class InitialConfig(_Strict):
    position: Vec3 = [0.0, 0.0, 0.0]
    velocity: Vec3 = [0.0, 0.0, 0.0]
    euler: Vec3 = [0.0, 0.0, 0.0]
    body_rates: Vec3 = [0.0, 0.0, 0.0]
    armed: bool = False   # closed loop: start armed, holding (in the air) the initial position


class InputConfig(_Strict):
    rotor_speeds: Annotated[list[NonNegFloat], Field(min_length=1)]


class RunConfig(_Strict):
    duration: PositiveFloat
    dt: PositiveFloat = 0.001
    integrator: Literal["document", "rk4"] = "rk4"
    ground: bool = False
    control_rate: PositiveFloat = 250.0

    @model_validator(mode="after")
    def _dt_divides(self) -> "RunConfig":
        n = self.duration / self.dt
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise ValueError(f"dt = {self.dt} s must divide duration = {self.duration} s")
        ratio = (1.0 / self.dt) / self.control_rate
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"control_rate = {self.control_rate} Hz must divide the physics rate 1/dt = "
                f"{1.0 / self.dt:g} Hz")
        return self


class HomeConfig(_Strict):
    latitude: Annotated[float, Field(ge=-90.0, le=90.0)] = 47.397742
    longitude: Annotated[float, Field(ge=-180.0, le=180.0)] = 8.545594
    altitude: Finite = 488.0


class SensorNoiseConfig(_Strict):
    noise: bool = False
    gyro_noise: NonNegFloat = 0.003        # rad/s (1 sigma)
    gyro_bias: NonNegFloat = 0.0           # rad/s (1 sigma of the constant bias)
    accel_noise: NonNegFloat = 0.05        # m/s^2
    baro_noise: NonNegFloat = 0.1          # m
    mag_noise: NonNegFloat = 0.002         # gauss
    gps_noise: NonNegFloat = 0.3           # m horizontal
    position_noise: NonNegFloat = 0.02     # m, estimate
    velocity_noise: NonNegFloat = 0.02     # m/s, estimate
    attitude_noise: NonNegFloat = 0.002    # rad, estimate


class DisturbanceConfig(_Strict):
    """The model's external force r and moment n (docs/model.md), in FRD, over [start, end) s."""

    start: NonNegFloat = 0.0
    end: PositiveFloat = 1e12
    force: Vec3 = [0.0, 0.0, 0.0]
    moment: Vec3 = [0.0, 0.0, 0.0]
    frame: Literal["body", "world"] = "body"


class GustConfig(_Strict):
    """A discrete gust (1 - cos profile, MIL-F-8785C): peaks at `velocity` halfway through."""

    start: NonNegFloat
    duration: PositiveFloat
    velocity: Vec3                 # m/s NED, added to the mean wind at the peak


class WindConfig(_Strict):
    """Wind moving the air at `mean` (NED, m/s: [3, 0, 0] blows towards north), plus
    turbulence (Dryden-like: first-order filtered seeded noise per axis) and gusts."""

    mean: Vec3 = [0.0, 0.0, 0.0]
    turbulence: NonNegFloat = 0.0          # m/s, 1 sigma per axis
    turbulence_length: PositiveFloat = 50.0  # m; time constant = length / max(|mean|, 1 m/s)
    gusts: list[GustConfig] = []


FaultTarget = Literal["gyro", "accel", "mag", "baro", "gps", "battery", "motor"]
FaultKind = Literal["ok", "off", "stuck", "garbage", "wrong", "slow"]


class FaultConfig(_Strict):
    """One injected failure at sim time t (as MAV_CMD_INJECT_FAILURE, without SYS_FAILURE_EN)."""

    t: NonNegFloat
    kind: FaultKind
    target: FaultTarget
    instance: Annotated[int, Field(ge=0, le=255)] = 0   # motor number (file order), 0: all
    value: Finite | None = None   # motor: speed factor 0..1; battery: charge left 0..1;
    #                               sensors: the WRONG offset
    vehicle: Annotated[int, Field(ge=0, le=65534)] | None = None  # instance; None: every vehicle

    @model_validator(mode="after")
    def _supported(self) -> "FaultConfig":
        allowed = {"motor": ("ok", "off", "wrong", "slow"), "battery": ("ok", "off", "wrong")}
        kinds = allowed.get(self.target, ("ok", "off", "stuck", "garbage", "wrong"))
        if self.kind not in kinds:
            raise ValueError(f"kind '{self.kind}' is not supported for target "
                             f"'{self.target}'; allowed: {', '.join(kinds)}")
        if self.target in allowed and self.value is not None and not 0.0 <= self.value <= 1.0:
            raise ValueError(f"value for target '{self.target}' must be within 0..1")
        return self


SetpointKind = Literal[
    "arm", "disarm", "takeoff", "hold", "goto", "land", "mission",
    "position", "velocity", "acceleration", "attitude", "rates", "rotors",
]


class SetpointConfig(_Strict):
    t: NonNegFloat
    kind: SetpointKind
    vehicle: Annotated[int, Field(ge=0, le=65534)] | None = None  # instance; None: every vehicle
    position: Vec3OrNan | None = None     # m NED (nan: not controlled)
    velocity: Vec3OrNan | None = None     # m/s NED
    acceleration: Vec3OrNan | None = None  # m/s^2 NED
    euler: Vec3 | None = None             # rad (attitude)
    rates: Vec3 | None = None             # rad/s FRD
    thrust: Annotated[float, Field(ge=0.0, le=1.0)] | None = None  # collective, 0..1
    yaw: Finite | None = None             # rad
    yaw_rate: Finite | None = None        # rad/s
    altitude: PositiveFloat | None = None  # m above home (takeoff)
    speed: PositiveFloat | None = None    # m/s (goto)
    rotor_speeds: list[NonNegFloat] | None = None  # rad/s

    @model_validator(mode="after")
    def _values_for_kind(self) -> "SetpointConfig":
        need = {
            "position": ("position",), "velocity": ("velocity",),
            "acceleration": ("acceleration",), "attitude": ("euler", "thrust"),
            "rates": ("rates", "thrust"), "rotors": ("rotor_speeds",), "goto": ("position",),
        }.get(self.kind, ())
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"kind '{self.kind}' needs {', '.join(repr(m) for m in missing)}")
        return self


def _param_value(value: object) -> int | float:
    """A parameter's value: a finite number (an integer within +-2**53, exactly), not a bool."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"must be a number (got {type(value).__name__})")
    if isinstance(value, int) and abs(value) > 2**53:
        raise ValueError("must be a number within +-2**53 (got an integer of "
                         f"{len(str(abs(value)))} digits)")
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"must be a finite number (got {value!r})")
    return value


ParamValue = Annotated[Union[int, float], BeforeValidator(_param_value)]
MAX_INSTANCE = 65534     # vehicle id = instance + 1 fits 16 bits (the Zenoh state layout)


class VehicleEntryConfig(_Strict):
    """One vehicle of a swarm scenario ([[vehicles]])."""

    vehicle: str | None = None   # vehicle file (default: the scenario's `vehicle`)
    position: Vec3 | None = None  # m NED start (default: the next free spot of a 3 m grid)
    yaw: Finite = 0.0            # rad, start heading
    # PX4 instance (default: the list index)
    instance: Annotated[int, Field(ge=0, le=MAX_INSTANCE)] | None = None


class ScenarioConfig(_Strict):
    vehicle: str | None = None   # needed unless every [[vehicles]] entry names its own
    seed: Annotated[int, Field(ge=0, le=2**64 - 1)] = 0
    initial: InitialConfig = InitialConfig()
    input: InputConfig | None = None
    run: RunConfig
    home: HomeConfig = HomeConfig()
    sensors: SensorNoiseConfig = SensorNoiseConfig()
    params: dict[str, ParamValue] = {}
    disturbances: list[DisturbanceConfig] = []
    setpoints: list[SetpointConfig] = []
    vehicles: list[VehicleEntryConfig] = []
    faults: list[FaultConfig] = []
    wind: WindConfig | None = None
    # a QGroundControl .plan file (path relative to the scenario file) loaded into every
    # vehicle before the first step; a [[setpoints]] entry of kind "mission" starts it
    mission: Annotated[str, Field(min_length=1, max_length=4096)] | None = None

    @model_validator(mode="after")
    def _one_input(self) -> "ScenarioConfig":
        # `sitl simulate` also needs one of them; `sitl run` flies what the links command
        if self.input is not None and self.setpoints:
            raise ValueError("has both [input] and [[setpoints]]; use one of them")
        if self.input is not None and self.vehicles:
            raise ValueError("open-loop [input] drives one vehicle; drop [[vehicles]]")
        if self.vehicle is None and (not self.vehicles or
                                     any(v.vehicle is None for v in self.vehicles)):
            raise ValueError("needs `vehicle` (a vehicle file), or one in every [[vehicles]] "
                             "entry")
        instances = [v.instance if v.instance is not None else k
                     for k, v in enumerate(self.vehicles)]
        if len(set(instances)) != len(instances):
            raise ValueError(f"[[vehicles]] instance numbers must be unique, got {instances}")
        return self
