"""MAVLink vehicle benchmarks (`make bench`):

- free-run speed of one vehicle with both links (API onboard rates, GCS normal rates) streaming
  to a listening client in another process, as simulated time / wall time;
- start-up: process launch -> ready line, -> first HEARTBEAT on the API port, -> MAVSDK
  health_all_ok; SIGTERM -> exit.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from live_vehicle import free_udp_ports  # noqa: E402

DRAIN = """
import socket, sys, time, select
socks = []
for port in map(int, sys.argv[1:]):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", port)); socks.append(s)
n = 0
end = time.time() + 60
while time.time() < end:
    r, _, _ = select.select(socks, [], [], 0.5)
    for s in r:
        s.recv(65535); n += 1
"""


def free_run_with_links(seconds: float) -> tuple[float, int]:
    from sitl.sim.vehicle_runtime import LinkPorts, RunOptions, build_runtime

    api, gcs, api_local, gcs_local = free_udp_ports(4)
    drain = subprocess.Popen([sys.executable, "-c", DRAIN, str(api), str(gcs)])
    time.sleep(0.5)
    runtime, _ = build_runtime(RunOptions(free_run=True, ports=LinkPorts(api, api_local, gcs,
                                                                        gcs_local)))
    runtime.sim.run_until(100_000)  # load the compiled kernels before timing
    t0_us = runtime.sim.t_us
    timer = threading.Timer(seconds, runtime.stop)
    start = time.perf_counter()
    timer.start()
    runtime.run()
    wall = time.perf_counter() - start
    sent = sum(link.stats["tx"] for link in runtime.links)
    runtime.close()
    drain.kill()
    return (runtime.sim.t_us - t0_us) * 1e-6 / wall, int(sent / wall)


async def _health(address: str) -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.logging import log_subscribe

    log_subscribe(lambda *a: True)
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    m = Mavsdk(cfg)
    await m.add_any_connection(address)
    system = await m.first_autopilot(timeout_s=10.0)
    tel = TelemetryAsync(system)
    while not await tel.health_all_ok():
        await asyncio.sleep(0.02)


def startup() -> dict[str, float]:
    api, gcs, api_local, gcs_local = free_udp_ports(4)
    listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listen.bind(("127.0.0.1", api))
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--api-port-base", str(api),
                             "--api-local-base", str(api_local), "--gcs-port", str(gcs),
                             "--gcs-local-base", str(gcs_local)], stdout=subprocess.PIPE,
                            text=True, cwd=ROOT)
    proc.stdout.readline()
    ready = time.monotonic() - start
    while True:
        data = listen.recv(65535)
        if len(data) > 7 and data[0] == 0xFD and data[7:10] == b"\x00\x00\x00":
            break
    first_hb = time.monotonic() - start
    listen.close()
    proc.send_signal(signal.SIGTERM)
    t = time.monotonic()
    proc.wait(timeout=10)
    stop = time.monotonic() - t
    # health_all_ok: a fresh process, MAVSDK listening from the start
    api2, gcs2, al2, gl2 = free_udp_ports(4)

    async def launch_and_wait() -> float:
        task = asyncio.create_task(_health(f"udpin://0.0.0.0:{api2}"))
        await asyncio.sleep(0.2)
        t0 = time.monotonic()
        p = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--api-port-base", str(api2),
                              "--api-local-base", str(al2), "--gcs-port", str(gcs2),
                              "--gcs-local-base", str(gl2)], stdout=subprocess.DEVNULL,
                             cwd=ROOT)
        await asyncio.wait_for(task, 30)
        dt = time.monotonic() - t0
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=10)
        return dt

    health = asyncio.run(launch_and_wait())
    return {"ready_line_s": ready, "first_heartbeat_s": first_hb, "health_all_ok_s": health,
            "sigterm_exit_s": stop}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default="bench_mavlink.json")
    args = ap.parse_args()
    os.environ.setdefault("MAVLINK20", "1")
    ratio, msgs = max(free_run_with_links(5.0) for _ in range(3))
    print(f"free run, 1 vehicle, API + GCS links streaming to a client: {ratio:6.1f} x real time"
          f" ({msgs} messages/s sent; target >= 50)")
    st = startup()
    print(f"start-up: ready line {st['ready_line_s']:.2f} s, first HEARTBEAT "
          f"{st['first_heartbeat_s']:.2f} s (target <= 0.5), MAVSDK health_all_ok "
          f"{st['health_all_ok_s']:.2f} s (target <= 2); SIGTERM -> exit {st['sigterm_exit_s']:.2f} s")
    Path(args.json).write_text(json.dumps({"free_run_links_x_realtime": round(ratio, 1),
                                           "messages_per_s": msgs, **{k: round(v, 3) for k, v in
                                                                      st.items()}}, indent=2))


if __name__ == "__main__":
    main()
