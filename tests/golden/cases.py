"""Golden outputs: runs whose bytes must not change when the code is reshaped.

Each case returns the bytes of one output (a truth log, a `sitl simulate` CSV, an API flight's
trace).  `python tests/golden/cases.py --write` records their SHA-256 in hashes.json (do that
only for a change meant to alter behaviour, and say so in the commit); test_golden.py checks
them.  `--out DIR` also keeps the outputs themselves, to diff a failing case.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SCENARIOS = ROOT / "configs" / "scenarios"
HASHES = HERE / "hashes.json"
sys.path.insert(0, str(HERE.parent))


def _simulate(scenario: Path, *extra: str) -> bytes:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out.csv"
        subprocess.run([sys.executable, "-m", "sitl", "simulate", str(scenario), "--out",
                        str(out), *extra], check=True, capture_output=True, cwd=ROOT)
        return out.read_bytes()


def _run(scenario: Path, duration_s: float, *extra: str) -> bytes:
    from sitl.testing.ports import free_udp_port_blocks

    api, api_local, gcs, gcs_local = free_udp_port_blocks(4, 8)   # (a swarm's port bases)
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "truth.csv"
        subprocess.run([sys.executable, "-m", "sitl", "run", "--config", str(scenario),
                        "--free-run", "--duration", str(duration_s), "--truth-log", str(out),
                        "--api-port-base", str(api), "--api-local-base", str(api_local),
                        "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local), *extra],
                       check=True, capture_output=True, cwd=ROOT,
                       env={**os.environ, "PYTHONUNBUFFERED": "1"})
        return out.read_bytes()


def _api_flight() -> bytes:
    """Two vehicles driven through sitl.api at fixed steps: takeoff, goto, an offboard
    position stream, land; truth every 10 steps plus every notice, mode and result."""
    from sitl.api import Sim
    from sitl.autopilot import commands as cmd
    from sitl.autopilot.modes import FlightMode

    sim = Sim(count=2)
    a, b = sim.vehicles
    buf = io.StringIO()

    def trace(label: str) -> None:
        buf.write(f"# {sim.t_us} {label}\n")

    def run(steps: int, stream: tuple[float, float, float] | None = None) -> None:
        for k in range(steps // 10):
            if stream is not None and k % 2 == 0:   # a 50 Hz offboard stream in sim time
                a.offboard(pos=stream, yaw=0.3)
            sim.step(10)
            for v in sim.vehicles:
                row = [sim.t_us, v.index, *v.truth.pos_ned_m, *v.truth.vel_ned_mps,
                       *v.truth.q_ned_frd, *v.rotor_speeds_radps, int(v.armed),
                       v.mode.name, int(v.landed_state)]
                buf.write(",".join(f"{x:.17g}" if isinstance(x, float) else str(x)
                                   for x in row) + "\n")
            for v in sim.vehicles:
                for notice in v.events():
                    buf.write(f"! {v.index} {int(notice.severity)} {notice.text}\n")

    for v in sim.vehicles:
        trace(str(v.command(cmd.Arm())))
        trace(str(v.command(cmd.Takeoff(4.0))))
    run(5000)
    trace(str(b.command(cmd.Reposition(3.0, -2.0, -6.0, 2.0, 1.0))))
    a.offboard(pos=(0.0, 0.0, -4.0), yaw=0.3)
    trace(str(a.command(cmd.SetMode(FlightMode.OFFBOARD))))
    run(4000, stream=(2.0, 1.0, -5.0))
    trace(str(a.command(cmd.SetMode(FlightMode.HOLD))))
    b.push(force_frd_n=(0.5, 0.0, 0.0))
    run(2000)
    for v in sim.vehicles:
        trace(str(v.command(cmd.Land())))
    run(15000)
    return buf.getvalue().encode()


CASES: dict[str, Callable[[], bytes]] = {
    "simulate_closed_loop_rk4": lambda: _simulate(SCENARIOS / "takeoff_hold_land.toml"),
    "simulate_closed_loop_document": lambda: _simulate(SCENARIOS / "takeoff_hold_land.toml",
                                                       "--integrator", "document"),
    "simulate_open_loop_document": lambda: _simulate(SCENARIOS / "seed_hover.toml"),
    "simulate_open_loop_rk4": lambda: _simulate(SCENARIOS / "seed_hover.toml",
                                                "--integrator", "rk4"),
    "simulate_noise_goto": lambda: _simulate(HERE / "noise_goto.toml"),
    "simulate_wind_faults": lambda: _simulate(SCENARIOS / "wind_faults.toml"),
    "run_one_vehicle_timeline": lambda: _run(SCENARIOS / "takeoff_hold_land.toml", 30.0),
    "run_swarm4": lambda: _run(SCENARIOS / "swarm4.toml", 12.0),
    "run_wind_faults": lambda: _run(SCENARIOS / "wind_faults.toml", 30.0),
    "run_wind_faults_document": lambda: _run(HERE / "wind_faults_doc.toml", 12.0),
    "run_noise_goto": lambda: _run(HERE / "noise_goto.toml", 16.0),
    "api_flight": _api_flight,
}


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def main(argv: list[str]) -> int:
    out_dir = Path(argv[argv.index("--out") + 1]) if "--out" in argv else None
    hashes = {}
    for name, case in CASES.items():
        data = case()
        hashes[name] = digest(data)
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / name).write_bytes(data)
        print(f"{name}: {len(data)} bytes {hashes[name]}", flush=True)
    if "--write" in argv:
        HASHES.write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
