"""Closed-loop free-run speed of one vehicle: physics 1 kHz (rk4 and document) + control 250 Hz
+ sensors, as the ratio of simulated time to wall time.  Run by `make bench`."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sitl.autopilot.parameters import Parameters
from sitl.config.loader import load_vehicle
from sitl.config.schema import SensorNoiseConfig
from sitl.physics.bodies import Integrator
from sitl.config.model import build_vehicle_model
from sitl.autopilot.commands import Arm, Reposition, Takeoff
from sitl.engine.loop import Engine
from sitl.engine.simulation import InitialState, Simulation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import Figures  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SIM_S = 60.0
TARGET = 100.0   # target: >= 100x real time, one closed-loop vehicle, free run


def ratio(integrator: Integrator, noise: bool) -> float:
    model = build_vehicle_model(load_vehicle(ROOT / "configs" / "vehicles" / "seed_x.toml"))
    sim = Simulation([model], [Parameters()], [InitialState()], integrator=integrator,
                     noise=SensorNoiseConfig(noise=noise), seed=1)
    engine = Engine(sim)
    port = engine.ports[0]
    port.command(Arm())
    engine.run_until(100_000)  # also compiles / loads the kernels before timing
    port.command(Takeoff(10.0))
    t0_us = sim.t_us
    start = time.perf_counter()
    engine.run_until(t0_us + 8_000_000)
    port.command(Reposition(20.0, 10.0, -10.0))
    engine.run_until(t0_us + int(SIM_S * 1e6))
    wall = time.perf_counter() - start
    return (sim.t_us - t0_us) * 1e-6 / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", default="bench_closed_loop.json")
    args = ap.parse_args()
    out = Figures("closed_loop")
    results: dict[str, float] = {}
    for integ in (Integrator.RK4, Integrator.DOCUMENT):
        for noise in (False, True):
            best = max(ratio(integ, noise) for _ in range(3))
            results[f"closed_loop_{integ.value}_{'noise' if noise else 'clean'}_x_realtime"] = \
                round(best, 1)
            out.add(f"closed loop, 1 vehicle, {integ.value}, sensor noise "
                    f"{'on' if noise else 'off'}, free run", best, "x real time", target=TARGET)
    out.write(args.json, **results)

if __name__ == "__main__":
    main()
