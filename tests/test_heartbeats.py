"""The vehicle's HEARTBEAT: on sim time with a wall-clock floor, and its system_status as PX4
tells it (STANDBY, ACTIVE, CRITICAL in a failsafe, EMERGENCY after a crash)."""

from __future__ import annotations

import time

from pymavlink import mavutil

from conftest import api_sim, quiet
from live_vehicle import live_vehicle
from sitl.autopilot import commands as cmd
from sitl.autopilot.modes import FlightMode
from sitl.links.mavlink.messages import system_status

M = mavutil.mavlink
WINDOW_S = 3.0


def _vehicle_beats(c, since: int) -> list:
    """The vehicle's own heartbeats (system 1, component 1) since a mark, with arrival times."""
    return [rx for rx in c.rx("HEARTBEAT", since)
            if rx.msg.get_srcSystem() == 1 and rx.msg.get_srcComponent() == 1]


def _count_over(c, seconds: float) -> tuple[list, float]:
    mark = c.mark()
    t0 = time.monotonic()
    time.sleep(seconds)
    return _vehicle_beats(c, mark), time.monotonic() - t0


def test_heartbeats_follow_sim_time_at_a_fast_clock(mavlink):
    with live_vehicle(speed_factor=20.0) as v:
        c = mavlink(v.pymavlink_address)
        quiet(c)   # (the 50 Hz streams: 1000 messages a second each at 20x)
        c.expect("SYSTEM_TIME", since=c.mark())
        first = c.latest("SYSTEM_TIME")
        beats, wall_s = _count_over(c, WINDOW_S)
        last = c.latest("SYSTEM_TIME")
        sim_s = (last.time_boot_ms - first.time_boot_ms) / 1e3
        # the clock ran fast (20x asked; a loaded machine keeps less): at >= 5x, beats on sim
        # time (>= 5 a wall second) and on the 1 Hz wall floor (1 a wall second) differ
        assert sim_s / wall_s >= 5.0, (sim_s, wall_s)
        # one per second of sim time, as PX4 in lockstep: as many as sim seconds passed
        assert 0.9 * sim_s - 2 <= len(beats) <= sim_s + 2, (len(beats), sim_s, wall_s)


def test_heartbeats_keep_a_wall_clock_floor_at_a_slow_clock(mavlink):
    with live_vehicle(speed_factor=0.2) as v:
        c = mavlink(v.pymavlink_address)
        beats, wall_s = _count_over(c, WINDOW_S + 1.0)
        times = [rx.t for rx in beats]
        assert len(times) >= WINDOW_S, times       # at least one per wall second
        gaps = [b - a for a, b in zip(times, times[1:])]
        assert max(gaps) <= 1.2, gaps


def test_system_status_standby_active_critical_emergency():
    sim = api_sim(params={"COM_LOW_BAT_ACT": 3})
    v = sim.vehicle(0)
    snap = lambda: sim.simulation.snapshot(0)   # noqa: E731
    assert system_status(snap()) == M.MAV_STATE_STANDBY
    assert v.command(cmd.Arm()).accepted and v.command(cmd.Takeoff(10.0)).accepted
    sim.run_for(10.0)
    assert v.mode is FlightMode.HOLD and system_status(snap()) == M.MAV_STATE_ACTIVE
    battery = sim.simulation.battery
    battery.consumed_mah[0] = 0.94 * battery.capacity_mah[0]      # critical: a failsafe RTL
    sim.run_for(1.0)
    assert v.mode is FlightMode.RTL and system_status(snap()) == M.MAV_STATE_CRITICAL
    assert v.command(cmd.SetMode(FlightMode.HOLD)).accepted        # the user takes over
    sim.run_for(0.5)
    assert system_status(snap()) == M.MAV_STATE_ACTIVE
    v.fail_motor(0)
    sim.run_for(4.0)
    assert v.crashed and not v.armed
    assert system_status(snap()) == M.MAV_STATE_EMERGENCY
    assert v.command(cmd.Reboot()).accepted
    sim.run_for(0.1)
    assert system_status(snap()) == M.MAV_STATE_STANDBY
