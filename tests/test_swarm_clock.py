"""Many vehicles in one `sitl run`, clock control (lockstep, speed factor, pause) and
determinism, with real sockets and the real MAVSDK and pymavlink clients."""

from __future__ import annotations

import asyncio
import os
import re
import subprocess
import sys
import time

import pytest
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.logging import log_subscribe

from async_helpers import connect_autopilot, negate, poll
from conftest import M, quiet
from live_vehicle import ROOT, free_udp_ports, live_vehicle
from sitl.testing.ports import free_udp_port_blocks
from sitl.links.control import ControlClient

# CPU-heavy or timing-sensitive: one xdist worker runs this group in turn (make test uses
# --dist loadgroup), so a 20x clock is never starved by a 12-vehicle world next door
pytestmark = pytest.mark.xdist_group("heavy")

log_subscribe(lambda level, msg, file, line: True)
READY = re.compile(r"vehicle (\d+) ready \(sysid (\d+), component 1, instance (\d+), start NED "
                   r"(\S+) m\): API udp 127\.0\.0\.1:(\d+) -> 127\.0\.0\.1:(\d+) .*GCS udp "
                   r"127\.0\.0\.1:(\d+) -> 127\.0\.0\.1:(\d+)")
COUNT = 10
STREAMS = [getattr(M, f"MAVLINK_MSG_ID_{name}") for name in (   # PX4's default streams
    "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
    "HIGHRES_IMU", "ODOMETRY", "GPS_RAW_INT", "SYS_STATUS", "EXTENDED_SYS_STATE",
    "BATTERY_STATUS", "HOME_POSITION", "ALTITUDE", "VFR_HUD", "SERVO_OUTPUT_RAW",
    "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "SYSTEM_TIME", "SCALED_PRESSURE",
    "MISSION_CURRENT")]




@pytest.fixture(scope="module")
def swarm():
    with live_vehicle(count=COUNT, speed_factor=4.0) as v:
        yield v


def test_ready_lines_name_every_vehicle_and_the_ports_answer_as_printed(swarm, mavlink):
    parsed = [READY.search(line) for line in swarm.ready_lines]
    assert all(parsed), swarm.ready_lines
    starts = set()
    for k, m in enumerate(parsed):
        sysid, instance = int(m.group(2)), int(m.group(3))
        assert (int(m.group(1)), sysid, instance) == (k + 1, k + 1, k)
        assert int(m.group(5)) == swarm.api_local + k and int(m.group(6)) == swarm.api_port + k
        assert int(m.group(7)) == swarm.gcs_local + k and int(m.group(8)) == swarm.gcs_port
        starts.add(m.group(4))
    assert len(starts) == COUNT   # spawn points spread: no two vehicles start at one spot
    # every printed API port carries exactly its vehicle; the GCS port carries all of them
    for k in (0, 4, COUNT - 1):
        conn = mavlink(f"udpin:127.0.0.1:{swarm.api_port + k}")   # (after a HEARTBEAT)
        conn.until(lambda: len(conn.log) >= 100, 5.0, "100 messages")
        assert {m.get_srcSystem() for m in conn.messages()} == {k + 1}
    conn = mavlink(f"udpin:127.0.0.1:{swarm.gcs_port}")
    conn.until(lambda: len({m.get_srcSystem() for m in conn.messages("HEARTBEAT")}) == COUNT,
               10.0, "a HEARTBEAT of every vehicle")
    assert {m.get_srcSystem() for m in conn.messages("HEARTBEAT")} == set(range(1, COUNT + 1))


async def _fly_one(address: str, sysid: int, altitude_m: float) -> float:
    mavsdk, system = await connect_autopilot(address)
    tel, act, par = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)
    await poll(tel.health_all_ok, 5.0)
    assert await par.get_param_int("MAV_SYS_ID") == sysid
    await act.set_takeoff_altitude(altitude_m)
    await act.arm()
    await act.takeoff()

    async def there():
        return abs((await tel.position()).relative_altitude_m - altitude_m) < 0.3

    await poll(there, 30.0)
    alt = (await tel.position()).relative_altitude_m
    await act.land()
    await poll(lambda: negate(tel.armed), 40.0)
    del mavsdk
    return alt




def test_two_mavsdk_clients_fly_two_vehicles_of_ten_at_the_same_time(swarm, mavlink):
    async def both():
        return await asyncio.gather(
            _fly_one(swarm.mavsdk_address_of(2), 3, 3.0),
            _fly_one(swarm.mavsdk_address_of(7), 8, 6.0))

    alt3, alt8 = asyncio.run(asyncio.wait_for(both(), 120.0))
    assert abs(alt3 - 3.0) < 0.3 and abs(alt8 - 6.0) < 0.3
    # the others never moved: a listener on vehicle 5's API port sees it on the ground
    conn = mavlink(f"udpin:127.0.0.1:{swarm.api_port + 4}")
    pos = conn.expect("LOCAL_POSITION_NED", since=0)
    assert abs(pos.z) < 0.01 and {m.get_srcSystem() for m in conn.messages()} == {5}
    assert swarm.proc.poll() is None


def _sitl(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sitl", "run", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def _private_ports() -> list[str]:
    api, api_local, gcs, gcs_local = free_udp_port_blocks(4, 8)   # (a swarm's port bases)
    return ["--api-port-base", str(api), "--api-local-base", str(api_local), "--gcs-port",
            str(gcs), "--gcs-local-base", str(gcs_local)]


def _wait_control(port: int, proc: subprocess.Popen) -> ControlClient:
    assert proc.stdout is not None
    for _ in range(5):
        line = proc.stdout.readline()
        if "control udp" in line:
            return ControlClient(port)
    raise AssertionError(f"no control line; stderr: {proc.stderr.read() if proc.stderr else ''}")


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    return out


def test_lockstep_step_advances_exactly_n_physics_steps():
    (port,) = free_udp_ports(1)
    proc = _sitl("--lockstep", "--control-port", str(port), *_private_ports())
    try:
        c = _wait_control(port, proc)
        s0 = c.status()
        assert s0["mode"] == "lockstep" and s0["physics_steps"] == 0 and s0["t_us"] == 0
        time.sleep(0.3)
        assert c.status()["physics_steps"] == 0   # nothing moves unless told
        for n in (1, 3, 4, 250, 7):
            before = c.status()
            after = c.step(n)
            assert after["physics_steps"] - before["physics_steps"] == n
            assert after["t_us"] - before["t_us"] == n * 1000
        done = c.run_until(2.0)
        assert done["t_us"] == 2_000_000 and done["physics_steps"] == 2000
        with pytest.raises(RuntimeError, match="integer"):
            c.request("step", n="ten")
        with pytest.raises(RuntimeError, match=">= 0"):
            c.step(-3)
        with pytest.raises(RuntimeError, match="unknown op"):
            c.request("warp")
        c.sock.sendto(b"\xff{not json", c.addr)            # garbage: refused, counted, alive
        assert b"bad request" in c.sock.recv(4096)
        after = c.step(1)
        assert after["physics_steps"] == 2001 and after["bad_requests"] == 1
        c.close()
    finally:
        out = _stop(proc)
    assert "stopped at t = 2.001 s simulated (2001 physics steps)" in out


def _busy_s(pid: int) -> float:
    """Seconds the process's main (simulation) thread has spent on a CPU or waiting for one."""
    on_cpu_ns, waiting_ns, _ = open(f"/proc/{pid}/task/{pid}/schedstat").read().split()
    return (int(on_cpu_ns) + int(waiting_ns)) * 1e-9


def test_speed_factor_20_measured_over_20_simulated_seconds(tmp_path, mavlink):
    """Sim time against the wall clock at 20x, from the clock channel's status, which reads
    the simulation time and the wall time the run has spent (run_wall_s) under one lock: no
    network delay in the figures.  Checked at every sample, not just once.  The pacer is the
    subject, not the CPU: 250 Hz physics (one step per control period) and no telemetry
    streams (at 20x they are most of the work) leave a loaded machine room to keep up, and
    where it cannot, the kernel says whether the simulation was starved or asleep."""
    scenario = tmp_path / "light.toml"
    scenario.write_text(f'vehicle = "{(ROOT / "configs" / "vehicles" / "seed_x.toml").as_posix()}"'
                        "\n[run]\nduration = 60.0\ndt = 0.004\ncontrol_rate = 250.0\n")
    (port,) = free_udp_ports(1)
    ports = _private_ports()
    proc = _sitl("--config", str(scenario), "--speed-factor", "20", "--control-port", str(port),
                 *ports)
    try:
        c = _wait_control(port, proc)
        for link in (ports[1], ports[5]):            # the API link's and the GCS link's port
            quiet(mavlink(f"udpin:127.0.0.1:{link}"), STREAMS)
        c.status()
        time.sleep(0.3)  # past start-up
        busy0, w0, s0 = _busy_s(proc.pid), time.perf_counter(), c.status()
        samples = [s0]
        while samples[-1]["t_us"] - s0["t_us"] < 20_000_000:
            time.sleep(0.01)
            samples.append(c.status())
        w1, s1, busy1 = time.perf_counter(), samples[-1], _busy_s(proc.pid)
        # sim time ahead of 20 x the wall time since the start, at each sample (s of sim time)
        ahead = [s["t_us"] * 1e-6 - 20.0 * s["run_wall_s"] for s in samples]
        # never ahead: the pacer sleeps after every control period, so sim time leads by at
        # most one period (4 ms of sim time)
        assert max(ahead) <= 0.004 + 1e-4, max(ahead)
        # and never behind for want of pacing: at the window's end (its last 20 samples) it
        # is caught up (within 0.2 s of sim time, 10 ms of wall time: a sample may catch it
        # just descheduled), or else only a starved CPU held it back: then the simulation
        # thread never slept (it ran or waited for a CPU, >= 90 % of the window; the kernel's
        # schedstat).  A pacer at 19x would be 1.5 s behind and asleep a third of the time.
        busy = (busy1 - busy0) / (w1 - w0)
        assert max(ahead[-20:]) >= -0.2 or busy >= 0.9, (max(ahead[-20:]), busy)
        # the vehicle's wall clock is the client's: the window took as long for both (up to
        # the two status round trips, which a starved process may answer late)
        assert abs((w1 - w0) - (s1["run_wall_s"] - s0["run_wall_s"])) < 0.2
        # the clock's own figure, cumulative since the run began, says the same
        assert abs(s1["achieved_speed_factor"] * s1["run_wall_s"] - s1["t_us"] * 1e-6) < 1e-3
        c.close()
    finally:
        _stop(proc)


def test_pause_and_resume_keep_a_mavsdk_client_connected():
    (port,) = free_udp_ports(1)
    api, api_local, gcs, gcs_local = free_udp_ports(4)
    proc = _sitl("--speed-factor", "5", "--control-port", str(port), "--api-port-base",
                 str(api), "--api-local-base", str(api_local), "--gcs-port", str(gcs),
                 "--gcs-local-base", str(gcs_local))

    async def run(c: ControlClient) -> None:
        mavsdk, system = await connect_autopilot(f"udpin://0.0.0.0:{api}")
        tel, par = TelemetryAsync(system), ParamAsync(system)
        await poll(tel.health_all_ok, 5.0)
        paused_at = c.pause()["t_us"]
        states = []
        loop = asyncio.get_running_loop()
        end = loop.time() + 5.0           # longer than MAVSDK's 3 s heartbeat timeout
        while loop.time() < end:
            states.append(await system.is_connected())
            await asyncio.sleep(0.1)
        assert all(states) and len(states) > 30
        assert c.status()["t_us"] == paused_at          # time really stood still
        assert await par.get_param_int("MAV_SYS_ID") == 1   # and the vehicle still answers
        assert c.resume()["paused"] is False
        t_before = c.status()["t_us"]
        await asyncio.sleep(1.0)
        assert c.status()["t_us"] - t_before > 2_000_000   # running again at 5x
        assert await system.is_connected() and await tel.health_all_ok()
        del mavsdk

    try:
        c = _wait_control(port, proc)
        asyncio.run(asyncio.wait_for(run(c), 60.0))
        c.close()
    finally:
        _stop(proc)


SCENARIO = """
vehicle = "{vehicle}"
seed = 7
[run]
duration = 6.0
[sensors]
noise = true
[[vehicles]]
[[vehicles]]
position = [0.0, 5.0, 0.0]
[[vehicles]]
instance = 5
position = [4.0, -2.0, 0.0]
yaw = 1.0
[[setpoints]]
t = 0.1
kind = "arm"
[[setpoints]]
t = 0.2
kind = "takeoff"
altitude = 3.0
[[setpoints]]
t = 3.0
vehicle = 5
kind = "goto"
position = [2.0, 1.0, -4.0]
[[disturbances]]
start = 4.0
end = 4.5
force = [1.0, 0.0, 0.0]
frame = "world"
"""


def test_free_run_and_lockstep_give_identical_ground_truth_logs(tmp_path):
    scenario = tmp_path / "swarm.toml"
    scenario.write_text(SCENARIO.format(vehicle=ROOT / "configs" / "vehicles" / "seed_x.toml"))
    free_log, lock_log = tmp_path / "free.csv", tmp_path / "lock.csv"
    free = _sitl("--config", str(scenario), "--free-run", "--duration", "6",
                 "--truth-log", str(free_log), *_private_ports())
    out, err = free.communicate(timeout=120)
    assert free.returncode == 0, err
    assert "stopped at t = 6.000 s" in out
    (port,) = free_udp_ports(1)
    lock = _sitl("--config", str(scenario), "--lockstep", "--control-port", str(port),
                 "--duration", "6", "--truth-log", str(lock_log), *_private_ports())
    c = _wait_control(port, lock)
    for n in (1, 2, 997, 3, 1, 4000):          # chunks that cut control periods anywhere
        c.step(n)
    try:
        c.run_until(6.0)
    except (RuntimeError, OSError, TimeoutError):
        pass  # the run may end (duration reached) before the reply is sent
    c.close()
    lock.communicate(timeout=60)
    assert lock.returncode == 0
    a, b = free_log.read_bytes(), lock_log.read_bytes()
    rows = a.decode().splitlines()
    assert len(rows) == 1 + 3 * 6001                  # header + 3 vehicles x every physics step
    assert {r.split(",")[1] for r in rows[1:]} == {"1", "2", "6"}
    last = [r.split(",") for r in rows[-3:]]
    assert float(last[0][4]) < -2.5                    # they flew: the timeline applied
    assert a == b
