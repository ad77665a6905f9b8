"""Fault injection (MAV_CMD_INJECT_FAILURE, [[faults]], the Python API) and wind.

MAVLink paths use the real clients: pymavlink and MAVSDK 4.x's failure plugin, against a live
`sitl run`.  Effects of each fault kind are checked in-process (sitl.api), which runs the very
same code (sitl.engine.faults) on a simulated clock.
"""

from __future__ import annotations

import asyncio
import struct
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from async_helpers import connect_autopilot
from live_vehicle import ROOT, live_vehicle
from sitl.api import FailureType, FailureUnit, Sim
from sitl.autopilot import commands as cmd
from sitl.config import ConfigError, load_scenario
from sitl.config.schema import WindConfig
from sitl.physics.wind import WindModel

M = mavutil.mavlink
VEHICLE = (ROOT / "configs/vehicles/seed_x.toml").as_posix()
HOVER = f"""vehicle = "{VEHICLE}"
[initial]
position = [0.0, 0.0, -10.0]
armed = true
[run]
duration = 30.0
"""


def _scenario(tmp_path: Path, extra: str = "", name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(HOVER + extra)
    return p


def _hover_sim(tmp_path: Path, extra: str = "") -> Sim:
    return Sim.from_scenario(_scenario(tmp_path, extra))


def _int32_wire(v: int) -> float:
    return struct.unpack("<f", struct.pack("<i", v))[0]


# ------------------------------------------------------------------------------ MAVLink
def test_inject_failure_pymavlink_gated_by_sys_failure_en(tmp_path, mavlink):
    """Refused (DENIED + STATUSTEXT) while SYS_FAILURE_EN = 0; accepted once it is 1: GPS off
    shows as GPS_RAW_INT fix_type 0, a PX4 motor number stops that rotor, an unsupported kind
    is UNSUPPORTED."""
    with live_vehicle("--config", str(_scenario(tmp_path)), speed_factor=4.0) as v:
        c = mavlink(v.pymavlink_address)
        gps, off = M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_TYPE_OFF
        mark = c.mark()
        assert c.command(M.MAV_CMD_INJECT_FAILURE, gps, off).result == M.MAV_RESULT_DENIED
        c.expect_text("Failure injection disabled", since=mark)
        c.expect("GPS_RAW_INT", since=mark)
        assert {m.fix_type for m in c.messages("GPS_RAW_INT", since=mark)} == {3}

        c.set_param("SYS_FAILURE_EN", 1)
        mark = c.mark()
        ack = c.command(M.MAV_CMD_INJECT_FAILURE, gps, off)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        c.expect_text("Failure injected: gps off", since=mark)
        lost = c.expect("GPS_RAW_INT", lambda m: m.fix_type == 0, since=mark)
        assert lost.satellites_visible == 0
        # sim time: the GPS samples at 8 Hz and GPS_RAW_INT streams at 5 Hz on this link, so
        # the first report without a fix leaves at most 0.125 + 0.2 s after the command (plus
        # the 20 ms by which sim_s of the ack can trail: it is the stream stamp before it)
        assert 0.0 <= c.sim_s(lost) - c.sim_s(ack) <= 0.125 + 0.2 + 0.02

        mark = c.mark()
        assert c.command(M.MAV_CMD_INJECT_FAILURE, gps,
                         M.FAILURE_TYPE_DELAYED).result == M.MAV_RESULT_UNSUPPORTED

        # PX4 motor 1 is the front-right rotor = rotor 2 of the vehicle file's numbering; its
        # output (SERVO_OUTPUT_RAW in PX4 order) drops to the stopped value
        mark = c.mark()
        ack = c.command(M.MAV_CMD_INJECT_FAILURE, M.FAILURE_UNIT_SYSTEM_MOTOR, off, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        out = c.expect("SERVO_OUTPUT_RAW", lambda m: m.servo1_raw <= 1000, since=mark)
        assert min(out.servo2_raw, out.servo3_raw, out.servo4_raw) > 1000
        assert c.sim_s(out) - c.sim_s(ack) <= 0.02 + 0.02 + 0.004   # 50 Hz stream, next tick
        before = c.messages("SERVO_OUTPUT_RAW", since=0, until=c.index_of(ack))
        assert before[-1].servo1_raw > 1000                          # it was spinning


async def _mavsdk_failure(address: str) -> None:
    from mavsdk.asyncio.plugins.failure import FailureAsync, FailureError
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.failure import FailureResult
    from mavsdk.plugins.failure import FailureType as MType
    from mavsdk.plugins.failure import FailureUnit as MUnit

    mavsdk, system = await connect_autopilot(address)
    fail, par, tel = FailureAsync(system), ParamAsync(system), TelemetryAsync(system)
    # MAVSDK reads SYS_FAILURE_EN itself: DISABLED if it has read the 0 already (it then does
    # not send), else it sends and the vehicle answers DENIED
    with pytest.raises(FailureError) as exc:
        await asyncio.wait_for(fail.inject(MUnit.SYSTEM_BATTERY, MType.OFF, 0), 10.0)
    assert exc.value.result in (FailureResult.DISABLED, FailureResult.DENIED)
    await asyncio.wait_for(par.set_param_int("SYS_FAILURE_EN", 1), 10.0)
    # the plugin reads SYS_FAILURE_EN when it is created: a new one sees the 1
    fail.destroy()
    fail = FailureAsync(system)
    await asyncio.wait_for(fail.inject(MUnit.SYSTEM_BATTERY, MType.OFF, 0), 10.0)
    loop = asyncio.get_running_loop()
    deadline = loop.time() + 5.0
    while (await tel.battery()).remaining_percent > 1.0:
        assert loop.time() < deadline, "battery never read empty"
        await asyncio.sleep(0.1)
    with pytest.raises(FailureError) as exc:   # the vehicle's own answer: UNSUPPORTED
        await asyncio.wait_for(fail.inject(MUnit.SENSOR_AIRSPEED, MType.OFF, 0), 10.0)
    assert exc.value.result == FailureResult.UNSUPPORTED
    del fail, par, tel, system, mavsdk


def test_inject_failure_mavsdk_failure_plugin(tmp_path):
    """MAVSDK's failure plugin: DISABLED while SYS_FAILURE_EN = 0, then battery OFF is accepted
    and telemetry shows an empty battery."""
    from mavsdk.logging import log_subscribe
    log_subscribe(lambda level, msg, file, line: True)
    with live_vehicle("--config", str(_scenario(tmp_path)), speed_factor=4.0) as v:
        asyncio.run(_mavsdk_failure(v.mavsdk_address))


# ------------------------------------------------------------------------- fault effects
def test_sys_failure_en_gates_the_command_path(tmp_path):
    sim = _hover_sim(tmp_path)
    v = sim.vehicle(0)
    res = v.command(cmd.InjectFailure(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1))
    assert not res.accepted and "Failure injection disabled" in res.reason
    assert any("Failure injection disabled" in n.text for n in v.events())
    sim.run_for(0.1)
    assert v.rotor_speeds_radps[0] > 0.0
    sim.simulation.params[0].set("SYS_FAILURE_EN", 1)    # as PARAM_SET does
    assert v.command(cmd.InjectFailure(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1)).accepted
    sim.run_for(0.01)
    assert v.rotor_speeds_radps[0] == 0.0 and (v.rotor_speeds_radps[1:] > 0.0).all()


def test_motor_off_in_hover_falls_to_the_ground(tmp_path):
    """No magic recovery: with one rotor stopped a quad cannot hold; it hits the ground."""
    sim = _hover_sim(tmp_path)
    v = sim.vehicle(0)
    sim.run_until(2.0)
    assert abs(v.truth.pos_ned_m[2] + 10.0) < 0.05
    assert v.inject_failure(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 3).accepted
    sim.run_until(6.0)
    assert v.rotor_speeds_radps[2] == 0.0
    assert v.truth.pos_ned_m[2] > -0.01       # on the ground (ground plane at D = 0)


def test_motor_degraded_is_a_speed_factor(tmp_path):
    sim = _hover_sim(tmp_path)
    v = sim.vehicle(0)
    sim.run_until(1.0)
    assert v.inject_failure(FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, 2, 0.8).accepted
    sim.run_for(0.1)
    assert sim.simulation.rotor_health[0].tolist() == [1.0, 0.8, 1.0, 1.0]
    assert not v.inject_failure(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 7).accepted
    assert v.inject_failure(FailureUnit.SYSTEM_MOTOR, FailureType.OK, 0).accepted
    assert sim.simulation.rotor_health[0].tolist() == [1.0] * 4


def test_gps_off_estimate_stops_tracking(tmp_path):
    """GPS off: fix 0, the horizontal estimate dead-reckons away from the truth, and the
    estimator flags its position invalid after EKF2_NOAID_TOUT (5 s); GPS back: it resets."""
    sim = _hover_sim(tmp_path)
    v = sim.vehicle(0)
    sim.run_until(2.0)
    assert v.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OFF).accepted
    sim.run_for(0.2)
    s = sim.simulation.sensors
    assert s.gps_fix_type[0] == 0 and s.gps_satellites[0] == 0
    assert v.position_valid
    sim.run_until(12.0)
    err = np.hypot(*(v.truth.pos_ned_m[:2] - v.estimate.pos_ned_m[:2]))
    assert err > 2.0, err      # 0.5 * 0.15 m/s^2 * (10 s)^2 = 7.5 m of drift
    assert not v.position_valid
    assert abs(v.truth.pos_ned_m[2] - v.estimate.pos_ned_m[2]) < 0.1  # baro keeps height
    assert v.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OK).accepted
    sim.run_for(0.3)
    assert s.gps_fix_type[0] == 3 and v.position_valid
    assert np.allclose(v.truth.pos_ned_m, v.estimate.pos_ned_m, atol=0.05)


@pytest.mark.parametrize("unit,attr", [(FailureUnit.SENSOR_GYRO, "gyro_frd_radps"),
                                       (FailureUnit.SENSOR_MAG, "mag_frd_gauss"),
                                       (FailureUnit.SENSOR_BARO, "baro_alt_m")])
def test_sensor_stuck_freezes_the_value(tmp_path, unit, attr):
    """Stuck while the vehicle climbs and turns: the reading keeps its value; OK unfreezes."""
    sim = _hover_sim(tmp_path, "[sensors]\nnoise = true\n")
    v = sim.vehicle(0)
    s = sim.simulation.sensors
    sim.run_until(1.0)
    assert v.inject_failure(unit, FailureType.STUCK).accepted
    frozen = np.array(getattr(s, attr)[0], copy=True)
    v.command(cmd.Reposition(north_m=0.0, east_m=0.0, down_m=-14.0, yaw_rad=1.0))
    readings = []
    for _ in range(20):
        sim.run_for(0.1)
        readings.append(np.array(getattr(s, attr)[0], copy=True))
    assert all(np.array_equal(r, frozen) for r in readings)
    assert v.inject_failure(unit, FailureType.OK).accepted
    sim.run_for(0.2)
    assert not np.array_equal(getattr(s, attr)[0], frozen)


def test_sensor_garbage_and_wrong(tmp_path):
    sim = _hover_sim(tmp_path)
    v = sim.vehicle(0)
    s = sim.simulation.sensors
    sim.run_until(1.0)
    healthy = s.baro_alt_m[0]
    assert v.inject_failure(FailureUnit.SENSOR_BARO, FailureType.WRONG, value=50.0).accepted
    sim.run_for(0.2)
    assert abs(s.baro_alt_m[0] - healthy - 50.0) < 0.1
    assert v.inject_failure(FailureUnit.SENSOR_ACCEL, FailureType.GARBAGE).accepted
    values = []
    for _ in range(10):
        sim.run_for(0.004)
        values.append(s.accel_frd_mps2[0].copy())
    assert np.std(values, axis=0).min() > 5.0    # nothing like a hovering IMU's 0.05 m/s^2
    assert v.inject_failure(FailureUnit.SENSOR_GPS, FailureType.WRONG).accepted
    sim.run_for(0.2)
    assert abs(s.gps_lat_deg[0] - sim.simulation.home.latitude - 1.0) < 1e-3   # PX4's +1 deg


def test_battery_low_shows_in_telemetry(tmp_path):
    sim = _hover_sim(tmp_path)
    v = sim.vehicle(0)
    sim.run_until(1.0)
    healthy = sim.simulation.snapshot(0)
    assert v.inject_failure(FailureUnit.SYSTEM_BATTERY, FailureType.WRONG, value=0.1).accepted
    sim.run_for(0.1)
    low = sim.simulation.snapshot(0)
    assert abs(low.battery_remaining - 0.1) < 1e-9
    assert low.battery_voltage_v < healthy.battery_voltage_v - 2.0   # 4 cells x 0.63 V
    assert v.inject_failure(FailureUnit.SYSTEM_BATTERY, FailureType.OFF).accepted
    sim.run_for(0.1)
    assert sim.simulation.snapshot(0).battery_remaining == 0.0
    from sitl.links.mavlink.messages import battery_status, sys_status
    from sitl.links.mavlink.messages import LinkContext
    ctx = LinkContext(1, [0, 1, 2, 3], 0, 488.0, 47.0, 8.0)
    snap = sim.simulation.snapshot(0)
    assert battery_status(snap, ctx).battery_remaining == 0
    assert sys_status(snap, ctx).battery_remaining == 0
    assert v.inject_failure(FailureUnit.SYSTEM_BATTERY, FailureType.OK).accepted
    sim.run_for(0.1)
    assert sim.simulation.snapshot(0).battery_remaining > 0.9


def test_reboot_heals_every_fault(tmp_path):
    sim = _hover_sim(tmp_path, "[params]\nSYS_FAILURE_EN = 1\n")
    v = sim.vehicle(0)
    s = sim.simulation
    assert v.inject_failure(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 0).accepted
    assert v.inject_failure(FailureUnit.SENSOR_GPS, FailureType.OFF).accepted
    assert v.inject_failure(FailureUnit.SYSTEM_BATTERY, FailureType.OFF).accepted
    sim.run_until(3.0)
    # every fault is active: all rotors stopped (it fell), no GPS fix, an empty battery
    assert (v.rotor_speeds_radps == 0.0).all() and v.truth.pos_ned_m[2] == 0.0
    assert s.sensors.gps_fix_type[0] == 0
    assert s.snapshot(0).battery_remaining == 0.0
    assert v.command(cmd.Disarm(force=True)).accepted
    assert v.command(cmd.Reboot()).accepted
    sim.run_for(0.3)
    assert s.rotor_health[0].tolist() == [1.0] * 4
    assert s.sensors.gps_fix_type[0] == 3
    assert s.snapshot(0).battery_remaining > 0.9
    assert v.command(cmd.Arm()).accepted            # the rotors really turn again
    sim.run_for(0.1)
    assert (v.rotor_speeds_radps > 0.0).all()


# ------------------------------------------------------------------------- the timeline
def test_faults_timeline_applies_at_its_time(tmp_path):
    sim = _hover_sim(tmp_path, """
[[faults]]
t = 2.0
kind = "off"
target = "gps"
[[faults]]
t = 3.0
kind = "slow"
target = "motor"
instance = 4
value = 0.7
""")
    s = sim.simulation
    sim.run_until(1.996)
    assert s.sensors.gps_fix_type[0] == 3
    sim.run_until(2.2)
    assert s.sensors.gps_fix_type[0] == 0
    assert s.rotor_health[0, 3] == 1.0
    sim.run_until(2.996)
    assert s.rotor_health[0, 3] == 1.0
    sim.run_until(3.004)
    assert s.rotor_health[0, 3] == 0.7
    assert any("Failure injected: motor 4 slow" in n.text for n in sim.vehicle(0).events())


@pytest.mark.parametrize("body,needle", [
    ('[[faults]]\nt = 1.0\nkind = "stuck"\ntarget = "motor"\n', "faults[0]"),
    ('[[faults]]\nt = 1.0\nkind = "off"\ntarget = "lidar"\n', "faults[0].target"),
    ('[[faults]]\nt = 1.0\nkind = "wrong"\ntarget = "battery"\nvalue = 3.0\n', "faults[0]"),
    ('[wind]\nmean = [1.0, 2.0]\n', "wind.mean"),
    ('[wind]\nturbulence = -1.0\n', "wind.turbulence"),
])
def test_bad_faults_and_wind_give_one_line(tmp_path, body, needle):
    with pytest.raises(ConfigError) as exc:
        load_scenario(_scenario(tmp_path, body))
    text = str(exc.value)
    assert "\n" not in text and needle in text and "s.toml" in text


# ------------------------------------------------------------------------------ wind
def _predicted_peak_offset_m(force_n: float, mass_kg: float, p) -> float:
    """Peak displacement of the position/velocity cascade under a step force, from its gains.

    Point mass, the controller's acceleration demand realised at once (the attitude loop is
    ~10x faster than the velocity loop): v_sp = -MPC_XY_P x; e = v_sp - v;
    a = MPC_XY_VEL_P_ACC e + I - MPC_XY_VEL_D_ACC dv/dt; dI = (1 - e^2) MPC_XY_VEL_I_ACC e dt
    (the kernel's i-factor); x'' = F/m + a.  The integrator removes the steady-state offset,
    so the figure to check is the peak."""
    kp, kv, ki, kd = (p["MPC_XY_P"], p["MPC_XY_VEL_P_ACC"], p["MPC_XY_VEL_I_ACC"],
                      p["MPC_XY_VEL_D_ACC"])
    dt = 0.004
    x = v = v_prev = integ = peak = 0.0
    for _ in range(int(10.0 / dt)):
        e = -kp * x - v
        a = kv * e + integ - kd * (v - v_prev) / dt
        v_prev = v
        if 1.0 - e * e > 0.0:
            integ += (1.0 - e * e) * ki * e * dt
        v += (force_n / mass_kg + a) * dt
        x += v * dt
        peak = max(peak, x)
    return peak


def _north_track(sim: Sim, t_end_s: float) -> np.ndarray:
    xs = []
    while sim.t_s < t_end_s - 1e-9:
        sim.run_for(0.02)
        xs.append(sim.vehicle(0).truth.pos_ned_m[0])
    return np.array(xs)


def test_wind_displaces_hover_as_the_controller_predicts(tmp_path):
    """A steady 8 m/s wind from the south on a vehicle holding position at 10 m.

    Drag on the resting vehicle: F = c |w| w = 0.03 * 8^2 = 1.92 N north (seed_x's default
    drag_coefficient).  The hold's disturbance rejection, derived from the position P and
    velocity PID gains (_predicted_peak_offset_m), predicts a peak offset of ~0.34 m downwind
    and none in steady state (the velocity integrator takes the force over).  The simulated
    flight must match the prediction within 20 % (the attitude loop's lag is not in it), and
    match a run with the equal constant external force within 10 % (drag shrinks slightly as
    the vehicle moves downwind, so the wind run peaks a little lower)."""
    wind = _north_track(_hover_sim(tmp_path, "[wind]\nmean = [8.0, 0.0, 0.0]\n"), 10.0)
    push_sim = Sim.from_scenario(_scenario(tmp_path, """[[disturbances]]
force = [1.92, 0.0, 0.0]
frame = "world"
""", "push.toml"))
    push = _north_track(push_sim, 10.0)
    p = push_sim.simulation.params[0]
    predicted = _predicted_peak_offset_m(1.92, 1.4, p)
    assert 0.25 < predicted < 0.45
    assert abs(wind.max() - predicted) < 0.2 * predicted, (wind.max(), predicted)
    assert abs(push.max() - predicted) < 0.2 * predicted, (push.max(), predicted)
    assert abs(wind.max() - push.max()) < 0.1 * push.max()
    assert abs(wind[-1]) < 0.05            # integrator: no steady-state offset


def test_gust_and_turbulence_are_seeded():
    """Gust: 1 - cos, peak at mid-duration.  Turbulence: seeded, ~sigma per axis."""
    cfg = WindConfig(mean=[2.0, 0.0, 0.0], turbulence=1.0, turbulence_length=2.0,
                     gusts=[{"start": 1.0, "duration": 2.0, "velocity": [0.0, 4.0, 0.0]}])
    a, b = WindModel(cfg, 2, seed=7), WindModel(cfg, 2, seed=7)
    wa = np.array([a.sample(k * 0.004, 0.004).copy() for k in range(25000)])
    wb = np.array([b.sample(k * 0.004, 0.004).copy() for k in range(25000)])
    assert np.array_equal(wa, wb)
    assert not np.array_equal(wa[0], WindModel(cfg, 2, seed=8).sample(0.0, 0.004))
    assert 0.8 < wa[:, 0, 2].std() < 1.2 and abs(wa[:, 1, 0].mean() - 2.0) < 0.4
    assert np.allclose(a.gust_ned_mps(2.0), [0.0, 4.0, 0.0])
    assert np.allclose(a.gust_ned_mps(0.5), 0.0) and np.allclose(a.gust_ned_mps(3.5), 0.0)


def test_wind_run_is_deterministic(tmp_path):
    body = "[wind]\nmean = [3.0, 1.0, 0.0]\nturbulence = 1.0\n" \
        "[[wind.gusts]]\nstart = 1.0\nduration = 1.0\nvelocity = [0.0, 5.0, 0.0]\n"
    runs = []
    for _ in range(2):
        sim = _hover_sim(tmp_path, body)
        sim.run_until(3.0)
        runs.append(sim.simulation.truth[0].copy())
    assert np.array_equal(runs[0], runs[1])
    assert np.hypot(runs[0][0], runs[0][1]) > 0.02   # the wind moved it off its hold
