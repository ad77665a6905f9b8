"""MAVLink 2 signing (`sitl run --signing-key-file`): the right key commands, others cannot.

A pymavlink client with the key arms the vehicle; clients without a key, with a wrong key, or
replaying an old signed packet change nothing (arming, a parameter set, a mode change, a
mission upload, a setpoint), and the rejections are counted (STATUSTEXT "Link gcs: ... sig N",
SYS_STATUS errors_count2).  Telemetry arrives signed; the key appears nowhere in the output.
"""

from __future__ import annotations

import os
import time

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from live_vehicle import live_vehicle  # noqa: E402
from sitl.links.mavlink.signing import SigningKeyError, load_key  # noqa: E402

M = mavutil.mavlink
KEY = bytes(range(1, 33))
WRONG = bytes(range(101, 133))


def _client(port: int, key: bytes | None):
    c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                   source_component=190)
    if key is not None:   # allow_unsigned: a wrong-key client still hears the vehicle
        c.setup_signing(key, sign_outgoing=True,
                        allow_unsigned_callback=None if key == KEY else lambda *_: True)
    hb = c.wait_heartbeat(timeout=10)
    assert hb is not None
    c.target_system, c.target_component = 1, 1
    return c, hb


def _wait(c, kind: str, seconds: float = 3.0, cond=lambda m: True):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = c.recv_match(type=kind, blocking=True, timeout=0.1)
        if m is not None and cond(m):
            return m
    return None


def _try_everything(c) -> None:
    """Every kind of state change, unsigned or wrongly signed."""
    c.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    c.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 9.0, M.MAV_PARAM_TYPE_REAL32)
    c.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (4 << 16) | (6 << 24))
    c.mav.mission_count_send(1, 1, 1, 0)
    c.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                             0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)


def _sig_count(c, seconds: float = 4.0) -> int:
    """The api link's rejected-unsigned counter from its STATUSTEXT report (0 if none)."""
    best = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = c.recv_match(type="STATUSTEXT", blocking=True, timeout=0.1)
        if m is not None and m.text.startswith("Link api:"):
            words = m.text.split(":", 1)[1].split()
            best = max(best, dict(zip(words[::2], map(int, words[1::2]))).get("sig", 0))
    return best


def test_only_the_right_key_changes_state(tmp_path):
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.hex() + "\n")
    with live_vehicle("--signing-key-file", str(key_file), log_dir=tmp_path / "logs") as v:
        assert "signing on" in v.ready_line and KEY.hex() not in v.ready_line
        good, hb = _client(v.gcs_port, KEY)          # the GCS link: the right key
        assert hb._signed   # telemetry is signed with the key (pymavlink verified it)
        for key in (None, WRONG):                      # the API link: no key, a wrong key
            bad, _ = _client(v.api_port, key)
            _try_everything(bad)
            # a read-only request is still answered without a key (as telemetry is)
            bad.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
            pv = _wait(bad, "PARAM_VALUE")
            assert pv is not None and pv.param_value == 2.5   # the set was not applied
            if key is WRONG:
                assert _sig_count(bad) >= 10   # the api link's report counts the rejections
            bad.close()
        hb = _wait(good, "HEARTBEAT", cond=lambda m: m.get_srcSystem() == 1)
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert good.flightmode == "LOITER"
        assert _wait(good, "MISSION_REQUEST_INT", 0.5) is None   # no upload started
        st = _wait(good, "SYS_STATUS")
        assert st.errors_count2 >= 10   # 5 unsigned + 5 wrongly signed, counted
        # the right key: accepted
        good.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0,
                                   0)
        ack = _wait(good, "COMMAND_ACK", cond=lambda m: m.command == 400)
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
        assert _wait(good, "HEARTBEAT", cond=lambda m: m.base_mode
                     & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
        # a replay of a correctly signed packet (old timestamp) is rejected
        before = _wait(good, "SYS_STATUS").errors_count2
        replay = good.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0,
                                              0, 0, 0, 0, 0)
        buf = replay.pack(good.mav)
        good.mav.signing.timestamp -= 10_000_000    # 100 s in the past
        old = replay.pack(good.mav)
        assert buf != old
        good.write(old)
        time.sleep(0.3)
        assert _wait(good, "SYS_STATUS", cond=lambda m: m.errors_count2 > before) is not None
        assert _wait(good, "HEARTBEAT", cond=lambda m: m.get_srcSystem() == 1).base_mode \
            & M.MAV_MODE_FLAG_SAFETY_ARMED
    out = v.stdout + v.stderr
    assert KEY.hex() not in out and KEY.hex() not in v.ready_line
    tlog = (tmp_path / "logs" / "vehicle1.tlog").read_bytes()
    assert KEY not in tlog and KEY.hex().encode() not in tlog


def test_key_file_formats(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    assert load_key(raw) == KEY
    hexed = tmp_path / "hex.key"
    hexed.write_text("  " + KEY.hex().upper() + "\n")
    assert load_key(hexed) == KEY
    for bad in (b"short", KEY.hex().encode()[:-1], b"z" * 64):
        f = tmp_path / "bad.key"
        f.write_bytes(bad)
        with pytest.raises(SigningKeyError, match="32 raw bytes or 64 hex"):
            load_key(f)
    with pytest.raises(SigningKeyError, match="missing.key"):
        load_key(tmp_path / "missing.key")
