"""Orbit, manual control and Follow Target flown by the real mavsdk 4.x client over loopback,
with a pymavlink ground station on the GCS link watching (its log carries sim time)."""

from __future__ import annotations

import asyncio
import math
import threading
import time

import numpy as np
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.follow_me import FollowMeAsync
from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from mavsdk.logging import log_subscribe
from mavsdk.plugins.action import OrbitYawBehavior
from mavsdk.plugins.follow_me import Config, TargetLocation

from async_helpers import connect_autopilot, poll
from conftest import HOME, M
from live_vehicle import live_vehicle
from sitl.sensors.geo import ned_to_geodetic

log_subscribe(lambda level, msg, file, line: True)
ORBIT_CUSTOM_MODE = (3 << 16) | (1 << 24)       # PX4: POSCTL main mode, ORBIT sub mode
FOLLOW_CUSTOM_MODE = (4 << 16) | (8 << 24)      # PX4: AUTO main mode, FOLLOW_TARGET sub mode
RTL_CUSTOM_MODE = (4 << 16) | (5 << 24)
HOLD_CUSTOM_MODE = (4 << 16) | (3 << 24)


async def _airborne(system, altitude_m: float) -> tuple[ActionAsync, TelemetryAsync]:
    act, tel = ActionAsync(system), TelemetryAsync(system)
    await poll(tel.health_all_ok, 10.0)
    await act.set_takeoff_altitude(altitude_m)
    await act.arm()
    await act.takeoff()

    async def up():
        return (await tel.position()).relative_altitude_m > altitude_m - 0.3

    await poll(up, 30.0)
    return act, tel


def _positions(c, since: int) -> tuple[np.ndarray, np.ndarray]:
    """(sim times, NED positions) of the LOCAL_POSITION_NED the GCS link received."""
    msgs = c.messages("LOCAL_POSITION_NED", since=since)
    return (np.array([m.time_boot_ms * 1e-3 for m in msgs]),
            np.array([(m.x, m.y, m.z) for m in msgs], dtype=float).reshape(-1, 3))


# --------------------------------------------------------------------------------- orbit
async def _orbit(v, c) -> None:
    mavsdk, system = await connect_autopilot(v.mavsdk_address)
    act, tel = await _airborne(system, 10.0)
    lat, lon, alt = ned_to_geodetic(50.0, 0.0, -15.0, *HOME)   # 50 m north, 15 m up
    mark = c.mark()
    await act.do_orbit(10.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, lat, lon, alt)
    c.heartbeat(lambda m: m.custom_mode == ORBIT_CUSTOM_MODE, 5.0, mark)

    def circled() -> bool:   # 30 s of sim time after reaching the circle
        t, p = _positions(c, mark)
        on = np.abs(np.hypot(p[:, 0] - 50.0, p[:, 1]) - 10.0) < 1.0
        return bool(on.any()) and t[-1] - t[np.argmax(on)] > 30.0

    c.until(circled, 90.0, "30 s on the circle")
    status = c.messages("ORBIT_EXECUTION_STATUS", since=mark)
    await act.return_to_launch()
    c.heartbeat(lambda m: m.custom_mode == RTL_CUSTOM_MODE, 5.0)
    ended = c.mark()
    time.sleep(1.0)                                    # 8 s of sim time in Return
    after = c.messages("ORBIT_EXECUTION_STATUS", since=ended)
    del mavsdk

    t, p = _positions(c, mark)
    on = np.abs(np.hypot(p[:, 0] - 50.0, p[:, 1]) - 10.0) < 1.0
    start = t[np.argmax(on)] + 5.0           # settled on the circle
    w = (t >= start) & (t <= start + 22.0)
    radius = np.hypot(p[w, 0] - 50.0, p[w, 1])
    assert t[w][-1] - t[w][0] >= 20.0
    assert np.all(np.abs(radius - 10.0) <= 1.5), (radius.min(), radius.max())
    assert np.all(np.abs(-p[w, 2] - 15.0) <= 1.0)                       # commanded altitude
    sweep = np.unwrap(np.arctan2(p[w, 1], p[w, 0] - 50.0))
    assert math.degrees(sweep[-1] - sweep[0]) >= 180.0                  # clockwise (+)
    assert len(status) >= 20
    s = status[-1]
    assert abs(s.radius - 10.0) < 1e-3 and s.frame == M.MAV_FRAME_GLOBAL
    assert abs(s.x * 1e-7 - lat) < 2e-7 and abs(s.y * 1e-7 - lon) < 2e-7
    assert abs(s.z - alt) < 0.01
    assert not after                                   # the status stops with the orbit


def test_mavsdk_do_orbit_flies_the_circle_streams_its_status_and_return_ends_it(mavlink):
    with live_vehicle(speed_factor=8.0) as v:
        c = mavlink(v.pymavlink_address)
        asyncio.run(asyncio.wait_for(_orbit(v, c), 150.0))


# ------------------------------------------------------------------------ manual control
class _Sticks:
    """MAVSDK's set_manual_control_input at 25 Hz of wall time (QGroundControl's rate) from
    a task, with the sticks of the moment (x pitch, y roll, z throttle 0..1, r yaw)."""

    def __init__(self, manual: ManualControlAsync) -> None:
        self.manual = manual
        self.xyzr = (0.0, 0.0, 0.5, 0.0)
        self.last_sent = 0.0
        self._task: asyncio.Task | None = None

    async def _run(self) -> None:
        while True:
            await self.manual.set_manual_control_input(*self.xyzr)
            self.last_sent = time.monotonic()
            await asyncio.sleep(0.04)

    def start(self) -> None:
        self._task = asyncio.ensure_future(self._run())

    async def stop(self) -> None:
        assert self._task is not None
        self._task.cancel()
        await asyncio.gather(self._task, return_exceptions=True)


async def _sim_window(c, since: int, seconds: float) -> list:
    """The LOCAL_POSITION_NED since the mark once they span `seconds` of sim time (waiting
    on the event loop: the stick task keeps sending meanwhile)."""
    async def enough():
        msgs = c.messages("LOCAL_POSITION_NED", since=since)
        return len(msgs) > 1 and (msgs[-1].time_boot_ms - msgs[0].time_boot_ms) * 1e-3 >= \
            seconds and msgs
    return await poll(enough, 60.0, 0.02)


async def _command(c, *args: float):
    """c.command off the event loop (the stick task must keep sending)."""
    return await asyncio.get_running_loop().run_in_executor(None, lambda: c.command(*args))


async def _manual(v, c) -> None:
    # a loaded machine can stall this client for a second: a longer loss time than PX4's
    # 0.5 s keeps the stream alive while it is being sent
    c.set_param("COM_RC_LOSS_T", 3.0)
    mavsdk, system = await connect_autopilot(v.mavsdk_address)
    act, tel = await _airborne(system, 10.0)
    sticks = _Sticks(ManualControlAsync(system))
    sticks.start()
    await asyncio.sleep(0.2)
    await sticks.manual.start_position_control()
    await poll(lambda: _mode_is(tel, FlightMode.POSCTL), 5.0)

    hold = await _sim_window(c, c.mark(), 10.0)                 # centred sticks: hold
    p = np.array([(m.x, m.y, m.z) for m in hold])
    assert np.max(np.linalg.norm(p - p[0], axis=1)) < 1.0

    sticks.xyzr = (1.0, 0.0, 0.5, 0.0)                    # full forward pitch (heading north)
    fwd = await _sim_window(c, c.mark(), 6.0)
    assert max(m.vx for m in fwd) >= 0.8 * 10.0            # MPC_VEL_MANUAL
    assert max(abs(m.vy) for m in fwd) < 0.5

    sticks.xyzr = (0.0, 0.0, 1.0, 0.0)                    # throttle up: climb
    up = await _sim_window(c, c.mark(), 3.0)
    assert min(m.vz for m in up) < -2.5                    # MPC_Z_VEL_MAX_UP 3 m/s
    assert up[-1].z < up[0].z - 3.0

    sticks.xyzr = (0.0, 0.0, 0.5, 0.0)
    await sticks.manual.start_altitude_control()
    await poll(lambda: _mode_is(tel, FlightMode.ALTCTL), 5.0)
    await _sim_window(c, c.mark(), 2.0)                   # (the climb brakes)
    alt = await _sim_window(c, c.mark(), 4.0)             # centred: the altitude is held
    assert abs(alt[-1].z - alt[0].z) < 0.3
    sticks.xyzr = (0.5, 0.0, 0.5, 0.0)                    # half pitch: an acceleration north
    acc = await _sim_window(c, c.mark(), 2.0)
    assert acc[-1].vx - acc[0].vx > 2.0 * 0.5 * 9.81 * math.tan(math.radians(35.0)) * 0.6
    sticks.xyzr = (0.0, 0.0, 0.5, 0.0)

    # MAVSDK has no Stabilized: the ground station sets it (PX4's main mode 7)
    assert (await _command(c, M.MAV_CMD_DO_SET_MODE, 1, 7)).result == M.MAV_RESULT_ACCEPTED
    await poll(lambda: _mode_is(tel, FlightMode.STABILIZED), 5.0)
    sticks.xyzr = (0.0, 0.5, 0.5, 0.0)                    # half right roll: half the tilt
    mark = c.mark()
    await _sim_window(c, mark, 2.0)
    roll = c.messages("ATTITUDE", since=mark)[-1].roll
    assert abs(math.degrees(roll) - 0.5 * 35.0) < 3.0      # MPC_MAN_TILT_MAX

    sticks.xyzr = (0.0, 0.0, 0.5, 0.0)
    assert (await _command(c, M.MAV_CMD_DO_SET_MODE, 1, 3)).result == M.MAV_RESULT_ACCEPTED
    await poll(lambda: _mode_is(tel, FlightMode.POSCTL), 5.0)
    mark = c.mark()
    await sticks.stop()                                   # the stream stops
    stopped = sticks.last_sent
    lost = c.expect_text("Manual control lost", 10.0, mark)
    assert c.arrival(lost) - stopped >= 3.0                # COM_RC_LOSS_T of wall time
    c.expect_text("Failsafe: manual control lost, returning", 2.0, mark)
    c.heartbeat(lambda m: m.custom_mode == RTL_CUSTOM_MODE, 5.0, mark)
    del mavsdk


async def _mode_is(tel: TelemetryAsync, mode: FlightMode) -> bool:
    return await tel.flight_mode() == mode


def test_mavsdk_manual_control_position_altitude_stabilized_and_stick_loss(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        asyncio.run(asyncio.wait_for(_manual(v, c), 150.0))


# --------------------------------------------------------------------------- follow me
SQUARE_SIDE_M = 40.0
TARGET_SPEED_MPS = 3.0


def square_target(t_s: float) -> tuple[float, float]:
    """A target walking a 40 m square at 3 m/s from (10, 0) north first (NED m)."""
    s = (TARGET_SPEED_MPS * max(t_s, 0.0)) % (4 * SQUARE_SIDE_M)
    k, f = divmod(s, SQUARE_SIDE_M)
    corners = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)]
    (a0, a1), (b0, b1) = corners[int(k)], corners[int(k) + 1]
    return (10.0 + SQUARE_SIDE_M * (a0 + (b0 - a0) * f / SQUARE_SIDE_M),
            SQUARE_SIDE_M * (a1 + (b1 - a1) * f / SQUARE_SIDE_M))


class _Pump:
    """Advance a lockstep vehicle's clock from a thread, 50 ms of sim time at a time, while a
    MAVSDK client discovers it and is answered (what a real-time clock would do)."""

    running: list["_Pump"] = []

    def __init__(self, v) -> None:
        self.v = v
        _Pump.running.append(self)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self.v.run_for(0.05)
        except Exception:   # the vehicle is gone (the test failed): stop stepping
            return

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        if self in _Pump.running:
            _Pump.running.remove(self)

    @classmethod
    def stop_all(cls) -> None:
        """(a failed test leaves no thread stepping a stopped vehicle)"""
        for pump in list(cls.running):
            pump.stop()


async def _follow(v, c) -> None:
    pump = _Pump(v)
    mavsdk, system = await connect_autopilot(v.mavsdk_address)
    act, tel = await _airborne(system, 2.5)
    follow = FollowMeAsync(system)
    await follow.set_config(Config(follow_height_m=10.0, follow_distance_m=6.0,
                                   responsiveness=0.1,
                                   altitude_mode=Config.FollowAltitudeMode.CONSTANT,
                                   max_tangential_vel_m_s=5.0, follow_angle_deg=180.0))
    assert abs(c.get_param("FLW_TGT_DST") - 6.0) < 1e-6
    assert abs(c.get_param("FLW_TGT_HT") - 10.0) < 1e-6
    mark = c.mark()
    await follow.start()
    c.heartbeat(lambda m: m.custom_mode == FOLLOW_CUSTOM_MODE, 5.0, mark)
    await poll(follow.is_active, 5.0)        # (MAVSDK's own view of the heartbeat)
    pump.stop()
    # the clock stands while the target is sent: its position at 5 Hz of sim time, exact
    t0 = v.sim_time_s
    while (t := v.sim_time_s - t0) < 60.0:
        n, e = square_target(t)
        lat, lon, alt = ned_to_geodetic(n, e, 0.0, *HOME)
        follow._plugin.set_target_location(TargetLocation(lat, lon, alt, 0.0, 0.0, 0.0))
        time.sleep(0.003)                      # (on the vehicle's inbox before the step)
        v.run_for(0.2)
    pump = _Pump(v)
    await follow.stop()
    stopped = c.mark()
    c.heartbeat(lambda m: m.custom_mode == HOLD_CUSTOM_MODE, 5.0, stopped)
    held = await _sim_window(c, stopped, 8.0)
    pump.stop()
    del mavsdk

    t, p = _positions(c, mark)
    t = t - t0
    w = (t > 15.0) & (t < 60.0)                     # after catching up: three corners
    target = np.array([square_target(x) for x in t[w]])
    dist = np.hypot(p[w, 0] - target[:, 0], p[w, 1] - target[:, 1])
    bad = np.abs(dist - 6.0) > 1.5
    assert not bad.any(), (dist.min(), dist.max(), t[w][bad][:3], c.texts(0))
    assert np.all(np.abs(-p[w, 2] - 10.0) <= 1.0)
    late = np.array([(m.x, m.y) for m in held if m.time_boot_ms >= held[-1].time_boot_ms - 4000])
    assert np.max(np.hypot(*(late - late[0]).T)) < 0.3           # stop() holds there


def test_mavsdk_follow_me_keeps_distance_and_height_behind_a_target_on_a_square(mavlink):
    # lockstep: the target's positions are exact functions of sim time, whatever the load
    with live_vehicle(lockstep=True) as v:
        c = mavlink(v.pymavlink_address)
        try:
            asyncio.run(asyncio.wait_for(_follow(v, c), 150.0))
        finally:
            _Pump.stop_all()


# --------------------------------------------------------------------------- bad input
def test_bad_orbit_follow_target_and_stick_messages_are_refused_or_clamped_saying_why(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        mark = c.mark()
        ack = c.command(M.MAV_CMD_DO_ORBIT, 10.0, 2.0, 0.0, math.nan, 47.4, 8.5, 500.0)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED          # on the ground
        c.expect_text("Orbit denied: not in air", 3.0, mark)
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
                         math.nan).result == M.MAV_RESULT_ACCEPTED
        c.expect_text("Takeoff complete", 15.0, mark)
        for params, text in (((math.inf, 2.0, 0.0), "Orbit denied: infinite parameter"),
                             ((10.0, 2.0, 9.0), "Orbit denied: yaw behaviour 9"),
                             ((10.0, 2.0, 0.0, math.nan, 95.0, 8.5), "Orbit denied: bad coord")):
            mark = c.mark()
            ack = c.command(M.MAV_CMD_DO_ORBIT, *params)
            assert ack.result == M.MAV_RESULT_DENIED
            c.expect_text(text, 3.0, mark)
        mark = c.mark()
        c.mav.follow_target_send(0, 1, 910_000_000, 85_000_000, 500.0, [0.0] * 3, [0.0] * 3,
                                 [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, 0)
        c.expect_text("FOLLOW_TARGET ignored: bad coordinates", 3.0, mark)
        # sticks beyond their ranges are clamped: full forward, never more
        assert c.command(M.MAV_CMD_DO_SET_MODE, 1, 3).result == M.MAV_RESULT_ACCEPTED
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            c.mav.manual_control_send(1, 32767, 0, 500, 0, 0)
            time.sleep(0.04)
        fast = max(m.vx for m in c.messages("LOCAL_POSITION_NED", since=mark))
        assert 7.0 < fast <= 10.5                                     # MPC_VEL_MANUAL
        assert v.proc.poll() is None and "Traceback" not in v.stderr
