"""`sitl plot`: a mission flight's .tlog, and its ULog, become one picture drawn from the logged
data."""

from __future__ import annotations

import subprocess
import sys

import mavsdk_mission
import numpy as np
from pymavlink import mavutil
from pyulog import ULog

from live_vehicle import live_vehicle
from sitl.output.flightlog import load_flight
from sitl.output.plot import plot_flight


def test_plot_of_a_mission_tlog_matches_the_logged_track(tmp_path):
    with live_vehicle(speed_factor=5.0, log_dir=tmp_path) as v:
        mavsdk_mission.run(v.mavsdk_address, 120.0)
    tlog = tmp_path / "vehicle1.tlog"
    # the positions, read independently of the plotting code
    log = mavutil.mavlink_connection(str(tlog))
    logged = {}
    while (m := log.recv_match(type="LOCAL_POSITION_NED")) is not None:
        logged[m.time_boot_ms] = (m.x, m.y, m.z)
    keys = sorted(logged)
    expected = np.array([logged[k] for k in keys])
    data = plot_flight(load_flight(tlog), tmp_path / "direct.png")
    np.testing.assert_allclose(data.track[:, 1:], expected)
    np.testing.assert_allclose(data.track[:, 0], np.array(keys) / 1000.0)
    assert np.abs(expected[:, :2]).max() > 10.0              # it did fly the mission
    assert len(data.waypoints_ned) == 4                       # the uploaded waypoints
    assert {"Mission", "Hold"} <= {name for _, name in data.modes}   # flown, paused
    out = tmp_path / "flight.png"
    res = subprocess.run([sys.executable, "-m", "sitl", "plot", str(tlog), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert out.stat().st_size > 20_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _check_ulog_plot(tmp_path)


def _check_ulog_plot(tmp_path) -> None:
    """The same flight's ULog: its track read independently by pyulog, drawn."""
    (ulg,) = (tmp_path / "vehicle1" / "log").glob("*/*.ulg")
    pos = ULog(str(ulg), ["vehicle_local_position"]).get_dataset("vehicle_local_position").data
    data = plot_flight(load_flight(ulg), tmp_path / "ulog.png")
    np.testing.assert_allclose(data.track[:, 0], pos["timestamp"] * 1e-6)
    np.testing.assert_allclose(data.track[:, 1:], np.column_stack((pos["x"], pos["y"], pos["z"])))
    assert np.abs(data.track[:, 1:3]).max() > 10.0
    assert {"Mission", "Hold"} <= {name for _, name in data.modes}
    assert data.attitude is not None and data.rotors is not None and data.battery is not None
    out = tmp_path / "ulog_cli.png"
    res = subprocess.run([sys.executable, "-m", "sitl", "plot", str(ulg), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_of_a_bad_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "empty.tlog"
    bad.write_bytes(b"")
    res = subprocess.run([sys.executable, "-m", "sitl", "plot", str(bad)], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and "no LOCAL_POSITION_NED" in res.stderr
    assert "Traceback" not in res.stderr


def test_plot_of_a_bad_ulog_is_a_clear_error(tmp_path):
    bad = tmp_path / "cut.ulg"
    bad.write_bytes(b"ULog\x01\x12\x35\x01" + b"\x00" * 7)
    res = subprocess.run([sys.executable, "-m", "sitl", "plot", str(bad)], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and str(bad) in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
