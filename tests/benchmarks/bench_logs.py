"""Log download benchmark (`make bench`): a 10 MB ULog in the vehicle's log folder, listed and
downloaded by MAVSDK's log_files plugin from a real `sitl run` (real time, speed factor 1) over
loopback; the file must come down byte for byte.  Also the cost of the ULog writer per control
period, in process: free-run speed of a flight with and without a log directory's recorder.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from async_helpers import connect_autopilot  # noqa: E402
from live_vehicle import live_vehicle  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import Figures  # noqa: E402

SIZE_B = 10 * 1024 * 1024


async def _download(address: str, out: Path) -> tuple[float, float]:
    from mavsdk.asyncio.plugins.log_files import LogFilesAsync

    mavsdk, system = await connect_autopilot(address)
    files = LogFilesAsync(system)
    t0 = time.monotonic()
    entries = await files.get_entries()
    listed = time.monotonic() - t0
    t0 = time.monotonic()
    async for _ in files.download_log_file(entries[0], str(out)):
        pass
    took = time.monotonic() - t0
    del mavsdk
    return listed, took


def download_10mb() -> tuple[float, float]:
    with tempfile.TemporaryDirectory(prefix="sitl-bench-") as scratch:
        logs = Path(scratch) / "logs"
        log = logs / "vehicle1" / "log" / "2026-01-01" / "00_00_00.ulg"
        log.parent.mkdir(parents=True)
        data = os.urandom(SIZE_B)
        log.write_bytes(data)
        out = Path(scratch) / "download.ulg"
        with live_vehicle(speed_factor=1.0, log_dir=logs) as v:
            listed, took = asyncio.run(asyncio.wait_for(_download(v.mavsdk_address, out), 300))
        assert out.read_bytes() == data, "the download differs from the file"
    return listed, took


def recorder_cost(seconds: float) -> tuple[float, float]:
    """Free-run x real time of a hovering flight on the API, without and with a ULog."""
    from sitl.api import Sim
    from sitl.autopilot import commands as cmd
    from sitl.engine.loop import HookOrder
    from sitl.output.ulog import SystemInfo, ULogRecorder

    speeds = []
    for with_log in (False, True):
        with tempfile.TemporaryDirectory(prefix="sitl-bench-") as scratch:
            sim = Sim()
            rec = None
            if with_log:
                rec = ULogRecorder(sim.simulation, sim.engine.ports, [Path(scratch)],
                                   [SystemInfo(1, 0)], [[0, 1, 2, 3]], int(time.time() * 1e6))
                sim.engine.add_tick_hook(rec, HookOrder.LOGS)
            sim.vehicle(0).command(cmd.Arm())
            sim.run_for(0.1)
            sim.vehicle(0).command(cmd.Takeoff(5.0))
            t0 = time.perf_counter()
            sim.run_for(seconds)
            speeds.append(seconds / (time.perf_counter() - t0))
            if rec is not None:
                rec.close()
    return speeds[0], speeds[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default="bench_logs.json")
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    out = Figures("logs")
    listed, took = download_10mb()
    out.add("log download: 10 MB ULog, MAVSDK log_files over loopback", took, "s",
            target=10.0, op="<=")
    out.add("log download: throughput", SIZE_B / took / 1e6, "MB/s")
    out.add("log download: get_entries", listed, "s")
    plain, logged = recorder_cost(args.seconds)
    out.add("closed-loop flight on the API, free run, no ULog", plain, "x real time")
    out.add("closed-loop flight on the API, free run, with ULog", logged, "x real time")
    out.add("ULog writer: speed kept", logged / plain, "", target=0.9, op=">=")
    out.write(args.json, download_s=round(took, 2), ulog_speed_ratio=round(logged / plain, 3))


if __name__ == "__main__":
    main()
