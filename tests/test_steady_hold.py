"""A big hovering swarm repeats its steady vehicles' ticks without running their autopilots
(sitl.autopilot.steady): every kind of event flown through it leaves each control period's
setpoints, truth, estimate and battery, and every vehicle's notices, bit for bit those of the
same flight ticked in full."""

from __future__ import annotations

import hashlib
import itertools
import math
import struct

import pytest

import sitl.autopilot.steady as steady_module
from live_vehicle import ROOT
from sitl.api import Sim
from sitl.autopilot import commands as c
from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.setpoint import SetpointKind
from sitl.autopilot.trajectory import YawTrajectory
from sitl.config.loader import load_scenario
from sitl.sensors.faults import FailureType, FailureUnit

N = 24
SIM_S = 4.0

SCENARIO = """vehicle = "{vehicle}"
seed = 3
[initial]
position = [0.0, 0.0, -5.0]
armed = true
[run]
duration = 60.0
control_rate = 250.0
[wind]
mean = [3.0, 1.0, 0.0]
turbulence = 0.5
"""


def _offboard(v) -> None:
    v.offboard(SetpointKind.TRAJECTORY, pos=(1.0, 1.0, -6.0), yaw=0.5)


# sim time (s) -> what happens then, to which vehicle
EVENTS = [
    (0.6, 1, lambda v: v.command(c.Reposition(3.0, 2.0, -6.0))),
    (0.8, 2, lambda v: v.command(c.SetParam("MPC_YAWRAUTO_MAX", 30.0))),
    (0.9, 3, lambda v: v.command(c.Reposition(yaw_rad=1.0))),
    (1.0, 4, lambda v: v.command(c.SetRoi(10.0, 10.0))),
    (1.1, 5, lambda v: v.command(c.Land())),
    (1.2, 6, lambda v: v.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OFF)),
    (1.3, 7, lambda v: v.push((0.0, 0.0, 30.0))),
    (1.6, 7, lambda v: v.push((0.0, 0.0, 0.0))),
    (1.4, 8, lambda v: v.command(c.Disarm(force=True))),
    (1.5, 9, lambda v: v.command(c.ChangeSpeed(2.0))),
    (1.6, 9, lambda v: v.command(c.Reposition(-4.0, 0.0))),
    (1.6, 10, lambda v: v.fail_motor(0, 0.6)),
    (1.7, 11, lambda v: v.command(c.ReturnToLaunch())),
    (1.8, 12, lambda v: v.command(c.SetHome(2.0, 2.0, 0.0))),
    (1.9, 14, lambda v: v.command(c.Hold())),
    (2.0, 16, lambda v: v.command(c.Orbit(radius_m=3.0, speed_mps=2.0))),
    (2.1, 17, lambda v: v.command(c.SetParam("MC_ROLL_P", 5.0))),
    (2.2, 18, lambda v: v.inject_failure(FailureUnit.SYSTEM_BATTERY, FailureType.WRONG,
                                         value=0.1)),
    (2.3, 19, lambda v: v.command(c.ResetParams())),        # refused: armed
    (2.4, 20, lambda v: v.command(c.Reposition(0.0, 0.0, -0.05))),   # into the ground band
    (2.5, 21, lambda v: v.command(c.SetParam("MPC_YAWRAUTO_MAX", 0.0))),   # a -0 yaw rate
    *[(1.0 + 0.1 * k, 15, _offboard) for k in range(6)],
    (1.2, 15, lambda v: v.command(c.SetMode(FlightMode.OFFBOARD))),   # then its stream stops
    *[(0.5 * k, 13, lambda v: v.gcs_heartbeat()) for k in range(1, 8)],
]


def _fly(tmp_path, monkeypatch, min_vehicles: int, scenario: str | None,
         events: list) -> tuple[list[str], list, int]:
    monkeypatch.setattr(steady_module, "MIN_VEHICLES", min_vehicles)
    loaded = None
    if scenario is not None:
        path = tmp_path / f"swarm{min_vehicles}.toml"
        path.write_text(scenario.format(vehicle=ROOT / "configs" / "vehicles" / "seed_x.toml"))
        loaded = load_scenario(path)
    sim = Sim(loaded, count=N)
    s = sim.simulation
    due = sorted(events, key=lambda e: e[0])
    digests, most_steady = [], 0
    period_s = s.control_dt_us * 1e-6
    for k in range(1, int(round(SIM_S / period_s)) + 1):
        while due and due[0][0] <= sim.t_s + 1e-9:
            _, i, act = due.pop(0)
            act(sim.vehicles[i])
        sim.run_until(k * period_s)
        most_steady = max(most_steady, s.steady.count)
        digests.append(hashlib.sha256(s.setpoints.tobytes() + s.truth.tobytes() +
                                      s.estimator.estimate.tobytes() +
                                      s.battery.consumed_mah.tobytes()).hexdigest())
    said = [[(n.severity, n.text) for n in v.events()] for v in sim.vehicles]
    states = [(v.armed, v.mode, v.landed_state) for v in sim.vehicles]
    return digests, [said, states], most_steady


def _same_flight(tmp_path, monkeypatch, scenario: str | None, events: list) -> list:
    full, full_end, full_steady = _fly(tmp_path, monkeypatch, 10**9, scenario, events)
    fast, fast_end, fast_steady = _fly(tmp_path, monkeypatch, 1, scenario, events)
    assert full_steady == 0
    assert fast_steady >= N - 4          # the skip did engage, for nearly all of them
    first = next((k for k, (a, b) in enumerate(zip(full, fast)) if a != b), None)
    assert first is None, f"control period {first} differs"
    assert fast_end == full_end
    return fast_end


def test_skipped_steady_ticks_in_the_air_are_bit_for_bit_the_full_ones(tmp_path, monkeypatch):
    said, states = _same_flight(tmp_path, monkeypatch, SCENARIO, EVENTS)
    # the events took effect (so the equality above covers them)
    assert states[8][0] is False and states[5][1] is FlightMode.LAND
    assert states[11][1] is FlightMode.RTL and states[16][1] is FlightMode.ORBIT
    assert any("denied" in text.lower() for _, text in said[19])


# the same on the ground: a disarmed swarm (no scenario)
GROUND_EVENTS = [
    (0.3, 1, lambda v: v.command(c.Arm())),
    (0.4, 1, lambda v: v.command(c.Takeoff(3.0))),
    (0.4, 2, lambda v: v.command(c.SetParam("COM_MOT_TEST_EN", 1))),
    (0.5, 2, lambda v: v.command(c.MotorTest(0, 0.3, 0.5))),
    (0.6, 3, lambda v: v.command(c.Reboot())),
    (0.7, 4, lambda v: v.command(c.SetParam("MPC_XY_VEL_MAX", 4.0))),
    (0.8, 5, lambda v: v.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OFF)),
    (0.9, 6, lambda v: v.command(c.SetHome(1.0, 1.0, 0.0))),
    (1.0, 7, lambda v: v.push((0.0, 0.0, -40.0))),      # lifted while disarmed
    (1.5, 7, lambda v: v.push((0.0, 0.0, 0.0))),
    (1.0, 8, lambda v: v.command(c.Arm())),             # armed, idling on the ground
    (1.1, 10, lambda v: v.command(c.Takeoff(2.0))),     # refused: disarmed
    (1.2, 12, lambda v: v.command(c.Terminate())),
    *[(0.5 * k, 9, lambda v: v.gcs_heartbeat()) for k in range(1, 8)],
]


def test_skipped_steady_ticks_on_the_ground_are_bit_for_bit_the_full_ones(tmp_path,
                                                                          monkeypatch):
    said, states = _same_flight(tmp_path, monkeypatch, None, GROUND_EVENTS)
    assert states[1][0] is True and states[8][0] is True and states[0][0] is False
    assert any("Motor test" in text for _, text in said[2])
    assert any("denied" in text.lower() for _, text in said[10])


@pytest.mark.parametrize("n, engaged", [(1, False), (steady_module.MIN_VEHICLES, True)])
def test_the_skip_is_used_for_swarms_only(tmp_path, n, engaged):
    path = tmp_path / "hover.toml"
    path.write_text(SCENARIO.format(vehicle=ROOT / "configs" / "vehicles" / "seed_x.toml"))
    sim = Sim(load_scenario(path), count=n)
    sim.run_for(0.5)
    assert sim.simulation.steady.count == (n if engaged else 0)


def test_every_autopilot_method_but_its_reads_drops_the_vehicle_first():
    # a method added later that changes the next tick must be listed (or it would be skipped)
    reads = {"link_state", "orbit_status", "refuse", "update"}
    public = {name for name, v in vars(Autopilot).items()
              if not name.startswith("_") and callable(v)}
    assert public - reads == set(steady_module.STATE_CHANGING)
    sim = Sim(count=steady_module.MIN_VEHICLES)
    slot = sim.simulation.autopilots[3].steady
    slot.hold(sim.simulation.setpoints[3], 1.0, 2.0, 0.0)
    assert sim.simulation.steady.count == 1
    sim.vehicles[3].gcs_heartbeat()
    assert sim.simulation.steady.count == 0 and not slot.on


def test_a_heading_at_rest_is_a_fixed_point_of_its_update():
    # signed zeros too: a -0 yaw rate in the repeated row would differ from the full tick's
    values = (0.0, -0.0, 1.25, -3.0, 1.25 + 1e-12, math.inf)
    for yaw, target, rate, max_rate in itertools.product(values, values, (0.0, -0.0, 0.5),
                                                         (0.0, 1.0)):
        h = YawTrajectory(yaw)
        h.target_rad, h.rate_radps = target, rate
        at_rest = h.at_rest(0.004, max_rate)
        before = (h.yaw_rad, h.rate_radps)
        h.update(0.004, max_rate)
        same = struct.pack("2d", *before) == struct.pack("2d", h.yaw_rad, h.rate_radps)
        assert same or not at_rest, (yaw, target, rate, max_rate, (h.yaw_rad, h.rate_radps))
    assert YawTrajectory(1.25).at_rest(0.004, 1.0)
