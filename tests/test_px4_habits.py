"""PX4 SITL habits: PX4_HOME_* and PX4_SIM_SPEED_FACTOR start the vehicle where and as fast as
they say (options win), and `sitl run -v` is a console of what the vehicle says, with sim time.

Each test runs the real `sitl run` and talks to it with pymavlink and the control channel."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from live_vehicle import free_udp_ports  # noqa: E402
from sitl.links.control import ControlClient  # noqa: E402

pytestmark = pytest.mark.xdist_group("heavy")   # measures a speed factor: not beside a swarm
M = mavutil.mavlink
NAN = float("nan")
HOME = {"PX4_HOME_LAT": "52.520008", "PX4_HOME_LON": "13.404954", "PX4_HOME_ALT": "34.5"}
CONSOLE = re.compile(r"^\[t=(\d+\.\d{3}) s\] vehicle 1: (.*)$")


def _start(env: dict, *args: str) -> tuple[subprocess.Popen, mavutil.mavfile, ControlClient]:
    api, api_local, gcs, gcs_local, control = free_udp_ports(5)
    base = {k: v for k, v in os.environ.items() if not k.startswith("PX4_")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl", "run", "--api-port-base", str(api), "--api-local-base",
         str(api_local), "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local),
         "--control-port", str(control), *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**base, **env, "PYTHONUNBUFFERED": "1"})
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs}", source_system=255,
                                      source_component=190)
    assert proc.stdout is not None
    line = ""
    while "control udp" not in line:   # the ready line, then the control line
        line = proc.stdout.readline()
        assert line.startswith("sitl:"), (line, proc.stderr.read() if not line else "")
    return proc, conn, ControlClient(control)


def _stop(proc: subprocess.Popen) -> tuple[str, str]:
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    return out, err


def _home(conn) -> tuple[float, float, float]:
    hp = conn.recv_match(type="HOME_POSITION", blocking=True, timeout=15)
    assert hp is not None, "no HOME_POSITION"
    return hp.latitude * 1e-7, hp.longitude * 1e-7, hp.altitude * 1e-3


def _measured_speed(clock: ControlClient, wall_s: float = 2.0) -> float:
    s0, w0 = clock.status()["t_us"], time.monotonic()
    time.sleep(wall_s)
    s1, w1 = clock.status()["t_us"], time.monotonic()
    return (s1 - s0) * 1e-6 / (w1 - w0)


def test_px4_environment_sets_home_and_speed_and_v_prints_the_console():
    proc, conn, clock = _start({**HOME, "PX4_SIM_SPEED_FACTOR": "5"}, "-v")
    try:
        lat, lon, alt = _home(conn)
        assert abs(lat - 52.520008) < 1e-6 and abs(lon - 13.404954) < 1e-6
        assert abs(alt - 34.5) < 0.01
        assert clock.status()["speed_factor"] == 5.0
        assert 4.0 < _measured_speed(clock) < 5.5
        conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, NAN, NAN, NAN, NAN)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            m = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=1)
            if m is not None and m.text == "Takeoff complete":
                break
        else:
            raise AssertionError("no 'Takeoff complete'")
        t_done = clock.status()["t_us"] * 1e-6
    finally:
        out, err = _stop(proc)
        conn.close()
        clock.close()
    said = [(float(m.group(1)), m.group(2)) for m in map(CONSOLE.match, out.splitlines()) if m]
    texts = [text for _, text in said]
    for expected in ("Armed", "Mode: AUTO.TAKEOFF", "Takeoff complete", "Mode: AUTO.LOITER"):
        assert expected in texts, out
    times = {text: t for t, text in reversed(said)}   # first occurrence
    # (the clock's status counts a period once it is done; the STATUSTEXT leaves during it)
    period_s = 0.004
    assert times["Armed"] <= times["Mode: AUTO.TAKEOFF"] < times["Takeoff complete"] \
        <= t_done + period_s
    assert times["Takeoff complete"] - times["Armed"] > 1.0   # sim seconds, not wall seconds
    assert "Traceback" not in err


def test_options_win_over_the_px4_environment_and_help_says_so():
    proc, conn, clock = _start({**HOME, "PX4_SIM_SPEED_FACTOR": "5"}, "--speed-factor", "2",
                               "--home", "10.5,20.25,100")
    try:
        lat, lon, alt = _home(conn)
        assert (round(lat, 6), round(lon, 6), round(alt, 2)) == (10.5, 20.25, 100.0)
        assert clock.status()["speed_factor"] == 2.0
        assert 1.6 < _measured_speed(clock, 1.5) < 2.2
    finally:
        out, _ = _stop(proc)
        conn.close()
        clock.close()
    assert not CONSOLE.search(out)   # no console without -v
    helptext = " ".join(subprocess.run([sys.executable, "-m", "sitl", "run", "--help"],
                                       capture_output=True, text=True).stdout.split())
    assert "PX4_HOME_LAT, PX4_HOME_LON, PX4_HOME_ALT and PX4_SIM_SPEED_FACTOR" in helptext
    assert "--home and --speed-factor win over them" in helptext


def test_one_px4_variable_changes_only_its_part_of_the_home():
    proc, conn, clock = _start({"PX4_HOME_ALT": "1200"})
    try:
        lat, lon, alt = _home(conn)
        assert (round(lat, 6), round(lon, 6), round(alt, 2)) == (47.397742, 8.545594, 1200.0)
        assert clock.status()["speed_factor"] == 1.0
    finally:
        _stop(proc)
        conn.close()
        clock.close()


@pytest.mark.parametrize("env, words", [
    ({"PX4_HOME_LAT": "north"}, ["PX4_HOME_LAT='north'", "not a number"]),
    ({"PX4_HOME_LON": "200"}, ["PX4_HOME_LON=200", "-180..180"]),
    ({"PX4_HOME_ALT": "nan"}, ["PX4_HOME_ALT='nan'", "finite"]),
    ({"PX4_SIM_SPEED_FACTOR": "0"}, ["PX4_SIM_SPEED_FACTOR=0", ">= 0.01"]),
    ({"PX4_SIM_SPEED_FACTOR": "fast"}, ["PX4_SIM_SPEED_FACTOR='fast'", "not a number"]),
])
def test_a_bad_px4_variable_is_one_error_line_and_exit_2(env, words):
    ports = [str(p) for p in free_udp_ports(4)]
    base = {k: v for k, v in os.environ.items() if not k.startswith("PX4_")}
    res = subprocess.run([sys.executable, "-m", "sitl", "run", "--api-port-base", ports[0],
                          "--api-local-base", ports[1], "--gcs-port", ports[2],
                          "--gcs-local-base", ports[3]], capture_output=True, text=True,
                         env={**base, **env}, timeout=60)
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert all(w in lines[0] for w in words), lines[0]
