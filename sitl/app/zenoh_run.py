"""`sitl run --zenoh/--zenoh-connect/--world/--connect` and `sitl world`: arguments and wiring
(imports Zenoh only when used, so `sitl run` without it starts as fast as before)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


def add_run_arguments(run: argparse.ArgumentParser, positive_float: Callable) -> None:
    """The Zenoh options of `sitl run`."""
    g = run.add_argument_group("Zenoh world bus")
    g.add_argument("--zenoh", nargs="?", const=DEFAULT_LISTEN, metavar="ENDPOINT",
                   help="publish every vehicle on Zenoh; the session listens on ENDPOINT "
                   f"(bare --zenoh: {DEFAULT_LISTEN})")
    g.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                   help="publish on Zenoh through an existing router or peer (e.g. "
                   "tcp/10.0.0.1:7447)")
    g.add_argument("--world", default="default", metavar="NAME",
                   help="world name: keys are sitl/NAME/vehicle/<id>/...")
    g.add_argument("--zenoh-rate", type=positive_float, default=50.0, metavar="HZ",
                   help="state messages per second per vehicle (up to the physics rate)")
    g.add_argument("--connect", metavar="ENDPOINT",
                   help="join the world coordinator (`sitl world`) at ENDPOINT as a worker: "
                   "vehicle ids and the clock come from the world")
    g.add_argument("--zenoh-multicast", action="store_true",
                   help="also find peers by multicast scouting (off: only named endpoints)")


def add_world_parser(sub: Any, positive_float: Callable) -> None:
    """`sitl world`: the coordinator of a distributed world."""
    from sitl.world import DEFAULT_SYNC_PERIODS   # (a constant: nothing heavy imported)

    w = sub.add_parser("world", help="run a world coordinator (clock, membership, Zenoh "
                       "router) that `sitl run --world W --connect ...` workers join",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    w.add_argument("--name", default="default", help="world name")
    w.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help=f"router endpoint(s) (default {DEFAULT_LISTEN})")
    w.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="also connect to another router (e.g. a standalone zenohd)")
    w.add_argument("--speed-factor", type=positive_float, metavar="X",
                   help="real-time world paced at X times wall time (default: lockstep, "
                   "each step when every worker is done)")
    w.add_argument("--control-rate", type=positive_float, default=250.0, metavar="HZ",
                   help="the vehicles' control rate: control periods per simulated second")
    w.add_argument("--sync-periods", type=int, default=DEFAULT_SYNC_PERIODS, metavar="K",
                   help="control periods per world step: workers run K periods on their own "
                   "between two clock messages (5: the period of the default 50 Hz states)")
    w.add_argument("--duration", type=positive_float, metavar="S",
                   help="stop after S seconds of world time")


def cmd_world(args: argparse.Namespace) -> int:
    import signal

    from sitl.world.coordinator import Coordinator

    listen = args.listen or [DEFAULT_LISTEN]
    try:
        coord = Coordinator(args.name, listen, lockstep=args.speed_factor is None,
                            speed_factor=args.speed_factor or 1.0,
                            control_dt_us=int(round(1e6 / args.control_rate)),
                            sync_periods=args.sync_periods, connect=args.connect,
                            say=lambda text: print(text, flush=True))
    except ValueError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, coord.stop_from_signal)
    mode = "lockstep" if coord.lockstep else f"real time x{coord.speed_factor:g}"
    print(f"sitl: world {coord.world} ready: router on {', '.join(listen)} ({mode}, step "
          f"{coord.step_us} us = {coord.step_us // coord.control_dt_us} control periods)",
          flush=True)
    try:
        coord.run(args.duration)
    finally:
        coord.close()
    print(f"sitl: world {coord.world} stopped at t = {coord.t_us * 1e-6:.3f} s "
          f"({coord.steps} steps)", flush=True)
    return 0


def _shard_count(args: argparse.Namespace) -> int:
    """The vehicles this process flies: its shard of a sharded run, else --count."""
    shard = getattr(args, "shard", None)
    return shard[1] - shard[0] if shard else args.count or 1


def wanted(args: argparse.Namespace) -> bool:
    return bool(args.zenoh or args.zenoh_connect or args.connect)


class ZenohRun:
    """The Zenoh side of one `sitl run`: session, optional world membership, vehicle bus."""

    def __init__(self, args: argparse.Namespace) -> None:
        from sitl.links.zenoh.keys import check_world_name
        from sitl.links.zenoh.session import open_session

        self.world = check_world_name(args.world)
        self.joined = None
        self.instance: int | None = None   # a world worker's first instance, once joined
        self.lockstep = False
        if args.connect:   # a worker: a client of the coordinator's router, no listening
            self.session = open_session("client", (), [args.connect, *args.zenoh_connect],
                                        args.zenoh_multicast)
            from sitl.world.worker import join

            try:
                self.joined = join(self.session, self.world, _shard_count(args),
                                   worker=getattr(args, "worker_id", None))
            except ValueError:
                self.session.close()
                raise
            self.instance = self.joined.instance   # the world hands out our instances
            self.lockstep = True                   # and drives our clock
        else:
            listen = [args.zenoh] if args.zenoh else []
            self.session = open_session("peer", listen, args.zenoh_connect,
                                        args.zenoh_multicast)
        self.bus = None
        self.worker = None
        # a worker of a sharded run takes only the clock from the bus, unless the user asked
        # for the vehicles on Zenoh (publishing every state costs each worker ~10 %)
        self.publish = getattr(args, "shard", None) is None or bool(args.zenoh or
                                                                    args.zenoh_connect)

    def attach(self, runtime, rate_hz: float) -> list[str]:
        """Publish the runtime's vehicles; a worker also takes its clock from the world."""
        lines = self._publish(runtime, rate_hz) if self.publish else []
        if self.joined is not None:
            from sitl.world.worker import WorkerClock

            from sitl.engine.loop import HookOrder

            self.worker = WorkerClock(self.session, self.world, self.joined, runtime.clock,
                                      runtime.engine, say=runtime.announcer.say)
            runtime.add_tick_hook(self.worker.on_tick, HookOrder.WORLD)
            runtime.channels.add(self.worker.counters)
            lines.append(f"sitl: worker {self.joined.worker} of world {self.world} "
                         f"({self.joined.mode}, joined at t = {self.joined.t_us * 1e-6:.3f} s)")
        return lines

    def _publish(self, runtime, rate_hz: float) -> list[str]:
        from sitl.links.zenoh.bus import VehicleBus

        ids = [i + 1 for i in runtime.instances]
        self.bus = VehicleBus(self.session, self.world, runtime.engine, ids, rate_hz)
        self.bus.attach(publish_now=self.joined is None)
        runtime.channels.add(self.bus.counters)   # in the vehicles' channel report
        self.bus.inputs = runtime.channels.channels   # (and in `get .../info`, all of them)
        runtime.world = self.bus.world_view   # other vehicles' states, by id
        return [f"sitl: zenoh world {self.world}: vehicles {ids[0]}..{ids[-1]} on "
                f"sitl/{self.world}/vehicle/<id>/state at "
                f"{1e6 / (self.bus.states.every_steps * runtime.sim.physics_dt_us):g} Hz"]

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()
        if self.bus is not None:
            self.bus.close()
        self.session.close()
