"""`sitl simulate`, `sitl plot`, `sitl params`, `sitl check-config`: the commands without a
network, and the checks of the files they are given."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


class UsageError(Exception):
    """A bad command-line value found after parsing: one line, exit 2."""


def output_file(path: str | None, flag: str) -> None:
    """Refuse, before any work, an output path that cannot be a file."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{flag} {path}: is a directory, expected a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: directory {parent} does not exist")


def input_file(path: str, what: str) -> None:
    p = Path(path)
    if not p.exists():
        raise UsageError(f"{path}: {what} not found")
    if not p.is_file():
        raise UsageError(f"{path}: is a directory, expected a {what}")


def cmd_simulate(args: argparse.Namespace) -> int:
    from sitl.config import load_scenario
    from sitl.engine.runner import simulate_scenario
    from sitl.output.csvlog import write_csv
    from sitl.output.progress import Progress
    from sitl.physics.bodies import Integrator

    output_file(args.out, "--out")
    output_file(args.plot, "--plot")
    if args.plot:   # before the run: a missing extra is told at once, not after the work
        from sitl.extras import require

        require("matplotlib", "plot", "--plot")
    scenario = load_scenario(args.scenario)
    integrator = Integrator(args.integrator) if args.integrator else None
    pacer = None
    if args.speed_factor is not None:
        from sitl.engine.clock import ClockKind, Pacer

        pacer = Pacer(ClockKind.REAL_TIME, args.speed_factor)
    columns, rows, events = simulate_scenario(scenario, integrator, pacer,
                                              Progress(scenario.path.name))
    for t_s, text in events:
        print(f"[{t_s:8.3f} s] {text}")
    if args.out:
        write_csv(args.out, columns, rows)
        print(f"wrote {len(rows)} rows to {args.out}")
    if args.plot:
        _plot_run(args, scenario.path.name, columns, rows)
    if not args.out:
        final = rows[-1]
        used = integrator.value if integrator else scenario.config.run.integrator
        print(f"{scenario.path.name}: final state after {final[0]:g} s "
              f"({scenario.vehicle.name}, {used})")
        for name, value in zip(columns[:13], final):
            print(f"  {name:>8} = {value: .9f}")
    return 0


def _plot_run(args: argparse.Namespace, title: str, columns, rows) -> None:
    """The picture is drawn from the same CSV a user would get."""
    import tempfile

    from sitl.output.csvlog import write_csv
    from sitl.output.flightlog import from_csv
    from sitl.output.plot import plot_flight

    csv_path = args.out
    if not csv_path:
        csv_path = str(Path(tempfile.mkdtemp()) / "run.csv")
        write_csv(csv_path, columns, rows)
    plot_flight(from_csv(csv_path), args.plot, title=title)
    print(f"wrote plot to {args.plot}")


def cmd_plot(args: argparse.Namespace) -> int:
    from sitl.autopilot.plan_file import read_plan
    from sitl.output.flightlog import load_flight, with_plan
    from sitl.output.plot import plot_flight

    input_file(args.log, "flight log (.tlog, .ulg or .csv)")
    output_file(args.out, "--out")
    plan = read_plan(args.plan) if args.plan else None   # a bad plan: one ConfigError line
    out = args.out or str(Path(args.log).with_suffix(".png"))
    try:
        data = load_flight(args.log)
        plot_flight(with_plan(data, plan) if plan is not None else data, out)
    except (OSError, ValueError) as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote plot to {out}")
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from sitl.autopilot.param_doc import parameter_reference

    sys.stdout.write(parameter_reference())
    return 0


def cmd_check_config(args: argparse.Namespace) -> int:
    from sitl.autopilot.plan_file import read_plan
    from sitl.config.loader import load_scenario, read_toml
    from sitl.config.report import describe

    lines = describe(args.file)
    if "mission" in read_toml(Path(args.file)):   # its plan file, checked as sitl run reads it
        scenario = load_scenario(args.file)
        assert scenario.config.mission is not None
        plan = read_plan(scenario.path.parent / scenario.config.mission)
        lines.append(f"plan {plan.path.name}: {len(plan.mission)} mission items, "
                     f"{len(plan.fence)} fence items, {len(plan.rally)} rally points")
    print("\n".join(lines))
    return 0
