"""Command line: argument parsing and wiring only."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sitl import __version__
from sitl.config.errors import ConfigError
from sitl.app import zenoh_run as zenoh_cli


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: 'sitl run: error: ... (see sitl run --help)', exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sitl", description="PX4-compatible MAVLink software-in-the-loop quadcopter.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--version", action="version", version=f"sitl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser(
        "simulate", help="run a scenario without any network: open loop ([input]) or closed "
        "loop ([[setpoints]])", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    sim.add_argument("scenario", help="scenario TOML file")
    sim.add_argument("--out", metavar="FILE.csv", help="write one CSV row per physics step")
    sim.add_argument("--plot", metavar="FILE.png", help="draw the run into one PNG")
    sim.add_argument("--integrator", choices=("document", "rk4"),
                     help="override the scenario's [run] integrator")
    sim.add_argument("--speed-factor", type=_speed_factor, metavar="X",
                     help="closed loop: run paced at X times real time instead of free run")
    plot = sub.add_parser(
        "plot", help="draw a flight log (.tlog from sitl run --log, or a sitl simulate CSV)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    plot.add_argument("log", help="a .tlog or a .csv")
    plot.add_argument("--out", metavar="FILE.png", help="the picture (default: LOG with .png)")
    sub.add_parser("params", help="print the parameter reference (Markdown)",
                   formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    chk = sub.add_parser(
        "check-config", help="validate a vehicle or scenario file and print its resolved values",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    chk.add_argument("file", help="vehicle or scenario TOML file")
    run = sub.add_parser(
        "run", help="fly one vehicle or a swarm with PX4-style MAVLink links (MAVSDK, "
        "pymavlink, QGC)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    run.add_argument("--config", metavar="SCENARIO.toml",
                     help="scenario: vehicle, initial state, params, sensors (default: the seed "
                     "X vehicle on the ground at home)")
    run.add_argument("--instance", type=int, default=0, metavar="I",
                     help="PX4 instance of the first vehicle: system id I+1, ports 14580+I -> "
                     "14540+I, 18570+I -> 14550")
    run.add_argument("--count", type=_positive_int, metavar="N",
                     help="fly N vehicles (instances I..I+N-1, spread on a 3 m grid); default: "
                     "the scenario's [[vehicles]], or 1")
    run.add_argument("--speed-factor", type=_speed_factor, default=1.0, metavar="X",
                     help="run at X times real time")
    clock = run.add_mutually_exclusive_group()
    clock.add_argument("--free-run", action="store_true", help="run as fast as the CPU allows")
    clock.add_argument("--lockstep", action="store_true",
                       help="advance only when told over the control channel (step/run_until)")
    run.add_argument("--control-port", type=_port, metavar="PORT",
                     help="serve the clock control channel (JSON over UDP) on this port")
    run.add_argument("--duration", type=_positive_float, metavar="S",
                     help="stop after S seconds of simulated time")
    run.add_argument("--truth-log", metavar="FILE.csv",
                     help="write every vehicle's true state (exact, one row per vehicle)")
    run.add_argument("--truth-rate", type=_positive_float, metavar="HZ",
                     help="ground-truth rows per second (default: every physics step)")
    run.add_argument("--home", type=_home, metavar="LAT,LON,ALT_AMSL",
                     help="geodetic NED origin (default: the scenario's [home], else PX4 SITL's "
                     "47.397742,8.545594,488.0)")
    run.add_argument("--log", metavar="DIR", help="write a .tlog of every message in and out")
    run.add_argument("--link", action="append", default=[], metavar="URL",
                     help="add a link: udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT "
                     "(e.g. tcpin:127.0.0.1:5760 for MAVProxy's tcp:127.0.0.1:5760)")
    run.add_argument("--api-port-base", type=_port, default=14540, metavar="PORT",
                     help="the API link sends to PORT+I (MAVSDK listens there)")
    run.add_argument("--api-local-base", type=_port, default=14580, metavar="PORT",
                     help="the API link is bound to PORT+I")
    run.add_argument("--gcs-port", type=_port, default=14550, metavar="PORT",
                     help="the GCS link sends to PORT (QGroundControl, MAVProxy, pymavlink)")
    run.add_argument("--gcs-local-base", type=_port, default=18570, metavar="PORT",
                     help="the GCS link is bound to PORT+I")
    run.add_argument("--bind", default="127.0.0.1", metavar="HOST",
                     help="address of the default links (another interface only when named)")
    run.add_argument("--signing-key-file", metavar="FILE",
                     help="MAVLink 2 signing: 32 raw bytes or 64 hex characters; sign all "
                          "telemetry, act only on validly signed commands/setpoints/sets")
    zenoh_cli.add_run_arguments(run, _positive_float)
    zenoh_cli.add_world_parser(sub, _positive_float)
    return parser


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 < value < 65536:
        raise argparse.ArgumentTypeError(f"port must be 1..65535, got {value}")
    return value


def _home(text: str):
    from sitl.config.schema import HomeConfig

    parts = text.split(",")
    try:
        lat, lon, alt = (float(v) for v in parts)
        return HomeConfig(latitude=lat, longitude=lon, altitude=alt)
    except (ValueError, TypeError):
        raise argparse.ArgumentTypeError(
            f"--home needs LAT,LON,ALT_AMSL with -90<=LAT<=90, -180<=LON<=180, got {text!r}"
        ) from None


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


MIN_SPEED_FACTOR = 0.01   # slower would stall a stop request for seconds in one paced sleep


def _speed_factor(text: str) -> float:
    value = _positive_float(text)
    if value < MIN_SPEED_FACTOR:
        raise argparse.ArgumentTypeError(f"must be >= {MIN_SPEED_FACTOR:g}, got {text!r}")
    return value


class _UsageError(Exception):
    """A bad command-line value found after parsing: one line, exit 2."""


def _output_file(path: str | None, flag: str) -> None:
    """Refuse, before any work, an output path that cannot be a file."""
    if path is None:
        return
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise _UsageError(f"{flag} {path}: is a directory, expected a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise _UsageError(f"{flag} {path}: directory {parent} does not exist")


def _input_file(path: str, what: str) -> None:
    from pathlib import Path

    p = Path(path)
    if not p.exists():
        raise _UsageError(f"{path}: {what} not found")
    if not p.is_file():
        raise _UsageError(f"{path}: is a directory, expected a {what}")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from sitl.config import load_scenario
    from sitl.output.csvlog import write_csv
    from sitl.physics.bodies import Integrator
    from sitl.engine.runner import simulate_scenario

    _output_file(args.out, "--out")
    _output_file(args.plot, "--plot")
    scenario = load_scenario(args.scenario)
    integrator = Integrator(args.integrator) if args.integrator else None
    pacer = None
    if args.speed_factor is not None:
        from sitl.engine.clock import ClockKind, Pacer

        pacer = Pacer(ClockKind.REAL_TIME, args.speed_factor)
    from sitl.output.progress import Progress

    columns, rows, events = simulate_scenario(scenario, integrator, pacer,
                                              Progress(scenario.path.name))
    for t_s, text in events:
        print(f"[{t_s:8.3f} s] {text}")
    if args.out:
        write_csv(args.out, columns, rows)
        print(f"wrote {len(rows)} rows to {args.out}")
    if args.plot:
        import tempfile
        from pathlib import Path

        from sitl.output.flightlog import from_csv
        from sitl.output.plot import plot_flight

        csv_path = args.out
        if not csv_path:  # the picture is drawn from the same CSV a user would get
            csv_path = str(Path(tempfile.mkdtemp()) / "run.csv")
            write_csv(csv_path, columns, rows)
        plot_flight(from_csv(csv_path), args.plot, title=scenario.path.name)
        print(f"wrote plot to {args.plot}")
    if not args.out:
        final = rows[-1]
        print(f"{scenario.path.name}: final state after {final[0]:g} s "
              f"({scenario.vehicle.name}, {integrator.value if integrator else scenario.config.run.integrator})")
        for name, value in zip(columns[:13], final):
            print(f"  {name:>8} = {value: .9f}")
    return 0


def _boot_instances(args: argparse.Namespace) -> list[int]:
    """The instances `sitl run` will fly, guessed cheaply (stdlib only) for the boot beacon;
    [] when unsure (the real loader then reports any problem)."""
    if args.instance < 0 or args.connect:   # a world worker learns its instances later
        return []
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


def _boot_beacon(args: argparse.Namespace):
    from sitl.links.mavlink.boot import BootBeacon

    beacon = BootBeacon()
    for i in _boot_instances(args):
        if max(args.api_local_base, args.api_port_base, args.gcs_local_base) + i > 65535:
            break
        if i + 1 > 255:   # no such MAVLink system id: the loader says so properly
            break
        beacon.announce((args.bind, args.api_local_base + i), (args.bind, args.api_port_base + i),
                        i + 1)
        beacon.announce((args.bind, args.gcs_local_base + i), (args.bind, args.gcs_port), i + 1)
    return beacon


def _cmd_run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    beacon = _boot_beacon(args)   # first: a booting HEARTBEAT within ~0.1 s of launch
    try:
        return _run(args, parser, beacon)
    finally:
        beacon.close()


def _run(args: argparse.Namespace, parser: argparse.ArgumentParser, beacon) -> int:
    import signal
    from pathlib import Path

    from sitl.config import load_scenario
    from sitl.links.mavlink.endpoints import EndpointError, parse_endpoint
    from sitl.app.vehicles import LinkPorts, RunOptions, build_runtime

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
    if args.lockstep and args.control_port is None:
        parser.error("--lockstep needs --control-port (the simulation waits for step requests)")
    if args.truth_log and Path(args.truth_log).is_dir():
        parser.error(f"--truth-log {args.truth_log}: is a directory, expected a file name")
    signing_key = None
    if args.signing_key_file:
        from sitl.links.mavlink.signing import SigningKeyError, load_key

        try:
            signing_key = load_key(args.signing_key_file)
        except SigningKeyError as exc:
            print(f"sitl: error: {exc}", file=sys.stderr)
            return 2
    zen = None
    if zenoh_cli.wanted(args):
        try:
            zen = zenoh_cli.ZenohRun(args)   # a world worker gets its instances and clock here
        except ValueError as exc:
            print(f"sitl: error: {exc}", file=sys.stderr)
            return 2
    options = RunOptions(
        instance=args.instance, count=args.count, speed_factor=args.speed_factor,
        free_run=args.free_run, lockstep=args.lockstep, home=args.home, extra_links=links,
        log_dir=Path(args.log) if args.log else None, duration_s=args.duration,
        signing_key=signing_key,
        ports=LinkPorts(args.api_port_base, args.api_local_base, args.gcs_port,
                        args.gcs_local_base, args.bind))
    try:
        runtime, lines = build_runtime(options, scenario, beacon)
        beacon.close()   # release sockets the links did not take over
    except (EndpointError, ValueError) as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"sitl: error: cannot open a link: {exc} (is another sitl using these ports? "
              "see --instance, --api-port-base, --gcs-local-base)", file=sys.stderr)
        return 2
    closers = []
    if zen is not None:
        try:
            lines += zen.attach(runtime, args.zenoh_rate)
        except ValueError as exc:
            print(f"sitl: error: {exc}", file=sys.stderr)
            return 2
        closers.append(zen.close)
    if args.control_port is not None:
        from sitl.links.control import ControlServer

        try:
            server = ControlServer(runtime.clock, args.bind, args.control_port)
        except OSError as exc:
            runtime.close()
            print(f"sitl: error: control port {args.control_port}: {exc}", file=sys.stderr)
            return 2
        server.start(runtime.supervisor)
        runtime.channels.add(server.counters)
        closers.append(server.close)
        state = "paused until step/run_until" if args.lockstep else "pause/resume/step/mode"
        lines.append(f"sitl: control udp {server.local[0]}:{server.local[1]} "
                     f"(clock {runtime.clock.status()['mode']}, {state})")
    if args.truth_log:
        from sitl.output.truthlog import TruthLog

        sim = runtime.sim
        every = 1 if args.truth_rate is None else max(
            1, round(1e6 / args.truth_rate / sim.physics_dt_us))
        truth = TruthLog(args.truth_log, sim, [i + 1 for i in runtime.instances], every)
        runtime.add_step_hook(truth.record)
        closers.append(truth.close)
        from sitl.engine.loop import HookOrder
        from sitl.output.logfile import LogAlarm

        runtime.add_tick_hook(LogAlarm([(truth.file, range(sim.n))], runtime.engine.ports,
                                       runtime.heard), HookOrder.LOGS)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: runtime.stop())
    for line in lines:
        print(line, flush=True)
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


def _cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sitl.output.flightlog import load_flight
    from sitl.output.plot import plot_flight

    _input_file(args.log, "flight log (.tlog or .csv)")
    _output_file(args.out, "--out")
    out = args.out or str(Path(args.log).with_suffix(".png"))
    try:
        plot_flight(load_flight(args.log), out)
    except (OSError, ValueError) as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote plot to {out}")
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    from sitl.autopilot.param_doc import parameter_reference

    sys.stdout.write(parameter_reference())
    return 0


def _cmd_check_config(args: argparse.Namespace) -> int:
    from sitl.config.report import describe

    print("\n".join(describe(args.file)))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sitl`` console script; returns the exit code."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    commands = {"simulate": _cmd_simulate, "run": lambda a: _cmd_run(a, parser),
                "plot": _cmd_plot, "params": _cmd_params, "check-config": _cmd_check_config,
                "world": zenoh_cli.cmd_world}
    try:
        return commands[args.command](args)
    except ConfigError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        if args.command == "check-config":
            print("hint: the README's 'Scenario files' and 'Vehicle files' sections list every "
                  "key", file=sys.stderr)
        return 2
    except _UsageError as exc:
        print(f"sitl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:   # e.g. an output that cannot be written after all (full disk)
        what = "cannot write " if args.command in ("simulate", "plot") else ""
        name = exc.filename or ("the output" if what else "")
        print(f"sitl {args.command}: error: {what}{name}{': ' if name else ''}"
              f"{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
