"""Command line: argument parsing and wiring only."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sitl import __version__
from sitl.config import ConfigError


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    sim.add_argument("--speed-factor", type=_positive_float, metavar="X",
                     help="closed loop: run paced at X times real time instead of free run")
    return parser


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _cmd_simulate(args: argparse.Namespace) -> int:
    from sitl.config import load_scenario
    from sitl.output.csvlog import write_csv
    from sitl.physics.bodies import Integrator
    from sitl.sim.runner import simulate_scenario

    scenario = load_scenario(args.scenario)
    integrator = Integrator(args.integrator) if args.integrator else None
    pacer = None
    if args.speed_factor is not None:
        from sitl.sim.clock import ClockKind, Pacer

        pacer = Pacer(ClockKind.REAL_TIME, args.speed_factor)
    columns, rows, events = simulate_scenario(scenario, integrator, pacer)
    for t_s, text in events:
        print(f"[{t_s:8.3f} s] {text}")
    if args.out:
        write_csv(args.out, columns, rows)
        print(f"wrote {len(rows)} rows to {args.out}")
    if args.plot:
        from sitl.output.plot import plot_columns

        plot_columns(args.plot, columns, rows, title=scenario.path.name)
        print(f"wrote plot to {args.plot}")
    if not args.out:
        final = rows[-1]
        print(f"{scenario.path.name}: final state after {final[0]:g} s "
              f"({scenario.vehicle.name}, {integrator.value if integrator else scenario.config.run.integrator})")
        for name, value in zip(columns[:13], final):
            print(f"  {name:>8} = {value: .9f}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sitl`` console script; returns the exit code."""
    args = _build_parser().parse_args(argv)
    try:
        if args.command == "simulate":
            return _cmd_simulate(args)
    except ConfigError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
