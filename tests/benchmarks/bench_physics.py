"""Physics benchmark: per-step cost of each integrator, and vehicle-steps/s of the batched kernel.

A plain script (pytest does not collect tests/benchmarks):

    python tests/benchmarks/bench_physics.py [--json bench_physics.json] [--repeat 5]

Figures, for both integrators ("document", "rk4"), one vehicle of configs/vehicles/seed_x.toml:
- kernel_batch_us_per_step: the kernel called once with n_steps = 10000;
- kernel_loop_us_per_step:  the kernel called from a Python loop, n_steps = 1 per call;
- bodies_loop_us_per_step:  RigidBodies.step(dt, 1) from a Python loop (the public face);
and vehicle-steps/s of RigidBodies with N copies of the vehicle, step(dt, n) in one call, for
N = 1, 100, 1000, 10000.  Best of --repeat runs each; numba is warmed up before any timing.
Prints one summary line per figure and writes all figures as JSON to --json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import numba  # noqa: E402

from sitl.config import load_vehicle  # noqa: E402
from sitl.physics import kernels  # noqa: E402
from sitl.physics.bodies import Integrator, RigidBodies  # noqa: E402
from sitl.config.model import build_vehicle_model  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import Figures  # noqa: E402

DT = 1e-3
BATCH_STEPS = 10_000
LOOP_STEPS = 10_000
FLEET_SIZES = (1, 100, 1000, 10_000)
TARGET_STEPS_PER_S = 1e6      # target (docs/performance.md): at N = 10 000
FLEET_WORK = 2_000_000          # vehicle-steps per timed fleet run
MAX_FLIGHT_STEPS = 10_000       # steps per call (10 s of flight), state reset between calls


def _fleet(model, n: int, integrator: Integrator) -> tuple[RigidBodies, np.ndarray]:
    """n copies of the vehicle at hover, each with its own small body rates."""
    b = RigidBodies([model] * n, integrator)
    rng = np.random.default_rng(1)
    for i in range(n):
        b.set_state(i, (0.0, 0.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                    rng.uniform(-0.2, 0.2, 3))
    b.rotor_speed_radps[:, :4] = model.hover_speed_radps
    return b, b.state.copy()


def _kernel_args(b: RigidBodies) -> tuple:
    return (b.state, b.params, b.alloc, b.gyro, b.rotor_speed_radps, b.ext_force_frd_n,
            b.ext_moment_frd_nm)


def _best(fn, repeat: int) -> float:
    """Best wall time (s) of fn() over repeat runs."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench(repeat: int) -> dict:
    model = build_vehicle_model(load_vehicle(REPO / "configs" / "vehicles" / "seed_x.toml"))
    figures: dict[str, dict] = {}
    for integrator in (Integrator.DOCUMENT, Integrator.RK4):
        code = integrator.code
        b, x0 = _fleet(model, 1, integrator)
        args = _kernel_args(b)
        ground, contact = b.ground_d_m, b.contact
        kernels.step(*args, DT, 1, code, ground, contact)          # warm up numba
        b.step(DT, 1)

        def batch():
            b.state[:] = x0
            kernels.step(*args, DT, BATCH_STEPS, code, ground, contact)

        def kernel_loop():
            b.state[:] = x0
            step = kernels.step
            for _ in range(LOOP_STEPS):
                step(*args, DT, 1, code, ground, contact)

        def bodies_loop():
            b.state[:] = x0
            for _ in range(LOOP_STEPS):
                b.step(DT, 1)

        f = figures.setdefault(integrator.value, {})
        f["kernel_batch_us_per_step"] = _best(batch, repeat) / BATCH_STEPS * 1e6
        f["kernel_loop_us_per_step"] = _best(kernel_loop, repeat) / LOOP_STEPS * 1e6
        f["bodies_loop_us_per_step"] = _best(bodies_loop, repeat) / LOOP_STEPS * 1e6
        assert np.all(np.isfinite(b.state))

        fleet = f.setdefault("vehicle_steps_per_s", {})
        for n in FLEET_SIZES:
            fb, fx0 = _fleet(model, n, integrator)
            steps = max(10, min(MAX_FLIGHT_STEPS, FLEET_WORK // n))
            calls = max(1, FLEET_WORK // (n * steps))
            fb.step(DT, 1)

            def run():
                for _ in range(calls):       # at most 10 s of flight per call: a sane state
                    fb.state[:] = fx0
                    fb.step(DT, steps)

            fleet[str(n)] = n * steps * calls / _best(run, repeat)
            assert np.all(np.isfinite(fb.state))
    return figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default="bench_physics.json", help="write the figures here")
    parser.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    args = parser.parse_args(argv)

    figures = bench(max(1, args.repeat))
    out = Figures("physics")
    for name, f in figures.items():
        out.add(f"physics {name}, 1 vehicle, kernel, n_steps={BATCH_STEPS} in one call",
                f["kernel_batch_us_per_step"], "us/step")
        out.add(f"physics {name}, 1 vehicle, kernel, n_steps=1 per call from Python",
                f["kernel_loop_us_per_step"], "us/step")
        out.add(f"physics {name}, 1 vehicle, RigidBodies.step(dt, 1) from Python",
                f["bodies_loop_us_per_step"], "us/step")
        for n, rate in f["vehicle_steps_per_s"].items():
            out.add(f"physics {name}, N={int(n)} vehicles, step(dt, n) in one call", rate,
                    "vehicle-steps/s", target=TARGET_STEPS_PER_S if int(n) == 10_000 else None)
    out.write(args.json, dt_s=DT, figures=figures,
              versions={"numpy": np.__version__, "numba": numba.__version__})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
