"""ULog flight logs of a real `sitl run`: MAVSDK lists and downloads them (byte for byte), pyulog
reads PX4's topics at PX4's rates, the attitude agrees with the truth log, the parameters are
the vehicle's; a SIGKILL leaves a log pyulog opens; .tlog records carry the flight's sim time."""

from __future__ import annotations

import asyncio
import struct
import time
from pathlib import Path

import numpy as np
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.log_files import LogFilesAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from pymavlink import mavutil
from pyulog import ULog

from async_helpers import connect_autopilot, negate, poll
from live_vehicle import ROOT, live_vehicle
from sitl.output.ulog_format import whole_messages

M = mavutil.mavlink
CONTROL_HZ = 250.0
# topic -> PX4's default logger rate (Hz): logged_topics.cpp intervals; sensor_combined at
# every control period; status and land detector on change plus 2 Hz and 1 Hz
RATES_HZ = {"vehicle_attitude": 20, "vehicle_local_position": 10, "vehicle_global_position": 5,
            "actuator_outputs": 10, "sensor_combined": CONTROL_HZ,
            "vehicle_angular_velocity": 50, "battery_status": 5,
            "vehicle_local_position_setpoint": 10, "vehicle_attitude_setpoint": 20,
            "vehicle_rates_setpoint": 50, "failure_detector_status": 10}
AT_LEAST_HZ = {"vehicle_status": 2, "vehicle_land_detected": 1}


def _ulogs(log_dir: Path) -> list[Path]:
    return sorted((log_dir / "vehicle1" / "log").glob("*/*.ulg"))


def _params_of(u: ULog) -> dict[str, float]:
    """The parameters at the log's end: the initial ones, then every change."""
    params = dict(u.initial_parameters)
    for _, name, value in u.changed_parameters:
        params[name] = value
    return params


async def _fly_and_download(address: str, out: Path) -> dict:
    mavsdk, system = await connect_autopilot(address)
    tel, act, par = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)
    files = LogFilesAsync(system)
    await poll(tel.health_all_ok, 5.0)
    await par.set_param_float("MPC_XY_CRUISE", 6.5)      # before the flight: initial value
    await act.set_takeoff_altitude(5.0)
    await act.arm()
    await act.takeoff()
    await poll(lambda: _above(tel, 4.5), 30.0)
    await par.set_param_int("COM_OBL_RC_ACT", 4)         # in flight: a logged change
    await act.land()
    await poll(lambda: negate(tel.armed), 60.0)
    entries = await files.get_entries()
    assert len(entries) == 1, entries
    started = time.monotonic()
    async for _result, _progress in files.download_log_file(entries[0], str(out)):
        pass
    everything = await par.get_all_params()
    params = {p.name: float(p.value) for p in everything.int_params}
    params.update({p.name: float(np.float32(p.value)) for p in everything.float_params})
    del mavsdk
    return {"entries": entries, "params": params, "download_s": time.monotonic() - started}


async def _above(tel, altitude_m: float) -> bool:
    return (await tel.position()).relative_altitude_m > altitude_m


def _truth(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)


def _check_rates(u: ULog) -> None:
    topics = {d.name: d.data["timestamp"] for d in u.data_list}
    missing = set(RATES_HZ) | set(AT_LEAST_HZ)
    assert not missing - set(topics), f"topics missing: {missing - set(topics)}"
    span_s = (u.last_timestamp - u.start_timestamp) / 1e6
    assert span_s > 5.0
    for name, hz in RATES_HZ.items():
        got = (len(topics[name]) - 1) / ((topics[name][-1] - topics[name][0]) / 1e6)
        assert abs(got - hz) < 0.05 * hz, f"{name}: {got:.1f} Hz, PX4 logs it at {hz} Hz"
    for name, hz in AT_LEAST_HZ.items():
        assert len(topics[name]) >= hz * span_s * 0.9, f"{name}: {len(topics[name])} samples"


def _check_attitude(u: ULog, truth: np.ndarray) -> None:
    """vehicle_attitude (the estimate) against the true attitude at the same sim times."""
    att = u.get_dataset("vehicle_attitude").data
    t_us = att["timestamp"].astype(float)
    q = np.column_stack([att[f"q[{k}]"] for k in range(4)])
    rows = truth[truth[:, 1] == 1]
    k = np.searchsorted(rows[:, 0], t_us).clip(0, len(rows) - 1)
    assert np.abs(rows[k, 0] - t_us).max() <= 20_000    # truth at 50 Hz
    q_true = rows[k, 8:12]
    angle_deg = np.degrees(2 * np.arccos(np.clip(np.abs((q * q_true).sum(axis=1)), 0, 1)))
    assert len(angle_deg) > 100
    assert angle_deg.max() < 3.0, f"estimate off the truth by {angle_deg.max():.2f} deg"


def test_mavsdk_lists_and_downloads_the_flight_ulog(tmp_path):
    truth = tmp_path / "truth.csv"
    out = tmp_path / "download.ulg"
    with live_vehicle("--truth-log", str(truth), "--truth-rate", "50", speed_factor=5.0,
                      log_dir=tmp_path / "logs") as v:
        got = asyncio.run(asyncio.wait_for(_fly_and_download(v.mavsdk_address, out), 150.0))
        (on_disk,) = _ulogs(tmp_path / "logs")
        assert v.proc.poll() is None
    assert got["entries"][0].size_bytes == on_disk.stat().st_size
    assert out.read_bytes() == on_disk.read_bytes()
    u = ULog(str(out))
    _check_rates(u)
    _check_attitude(u, _truth(truth))
    logged = _params_of(u)
    assert set(logged) == set(got["params"])
    assert {n: v for n, v in logged.items() if v != got["params"][n]} == {}
    assert u.initial_parameters["MPC_XY_CRUISE"] == np.float32(6.5)
    assert [(n, v) for _, n, v in u.changed_parameters] == [("COM_OBL_RC_ACT", 4)]
    texts = [m.message for m in u.logged_messages]
    assert "Armed" in texts[0] and any("AUTO.LAND" in t for t in texts), texts
    status = u.get_dataset("vehicle_status").data
    assert status["arming_state"][0] == 2 and 18 in status["nav_state"]   # armed, AUTO_LAND
    assert u.msg_info_dict["sys_name"] == "PX4"


def test_sigkill_mid_flight_leaves_a_ulog_pyulog_opens(tmp_path, mavlink):
    with live_vehicle(speed_factor=4.0, log_dir=tmp_path / "logs") as v:
        c = mavlink(v.pymavlink_address)
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, *[float("nan")] * 4).result == \
            M.MAV_RESULT_ACCEPTED
        c.until(lambda: c.latest("LOCAL_POSITION_NED").z < -2.0, 60.0, "climbing")
        flying_ms = c.latest("ATTITUDE").time_boot_ms
        time.sleep(1.0)                                     # two flushes at least
        v.proc.kill()
        v.proc.wait(timeout=10)
    (path,) = _ulogs(tmp_path / "logs")
    data = path.read_bytes()
    assert whole_messages(data) == len(data), "the file ends inside a message"
    u = ULog(str(path))
    att = u.get_dataset("vehicle_attitude").data["timestamp"]
    assert att[-1] >= flying_ms * 1000            # up to the flight, at least
    assert u.get_dataset("vehicle_local_position").data["z"].min() < -2.0


def _stamps(path: Path) -> np.ndarray:
    """The .tlog's record stamps (us)."""
    data, out, i = path.read_bytes(), [], 0
    while i + 11 <= len(data):
        n = 8 + (12 + data[i + 9] + (13 if data[i + 10] & 1 else 0) if data[i + 8] == 0xFD
                 else 8 + data[i + 9])
        out.append(struct.unpack(">Q", data[i:i + 8])[0])
        i += n
    return np.array(out, dtype=float)


def _free_run(log_dir: Path, *extra: str) -> tuple[np.ndarray, float, tuple[float, float]]:
    """A scripted flight in free run: (tlog stamps, simulated s, unix times around the run)."""
    duration_s = 20.0
    scenario = ROOT / "configs" / "scenarios" / "takeoff_hold_land.toml"
    before = time.time()
    with live_vehicle("--free-run", "--config", str(scenario), "--duration", str(duration_s),
                      *extra, log_dir=log_dir) as v:
        assert v.wait_exit(timeout_s=300) == 0, v.stderr
    return _stamps(log_dir / "vehicle1.tlog"), duration_s, (before, time.time())


def test_tlog_records_carry_sim_time_by_default_and_wall_time_on_request(tmp_path):
    stamps, sim_s, (before, after) = _free_run(tmp_path / "sim")
    span_s = (stamps.max() - stamps.min()) / 1e6
    assert abs(span_s - sim_s) <= 0.01 * sim_s, f"tlog spans {span_s:.2f} s of {sim_s} s"
    assert before - 1.0 <= stamps.min() / 1e6 <= after   # the run's start, in unix time
    # the same flight's ULog: sim time too, from arming (t 0) to the end of the run
    (ulog,) = _ulogs(tmp_path / "sim")
    u = ULog(str(ulog))
    assert abs((u.last_timestamp - u.start_timestamp) / 1e6 - sim_s) <= 0.01 * sim_s
    wall, _, (before, after) = _free_run(tmp_path / "wall", "--tlog-wall-time")
    assert before <= wall.min() / 1e6 and wall.max() / 1e6 <= after


def _plant(log_dir: Path, name: str, size: int) -> tuple[Path, bytes]:
    path = log_dir / "vehicle1" / "log" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    data = bytes((k * 7 + size) % 251 for k in range(size))
    path.write_bytes(data)
    return path, data


def test_log_protocol_list_data_end_erase_with_pymavlink(tmp_path, mavlink):
    logs = tmp_path / "logs"
    old, _ = _plant(logs, "2026-01-01/09_00_00.ulg", 1000)
    new, data = _plant(logs, "2026-01-02/08_30_00.ulg", 300)
    _plant(logs, "2026-01-02/notes.txt", 10)                 # not a log: not listed
    with live_vehicle(log_dir=logs) as v:
        c = mavlink(v.pymavlink_address)
        mark = c.mark()
        c.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        c.until(lambda: len(c.messages("LOG_ENTRY", since=mark)) == 2, 5.0, "two entries")
        entries = c.messages("LOG_ENTRY", since=mark)
        assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in entries] == \
            [(0, 2, 1, 1000), (1, 2, 1, 300)]                  # oldest first, ids from 0
        assert abs(entries[1].time_utc - new.stat().st_mtime) <= 1
        mark = c.mark()
        c.mav.log_request_data_send(1, 1, 1, 100, 250)
        c.until(lambda: sum(m.count for m in c.messages("LOG_DATA", since=mark)) == 200, 5.0,
                "the rest of the file from offset 100")
        chunks = c.messages("LOG_DATA", since=mark)
        assert [(m.ofs, m.count) for m in chunks] == [(100, 90), (190, 90), (280, 20)]
        assert b"".join(bytes(m.data[:m.count]) for m in chunks) == data[100:]
        mark = c.mark()
        c.mav.log_request_data_send(1, 1, 1, 300, 90)          # past the end: one empty chunk
        end = c.expect("LOG_DATA", None, 5.0, mark)
        assert (end.ofs, end.count) == (300, 0)
        c.mav.log_request_end_send(1, 1)
        mark = c.mark()
        c.mav.log_request_data_send(1, 1, 7, 0, 90)            # no such log: refused, told
        c.expect_text("Log download: no log 7", 5.0, mark)
        assert not c.messages("LOG_DATA", since=mark)
        c.mav.log_erase_send(1, 1)
        c.until(lambda: not old.exists() and not new.exists(), 5.0, "logs erased")
        mark = c.mark()
        c.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        none = c.expect("LOG_ENTRY", None, 5.0, mark)
        assert (none.id, none.num_logs) == (0, 0)               # PX4's "no logs"


def test_ulog_that_cannot_be_written_is_told_once_and_the_flight_goes_on(tmp_path, mavlink):
    logs = tmp_path / "logs"
    (logs / "vehicle1").mkdir(parents=True)
    (logs / "vehicle1" / "log").write_text("a file where the log folder should be\n")
    with live_vehicle(log_dir=logs) as v:
        c = mavlink(v.pymavlink_address)
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, *[float("nan")] * 4).result == \
            M.MAV_RESULT_ACCEPTED
        text = c.expect_text("Flight log stopped", 5.0, since=0)
        assert "Not a directory" in text.text
        c.until(lambda: c.latest("LOCAL_POSITION_NED").z < -2.0, 60.0, "still climbing")
        assert sum(t.startswith("Flight log stopped") for t in c.texts(0)) == 1   # once
        v.proc.terminate()
        assert v.wait_exit(timeout_s=20) == 0
    lines = [line for line in v.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Not a directory" in lines[0] and "continues" in lines[0], lines


def test_log_from_boot_starts_the_first_ulog_before_arming(tmp_path, mavlink):
    with live_vehicle("--log-from-boot", log_dir=tmp_path / "logs") as v:
        c = mavlink(v.pymavlink_address)
        c.until(lambda: c.latest("ATTITUDE").time_boot_ms > 2000, 20.0, "2 s of sim time")
        v.proc.terminate()
        assert v.wait_exit(timeout_s=20) == 0, v.stderr
    (path,) = _ulogs(tmp_path / "logs")
    u = ULog(str(path))
    status = u.get_dataset("vehicle_status").data
    assert u.start_timestamp <= 8000                      # from the first control periods
    assert set(status["arming_state"]) == {1}             # never armed: ARMING_STATE_DISARMED
    assert u.last_timestamp >= 2_000_000
    assert "manual_control_setpoint" not in {d.name for d in u.data_list}   # no sticks here


def test_manual_control_is_logged_once_a_stream_exists(tmp_path, mavlink):
    with live_vehicle("--log-from-boot", log_dir=tmp_path / "logs") as v:
        c = mavlink(v.pymavlink_address)
        c.until(lambda: c.latest("ATTITUDE").time_boot_ms > 500, 20.0, "0.5 s of sim time")
        t_first_ms = c.latest("ATTITUDE").time_boot_ms
        end = time.monotonic() + 2.0
        while time.monotonic() < end:        # a joystick at 25 Hz: half forward, 0.2 right
            c.mav.manual_control_send(1, 500, 200, 750, 0, 0)
            time.sleep(0.04)
        v.proc.terminate()
        assert v.wait_exit(timeout_s=20) == 0, v.stderr
    (path,) = _ulogs(tmp_path / "logs")
    man = ULog(str(path), ["manual_control_setpoint"]).get_dataset(
        "manual_control_setpoint").data
    assert len(man["timestamp"]) >= 5 and man["timestamp"][0] >= t_first_ms * 1000
    assert np.allclose(man["pitch"][-3:], 0.5) and np.allclose(man["roll"][-3:], 0.2)
    assert np.allclose(man["throttle"][-3:], 0.5)            # 2 z / 1000 - 1
    assert man["valid"][-3:].all() and set(man["data_source"]) == {2}
