"""Nothing lost: the .tlog and the ground-truth log of a real `sitl run` survive SIGTERM, SIGINT
and SIGKILL, and a log that cannot be written is reported once while the flight goes on."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from live_vehicle import live_vehicle

M = mavutil.mavlink
CLIENT_SYSID = 255
EXCEPTION_WORDS = ("Traceback", "Error", "Exception")


# ------------------------------------------------------------------------------------ helpers
def _records(path: Path) -> tuple[list[tuple[int, bytes]], int]:
    """Walk a .tlog by its framing: (stamp_us, frame) records and the bytes left over at the end
    (0 when the file ends on a record boundary)."""
    data = path.read_bytes()
    out, i = [], 0
    while i + 11 <= len(data):
        magic = data[i + 8]
        if magic == 0xFD:
            n = 8 + 12 + data[i + 9] + (13 if data[i + 10] & 1 else 0)
        elif magic == 0xFE:
            n = 8 + 8 + data[i + 9]
        else:
            raise AssertionError(f"{path}: no MAVLink frame at byte {i + 8}")
        if i + n > len(data):
            break
        out.append((struct.unpack(">Q", data[i:i + 8])[0], data[i + 8:i + n]))
        i += n
    return out, len(data) - i


def _pymavlink_read(path: Path) -> list:
    """Every message pymavlink reads from the file (the reader users have)."""
    log = mavutil.mavlink_connection(str(path))
    msgs = []
    try:
        while True:
            m = log.recv_msg()
            if m is None:
                break
            msgs.append(m)
    finally:
        log.close()
    return msgs


def _check_tlog(path: Path) -> tuple[list, list, list]:
    """The tlog is whole records only and pymavlink reads every one of them, none bad:
    (messages, out from the vehicle, in from the client)."""
    records, tail = _records(path)
    assert tail == 0, f"{path}: a partial record of {tail} bytes at the end"
    msgs = _pymavlink_read(path)
    bad = [m for m in msgs if m.get_type() == "BAD_DATA"]
    assert not bad, f"{len(bad)} unreadable messages, first {bad[0]}"
    assert len(msgs) == len(records)
    out = [m for m in msgs if m.get_srcSystem() == 1]
    inn = [m for m in msgs if m.get_srcSystem() == CLIENT_SYSID]
    return msgs, out, inn


def _connect(mavlink, v):
    """A ground station that speaks (1 Hz GCS heartbeats): the vehicle tells its clients about
    log failures once one has spoken."""
    c = mavlink(v.pymavlink_address, source_system=CLIENT_SYSID)
    c.gcs_heartbeats()
    return c


def _request_version(c) -> None:
    """A command whose COMMAND_LONG (in) and COMMAND_ACK (out) must both be in the tlog."""
    ack = c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED


def _stop(v, sig: int) -> tuple[int, str]:
    v.proc.send_signal(sig)
    rc = v.wait_exit(timeout_s=20)
    return rc, v.stderr


def _still_flying(c) -> None:
    """The vehicle answers a command and keeps streaming."""
    _request_version(c)
    mark = c.mark()
    c.until(lambda: len({m.time_boot_ms for m in c.messages("ATTITUDE", since=mark)}) >= 5,
            3.0, "ATTITUDE still streaming")


def _truth_rows(path: Path, may_be_empty: bool = False) -> np.ndarray:
    """Only complete rows: every line ends with a newline and has the header's columns."""
    text = path.read_text()
    if may_be_empty and not text:
        return np.zeros((0, 19))   # the disk was full before even the header went out
    assert text.endswith("\n"), f"{path}: last row cut short: {text[-80:]!r}"
    lines = text.splitlines()
    width = len(lines[0].split(","))
    assert all(len(line.split(",")) == width for line in lines[1:])
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    assert np.isfinite(rows).all()
    return rows


# -------------------------------------------------------------------------------- clean stops
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_clean_stop_leaves_a_whole_tlog_with_both_directions(tmp_path, sig, mavlink):
    truth = tmp_path / "truth.csv"
    with live_vehicle("--truth-log", str(truth), "--truth-rate", "50",
                      log_dir=tmp_path / "logs") as v:
        c = _connect(mavlink, v)
        _request_version(c)
        time.sleep(0.5)
        rc, err = _stop(v, sig)
    assert rc == 0, err
    assert not any(w in err for w in EXCEPTION_WORDS), err
    assert err.strip() == ""
    msgs, out, inn = _check_tlog(v.tlog)
    assert len(out) > 50 and len(inn) >= 1
    kinds_out = {m.get_type() for m in out}
    assert {"HEARTBEAT", "ATTITUDE", "COMMAND_ACK", "AUTOPILOT_VERSION"} <= kinds_out
    assert any(m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_REQUEST_MESSAGE
               for m in inn)
    assert any(m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_REQUEST_MESSAGE
               for m in out)
    rows = _truth_rows(truth)
    assert len(rows) >= 10 and (rows[:, 1] == 1).all()


# ------------------------------------------------------------------------------------ SIGKILL
def test_sigkill_loses_at_most_the_last_second(tmp_path, mavlink):
    truth = tmp_path / "truth.csv"
    with live_vehicle("--truth-log", str(truth), log_dir=tmp_path / "logs") as v:
        c = _connect(mavlink, v)
        _request_version(c)
        time.sleep(3.0)
        killed_at = time.monotonic()
        got = [(rx.t, rx.msg.time_boot_ms) for rx in c.rx("ATTITUDE")]   # (arrival, stamp)
        v.proc.kill()
        v.proc.wait(timeout=10)
    msgs, out, inn = _check_tlog(v.tlog)
    logged = {m.time_boot_ms for m in out if m.get_type() == "ATTITUDE"}
    older = [t for wall, t in got if wall < killed_at - 1.0]
    assert len(older) > 20
    missing = [t for t in older if t not in logged]
    assert not missing, f"{len(missing)} of {len(older)} ATTITUDE older than 1 s not in the tlog"
    assert any(m.get_type() == "COMMAND_LONG" for m in inn)
    rows = _truth_rows(truth)
    assert rows[-1, 0] >= 1e6   # at least a simulated second of rows reached the file


# ---------------------------------------------------------------------- unwritable / full disk
def _one_warning(err: str, words: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and words in lines[0] and "continues" in lines[0], err
    assert "Traceback" not in err


def test_log_dir_that_is_a_file_is_reported_once_and_the_flight_goes_on(tmp_path, mavlink):
    not_a_dir = tmp_path / "logs"
    not_a_dir.write_text("a file where the log directory should be\n")
    with live_vehicle(log_dir=not_a_dir) as v:
        c = _connect(mavlink, v)
        text = c.expect_text("Telemetry log stopped", 5.0, since=0)
        assert "Not a directory" in text.text
        _still_flying(c)
        time.sleep(1.5)
        assert sum(t.startswith("Telemetry log stopped") for t in c.texts(0)) == 1   # once
        rc, err = _stop(v, signal.SIGTERM)
    assert rc == 0
    _one_warning(err, "Not a directory")


def test_full_disk_is_reported_once_and_the_flight_goes_on(tmp_path, mavlink):
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "vehicle1.tlog").symlink_to("/dev/full")   # every write: ENOSPC
    with live_vehicle("--truth-log", "/dev/full", log_dir=logs) as v:
        c = _connect(mavlink, v)
        c.until(lambda: {t.split(":")[0] for t in c.texts(0)} >= {
            "Telemetry log stopped", "Truth log stopped"}, 10.0, "both log failures")
        texts = [t for t in c.texts(0) if "log stopped" in t]
        assert len(texts) == 2 and all("No space left" in t for t in texts), texts
        _still_flying(c)
        rc, err = _stop(v, signal.SIGTERM)
    assert rc == 0
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 2 and all("No space left" in line for line in lines), err
    assert "Traceback" not in err


def test_disk_filling_up_mid_flight_keeps_whole_records(tmp_path, mavlink):
    """A 64 KiB tmpfs fills within seconds: the short write is cut back to whole records."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        with live_vehicle("--truth-log", str(mnt / "truth.csv"), "--truth-rate", "100",
                          log_dir=mnt / "logs", speed_factor=8.0) as v:
            c = _connect(mavlink, v)
            c.expect("STATUSTEXT", lambda m: "log stopped: No space left" in m.text, 20.0, 0)
            _still_flying(c)
            rc, err = _stop(v, signal.SIGTERM)
        assert rc == 0 and "Traceback" not in err
        assert "No space left" in err
        msgs, out, _ = _check_tlog(v.tlog)
        assert len(out) > 100
        _truth_rows(mnt / "truth.csv", may_be_empty=True)
    finally:
        if subprocess.run(["umount", str(mnt)], capture_output=True).returncode:
            subprocess.run(["umount", "-l", str(mnt)], check=False)
