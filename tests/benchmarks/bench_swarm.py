"""Swarm benchmarks (`make bench`), all in free run (sim time / wall time >= 0.98 means the
fleet can hold real time):

- links: N vehicles in one process (build_runtime), each with its API and GCS MAVLink links
  streaming at PX4 rates to a client in another process that drains every API port and the
  GCS port; N steps through LINK_NS (up to 250, every MAVLink system id) until the ratio
  drops below 0.98, then the gap between the last passing and the first failing N is
  bisected.  Reports the curve and the largest N.
- headless: N vehicles hovering (started armed in the air at 5 m, HOLD) through the Python API
  (sitl.api.Sim), 1 kHz physics / 250 Hz control, no MAVLink; same stepping, bisection, plus
  the ratio at N = 1000.
- memory: resident set size of a fresh process with 1 vehicle and with 1 + MEM_EXTRA vehicles
  (after building and warm-up stepping), headless and with links; the growth per extra vehicle.

    python tests/benchmarks/bench_swarm.py [--json bench_swarm.json] [--profile N]

--profile N: instead, run the links case with N vehicles under cProfile and print the top
functions by own time (the main thread: the simulation loop).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import Figures  # noqa: E402

REAL_TIME = 0.98
LINK_NS = (1, 10, 25, 50, 75, 100, 150, 200, 250)   # 250: every system id MAVLink allows
HEADLESS_NS = (10, 100, 250, 500, 1000, 2000)
WALL_S = 4.0            # per timed run
BISECT_WALL_S = 2.0
BISECT_STEPS = 3
MEM_EXTRA = 200
TARGET_LINKS_N = 100    # the project's target (docs/performance.md)
TARGET_LINKS_X = 4.0    # 100 vehicles with links in one process, free run
TARGET_HEADLESS_N = 2000  # on one core
TARGET_MB_PER_VEHICLE = 2.0

HOVER_TOML = """vehicle = "{vehicle}"
[initial]
position = [0.0, 0.0, -5.0]
armed = true
[run]
duration = 3600.0
dt = 0.001
control_rate = 250.0
"""

# Binds every port given, says "ready", then drains them all (non-blocking) until killed or
# argv[1] seconds have passed.
DRAIN = """
import select, socket, sys, time
socks = []
for port in map(int, sys.argv[2:]):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    s.bind(("127.0.0.1", port)); s.setblocking(False); socks.append(s)
print("ready", flush=True)
end = time.time() + float(sys.argv[1])
while time.time() < end:
    r, _, _ = select.select(socks, [], [], 0.5)
    for s in r:
        try:
            while True:
                s.recv(65535)
        except (BlockingIOError, InterruptedError):
            pass
"""


# ----------------------------------------------------------------------------- links swarm
def _links_runtime(n: int):
    from sitl.app.vehicles import LinkPorts, RunOptions, build_runtime
    from sitl.testing.ports import free_udp_port_blocks

    api, api_local, gcs_local, gcs = free_udp_port_blocks(4, n)
    runtime, _ = build_runtime(RunOptions(count=n, free_run=True,
                                          ports=LinkPorts(api, api_local, gcs, gcs_local)))
    return runtime, [*range(api, api + n), gcs]


def links_ratio(n: int, wall_s: float = WALL_S, profile: cProfile.Profile | None = None
                ) -> tuple[float, int]:
    """(sim time / wall time, messages sent per wall second) of n vehicles with links."""
    runtime, listen_ports = _links_runtime(n)
    drain = subprocess.Popen([sys.executable, "-c", DRAIN, str(wall_s + 30),
                              *map(str, listen_ports)], stdout=subprocess.PIPE, text=True)
    try:
        if drain.stdout.readline().strip() != "ready":
            raise RuntimeError("the draining client did not start")
        runtime.engine.run_until(100_000)   # compiles / loads the kernels before timing
        t0_us = runtime.sim.t_us
        tx0 = sum(link.stats["tx"] for link in runtime.links)
        timer = threading.Timer(wall_s, runtime.stop)
        start = time.perf_counter()
        timer.start()
        if profile is not None:
            profile.runcall(runtime.run)
        else:
            runtime.run()
        wall = time.perf_counter() - start
        sent = sum(link.stats["tx"] for link in runtime.links) - tx0
        return (runtime.sim.t_us - t0_us) * 1e-6 / wall, int(sent / wall)
    finally:
        runtime.close()
        drain.kill()
        drain.wait()


# -------------------------------------------------------------------------- headless swarm
def hover_scenario():
    from sitl.config.loader import load_scenario

    path = Path(tempfile.mkdtemp(prefix="sitl-bench-")) / "hover.toml"
    path.write_text(HOVER_TOML.format(vehicle=ROOT / "configs" / "vehicles" / "seed_x.toml"))
    return load_scenario(path)


def headless_fleet(n: int, scenario):
    """(Engine of n vehicles hovering armed at 5 m, note), through sitl.api.Sim."""
    from sitl.api import Sim

    return Sim(scenario, count=n).engine, ""


def headless_ratio(n: int, scenario, wall_s: float = WALL_S) -> tuple[float, str]:
    engine, note = headless_fleet(n, scenario)
    sim = engine.sim
    assert sim.physics_dt_us == 1000 and sim.control_div == 4   # 1 kHz / 250 Hz
    engine.run_until(sim.t_us + 100_000)
    t0_us = sim.t_us
    start = time.perf_counter()
    while time.perf_counter() - start < wall_s:
        engine.run_until(sim.t_us + 20_000)
    wall = time.perf_counter() - start
    from sitl.physics.state import POS

    down = sim.truth[:, POS][:, 2]
    if not (down < -4.0).all():
        raise RuntimeError(f"N={n}: vehicles left the hover (min altitude {-down.max():.2f} m)")
    return (sim.t_us - t0_us) * 1e-6 / wall, note


# ---------------------------------------------------------------------------- N search
def largest_real_time(measure: Callable[[int, float], float], ns: tuple[int, ...]
                      ) -> tuple[dict[int, float], int, int]:
    """Step through ns until the ratio drops below REAL_TIME, then bisect the gap between the
    last pass and the first miss.  A ratio within a factor 1.5 of REAL_TIME is the best of two
    runs (the machine's speed jumps).  (curve, largest stepped N, refined N)."""
    def best(n: int, wall_s: float) -> float:
        r = measure(n, wall_s)
        if REAL_TIME / 1.5 <= r < REAL_TIME * 1.5:
            r = max(r, measure(n, wall_s))
        return r

    curve: dict[int, float] = {}
    lo, hi = 0, None
    for n in ns:
        r = best(n, WALL_S)
        curve[n] = r
        print(f"  N={n}: {r:.3f} x real time", flush=True)
        if r < REAL_TIME:
            hi = n
            break
        lo = n
    stepped, refined = lo, lo
    if hi is not None and lo > 0:
        for _ in range(BISECT_STEPS):
            if hi - lo <= max(1, lo // 20):
                break
            mid = (lo + hi) // 2
            r = best(mid, BISECT_WALL_S)
            curve[mid] = r
            print(f"  N={mid}: {r:.3f} x real time (bisection)", flush=True)
            lo, hi = (mid, hi) if r >= REAL_TIME else (lo, mid)
        refined = lo
    return dict(sorted(curve.items())), stepped, refined


# ------------------------------------------------------------------------------- memory
def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _build_and_step(kind: str, n: int) -> object:
    """n vehicles of kind, built and stepped (links: also run for 0.3 s wall); kept alive."""
    if kind == "headless":
        engine, _ = headless_fleet(n, hover_scenario())
        engine.run_until(engine.sim.t_us + 200_000)
        return engine
    runtime, _ = _links_runtime(n)
    runtime.engine.run_until(100_000)
    threading.Timer(0.3, runtime.stop).start()
    runtime.run()
    runtime.close()
    return runtime


def rss_child(kind: str, n: int) -> None:
    """In a fresh process: a throwaway 1-vehicle fleet of kind first (imports, kernels, lazy
    caches), then n vehicles; print the RSS (MB) before and after the n vehicles."""
    import gc

    keep = [_build_and_step(kind, 1)]
    gc.collect()
    before = _rss_mb()
    keep.append(_build_and_step(kind, n))
    gc.collect()
    print(before, _rss_mb())


def rss(kind: str, n: int) -> tuple[float, float]:
    """(RSS before, after building n vehicles of kind) in a fresh process, MB."""
    out = subprocess.run([sys.executable, __file__, "--rss-child", kind, str(n)], check=True,
                         capture_output=True, text=True, cwd=ROOT).stdout
    before, after = map(float, out.split()[-2:])
    return before, after


# --------------------------------------------------------------------------------- main
def profile_links(n: int) -> None:
    prof = cProfile.Profile()
    r, msgs = links_ratio(n, WALL_S, prof)
    print(f"links, N={n}: {r:.3f} x real time under cProfile ({msgs} messages/s)")
    pstats.Stats(prof).sort_stats("tottime").print_stats(12)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="bench_swarm.json")
    ap.add_argument("--profile", type=int, metavar="N")
    ap.add_argument("--rss-child", nargs=2, metavar=("KIND", "N"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rss_child:
        rss_child(args.rss_child[0], int(args.rss_child[1]))
        return 0
    if args.profile:
        profile_links(args.profile)
        return 0

    out = Figures("swarm")
    notes: dict[int, str] = {}
    print("links (API + GCS per vehicle, streaming to a draining client), free run:")
    links_curve, links_step, links_n = largest_real_time(lambda n, w: links_ratio(n, w)[0],
                                                         LINK_NS)
    for n, r in links_curve.items():
        out.add(f"swarm with links, N={n}, free run", r, "x real time",
                target=TARGET_LINKS_X if n == 100 else None)
    out.add("swarm with links: largest N at >= 0.98 x real time", links_n, "vehicles",
            target=TARGET_LINKS_N, note=f"stepped {links_step}, bisected {links_n}")

    scenario = hover_scenario()

    def headless(n: int, wall_s: float) -> float:
        r, note = headless_ratio(n, scenario, wall_s)
        if note:
            notes[n] = note
        return r

    print("headless (hovering, 1 kHz physics / 250 Hz control, no MAVLink), free run:")
    hl_curve, hl_step, hl_n = largest_real_time(headless, HEADLESS_NS)
    if 1000 not in hl_curve:
        hl_curve[1000] = headless(1000, BISECT_WALL_S)
    for n, r in sorted(hl_curve.items()):
        out.add(f"swarm headless, N={n} hovering, free run", r, "x real time",
                target=REAL_TIME if n == 1000 else None,
                note="repeated system ids: Sim refuses N > 250" if n in notes else "")
    out.add("swarm headless: largest N at >= 0.98 x real time", hl_n, "vehicles",
            target=TARGET_HEADLESS_N, note=f"stepped {hl_step}, bisected {hl_n}")

    mem: dict[str, dict[str, float]] = {}
    for kind in ("headless", "links"):
        b1, a1 = rss(kind, 1)
        bn, an = rss(kind, 1 + MEM_EXTRA)
        per = ((an - bn) - (a1 - b1)) / MEM_EXTRA
        mem[kind] = {"rss_1_mb": a1, "growth_1_mb": a1 - b1,
                     f"growth_{1 + MEM_EXTRA}_mb": an - bn, "per_vehicle_mb": per}
        out.add(f"resident memory, process with 1 vehicle, {kind}", a1, "MB")
        out.add(f"resident memory per extra vehicle, {kind} (N=1 vs N={1 + MEM_EXTRA})", per,
                "MB", target=TARGET_MB_PER_VEHICLE, op="<=")

    out.write(args.json, links_curve=links_curve, links_largest_n=links_n,
              headless_curve=hl_curve, headless_largest_n=hl_n, memory=mem, notes=notes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
