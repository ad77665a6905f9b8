"""`sitl run`: fly one vehicle or a swarm with PX4-style MAVLink links until stopped."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sitl.app import px4_env
from sitl.app import zenoh_run as zenoh_cli
from sitl.config.errors import ConfigError

if TYPE_CHECKING:
    from sitl.app.runtime import Runtime
    from sitl.links.mavlink.boot import BootBeacon

DEFAULT_SPEED_FACTOR = 1.0
SHARD_READY = "sitl: shard ready"


class RunError(Exception):
    """`sitl run` cannot start: one line on stderr, exit 2."""


def _boot_instances(args: argparse.Namespace) -> list[int]:
    """The instances `sitl run` will fly, guessed cheaply (stdlib only) for the boot beacon;
    [] when unsure (the real loader then reports any problem)."""
    if args.instance < 0 or (args.connect and args.shard is None):
        return []   # a world worker learns its instances later (a shard knows them)
    if args.shard is not None:
        a, b = args.shard
        return _fleet_instances(args)[a:b]
    return _fleet_instances(args)


def _fleet_instances(args: argparse.Namespace) -> list[int]:
    if args.config:
        import tomllib

        try:
            with open(args.config, "rb") as fh:
                vehicles = tomllib.load(fh).get("vehicles")
        except (OSError, ValueError):
            return []
        if vehicles:
            if not isinstance(vehicles, list) or args.count not in (None, len(vehicles)):
                return []
            out = [v.get("instance", args.instance + k) if isinstance(v, dict) else None
                   for k, v in enumerate(vehicles)]
            ok = all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i for i in out)
            return out if ok and len(set(out)) == len(out) else []
    return [args.instance + k for k in range(args.count or 1)]


def _boot_beacon(args: argparse.Namespace) -> "BootBeacon":
    from sitl.links.mavlink.boot import BootBeacon

    beacon = BootBeacon()
    for i in [] if args.no_mavlink else _boot_instances(args):
        if max(args.api_local_base, args.api_port_base, args.gcs_local_base) + i > 65535:
            break
        if i + 1 > 255:   # no such MAVLink system id: the loader says so properly
            break
        beacon.announce((args.bind, args.api_local_base + i), (args.bind, args.api_port_base + i),
                        i + 1)
        beacon.announce((args.bind, args.gcs_local_base + i), (args.bind, args.gcs_port), i + 1)
    return beacon


def cmd_run(args: argparse.Namespace, parser: argparse.ArgumentParser,
            min_speed_factor: float) -> int:
    """The `sitl run` command; returns the exit code."""
    try:
        _apply_px4_env(args, os.environ, min_speed_factor)
    except px4_env.EnvError as exc:
        parser.error(str(exc))
    if args.shard is not None:   # a worker: the sharded run serves the clock channel
        args.control_port, args.lockstep = None, False
        _end_with_parent()
    if args.processes > 1:
        from sitl.app import shards

        try:
            return shards.run_sharded(args, lambda: _check(args, parser))
        except RunError as exc:
            print(f"sitl: error: {exc}", file=sys.stderr)
            return 2
    beacon = _boot_beacon(args)   # first: a booting HEARTBEAT within ~0.1 s of launch
    try:
        return _run(args, parser, beacon)
    except RunError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    finally:
        beacon.close()


def _end_with_parent() -> None:
    """A worker of a sharded run gets SIGTERM when the run that started it dies (Linux)."""
    import signal

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM))   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):   # not Linux: the world's liveliness still tells
        return
    if os.getppid() == 1:   # the parent was already gone
        os.kill(os.getpid(), signal.SIGTERM)


def _apply_px4_env(args: argparse.Namespace, env: Any, min_speed_factor: float) -> None:
    """PX4's variables fill in what the options left unset (the home is merged later, once
    the scenario's own home is known)."""
    if args.speed_factor is None:
        from_env = px4_env.speed_factor_from_env(env, min_speed_factor)
        args.speed_factor = DEFAULT_SPEED_FACTOR if from_env is None else from_env
    args.px4_env = env


def _check(args: argparse.Namespace, parser: argparse.ArgumentParser):
    """Everything about the arguments that can be refused before anything is built:
    (scenario or None, extra link specs, signing key or None)."""
    from sitl.autopilot.plan_file import read_plan
    from sitl.config import load_scenario
    from sitl.links.mavlink.endpoints import EndpointError, parse_endpoint

    if args.instance < 0:
        parser.error("--instance must be >= 0")
    try:
        links = tuple(parse_endpoint(text) for text in args.link)
    except EndpointError as exc:
        parser.error(str(exc))
    scenario = load_scenario(args.config) if args.config else None
    if scenario is not None and scenario.config.input is not None:
        raise ConfigError(str(scenario.path), "input",
                          "sitl run flies the autopilot; open-loop [input] scenarios are for "
                          "sitl simulate")
    args.plan = read_plan(args.mission) if args.mission else None   # whole, before any link
    if args.no_mavlink:
        _check_no_mavlink(args, parser)
    if args.lockstep and args.control_port is None:
        parser.error("--lockstep needs --control-port (the simulation waits for step requests)")
    if args.truth_log and Path(args.truth_log).is_dir():
        parser.error(f"--truth-log {args.truth_log}: is a directory, expected a file name")
    if args.home is None:
        from sitl.config.schema import HomeConfig

        base = scenario.config.home if scenario is not None else HomeConfig()
        try:
            args.home = px4_env.home_from_env(args.px4_env, base)
        except px4_env.EnvError as exc:
            parser.error(str(exc))
    signing_key = None
    if args.signing_key_file:
        from sitl.links.mavlink.signing import SigningKeyError, load_key

        try:
            signing_key = load_key(args.signing_key_file)
        except SigningKeyError as exc:
            raise RunError(str(exc)) from None
    return scenario, links, signing_key


def _check_no_mavlink(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """--no-mavlink leaves the Zenoh bus as the vehicles' only way in and out."""
    if args.processes > 1 and not args.zenoh:
        parser.error("--no-mavlink with --processes needs --zenoh ENDPOINT (the bus the "
                     "vehicles are on): the workers' own bus is reachable by nobody")
    if not zenoh_cli.wanted(args):
        parser.error("--no-mavlink needs a Zenoh bus (--zenoh, --zenoh-connect, or --world "
                     "with --connect): without one nothing could reach the vehicles")
    for given, name in ((args.link, "--link"), (args.signing_key_file, "--signing-key-file")):
        if given:
            parser.error(f"--no-mavlink: {name} configures a MAVLink link; drop one of them")


def _build(args: argparse.Namespace, scenario, links, signing_key,
           beacon: "BootBeacon", zen) -> tuple["Runtime", list[str]]:
    from sitl.app.vehicles import LinkPorts, RunOptions, build_runtime
    from sitl.links.sandbox import FileLimits
    from sitl.links.mavlink.endpoints import EndpointError

    world_instance = zen is not None and zen.instance is not None and args.shard is None
    options = RunOptions(
        instance=zen.instance if world_instance else args.instance, shard=args.shard,
        count=args.count, speed_factor=args.speed_factor, free_run=args.free_run,
        lockstep=args.lockstep or (zen is not None and zen.lockstep), home=args.home,
        extra_links=links, mavlink=not args.no_mavlink,
        log_dir=Path(args.log) if args.log else None, duration_s=args.duration,
        log_from_boot=args.log_from_boot, tlog_wall_time=args.tlog_wall_time,
        signing_key=signing_key, ftp_root=Path(args.ftp_root) if args.ftp_root else None,
        ftp_limits=FileLimits(max_file_bytes=int(args.ftp_max_file_mb * 1024 * 1024)),
        ports=LinkPorts(args.api_port_base, args.api_local_base, args.gcs_port,
                        args.gcs_local_base, args.bind))
    try:
        runtime, lines = build_runtime(options, scenario, beacon)
        if args.plan is not None:   # --mission: in every vehicle before its first step
            runtime.engine.load_plan(args.plan)
        beacon.close()   # release sockets the links did not take over
    except (EndpointError, ValueError) as exc:
        raise RunError(str(exc)) from None
    except OSError as exc:
        raise RunError(f"cannot open a link: {exc} (is another sitl using these ports? see "
                       "--instance, --api-port-base, --gcs-local-base)") from None
    return runtime, lines


def _attach(args: argparse.Namespace, runtime: "Runtime", zen, lines: list[str],
            closers: list[Callable[[], None]]) -> None:
    """Zenoh, the control channel, the truth log and the console; each one's closer is
    appended to closers as soon as it exists."""
    from sitl.engine.loop import HookOrder

    if zen is not None:
        try:
            lines += zen.attach(runtime, args.zenoh_rate)
        except ValueError as exc:
            raise RunError(str(exc)) from None
    if args.control_port is not None:
        from sitl.links.control import ControlServer

        try:
            server = ControlServer(runtime.clock, args.bind, args.control_port)
        except OSError as exc:
            raise RunError(f"control port {args.control_port}: {exc}") from None
        server.start(runtime.supervisor)
        runtime.channels.add(server.counters)
        closers.append(server.close)
        state = "paused until step/run_until" if args.lockstep else "pause/resume/step/mode"
        lines.append(f"sitl: control udp {server.local[0]}:{server.local[1]} "
                     f"(clock {runtime.clock.status()['mode']}, {state})")
    if args.truth_log:
        from sitl.output.logfile import LogAlarm
        from sitl.output.truthlog import TruthLog

        sim = runtime.sim
        every = 1 if args.truth_rate is None else max(
            1, round(1e6 / args.truth_rate / sim.physics_dt_us))
        truth = TruthLog(args.truth_log, sim, [i + 1 for i in runtime.instances], every)
        runtime.add_step_hook(truth.record)
        closers.append(truth.close)
        runtime.add_tick_hook(LogAlarm([(truth.file, range(sim.n))], runtime.engine.ports,
                                       runtime.heard), HookOrder.LOGS)
    if args.verbose:
        from sitl.output.console import Console

        console = Console.of_ports(runtime.engine.ports, [i + 1 for i in runtime.instances])
        runtime.add_tick_hook(console.on_tick, HookOrder.CONSOLE)


def _run(args: argparse.Namespace, parser: argparse.ArgumentParser,
         beacon: "BootBeacon") -> int:
    import signal

    scenario, links, signing_key = _check(args, parser)
    zen = None
    if zenoh_cli.wanted(args):
        try:
            zen = zenoh_cli.ZenohRun(args)   # a world worker gets its instances and clock here
        except ValueError as exc:
            raise RunError(str(exc)) from None
    closers: list[Callable[[], None]] = [zen.close] if zen is not None else []
    try:
        runtime, lines = _build(args, scenario, links, signing_key, beacon, zen)
    except RunError:
        for close in closers:
            close()
        raise
    try:
        _attach(args, runtime, zen, lines, closers)
    except RunError:
        runtime.close()
        for close in closers:
            close()
        raise
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, runtime.stop_from_signal)
    for line in lines:
        print(line, flush=True)
    if args.shard is not None:
        print(SHARD_READY, flush=True)   # (the sharded run prints our lines in order)
    try:
        runtime.run()
    finally:
        runtime.close()
        for close in closers:
            close()
    st = runtime.clock.status()
    print(f"sitl: stopped at t = {st['t_us'] * 1e-6:.3f} s simulated ({st['physics_steps']} "
          f"physics steps), achieved {st['achieved_speed_factor']:.2f}x real time", flush=True)
    return 0
