"""Wire a Simulation to its PX4-style MAVLink links (what `sitl run` starts)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from queue import SimpleQueue

from sitl.autopilot.parameters import Parameters
from sitl.config.loader import Scenario, load_vehicle
from sitl.config.schema import HomeConfig, SensorNoiseConfig, VehicleConfig
from sitl.links.mavlink import px4
from sitl.links.mavlink.endpoints import EndpointSpec, UdpEndpoint, open_endpoint
from sitl.links.mavlink.link import MavlinkLink
from sitl.links.mavlink.messages import LinkContext, LinkProfile
from sitl.links.tlog import TlogWriter
from sitl.physics.bodies import Integrator
from sitl.physics.model import build_vehicle_model
from sitl.sim.clock import ClockKind, Pacer
from sitl.sim.commands import execute
from sitl.sim.runtime import Runtime
from sitl.sim.simulation import InitialState, Simulation


@dataclass(frozen=True)
class LinkPorts:
    """PX4's SITL port pattern for instance i: API 14580+i -> 14540+i, GCS 18570+i -> 14550."""

    api_remote_base: int = 14540
    api_local_base: int = 14580
    gcs_remote: int = 14550
    gcs_local_base: int = 18570
    host: str = "127.0.0.1"


@dataclass(frozen=True)
class RunOptions:
    instance: int = 0
    speed_factor: float = 1.0
    free_run: bool = False
    home: HomeConfig = HomeConfig()
    ports: LinkPorts = LinkPorts()
    extra_links: tuple[EndpointSpec, ...] = ()
    log_dir: Path | None = None
    gcs_link: bool = True


def default_vehicle() -> VehicleConfig:
    """The seed X vehicle shipped inside the package."""
    with resources.as_file(resources.files("sitl.presets").joinpath("seed_x.toml")) as path:
        return load_vehicle(path)


def build_runtime(options: RunOptions, scenario: Scenario | None = None) -> tuple[Runtime, list[str]]:
    """The simulation, its links (sockets bound) and the ready lines to print."""
    i = options.instance
    sysid = i + 1
    if scenario is not None:
        cfg = scenario.config
        vehicle = scenario.vehicle
        ini = cfg.initial
        initial = InitialState(ini.position, ini.velocity, ini.euler, ini.body_rates,
                               armed_in_air=ini.armed and ini.position[2] < 0)
        params = Parameters(cfg.params)
        dt_us = int(round(cfg.run.dt * 1e6))
        div = int(round((1.0 / cfg.run.dt) / cfg.run.control_rate))
        integrator, noise, seed = Integrator(cfg.run.integrator), cfg.sensors, cfg.seed
    else:
        vehicle, initial, params = default_vehicle(), InitialState(), Parameters()
        dt_us, div, integrator, noise, seed = 1000, 4, Integrator.RK4, SensorNoiseConfig(), 0
    params.set("MAV_SYS_ID", sysid)
    model = build_vehicle_model(vehicle)
    sim = Simulation([model], [params], [initial], integrator=integrator, physics_dt_us=dt_us,
                     control_div=div, ground=True, noise=noise, home=options.home, seed=seed)
    h = options.home
    ctx = LinkContext(sysid=sysid, motor_order=px4.px4_motor_order(model.rotors),
                      wall_epoch_us=int(time.time() * 1e6), home_alt_m=h.altitude,
                      home_lat_deg=h.latitude, home_lon_deg=h.longitude)
    inbox: SimpleQueue = SimpleQueue()
    tlog = TlogWriter(options.log_dir / f"vehicle{sysid}.tlog") if options.log_dir else None
    p = options.ports
    links: list[MavlinkLink] = []
    lines: list[str] = []
    api_remote = (p.host, p.api_remote_base + i)
    api = UdpEndpoint((p.host, p.api_local_base + i), [api_remote])
    links.append(MavlinkLink(api, "api", 0, sysid, LinkProfile.ONBOARD, ctx, inbox, execute, tlog))
    desc = [f"API udp {api.local[0]}:{api.local[1]} -> {api_remote[0]}:{api_remote[1]} "
            f"(MAVSDK udpin://0.0.0.0:{api_remote[1]})"]
    if options.gcs_link:
        gcs_remote = (p.host, p.gcs_remote)
        gcs = UdpEndpoint((p.host, p.gcs_local_base + i), [gcs_remote])
        links.append(MavlinkLink(gcs, "gcs", 0, sysid, LinkProfile.NORMAL, ctx, inbox, execute,
                                 tlog))
        desc.append(f"GCS udp {gcs.local[0]}:{gcs.local[1]} -> {gcs_remote[0]}:{gcs_remote[1]} "
                    f"(QGroundControl, pymavlink udpin:0.0.0.0:{gcs_remote[1]})")
    for spec in options.extra_links:
        ep = open_endpoint(spec)
        links.append(MavlinkLink(ep, spec.describe(), 0, sysid, LinkProfile.NORMAL, ctx, inbox,
                                 execute, tlog))
        desc.append(f"{spec.describe()} (local {ep.local[0]}:{ep.local[1]})")
    lines.append(f"sitl: vehicle {sysid} ready (sysid {sysid}, component 1): " + "; ".join(desc))
    pacer = Pacer(ClockKind.FREE_RUN if options.free_run else ClockKind.REAL_TIME,
                  options.speed_factor)
    return Runtime(sim, links, pacer, inbox), lines
