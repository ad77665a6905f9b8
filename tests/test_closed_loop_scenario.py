"""`sitl simulate` with a [[setpoints]] timeline: CSV, plot, repeatability, timeline, clocks."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from flight_helpers import ROOT, make_simulation
from sitl.config import load_scenario
from sitl.output.csvlog import read_csv
from sitl.engine.clock import ClockKind, Pacer
from sitl.engine.closedloop import run_closed_loop
from sitl.engine.loop import Engine, HookOrder

SCENARIO = ROOT / "configs" / "scenarios" / "takeoff_hold_land.toml"


def _scenario(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(f'vehicle = "{ROOT / "configs" / "vehicles" / "seed_x.toml"}"\n' + body)
    return path


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl", *args], capture_output=True, text=True,
                          cwd=ROOT)


def test_shipped_scenario_flies_the_whole_timeline():
    r = run_closed_loop(load_scenario(SCENARIO))
    c = {n: i for i, n in enumerate(r.columns)}
    rows = r.rows
    assert len(rows) == 45_001 and rows[0, 0] == 0.0
    assert (-rows[:, c["z"]]).max() > 9.9              # took off to 10 m
    k = int(17.9 / 0.001)
    assert abs(rows[k, c["x"]] - 10.0) < 0.2           # went 10 m north
    assert abs(rows[int(23.9 / 0.001), c["yaw"]] - np.pi / 2) < 0.035  # turned 90 deg
    assert rows[-1, c["z"]] == 0.0 and rows[-1, c["landed_state"]] == 1  # landed
    texts = [t for _, t in r.events]
    assert "Takeoff complete" in texts and "Landing detected" in texts


def test_same_seed_same_scenario_identical_csv(tmp_path):
    path = _scenario(tmp_path, """seed = 42
[initial]
position = [0.0, 0.0, 0.0]
[sensors]
noise = true
[run]
duration = 6.0
ground = true
[[setpoints]]
t = 0.0
kind = "arm"
[[setpoints]]
t = 0.2
kind = "takeoff"
altitude = 3.0
""")
    outs = [tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"]
    for out in outs[:2]:
        assert _cli("simulate", str(path), "--out", str(out)).returncode == 0
    assert outs[0].read_bytes() == outs[1].read_bytes()
    path.write_text(path.read_text().replace("seed = 42", "seed = 43"))
    assert _cli("simulate", str(path), "--out", str(outs[2])).returncode == 0
    assert outs[0].read_bytes() != outs[2].read_bytes()  # the seed really drives the noise


def test_csv_columns_setpoints_and_plot(tmp_path):
    path = _scenario(tmp_path, """[initial]
position = [0.0, 0.0, -5.0]
armed = true
[run]
duration = 3.0
ground = true
[[setpoints]]
t = 1.0
kind = "velocity"
velocity = [1.0, 0.0, 0.0]
position = [nan, nan, -5.0]
""")
    out, png = tmp_path / "v.csv", tmp_path / "v.png"
    res = _cli("simulate", str(path), "--out", str(out), "--plot", str(png))
    assert res.returncode == 0, res.stderr
    cols, rows = read_csv(out)
    assert cols[:13] == "t,x,y,z,vx,vy,vz,roll,pitch,yaw,wx,wy,wz".split(",")
    for name in ("rotor1", "rotor4", "sp_x", "sp_vx", "sp_yaw", "thrust_sp", "mode"):
        assert name in cols
    c = {n: i for i, n in enumerate(cols)}
    assert rows[-1, c["sp_vx"]] == 1.0 and abs(rows[-1, c["vx"]] - 1.0) < 0.1
    assert png.stat().st_size > 10_000


def test_attitude_and_rotor_kinds_from_a_timeline(tmp_path):
    path = _scenario(tmp_path, """[initial]
position = [0.0, 0.0, -30.0]
armed = true
[run]
duration = 2.0
[[setpoints]]
t = 0.5
kind = "attitude"
euler = [0.0, -0.2, 0.0]
thrust = 0.36
[[setpoints]]
t = 1.5
kind = "rotors"
rotor_speeds = [0.0, 0.0, 0.0, 0.0]
""")
    r = run_closed_loop(load_scenario(path))
    c = {n: i for i, n in enumerate(r.columns)}
    assert abs(r.rows[1400, c["pitch"]] + 0.2) < 0.01   # nose down
    assert r.rows[1400, c["vx"]] > 0.5                   # so it moves north
    assert (r.rows[-1, c["rotor1"]:c["rotor4"] + 1] == 0.0).all()


def test_real_time_pacer_does_not_run_ahead_of_the_wall_clock():
    sim = make_simulation(pos_ned_m=(0.0, 0.0, -5.0), armed_in_air=True)
    pacer = Pacer(ClockKind.REAL_TIME, speed_factor=10.0)
    start = time.perf_counter()
    pacer.start(sim.t_us)
    engine = Engine(sim)
    engine.add_tick_hook(lambda s: pacer.wait(s.t_us), HookOrder.PACE)
    engine.run_until(1_000_000)
    wall = time.perf_counter() - start
    # 1 s simulated at 10x: at least 0.1 s of wall time (a pacer running ahead would take the
    # ~0.01 s the steps cost); under 0.5 s (a pacer that over-sleeps, pacing at 2x or slower,
    # however busy the machine: the pacer has 0.09 s of slack to spend on the steps)
    assert 0.1 * 0.95 <= wall < 0.5, wall
    assert pacer.achieved_speed_factor(sim.t_us) <= 10.5
