"""MAVLink vehicle benchmarks (`make bench`):

- free-run speed of one vehicle with both links (API onboard rates, GCS normal rates) streaming
  to a listening client in another process, as simulated time / wall time;
- start-up, all from process launch: -> ready line on stdout, -> first HEARTBEAT datagram
  received on the API port, -> MAVSDK telemetry health_all_ok (MAVSDK listening before the
  launch); SIGTERM -> exit.  The package's bytecode is written first, as an install has it.
"""

from __future__ import annotations

import argparse
import asyncio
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import Figures, compile_bytecode  # noqa: E402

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
    from sitl.app.vehicles import LinkPorts, RunOptions, build_runtime

    api, gcs, api_local, gcs_local = free_udp_ports(4)
    drain = subprocess.Popen([sys.executable, "-c", DRAIN, str(api), str(gcs)])
    time.sleep(0.5)
    runtime, _ = build_runtime(RunOptions(free_run=True, ports=LinkPorts(api, api_local, gcs,
                                                                        gcs_local)))
    runtime.engine.run_until(100_000)  # load the compiled kernels before timing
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


async def _health(address: str, connected: asyncio.Event) -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.logging import log_subscribe

    log_subscribe(lambda *a: True)
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    m = Mavsdk(cfg)
    await m.add_any_connection(address)
    connected.set()
    system = await m.first_autopilot(timeout_s=10.0)
    tel = TelemetryAsync(system)
    while not await tel.health_all_ok():
        await asyncio.sleep(0.02)


def _sitl_cmd(api: int, api_local: int, gcs: int, gcs_local: int) -> list[str]:
    return [sys.executable, "-m", "sitl", "run", "--api-port-base", str(api), "--api-local-base",
            str(api_local), "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local)]


def _first_heartbeat(sock: socket.socket, out: list[float]) -> None:
    """Append the monotonic time at which the first MAVLink 2 HEARTBEAT arrives on sock."""
    while True:
        data = sock.recv(65535)
        if len(data) > 9 and data[0] == 0xFD and data[7:10] == b"\x00\x00\x00":
            out.append(time.monotonic())
            return


def startup() -> dict[str, float]:
    """Launch -> ready line, launch -> first HEARTBEAT datagram received on the API port (both
    from the same launch, the datagram timed by its own thread), SIGTERM -> exit; then, in a
    fresh process, launch -> MAVSDK health_all_ok with MAVSDK connected before the launch."""
    compile_bytecode(ROOT)
    api, gcs, api_local, gcs_local = free_udp_ports(4)
    listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listen.bind(("127.0.0.1", api))
    hb: list[float] = []
    watcher = threading.Thread(target=_first_heartbeat, args=(listen, hb), daemon=True)
    watcher.start()
    start = time.monotonic()
    proc = subprocess.Popen(_sitl_cmd(api, api_local, gcs, gcs_local), stdout=subprocess.PIPE,
                            text=True, cwd=ROOT)
    proc.stdout.readline()
    ready = time.monotonic() - start
    watcher.join(timeout=20)
    if not hb:
        proc.kill()
        raise RuntimeError("no HEARTBEAT on the API port within 20 s")
    first_hb = hb[0] - start
    proc.send_signal(signal.SIGTERM)
    t = time.monotonic()
    proc.wait(timeout=10)
    stop = time.monotonic() - t
    listen.close()
    if proc.returncode != 0:
        raise RuntimeError(f"sitl run exited {proc.returncode} on SIGTERM")

    api2, gcs2, al2, gl2 = free_udp_ports(4)

    async def launch_and_wait() -> float:
        connected = asyncio.Event()
        task = asyncio.create_task(_health(f"udpin://0.0.0.0:{api2}", connected))
        await asyncio.wait_for(connected.wait(), 20)
        t0 = time.monotonic()
        p = subprocess.Popen(_sitl_cmd(api2, al2, gcs2, gl2), stdout=subprocess.DEVNULL, cwd=ROOT)
        try:
            await asyncio.wait_for(task, 30)
            return time.monotonic() - t0
        finally:
            p.send_signal(signal.SIGTERM)
            p.wait(timeout=10)

    health = asyncio.run(launch_and_wait())
    return {"ready_line_s": ready, "first_heartbeat_s": first_hb, "health_all_ok_s": health,
            "sigterm_exit_s": stop}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default="bench_mavlink.json")
    args = ap.parse_args()
    os.environ.setdefault("MAVLINK20", "1")
    ratio, msgs = max(free_run_with_links(5.0) for _ in range(3))
    out = Figures("mavlink")
    out.add("free run, 1 vehicle, API + GCS links streaming to a client", ratio, "x real time",
            target=100.0)
    out.add("free run, 1 vehicle, messages sent", msgs, "messages/s")
    st = startup()
    out.add("start-up: launch -> ready line", st["ready_line_s"], "s", target=1.0, op="<=",
            note="README target")
    out.add("start-up: launch -> first HEARTBEAT on the API port", st["first_heartbeat_s"], "s",
            target=0.5, op="<=")
    out.add("start-up: launch -> MAVSDK health_all_ok", st["health_all_ok_s"], "s", target=2.0,
            op="<=")
    out.add("SIGTERM -> exit 0", st["sigterm_exit_s"], "s", target=2.0, op="<=",
            note="README target")
    out.write(args.json, free_run_links_x_realtime=round(ratio, 1), messages_per_s=msgs,
              **{k: round(v, 3) for k, v in st.items()})

if __name__ == "__main__":
    main()
