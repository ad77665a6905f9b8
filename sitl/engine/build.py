"""Build a Simulation of one vehicle or a fleet from a validated scenario (or the defaults)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

from sitl.autopilot.parameters import ParamError, Parameters
from sitl.config.errors import ConfigError
from sitl.config.loader import Scenario, load_vehicle
from sitl.config.schema import HomeConfig, InitialConfig, SensorNoiseConfig, VehicleConfig
from sitl.physics.bodies import Integrator
from sitl.config.model import build_vehicle_model
from sitl.physics.model import VehicleModel
from sitl.engine.simulation import InitialState, Simulation

GRID_SPACING_M = 3.0   # spawn grid: rotor tips of neighbours stay metres apart
MAX_MAVLINK_SYSID = 250  # PX4's MAV_SYS_ID range; larger fleets fly headless (API, Zenoh)


@dataclass(frozen=True)
class FleetMember:
    """One vehicle of a fleet: its PX4 instance (system id instance+1), model and start."""

    instance: int
    vehicle: VehicleConfig
    initial: InitialState
    origin_ne_m: tuple[float, float] = (0.0, 0.0)   # its local frame = world shifted by this

    @property
    def sysid(self) -> int:
        return self.instance + 1


@dataclass(frozen=True)
class RunSettings:
    """Clock and environment shared by every vehicle of a Simulation."""

    physics_dt_us: int = 1000
    control_div: int = 4
    integrator: Integrator = Integrator.RK4
    noise: SensorNoiseConfig = SensorNoiseConfig()
    home: HomeConfig = HomeConfig()
    seed: int = 0
    ground: bool = True

    @classmethod
    def of(cls, scenario: Scenario | None, *, home: HomeConfig | None = None,
           ground: bool | None = None, integrator: Integrator | None = None) -> "RunSettings":
        if scenario is None:
            return cls(home=home or HomeConfig(), ground=True if ground is None else ground,
                       integrator=integrator or Integrator.RK4)
        check_params(scenario)   # before anything is built: a bad table applies nothing
        cfg = scenario.config
        return cls(physics_dt_us=int(round(cfg.run.dt * 1e6)),
                   control_div=int(round((1.0 / cfg.run.dt) / cfg.run.control_rate)),
                   integrator=integrator or Integrator(cfg.run.integrator), noise=cfg.sensors,
                   home=home or cfg.home, seed=cfg.seed,
                   ground=cfg.run.ground if ground is None else ground)


def check_params(scenario: Scenario) -> None:
    """Every [params] entry is a known parameter within its range, or one ConfigError naming
    the file and the key (the loader cannot know the autopilot's parameter table)."""
    try:
        Parameters(scenario.config.params)
    except ParamError as exc:
        name = next((n for n in scenario.config.params if str(exc).startswith(n)
                     or repr(n) in str(exc)), None)
        raise ConfigError(str(scenario.path), f"params.{name}" if name else "params",
                          str(exc).removeprefix(f"{name}: ")) from None


def default_vehicle() -> VehicleConfig:
    """The seed X vehicle shipped inside the package."""
    with resources.as_file(resources.files("sitl.presets").joinpath("seed_x.toml")) as path:
        return load_vehicle(path)


def grid_offset_ne_m(k: int, count: int, spacing_m: float = GRID_SPACING_M) -> tuple[float, float]:
    """North/east of the k-th of count vehicles on a square grid (vehicle 0 at the origin)."""
    cols = max(1, math.ceil(math.sqrt(count)))
    return spacing_m * (k // cols), spacing_m * (k % cols)


def _initial(ini: InitialConfig, north_m: float, east_m: float, down_m: float,
             yaw_rad: float) -> InitialState:
    euler = (ini.euler[0], ini.euler[1], yaw_rad)
    in_air = ini.armed and down_m < 0.0 and not math.isclose(down_m, 0.0)
    return InitialState((north_m, east_m, down_m), tuple(ini.velocity), euler,
                        tuple(ini.body_rates), armed_in_air=in_air)


def fleet_members(scenario: Scenario | None, count: int | None = None,
                  first_instance: int = 0) -> list[FleetMember]:
    """The vehicles to fly: the scenario's [[vehicles]], or count copies of its (or the default)
    vehicle spread on a grid around its initial position, instances first_instance.. ."""
    if scenario is not None and scenario.config.vehicles:
        entries = scenario.config.vehicles
        if count is not None and count != len(entries):
            raise ConfigError(str(scenario.path), "vehicles",
                              f"lists {len(entries)} vehicles but --count {count} was given; "
                              "drop --count or the [[vehicles]] list")
        ini = scenario.config.initial
        members = []
        for k, (entry, (vehicle, _)) in enumerate(zip(entries, scenario.fleet)):
            if entry.position is not None:
                n, e, d = entry.position
            else:
                dn, de = grid_offset_ne_m(k, len(entries))
                n, e, d = ini.position[0] + dn, ini.position[1] + de, ini.position[2]
            instance = entry.instance if entry.instance is not None else first_instance + k
            members.append(FleetMember(instance, vehicle, _initial(ini, n, e, d, entry.yaw),
                                       (n - ini.position[0], e - ini.position[1])))
        return members
    count = 1 if count is None else count
    if count < 1:
        raise ValueError("count must be >= 1")
    vehicle = scenario.vehicle if scenario is not None else default_vehicle()
    ini = scenario.config.initial if scenario is not None else InitialConfig()
    members = []
    for k in range(count):
        dn, de = grid_offset_ne_m(k, count)
        members.append(FleetMember(first_instance + k, vehicle,
                                   _initial(ini, ini.position[0] + dn, ini.position[1] + de,
                                            ini.position[2], ini.euler[2]), (dn, de)))
    return members


def build_fleet(members: list[FleetMember], settings: RunSettings,
                params: dict[str, float] | None = None) -> Simulation:
    """A Simulation of every member; each gets its own parameters with MAV_SYS_ID = sysid
    (where MAVLink can carry it: up to 250)."""
    models, all_params = [], []
    built: dict[int, VehicleModel] = {}   # one model per distinct vehicle file
    for m in members:
        p = Parameters(params or {})
        if m.sysid <= MAX_MAVLINK_SYSID:
            p.set("MAV_SYS_ID", m.sysid)
        all_params.append(p)
        if id(m.vehicle) not in built:
            built[id(m.vehicle)] = build_vehicle_model(m.vehicle)
        models.append(built[id(m.vehicle)])
    return Simulation(models, all_params, [m.initial for m in members],
                      integrator=settings.integrator, physics_dt_us=settings.physics_dt_us,
                      control_div=settings.control_div, ground=settings.ground,
                      noise=settings.noise, home=settings.home, seed=settings.seed,
                      origin_ne_m=[m.origin_ne_m for m in members])


def warm_up_kernels(vehicle: VehicleConfig, settings: RunSettings) -> None:
    """Compile (or load from numba's cache) every kernel one control period uses, on a
    throwaway one-vehicle simulation, so the real one's first tick does not stall: with a cold
    cache (the first run after installing) that is seconds."""
    sim = build_fleet([FleetMember(0, vehicle, InitialState())], settings)
    sim.step(sim.control_div)
    sim.snapshot(0)


def build_simulation(scenario: Scenario, integrator: Integrator | None = None) -> Simulation:
    """One vehicle flying the scenario's vehicle from its initial state (`sitl simulate`)."""
    members = fleet_members(scenario, 1)
    return build_fleet(members, RunSettings.of(scenario, integrator=integrator),
                       scenario.config.params)
