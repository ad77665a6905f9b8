"""Sharded swarm benchmarks (`make bench`): `sitl run --count N [--processes P]` as a user runs
it, every vehicle's API and GCS links streaming at PX4 rates to a client in another process.

- free run: sim time / wall time from the moment every vehicle is ready (the worker-processes
  line; with one process, the last ready line) until the process exits at --duration, for
  N = 100 in one process and over two (the A/B of the same command), and N = 250 over two;
- real time with a ground station: N = 100 in one process and over two at 1x while one
  pymavlink connection on the GCS port (a process of its own) parses every message of all
  100: how fast sim time goes by the messages it parses (vehicle 1's time_boot_ms against
  its wall clock: does the simulation keep real time, and the ground station up?), and sim
  time / wall time from ready to exit at --duration (that includes the shutdown).

    python tests/benchmarks/bench_processes.py [--json bench_processes.json]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_swarm import DRAIN  # noqa: E402
from benchlib import Figures, compile_bytecode  # noqa: E402

TARGET_X = 4.0          # 100 and 250 vehicles with links, free run
REAL_TIME = 0.98


def _command(n: int, processes: int, ports: tuple[int, int, int, int], *extra: str) -> list[str]:
    api, api_local, gcs_local, gcs = ports
    return [sys.executable, "-m", "sitl", "run", "--count", str(n), "--processes",
            str(processes), "--api-port-base", str(api), "--api-local-base", str(api_local),
            "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local), *extra]


def _wait_ready(proc: subprocess.Popen, n: int, processes: int) -> None:
    ready = 0
    for line in proc.stdout:
        ready += " ready " in line
        if ("worker processes" in line) if processes > 1 else ready == n:
            return
    raise RuntimeError(f"sitl run ended before it was ready ({ready} ready lines)")


def _drain(ports: list[int]) -> subprocess.Popen:
    """A client draining ports (started and ready)."""
    drain = subprocess.Popen([sys.executable, "-c", DRAIN, "600", *map(str, ports)],
                             stdout=subprocess.PIPE, text=True)
    assert drain.stdout.readline().strip() == "ready"
    return drain


def _timed(n: int, processes: int, ports: tuple[int, int, int, int], duration_s: float,
           *clock: str) -> float:
    """Sim time / wall time of `sitl run ... --duration` from every vehicle ready to exit."""
    proc = subprocess.Popen(_command(n, processes, ports, *clock, "--duration", str(duration_s)),
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    _wait_ready(proc, n, processes)
    start = time.perf_counter()
    proc.stdout.read()
    proc.wait()
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"sitl run exited with {proc.returncode}")
    return duration_s / wall


def _timed_and_told(n: int, processes: int, ports: tuple[int, int, int, int],
                    duration_s: float, *clock: str) -> tuple[float, float]:
    """(what _timed measures, the lowest speed factor the run's stopped lines report)."""
    proc = subprocess.Popen(_command(n, processes, ports, *clock, "--duration", str(duration_s)),
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    _wait_ready(proc, n, processes)
    start = time.perf_counter()
    rest = proc.stdout.read()
    proc.wait()
    wall = time.perf_counter() - start
    told = [float(x) for x in re.findall(r"achieved ([0-9.]+)x real time", rest)]
    if proc.returncode != 0 or not told:
        raise RuntimeError(f"sitl run exited with {proc.returncode}: {rest[-300:]}")
    return duration_s / wall, min(told)


def free_run(n: int, processes: int, duration_s: float) -> float:
    """Free run, every API port and the GCS port drained."""
    from sitl.testing.ports import free_udp_port_blocks

    ports = free_udp_port_blocks(4, n)
    drain = _drain([*range(ports[0], ports[0] + n), ports[3]])
    try:
        return _timed(n, processes, ports, duration_s, "--free-run")
    finally:
        drain.kill()
        drain.wait()


# a ground station parsing every message it gets; SIGTERM: prints how many, and how fast sim
# time went by its messages (vehicle 1's time_boot_ms from 1 s on, against its own clock)
GCS = """
import signal, sys, time
from pymavlink import mavutil
conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{sys.argv[1]}")
n = [0]
seen = []   # (wall s, vehicle 1's time_boot_ms): the first from 1 s on, and the latest
def done(*_):
    pace = (seen[1][1] - seen[0][1]) * 1e-3 / (seen[1][0] - seen[0][0]) \
        if len(seen) == 2 and seen[1][0] > seen[0][0] else 0.0
    print(n[0], pace, flush=True)
    sys.exit(0)
signal.signal(signal.SIGTERM, done)
print("ready", flush=True)
end = time.time() + float(sys.argv[2])
while time.time() < end:
    m = conn.recv_msg()
    if m is None:
        time.sleep(0.0005)
        continue
    n[0] += 1
    stamp = getattr(m, "time_boot_ms", None)
    if stamp is not None and stamp >= 1000 and m.get_srcSystem() == 1:
        seen[min(len(seen), 1):] = [(time.monotonic(), stamp)]
done()
"""


def real_time_with_gcs(n: int, processes: int, duration_s: float = 10.0
                       ) -> tuple[float, float, float, float]:
    """(sim time / wall time at --speed-factor 1 from ready to exit, the speed factor the run
    reports, the same by the ground station's messages while it ran, messages/s the ground
    station parsed) with one pymavlink
    connection on the GCS port parsing every message of all n vehicles, in a process of its
    own (the API ports drained)."""
    from sitl.testing.ports import free_udp_port_blocks

    ports = free_udp_port_blocks(4, n)
    drain = _drain(list(range(ports[0], ports[0] + n)))
    gcs = subprocess.Popen([sys.executable, "-c", GCS, str(ports[3]), str(duration_s + 30)],
                           stdout=subprocess.PIPE, text=True)
    try:
        assert gcs.stdout.readline().strip() == "ready"
        ratio, told = _timed_and_told(n, processes, ports, duration_s, "--speed-factor", "1")
        gcs.terminate()
        parsed = gcs.stdout.read().split()   # (rate over the run's wall time, ready to exit)
        if len(parsed) < 2:
            raise RuntimeError(f"the ground station said {parsed}")
        return ratio, told, float(parsed[-1]), int(parsed[-2]) * ratio / duration_s
    finally:
        for p in (gcs, drain):
            p.kill()
            p.wait()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="bench_processes.json")
    args = ap.parse_args()
    compile_bytecode(ROOT)
    out = Figures("processes")
    one = free_run(100, 1, 6.0)
    out.add("sitl run --count 100, links streaming, free run, one process", one, "x real time")
    two = free_run(100, 2, 8.0)
    out.add("sitl run --count 100 --processes 2, links streaming, free run", two,
            "x real time", target=TARGET_X, note=f"{two / one:.2f} x one process")
    out.add("sitl run --count 250 --processes 2, links streaming, free run",
            free_run(250, 2, 3.0), "x real time", target=TARGET_X)
    for processes in (1, 2):
        ratio, told, pace, rate = real_time_with_gcs(100, processes)
        run = f"sitl run --count 100{' --processes 2' if processes > 1 else ''} at 1x"
        out.add(f"{run}, one pymavlink GCS parsing all 100: the run's own speed factor", told,
                "x real time", target=REAL_TIME, note=f"ready line to exit, shutdown "
                f"included: {ratio:.3f}x")
        out.add(f"{run}, the same: sim time by the messages the GCS parses", pace,
                "x real time", target=REAL_TIME, note=f"the GCS parsed {rate:.0f} messages/s")
    out.write(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
