"""Zenoh world bus benchmarks (`make bench`):

- world_lockstep: a `sitl world` coordinator (in this process, embedded router) and 4 worker
  processes (`sitl run --world --connect --count 4`) on loopback; control periods (4 ms) of
  world time per wall second, measured over WALL_S once every worker is in; with one world
  step per control period, and with the default sync period (a step of 5 periods); and
  4 Zenoh-only workers (`--no-mavlink`) x 250 vehicles at the default sync period, as x real
  time.
- states_1000: 1000 headless vehicles (sitl.api.Sim) with the state publisher at 50 Hz in
  this process, stepped as fast as they go; a subscriber in another process counts the state
  messages it receives per wall second (and the publisher's offered rate).

    python tests/benchmarks/bench_zenoh.py [--json bench_zenoh.json]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))
from benchlib import Figures  # noqa: E402

from sitl.testing.ports import free_tcp_port  # noqa: E402

WALL_S = 5.0
WORKERS = 4
HEADLESS_N = 1000
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(ROOT)}

SUBSCRIBER = """
import sys, time, zenoh
from sitl.links.zenoh.session import open_session
s = open_session("peer", (), [sys.argv[1]])
n = [0]
sub = s.declare_subscriber("sitl/bench/vehicle/*/state", lambda x: n.__setitem__(0, n[0] + 1))
print("ready", flush=True)
sys.stdin.readline()           # start
t0, n0 = time.perf_counter(), n[0]
sys.stdin.readline()           # stop
print(n[0] - n0, time.perf_counter() - t0, flush=True)
"""


def world_lockstep(fig: Figures, sync_periods: int, per_worker: int = 4) -> None:
    from sitl.testing.ports import free_udp_port_blocks
    from sitl.world.coordinator import Coordinator

    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    coord = Coordinator("benchw", [ep], sync_periods=sync_periods, say=lambda _t: None)
    threading.Thread(target=coord.run, daemon=True).start()
    # a world of more vehicles than MAVLink has system ids: Zenoh-only workers
    links = ["--no-mavlink"]
    if WORKERS * per_worker <= 250:
        api, api_local, gcs_local, gcs = free_udp_port_blocks(4, WORKERS * per_worker + 1)
        links = ["--api-port-base", str(api), "--api-local-base", str(api_local),
                 "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local)]
    procs = []
    try:
        for _ in range(WORKERS):
            p = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--world", "benchw",
                                  "--connect", ep, "--count", str(per_worker), *links],
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                 env=ENV, cwd=ROOT)
            procs.append(p)
            while "worker " not in (line := p.stdout.readline()):
                if not line:
                    raise RuntimeError(f"a worker ended before joining (exit {p.wait()})")
        deadline = time.monotonic() + 30
        while len(coord.members) < WORKERS and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        s0, t0 = coord.steps, time.perf_counter()
        time.sleep(WALL_S)
        steps, wall = coord.steps - s0, time.perf_counter() - t0
        x = f"{steps / wall * coord.control_dt_us * 1e-6:.2f}x real time"
        if per_worker != 4:
            fig.add(f"zenoh world lockstep, {WORKERS} workers x {per_worker} vehicles (sync "
                    f"{sync_periods}, loopback): x real time",
                    steps / wall * coord.control_dt_us * 1e-6, "x", target=1.0)
        elif sync_periods == 1:   # (the figure's name from before sync periods existed)
            fig.add("zenoh world lockstep steps/s (4 workers x 4 vehicles, loopback)",
                    steps / wall, "steps/s", note=f"one step per control period, {x}")
        else:
            fig.add(f"zenoh world lockstep, a step of {sync_periods} control periods (the "
                    "default): control periods/s (4 workers x 4 vehicles, loopback)",
                    steps / wall, "periods/s", target=2500.0, note=x)
    finally:
        for p in procs:
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        coord.stop()
        coord.close()


def states_1000(fig: Figures) -> None:
    from sitl.api import Sim
    from sitl.links.zenoh.publisher import StatePublisher
    from sitl.links.zenoh.session import open_session

    sim = Sim(count=HEADLESS_N)
    sim.run_for(0.2)   # compile and warm up before timing
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    session = open_session("peer", [ep])
    pub = StatePublisher(session, "bench", sim.simulation, [k + 1 for k in range(HEADLESS_N)],
                         50.0, sim.engine.ports)
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, ep], stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
    try:
        assert sub.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        sub.stdin.write("start\n")
        sub.stdin.flush()
        sent0, t0 = pub.sent, time.perf_counter()
        s = sim.simulation
        while time.perf_counter() - t0 < WALL_S:
            sim.step(s.control_div)
            pub.on_step(s)
        offered = (pub.sent - sent0) * HEADLESS_N / (time.perf_counter() - t0)
        sub.stdin.write("stop\n")
        sub.stdin.flush()
        n, wall = sub.stdout.readline().split()
        fig.add("zenoh state messages/s delivered to one subscriber (1000 headless vehicles)",
                int(n) / float(wall), "msg/s", note=f"offered {offered:,.0f} msg/s")
    finally:
        sub.kill()
        pub.close()
        session.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default="bench_zenoh.json", help="write the figures here")
    args = parser.parse_args(argv)
    fig = Figures("zenoh")
    from sitl.world import DEFAULT_SYNC_PERIODS

    world_lockstep(fig, 1)
    world_lockstep(fig, DEFAULT_SYNC_PERIODS)
    world_lockstep(fig, DEFAULT_SYNC_PERIODS, per_worker=250)
    states_1000(fig)
    fig.write(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
