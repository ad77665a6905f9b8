"""A QGroundControl .plan flies the same from `sitl simulate` (the scenario's `mission` key,
started by a [[setpoints]] entry) and from `sitl run --mission` driven by MAVSDK's
mission.start_mission(); a MAVLink download returns the plan's mission, fence and rally items.

"The same" is judged on the path, not the clock: the run starts its mission when MAVSDK says
so (a sim time of its own) and its sensor noise has its own seed, so the two tracks are
compared by shape (each waypoint's closest approach, in order; the largest distance from one
track to the other) and by the mission's duration from lift-off to touchdown.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys

import numpy as np
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.logging import log_subscribe

from async_helpers import connect_autopilot, negate, poll
from conftest import HOME, download
from live_vehicle import ROOT, live_vehicle
from sitl.autopilot.mission import NAV_WAYPOINT, item_ned
from sitl.autopilot.plan_file import read_plan
from sitl.output.flightlog import from_tlog, with_plan

log_subscribe(lambda *a: True)
PLAN = ROOT / "configs" / "missions" / "five_waypoints.plan"
SCENARIO = ROOT / "configs" / "scenarios" / "plan_mission.toml"
ACCEPT_M = 1.0        # a waypoint counts as reached within this distance (PX4's NAV_ACC_RAD 2 m)
SAME_PATH_M = 0.1     # the largest distance allowed between the two tracks


def _waypoints_ned() -> np.ndarray:
    zero = np.zeros(3)
    return np.array([item_ned(it, zero, zero, HOME) for it in read_plan(PLAN).mission
                     if it.command == NAV_WAYPOINT])


def _flight(t_s: np.ndarray, ned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, ned) of the airborne part (higher than 0.3 m)."""
    up = ned[:, 2] < -0.3
    return t_s[up], ned[up]


def _visits(t_s: np.ndarray, ned: np.ndarray, wps: np.ndarray) -> tuple[list[float], list[float]]:
    """Per waypoint: closest approach (m) and its time (s)."""
    d = np.linalg.norm(ned[None, :, :] - wps[:, None, :], axis=2)
    k = d.argmin(axis=1)
    return list(d[np.arange(len(wps)), k]), list(t_s[k])


def _track_gap_m(a: np.ndarray, b: np.ndarray) -> float:
    """The largest distance from a point of one track to the other track (both ways); both
    come every 20 ms of sim time."""
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


async def _fly_with_mavsdk(address: str) -> None:
    mavsdk, system = await connect_autopilot(address)
    tel, act, mis = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)
    await poll(tel.health_all_ok, 10.0)
    await act.arm()
    await mis.start_mission()
    await poll(tel.in_air, 20.0)
    await poll(lambda: negate(tel.armed), 90.0)   # landed and auto-disarmed: mission done
    del mavsdk


def test_plan_flies_alike_from_simulate_and_from_run_with_mavsdk(tmp_path, mavlink):
    wps = _waypoints_ned()
    assert len(wps) == 5
    sim_csv = tmp_path / "sim.csv"
    done = subprocess.run([sys.executable, "-m", "sitl", "simulate", str(SCENARIO), "--out",
                           str(sim_csv)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "Mission finished" in done.stdout
    rows = np.loadtxt(sim_csv, delimiter=",", skiprows=1, usecols=(0, 1, 2, 3))
    sim_t, sim_ned = _flight(rows[:, 0], rows[:, 1:4])

    truth = tmp_path / "truth.csv"
    with live_vehicle("--mission", str(PLAN), "--truth-log", str(truth), "--truth-rate", "250",
                      speed_factor=8.0, log_dir=tmp_path / "logs") as v:
        c = mavlink(v.pymavlink_address)
        plan = read_plan(PLAN)
        for mtype, items in plan.by_type().items():   # what the file said, over MAVLink
            got = download(c, mtype)
            assert [(g.command, g.frame, g.x, g.y) for g in got] == \
                [(it.command, it.frame, it.x, it.y) for it in items], mtype
            assert len(got) == {0: 7, 1: 4, 2: 2}[mtype]
        asyncio.run(asyncio.wait_for(_fly_with_mavsdk(v.mavsdk_address), 120))
        assert c.expect_text("Mission finished", 5.0, since=0) is not None
    # sitl plot --plan: the plan's waypoints in the tlog's frame, where the downloaded ones are
    logged = from_tlog(v.tlog)
    drawn = with_plan(logged, plan).waypoints_ned
    assert drawn.shape == (7, 3) and np.allclose(drawn[1:6], wps, atol=0.05), drawn
    assert np.allclose(logged.waypoints_ned[:, :2], drawn[:, :2], atol=0.05)
    run = np.loadtxt(truth, delimiter=",", skiprows=1, usecols=(0, 2, 3, 4))
    run_t, run_ned = _flight(run[:, 0] * 1e-6, run[:, 1:4])

    sim_miss, sim_when = _visits(sim_t, sim_ned, wps)
    run_miss, run_when = _visits(run_t, run_ned, wps)
    assert max(sim_miss) < ACCEPT_M and max(run_miss) < ACCEPT_M, (sim_miss, run_miss)
    assert sim_when == sorted(sim_when) and run_when == sorted(run_when)   # in plan order
    # the same legs at the same pace: each waypoint as long after lift-off in both
    lag = np.array(run_when) - run_t[0] - (np.array(sim_when) - sim_t[0])
    assert np.abs(lag).max() < 0.1, lag
    assert abs((run_t[-1] - run_t[0]) - (sim_t[-1] - sim_t[0])) < 0.1
    gap = _track_gap_m(sim_ned[::20], run_ned[::5])   # rows at 1 kHz and at 250 Hz
    assert gap < SAME_PATH_M, gap
    print(f"waypoint misses sim {np.round(sim_miss, 3)} run {np.round(run_miss, 3)} m; "
          f"lag {np.round(lag, 3)} s; track gap {gap:.3f} m; airborne sim "
          f"{sim_t[-1] - sim_t[0]:.2f} s run {run_t[-1] - run_t[0]:.2f} s")
