"""Command line: the parser and the dispatch; each command lives in its own module
(`sitl.app.run_cmd`, `sitl.app.commands`, `sitl.app.zenoh_run`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sitl import DISTRIBUTION, __version__
from sitl.app import commands
from sitl.app import zenoh_run as zenoh_cli
from sitl.app.px4_env import HELP as PX4_ENV_HELP
from sitl.config.errors import ConfigError

MIN_SPEED_FACTOR = 0.01   # slower would stall a stop request for seconds in one paced sleep


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: 'sitl run: error: ... (see sitl run --help)', exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults, except where there is none to show."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False or action.default == []:
            return action.help
        return super()._get_help_string(action)


def _sub(sub, name: str, **kwargs) -> argparse.ArgumentParser:
    return sub.add_parser(name, formatter_class=_Formatter, **kwargs)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sitl", formatter_class=_Formatter,
                     description="PX4-compatible MAVLink software-in-the-loop quadcopter.")
    parser.add_argument("--version", action="version", version=f"{DISTRIBUTION} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = _sub(sub, "simulate", help="run a scenario without any network: open loop ([input]) "
               "or closed loop ([[setpoints]])")
    sim.add_argument("scenario", help="scenario TOML file")
    sim.add_argument("--out", metavar="FILE.csv", help="write one CSV row per physics step")
    sim.add_argument("--plot", metavar="FILE.png", help="draw the run into one PNG")
    sim.add_argument("--integrator", choices=("document", "rk4"),
                     help="override the scenario's [run] integrator")
    sim.add_argument("--speed-factor", type=_speed_factor, metavar="X",
                     help="closed loop: run paced at X times real time instead of free run")
    plot = _sub(sub, "plot", help="draw a flight log (.tlog or .ulg from sitl run --log, or a "
                "sitl simulate CSV)")
    plot.add_argument("log", help="a .tlog, a .ulg or a .csv")
    plot.add_argument("--out", metavar="FILE.png", help="the picture (default: LOG with .png)")
    plot.add_argument("--plan", metavar="FILE.plan", help="draw this .plan's waypoints")
    _sub(sub, "params", help="print the parameter reference (Markdown)")
    chk = _sub(sub, "check-config",
               help="validate a vehicle or scenario file and print its resolved values")
    chk.add_argument("file", help="vehicle or scenario TOML file")
    _add_run_parser(sub)
    zenoh_cli.add_world_parser(sub, _positive_float)
    return parser


def _add_run_parser(sub) -> None:
    run = _sub(sub, "run", help="fly one vehicle or a swarm with PX4-style MAVLink links "
               "(MAVSDK, pymavlink, QGC)", epilog=PX4_ENV_HELP)
    run.add_argument("--config", metavar="SCENARIO.toml",
                     help="scenario: vehicle, initial state, params, sensors (default: the seed "
                     "X vehicle on the ground at home)")
    run.add_argument("--instance", type=int, default=0, metavar="I",
                     help="PX4 instance of the first vehicle: system id I+1, ports 14580+I -> "
                     "14540+I, 18570+I -> 14550")
    run.add_argument("--count", type=_positive_int, metavar="N",
                     help="fly N vehicles (instances I..I+N-1, spread on a 3 m grid); default: "
                     "the scenario's [[vehicles]], or 1")
    run.add_argument("--processes", type=_positive_int, default=1, metavar="P",
                     help="share the vehicles out over P worker processes under one world "
                     "clock (both cores for a swarm; same ids, ports and ready lines)")
    # a worker of a sharded run: vehicles A..B-1 of the fleet, joining under a given id
    run.add_argument("--shard", type=_shard, help=argparse.SUPPRESS)
    run.add_argument("--worker-id", help=argparse.SUPPRESS)
    run.add_argument("--speed-factor", type=_speed_factor, metavar="X",
                     help="run at X times real time (default: $PX4_SIM_SPEED_FACTOR if set, "
                     "else 1.0)")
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
                     help="geodetic NED origin (default: $PX4_HOME_LAT/_LON/_ALT where set, "
                     "else the scenario's [home], else PX4 SITL's 47.397742,8.545594,488.0)")
    run.add_argument("-v", "--verbose", action="store_true",
                     help="print every STATUSTEXT (arming, modes, failsafes, ...) and the "
                     "mission's progress with its sim time, like PX4's console")
    run.add_argument("--mission", metavar="FILE.plan",
                     help="load a QGroundControl .plan (mission, geofence, rally points)")
    run.add_argument("--log", metavar="DIR", help="write a .tlog of every message in and out "
                     "and a ULog per flight (DIR/vehicleN/log/DATE/TIME.ulg)")
    run.add_argument("--log-from-boot", action="store_true",
                     help="start the first ULog at boot, not at arming (PX4's SDLOG_MODE 1)")
    run.add_argument("--tlog-wall-time", action="store_true",
                     help="stamp .tlog records with the wall clock (default: the run's start "
                     "plus sim time, the flight's own time axis)")
    run.add_argument("--ftp-root", metavar="DIR",
                     help="the directory MAVLink FTP serves (default: the vehicle's folder "
                     "of --log DIR, where its ULogs show as log/; else a temporary directory)")
    run.add_argument("--ftp-max-file-mb", type=_positive_float, default=64.0, metavar="MB",
                     help="largest file an FTP upload may write, in MiB")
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
    run.add_argument("--no-mavlink", action="store_true",
                     help="no MAVLink links: the vehicles are on the Zenoh bus only (needs "
                     "--zenoh, --zenoh-connect or --connect); any number of vehicles, ids "
                     "beyond MAVLink's 250")
    run.add_argument("--signing-key-file", metavar="FILE",
                     help="MAVLink 2 signing: 32 raw bytes or 64 hex characters; sign all "
                          "telemetry, act only on validly signed commands/setpoints/sets")
    zenoh_cli.add_run_arguments(run, _positive_float)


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


def _shard(text: str) -> tuple[int, int]:
    a, _, b = text.partition(":")
    if not (a.isdigit() and b.isdigit() and int(a) < int(b)):
        raise argparse.ArgumentTypeError(f"expected A:B with A < B, got {text!r}")
    return int(a), int(b)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _speed_factor(text: str) -> float:
    value = _positive_float(text)
    if value < MIN_SPEED_FACTOR:
        raise argparse.ArgumentTypeError(f"must be >= {MIN_SPEED_FACTOR:g}, got {text!r}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sitl`` console script; returns the exit code."""
    from sitl.app.run_cmd import cmd_run
    from sitl.extras import MissingExtra

    parser = _build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)   # (a sharded run passes it on)
    run = {"simulate": commands.cmd_simulate, "plot": commands.cmd_plot,
           "params": commands.cmd_params, "check-config": commands.cmd_check_config,
           "run": lambda a: cmd_run(a, parser, MIN_SPEED_FACTOR),
           "world": zenoh_cli.cmd_world}[args.command]
    try:
        return run(args)
    except ConfigError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        if args.command == "check-config":
            print("hint: docs/configuration.md lists every key of scenario and vehicle files",
                  file=sys.stderr)
        return 2
    except (commands.UsageError, MissingExtra) as exc:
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
