"""Wire a Simulation of one or many vehicles to their PX4-style MAVLink links (`sitl run`)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

from sitl.config.loader import Scenario
from sitl.config.schema import HomeConfig
from sitl.links.mavlink import forwarding, px4
from sitl.links.mavlink.boot import BootBeacon
from sitl.links.mavlink.endpoints import EndpointSpec, UdpEndpoint, open_endpoint
from sitl.links.mavlink.link import MavlinkLink
from sitl.links.mavlink.messages import LinkContext, LinkProfile
from sitl.links.sandbox import FileLimits, Sandbox
from sitl.links.tlog import TlogWriter
from sitl.output.logfile import LogAlarm
from sitl.output.log_dirs import vehicle_dir
from sitl.engine.build import (
    MAX_MAVLINK_SYSID, FleetMember, RunSettings, build_fleet, default_vehicle, fleet_members,
    warm_up_kernels,
)
from sitl.engine.clock import ClockKind
from sitl.engine.clock_control import ClockControl
from sitl.engine.loop import Engine, HookOrder
from sitl.app.runtime import Runtime

__all__ = ["LinkPorts", "RunOptions", "build_runtime", "default_vehicle"]


@dataclass(frozen=True)
class LinkPorts:
    """PX4's SITL port pattern for instance i: API 14580+i -> 14540+i, GCS 18570+i -> 14550
    (without PX4's cap at 14549: the bases are free to choose)."""

    api_remote_base: int = 14540
    api_local_base: int = 14580
    gcs_remote: int = 14550
    gcs_local_base: int = 18570
    host: str = "127.0.0.1"


@dataclass(frozen=True)
class RunOptions:
    instance: int = 0                 # the first vehicle's PX4 instance
    count: int | None = None          # vehicles (default: the scenario's list, or 1)
    speed_factor: float = 1.0
    free_run: bool = False
    lockstep: bool = False
    home: HomeConfig | None = None    # default: the scenario's, or PX4 SITL's
    ports: LinkPorts = LinkPorts()
    extra_links: tuple[EndpointSpec, ...] = ()   # per vehicle, port + instance offset
    log_dir: Path | None = None
    gcs_link: bool = True
    mavlink: bool = True              # False: no links at all (the vehicles are on Zenoh only)
    duration_s: float | None = None   # stop after this much simulated time
    signing_key: bytes | None = dataclasses.field(default=None, repr=False)  # MAVLink 2 signing
    log_from_boot: bool = False       # the first ULog starts at boot (PX4's SDLOG_MODE 1)
    tlog_wall_time: bool = False      # .tlog stamps: wall clock (default: epoch + sim time)
    ftp_root: Path | None = None      # MAVLink FTP's root (default: the vehicle's log folder)
    ftp_limits: FileLimits = FileLimits()
    shard: tuple[int, int] | None = None   # fly only members a..b-1 of the fleet


def _clock_kind(options: RunOptions) -> ClockKind:
    if options.lockstep:
        return ClockKind.LOCKSTEP
    return ClockKind.FREE_RUN if options.free_run else ClockKind.REAL_TIME


def _check_ports(options: RunOptions, top_instance: int) -> None:
    """Every vehicle's ports exist (base + instance <= 65535), or one clear error."""
    p = options.ports
    bases = [("--api-port-base", p.api_remote_base), ("--api-local-base", p.api_local_base)]
    if options.gcs_link:
        bases.append(("--gcs-local-base", p.gcs_local_base))
    bases += [(f"--link {spec.describe()}", spec.port) for spec in options.extra_links]
    for name, base in bases:
        if base + top_instance > 65535:
            raise ValueError(f"{name}: port {base} + instance {top_instance} = "
                             f"{base + top_instance}, beyond 65535; choose a lower port")


def _check_mavlink(options: RunOptions, members: list[FleetMember]) -> None:
    """Every vehicle has a MAVLink system id and its ports exist, or one clear error."""
    too_high = [m.instance for m in members if m.sysid > MAX_MAVLINK_SYSID]
    if too_high:
        raise ValueError(f"MAVLink system ids go up to {MAX_MAVLINK_SYSID}: instance "
                         f"{too_high[0]} would be system id {too_high[0] + 1}; fly at most "
                         f"{MAX_MAVLINK_SYSID} vehicles per MAVLink world (more: --no-mavlink "
                         "on the Zenoh bus, or sitl.api)")
    _check_ports(options, max(m.instance for m in members))


def build_runtime(options: RunOptions, scenario: Scenario | None = None,
                  beacon: BootBeacon | None = None) -> tuple[Runtime, list[str]]:
    """The simulation, its links (sockets bound, or taken over from the boot beacon) and the
    ready lines to print."""

    def udp(local: tuple[str, int], remote: tuple[str, int]) -> UdpEndpoint:
        return UdpEndpoint(local, [remote], beacon.take(local) if beacon else None)

    members = fleet_members(scenario, options.count, options.instance)
    if options.shard is not None:   # (checked by the sharded run that made us)
        members = members[options.shard[0]:options.shard[1]]
    if options.mavlink:
        _check_mavlink(options, members)
    settings = RunSettings.of(scenario, home=options.home, ground=True)
    warm_up_kernels(members[0].vehicle, settings)   # before "ready": no stall at the first tick
    sim = build_fleet(members, settings, scenario.config.params if scenario else None)
    engine = Engine.of(sim, scenario, [m.instance for m in members])
    wall_epoch_us = int(time.time() * 1e6)
    inbox = engine.inbox
    p = options.ports
    links: list[MavlinkLink] = []
    lines: list[str] = []
    tlogs: list[tuple[TlogWriter, int]] = []
    log_dir = options.log_dir
    stamp = None if options.tlog_wall_time else lambda: wall_epoch_us + sim.t_us
    roots = [vehicle_dir(log_dir, m.sysid) if log_dir else None for m in members]
    for k, member in enumerate(members):
        i, sysid = member.instance, member.sysid
        if not options.mavlink:
            n, e, d = member.initial.pos_ned_m
            lines.append(f"sitl: vehicle {sysid} ready (id {sysid}, instance {i}, start NED "
                         f"{n:g},{e:g},{d:g} m): no MAVLink links (Zenoh only)")
            continue
        lat0, lon0, alt0 = engine.ports[k].origin   # its local frame's geodetic origin
        ctx = LinkContext(sysid=sysid, motor_order=px4.px4_motor_order(sim.models[k].rotors),
                          wall_epoch_us=wall_epoch_us, home_alt_m=alt0, home_lat_deg=lat0,
                          home_lon_deg=lon0, log_root=roots[k],
                          files=Sandbox(options.ftp_root or roots[k], options.ftp_limits))
        tlog = TlogWriter(log_dir / f"vehicle{sysid}.tlog", stamp) if log_dir else None
        if tlog is not None:
            tlogs.append((tlog, k))
        api_remote = (p.host, p.api_remote_base + i)
        api = udp((p.host, p.api_local_base + i), api_remote)
        links.append(MavlinkLink(api, "api", k, sysid, LinkProfile.ONBOARD, ctx, inbox,
                                 engine.ports[k], tlog, signing_key=options.signing_key))
        desc = [f"API udp {api.local[0]}:{api.local[1]} -> {api_remote[0]}:{api_remote[1]} "
                f"(MAVSDK udpin://0.0.0.0:{api_remote[1]})"]
        if options.gcs_link:
            gcs_remote = (p.host, p.gcs_remote)
            gcs = udp((p.host, p.gcs_local_base + i), gcs_remote)
            links.append(MavlinkLink(gcs, "gcs", k, sysid, LinkProfile.NORMAL, ctx, inbox,
                                     engine.ports[k], tlog, signing_key=options.signing_key))
            desc.append(f"GCS udp {gcs.local[0]}:{gcs.local[1]} -> {gcs_remote[0]}:"
                        f"{gcs_remote[1]} (QGroundControl, pymavlink udpin:0.0.0.0:"
                        f"{gcs_remote[1]})")
        for spec in options.extra_links:
            spec_i = dataclasses.replace(spec, port=spec.port + i)
            ep = open_endpoint(spec_i)
            links.append(MavlinkLink(ep, spec_i.describe(), k, sysid, LinkProfile.NORMAL, ctx,
                                     inbox, engine.ports[k], tlog,
                                     signing_key=options.signing_key))
            desc.append(f"{spec_i.describe()} (local {ep.local[0]}:{ep.local[1]})")
        forwarding.join([link for link in links if link.vehicle == k])   # as PX4's -f
        if options.signing_key is not None:
            desc.append("MAVLink 2 signing on")
        n, e, d = member.initial.pos_ned_m
        lines.append(f"sitl: vehicle {sysid} ready (sysid {sysid}, component 1, instance {i}, "
                     f"start NED {n:g},{e:g},{d:g} m): " + "; ".join(desc))
    api_ports = {p.api_remote_base + m.instance for m in members}
    if options.mavlink and options.gcs_link and p.gcs_remote in api_ports:
        lines.append(f"sitl: warning: an API link sends to {p.gcs_remote}, the GCS port; choose "
                     "another --api-port-base or --gcs-port")
    clock = ClockControl(_clock_kind(options), options.speed_factor, sim.physics_dt_us)
    runtime = Runtime(engine, links, clock, instances=[m.instance for m in members],
                      end_us=None if options.duration_s is None
                      else int(round(options.duration_s * 1e6)))
    _attach_logs(runtime, options, [m.sysid for m in members], roots, tlogs, wall_epoch_us)
    return runtime, lines


def _attach_logs(runtime: Runtime, options: RunOptions, sysids: list[int],
                 roots: list[Path | None],
                 tlogs: list[tuple[TlogWriter, int]], wall_epoch_us: int) -> None:
    """A ULog per flight of each vehicle, and the alarm of tlogs that cannot be written."""
    sim, ports = runtime.sim, runtime.engine.ports
    if options.log_dir is not None:
        from sitl.output.ulog import SystemInfo, ULogRecorder   # (only with --log)

        recorder = ULogRecorder(sim, ports, roots,
                                [SystemInfo(s, px4.FLIGHT_SW_VERSION) for s in sysids],
                                [px4.px4_motor_order(model.rotors) for model in sim.models],
                                wall_epoch_us, options.log_from_boot)
        runtime.add_tick_hook(recorder, HookOrder.LOGS)
        runtime.logs.append(recorder)
    if tlogs:   # a tlog that cannot be written is told to the vehicle's clients once
        runtime.add_tick_hook(LogAlarm([(t.file, [k]) for t, k in tlogs], ports,
                                       runtime.heard), HookOrder.LOGS)

