"""`sitl run --processes P`: one swarm shared out over P worker processes under one clock.

The parent runs the world coordinator (sitl.world.coordinator) on a loopback endpoint and
starts P `sitl run` workers, each flying a contiguous shard of the fleet with the instances,
system ids, ports and start positions one process would give those vehicles.  Free run is the
world's lockstep (a step when every worker is done); a speed factor paces the world clock.
The parent prints the workers' ready lines in vehicle order, passes on what they print later,
and prints one stop line.  A worker that dies is told (stderr, a world event, a STATUSTEXT on
every other vehicle) and the others fly on; SIGINT/SIGTERM stop the workers, then the clock.
The clock (free run, real time x speed factor, lockstep) is this process's, served on
--control-port as one process serves it; each world step waits for every worker.  A truth
log is written by each worker into its own part and merged as it grows, row for row as one
process writes it (sitl.app.truth_merge).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

STOP_TIMEOUT_S = 10.0
FREE_RUN_SYNC_PERIODS = 25
POLL_S = 0.1
# what a worker prints that one process would not (its world membership)
_WORKER_LINES = ("sitl: worker ",)
_STOPPED = "sitl: stopped at "


def split(n: int, p: int) -> list[tuple[int, int]]:
    """Fleet indices a..b-1 of each of p shards of n vehicles, as even as they come."""
    bounds = [k * n // p for k in range(p + 1)]
    return list(zip(bounds[:-1], bounds[1:]))


@dataclass
class Worker:
    """One worker process and what it printed."""

    shard: tuple[int, int]
    worker_id: str
    proc: subprocess.Popen
    ready_lines: list[str] = field(default_factory=list)
    ready: threading.Event = field(default_factory=threading.Event)
    stopped_line: str | None = None
    lost: bool = False            # exited on its own, not at our request

    def vehicles(self, first_instance: int) -> str:
        """Its vehicle ids, e.g. "1..50" (system id = instance + 1)."""
        return f"{first_instance + self.shard[0] + 1}..{first_instance + self.shard[1]}"


def _refuse(args: argparse.Namespace) -> None:
    """Options a sharded run cannot take: one clear line each."""
    from sitl.app.run_cmd import RunError

    if args.connect:
        raise RunError("--processes runs its own world; drop --connect (or --processes)")


def _fleet_size(args: argparse.Namespace, scenario) -> int:
    if scenario is not None and scenario.config.vehicles:
        return len(scenario.config.vehicles)
    return args.count or 1


def _free_endpoint() -> str:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return f"tcp/127.0.0.1:{port}"


def _worker_argv(args: argparse.Namespace, shard: tuple[int, int], worker_id: str,
                 endpoint: str, truth: str | None) -> list[str]:
    """The user's own arguments, then what makes this process one worker (the later
    occurrence of an option wins)."""
    argv = [sys.executable, "-m", "sitl", *args.argv, "--processes", "1",
            "--shard", f"{shard[0]}:{shard[1]}", "--worker-id", worker_id,
            "--connect", endpoint, "--world", args.world]
    if truth is not None:
        argv += ["--truth-log", truth]
    return argv


def _truth_part(path: str, k: int) -> str:
    return f"{path}.worker{k}"


class ShardedRun:
    """The parent of a sharded `sitl run`: the world clock and its worker processes."""

    def __init__(self, args: argparse.Namespace, n: int, control_dt_us: int,
                 physics_dt_us: int) -> None:
        from sitl.engine.clock import ClockKind
        from sitl.engine.clock_control import ClockControl
        from sitl.world import DEFAULT_SYNC_PERIODS
        from sitl.world.coordinator import Coordinator

        self.args = args
        self.endpoint = args.zenoh or _free_endpoint()
        self.stop_event = threading.Event()
        self.stop_asked = False       # by a signal handler: no lock taken there (see _run)
        self._print_lock = threading.Lock()
        self._live = False            # world events are printed once every worker is ready
        kind = ClockKind.LOCKSTEP if args.lockstep else \
            ClockKind.FREE_RUN if args.free_run else ClockKind.REAL_TIME
        self.clock = ClockControl(kind, args.speed_factor, physics_dt_us)
        # with the control channel, a world step per control period (the channel's step and
        # run_until end on a step boundary); in free run 25 (the clock round trip, ~1-2 ms,
        # costs a 4-vehicle run a third of its speed at 5); paced, the default 5 (bursts of
        # 20 ms of telemetry, as often as the default state stream)
        sync = 1 if args.control_port is not None else \
            FREE_RUN_SYNC_PERIODS if args.free_run else DEFAULT_SYNC_PERIODS
        self.coord = Coordinator(args.world, [self.endpoint], control_dt_us=control_dt_us,
                                 sync_periods=sync, connect=args.zenoh_connect,
                                 say=self._world_says, wait_for=args.processes,
                                 clock=self.clock)
        self.server = None
        self.truth = None
        self.shards = split(n, args.processes)
        self.workers: list[Worker] = []
        self._threads: list[threading.Thread] = []

    # ---------------------------------------------------------------------------- output
    def say(self, text: str, err: bool = False) -> None:
        with self._print_lock:
            print(text, file=sys.stderr if err else sys.stdout, flush=True)

    def _world_says(self, text: str) -> None:
        """World events after start-up, but not its membership: a worker that ends is told
        by watch() (the world tells the other workers' vehicles)."""
        if self._live and not self.stopping() and \
                not any(word in text for word in (" joined (", " left (")):
            self.say(text)

    def _pump(self, w: Worker) -> None:
        """A worker's stdout: ready lines kept until it is ready, then passed on."""
        from sitl.app.run_cmd import SHARD_READY

        for line in w.proc.stdout:
            line = line.rstrip("\n")
            if not w.ready.is_set():
                if line == SHARD_READY:
                    w.ready.set()
                elif not line.startswith(_WORKER_LINES):
                    w.ready_lines.append(line)
            elif line.startswith(_STOPPED):
                w.stopped_line = line
            else:
                self.say(line)
        w.ready.set()   # (it ended before it was ready: the waiter sees it exit)

    # --------------------------------------------------------------------------- running
    def start(self) -> None:
        """The control channel, the clock thread, the truth merger, then every worker with
        its vehicles set aside in the world."""
        args = self.args
        if args.control_port is not None:
            from sitl.links.control import ControlServer

            try:
                self.server = ControlServer(self.clock, args.bind, args.control_port)
            except OSError as exc:
                from sitl.app.run_cmd import RunError

                raise RunError(f"control port {args.control_port}: {exc}") from None
            self.server.start()
        if args.truth_log:
            from sitl.app.truth_merge import TruthMerger

            self.truth = TruthMerger(args.truth_log, [_truth_part(args.truth_log, k)
                                                      for k in range(len(self.shards))])
        clock = threading.Thread(target=self.coord.run, name="world clock", daemon=True)
        clock.start()
        self._threads.append(clock)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        for k, shard in enumerate(self.shards):
            wid = f"p{k}"
            self.coord.assign(wid, self.args.instance + shard[0], shard[1] - shard[0])
            truth = _truth_part(self.args.truth_log, k) if self.args.truth_log else None
            # a session of its own: a terminal's Ctrl-C reaches only us, and we stop the
            # workers in step (each one also ends if we die: run_cmd's parent watch)
            proc = subprocess.Popen(_worker_argv(self.args, shard, wid, self.endpoint, truth),
                                    stdout=subprocess.PIPE, text=True, env=env,
                                    start_new_session=True)
            w = Worker(shard, wid, proc)
            self.workers.append(w)
            pump = threading.Thread(target=self._pump, args=(w,), daemon=True)
            pump.start()
            self._threads.append(pump)

    def wait_ready(self) -> bool:
        """True once every worker printed its ready lines (False: one exited first)."""
        for w in self.workers:
            while not w.ready.wait(POLL_S):
                if self.stopping():
                    return False
            if not w.ready_lines and w.proc.poll() is not None:
                return False
        for w in self.workers:
            for line in w.ready_lines:
                self.say(line)
        if self.server is not None:
            host, port = self.server.local
            state = "paused until step/run_until" if self.args.lockstep else \
                "pause/resume/step/mode"
            self.say(f"sitl: control udp {host}:{port} (clock "
                     f"{self.clock.status()['mode']}, {state})")
        mode = "lockstep" if self.args.lockstep else "free run" if self.args.free_run else \
            f"real time x{self.args.speed_factor:g}"
        pids = ", ".join(f"{w.worker_id} pid {w.proc.pid} vehicles "
                         f"{w.vehicles(self.args.instance)}" for w in self.workers)
        self.say(f"sitl: {len(self.workers)} worker processes ({pids}); world "
                 f"{self.coord.world} on {self.endpoint} ({mode})")
        self._live = True
        return True

    def stopping(self) -> bool:
        return self.stop_asked or self.stop_event.is_set()

    def watch(self) -> None:
        """Until stopped or every worker ended: tell each worker that dies."""
        while not (self.stop_event.wait(POLL_S) or self.stop_asked):
            running = 0
            for w in self.workers:
                rc = w.proc.poll()
                if rc is None:
                    running += 1
                elif rc != 0 and not w.lost:
                    w.lost = True
                    if self.truth is not None:
                        self.truth.lost(self.workers.index(w))
                    self.say(f"sitl: error: worker {w.worker_id} (pid {w.proc.pid}, vehicles "
                             f"{w.vehicles(self.args.instance)}) exited with "
                             f"{_exit_text(rc)}; the other vehicles fly on", err=True)
            if running == 0:
                return

    def stop(self) -> int:
        """Stop every worker, then the clock; the exit code (1 when a worker was lost).  The
        clock is paused first, so every worker stops at the same world step (the truth log
        ends on one time, as one process's does)."""
        self.stop_event.set()
        if all(w.proc.poll() is None for w in self.workers):
            self.clock.pause()
        for w in self.workers:
            if w.proc.poll() is None:
                w.proc.send_signal(signal.SIGTERM)
        for w in self.workers:
            try:
                w.proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                w.proc.kill()
                w.proc.wait()
                w.lost = True
        self.coord.stop()
        for t in self._threads:
            t.join(timeout=STOP_TIMEOUT_S)
        self.coord.close()
        if self.server is not None:
            self.server.close()
        if self.truth is not None:
            self.truth.close()
        lines = [w.stopped_line for w in self.workers if w.stopped_line]
        if lines:
            self.say(min(lines, key=_stopped_time))
        lost = any(w.lost or w.proc.returncode != 0 for w in self.workers)
        return 1 if lost else 0


def _exit_text(rc: int) -> str:
    if rc < 0:
        try:
            return f"signal {signal.Signals(-rc).name}"
        except ValueError:
            return f"signal {-rc}"
    return f"status {rc}"


def _stopped_time(line: str) -> float:
    try:
        return float(line[len(_STOPPED):].split()[2])
    except (IndexError, ValueError):
        return float("inf")


def run_sharded(args: argparse.Namespace, check: Callable[[], tuple]) -> int:
    """`sitl run --processes P`: validate once here, then run the workers; the exit code."""
    from sitl.app.run_cmd import RunError

    _refuse(args)
    scenario, _, _ = check()   # every argument and file checked once, before any process
    n = _fleet_size(args, scenario)
    if args.processes > n:
        raise RunError(f"--processes {args.processes}: more processes than vehicles ({n}); "
                       f"use --count N with N >= {args.processes}")
    rate_hz = scenario.config.run.control_rate if scenario is not None else 250.0
    dt_s = scenario.config.run.dt if scenario is not None else 0.001
    try:
        run = ShardedRun(args, n, int(round(1e6 / rate_hz)), int(round(dt_s * 1e6)))
    except (ValueError, OSError) as exc:
        raise RunError(f"world clock on {args.zenoh or 'loopback'}: {exc}") from None

    def on_signal(*_: object) -> None:
        # no lock here: a handler runs on the main thread between two bytecodes, possibly
        # inside an earlier handler's Event.set(), and would wait for itself forever
        run.stop_asked = True

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    ready = False
    try:
        run.start()
        ready = run.wait_ready()
        if ready:
            run.watch()
    finally:
        code = run.stop()
    return code if ready or run.stop_asked else 2   # (a worker could not start: it said why)
