"""The in-process Python API (sitl.api): build from a scenario, step, read, command, inject."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from sitl.api import Sim
from sitl.autopilot import commands as cmd
from sitl.autopilot.modes import FlightMode
from sitl.config import ConfigError
from sitl.engine.build import GRID_SPACING_M

from flight_helpers import ROOT

SEED_X = ROOT / "configs" / "vehicles" / "seed_x.toml"


def _scenario(tmp_path, body: str, top: str = ""):
    path = tmp_path / "s.toml"
    path.write_text(f'vehicle = "{SEED_X}"\n{top}\n[run]\nduration = 5.0\n' + body)
    return path


def test_step_advances_exactly_n_physics_steps_across_control_periods():
    sim = Sim(count=2)
    for n in (1, 2, 5, 3, 1000, 7):
        steps, t_us = sim.physics_steps, sim.t_us
        sim.step(n)
        assert sim.physics_steps - steps == n and sim.t_us - t_us == n * 1000
    sim.run_until(2.5)
    assert sim.t_us == 2_500_000


def test_same_inputs_give_the_same_run_however_it_is_stepped(tmp_path):
    path = _scenario(tmp_path, top="seed = 3", body="""
[sensors]
noise = true
[[setpoints]]
t = 0.0
kind = "arm"
[[setpoints]]
t = 0.1
kind = "takeoff"
altitude = 4.0
""")
    a, b = Sim.from_scenario(path, count=3), Sim.from_scenario(path, count=3)
    a.run_until(4.0)
    rng = np.random.default_rng(0)
    while b.t_us < 4_000_000:
        b.step(int(min(rng.integers(1, 50), (4_000_000 - b.t_us) // 1000)))
    assert np.array_equal(a.simulation.truth, b.simulation.truth)
    assert np.array_equal(a.simulation.estimator.estimate, b.simulation.estimator.estimate)
    assert a.vehicle(2).truth.pos_ned_m[2] < -3.5   # the timeline flew every vehicle


def test_truth_is_in_the_world_frame_and_the_estimate_in_each_vehicle_frame():
    sim = Sim(count=4)
    for v in sim.vehicles:
        assert v.command(cmd.Arm()).accepted
        assert v.command(cmd.Takeoff(3.0)).accepted
    sim.run_until(5.0)
    spots = {tuple(np.round(v.truth.pos_ned_m[:2], 3)) for v in sim.vehicles}
    assert spots == {(0.0, 0.0), (0.0, GRID_SPACING_M), (GRID_SPACING_M, 0.0),
                     (GRID_SPACING_M, GRID_SPACING_M)}
    for v in sim.vehicles:
        assert np.allclose(v.estimate.pos_ned_m, (0.0, 0.0, -3.0), atol=0.05)
        assert v.mode is FlightMode.HOLD and v.sysid == v.index + 1


def test_commands_take_the_mavlink_path_with_its_refusals():
    sim = Sim()
    v = sim.vehicle(0)
    refused = v.command(cmd.Takeoff(5.0))
    assert not refused.accepted and refused.reason   # same reason text a STATUSTEXT carries
    assert v.command(cmd.Arm()).accepted
    sim.step(10)
    assert v.armed


def _stream(sim: Sim, v, seconds: float, **setpoint) -> None:
    """An offboard stream at 50 Hz of sim time, as a script would send it."""
    for _ in range(int(round(seconds / 0.02))):
        v.offboard(**setpoint)
        sim.run_for(0.02)


def test_an_api_offboard_stream_that_stops_is_lost_as_over_mavlink():
    sim = Sim(count=1)
    v = sim.vehicle(0)
    v.command(cmd.Arm())
    v.command(cmd.Takeoff(3.0))
    sim.run_until(5.0)
    v.events()
    v.offboard(pos=(0.0, 0.0, -3.0))
    assert v.command(cmd.SetMode(FlightMode.OFFBOARD)).accepted
    _stream(sim, v, 0.5, pos=(0.0, 0.0, -3.0))
    assert v.mode is FlightMode.OFFBOARD            # alive while it streams
    loss_s = sim.simulation.params[0]["COM_OF_LOSS_T"]
    sim.run_for(loss_s + 0.1)                       # the stream stops (sim time)
    assert v.mode is not FlightMode.OFFBOARD
    assert any("offboard signal lost" in n.text for n in v.events())


def test_offboard_setpoint_and_external_force_and_motor_failure():
    sim = Sim(count=3)
    for v in sim.vehicles:
        v.command(cmd.Arm())
        v.command(cmd.Takeoff(5.0))
    sim.run_until(6.0)
    flyer, pushed, broken = sim.vehicles
    flyer.offboard(pos=(2.0, -1.0, -6.0), yaw=0.0)
    assert flyer.command(cmd.SetMode(FlightMode.OFFBOARD)).accepted
    pushed.push(force_frd_n=(2.0, 0.0, 0.0))
    broken.fail_motor(0)
    _stream(sim, flyer, 1.0, pos=(2.0, -1.0, -6.0), yaw=0.0)
    assert broken.truth.pos_ned_m[2] > -4.0           # one motor off: it falls
    assert pushed.estimate.pos_ned_m[0] > 0.05         # 2 N forward displaces it forward
    _stream(sim, flyer, 5.0, pos=(2.0, -1.0, -6.0), yaw=0.0)
    assert flyer.mode is FlightMode.OFFBOARD
    assert np.allclose(flyer.estimate.pos_ned_m, (2.0, -1.0, -6.0), atol=0.1)
    assert broken.truth.pos_ned_m[2] == pytest.approx(0.0, abs=0.05)   # on the ground
    pushed.push(force_frd_n=(0.0, 0.0, 0.0))   # the integrator unwinds: back home
    sim.run_for(15.0)
    assert np.allclose(pushed.estimate.pos_ned_m, (0.0, 0.0, -5.0), atol=0.05)
    with pytest.raises(ValueError):
        broken.fail_motor(7)


def test_vehicles_list_places_each_vehicle_and_the_timeline_targets_one(tmp_path):
    path = _scenario(tmp_path, """
[[vehicles]]
position = [10.0, 0.0, 0.0]
instance = 3
[[vehicles]]
position = [0.0, -6.0, 0.0]
yaw = 1.5
[[setpoints]]
t = 0.0
kind = "arm"
vehicle = 3
[[setpoints]]
t = 0.1
kind = "takeoff"
vehicle = 3
altitude = 2.0
""")
    sim = Sim.from_scenario(path)
    a, b = sim.vehicles
    assert (a.sysid, b.sysid) == (4, 2)
    sim.run_until(4.0)
    assert np.allclose(a.truth.pos_ned_m, (10.0, 0.0, -2.0), atol=0.05)
    assert np.allclose(b.truth.pos_ned_m, (0.0, -6.0, 0.0), atol=1e-9) and not b.armed
    assert b.truth.euler_rad[2] == pytest.approx(1.5)


@pytest.mark.parametrize("body, key, words", [
    ("[[vehicles]]\ninstance = 1\n[[vehicles]]\ninstance = 1\n", "scenario",
     ["instance numbers must be unique"]),
    ("[[vehicles]]\nvehicle = \"missing.toml\"\n", "vehicles[0].vehicle",
     ["vehicle file not found"]),
    ("[[vehicles]]\n[[setpoints]]\nt = 0.0\nkind = \"arm\"\nvehicle = 4\n",
     "setpoints[0].vehicle", ["no vehicle with instance 4"]),
    ("[[vehicles]]\nposition = [1.0, 2.0]\n", "vehicles[0].position", ["3"]),
])
def test_bad_vehicle_lists_are_one_clear_error(tmp_path, body, key, words):
    path = _scenario(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        Sim.from_scenario(path)
    text = str(err.value)
    assert str(path) in text and all(w in text for w in words), text
    assert key == "scenario" or key in text


def test_sitl_run_with_a_bad_vehicle_list_exits_2_naming_file_and_key(tmp_path):
    path = _scenario(tmp_path, "[[vehicles]]\n[[vehicles]]\n")
    proc = subprocess.run([sys.executable, "-m", "sitl", "run", "--config", str(path),
                           "--count", "3"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "--count 3" in lines[0], lines


def test_sitl_run_refuses_more_vehicles_than_mavlink_system_ids():
    proc = subprocess.run([sys.executable, "-m", "sitl", "run", "--count", "251"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "sitl: error: MAVLink system ids go up to 250: instance 250 would be system id 251; "
        "fly at most 250 vehicles per MAVLink world (more: --no-mavlink on the Zenoh bus, or "
        "sitl.api)"]
    assert len(Sim(count=300).vehicles) == 300    # headless fleets have no such limit
