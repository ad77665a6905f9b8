"""MAVLink 2 signing (`sitl run --signing-key-file`): the right key commands, others cannot.

A pymavlink client with the key arms the vehicle; clients without a key, with a wrong key, or
replaying an old signed packet change nothing (arming, a parameter set, a mode change, a
mission upload, a setpoint), and the rejections are counted (STATUSTEXT "Link gcs: ... sig N",
SYS_STATUS errors_count2).  Telemetry arrives signed; the key appears nowhere in the output.
"""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil

from conftest import HOLD, OFFBOARD, armed
from live_vehicle import live_vehicle
from sitl.links.mavlink.signing import SigningKeyError, load_key

M = mavutil.mavlink
KEY = bytes(range(1, 33))
WRONG = bytes(range(101, 133))
SETPOINTS = 10          # the unsigned offboard stream: 0.5 s at 20 Hz
CHANGES = 4 + SETPOINTS  # state-changing messages each bad client sends


def _try_everything(c, good) -> int:
    """Every kind of state change, unsigned or wrongly signed, from c: arm, a parameter set, a
    mode change (to AUTO.LAND), a mission upload and an offboard setpoint stream, during which
    the good client asks for Offboard.  Returns the good client's COMMAND_ACK result."""
    c.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    c.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 9.0, M.MAV_PARAM_TYPE_REAL32)
    c.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (4 << 16) | (6 << 24))
    c.mav.mission_count_send(1, 1, 1, 0)
    for k in range(SETPOINTS):
        c.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                 0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
        if k == SETPOINTS // 2:   # a live stream would make Offboard acceptable now
            result = good.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                  6).result
        time.sleep(0.05)
    return result


def _sig_count(c, since: int) -> int:
    """The api link's rejected-unsigned counter from its latest STATUSTEXT report (0 if none)."""
    best = 0
    for text in c.texts(since):
        if text.startswith("Link api:"):
            words = text.split(":", 1)[1].split()
            best = max(best, dict(zip(words[::2], map(int, words[1::2]))).get("sig", 0))
    return best


def _replay(good, msg, age_s: float) -> bytes:
    """msg signed with the good client's key and link id, but age_s in the past: a packet
    recorded earlier on its stream and sent again."""
    enc = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    enc.signing.secret_key = KEY
    enc.signing.link_id = good.mav.signing.link_id
    enc.signing.timestamp = good.mav.signing.timestamp - int(age_s * 1e5)
    enc.signing.sign_outgoing = True
    return msg.pack(enc)


def test_only_the_right_key_changes_state(tmp_path, mavlink):
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.hex() + "\n")
    with live_vehicle("--signing-key-file", str(key_file), log_dir=tmp_path / "logs") as v:
        assert "signing on" in v.ready_line and KEY.hex() not in v.ready_line
        good = mavlink(f"udpin:127.0.0.1:{v.gcs_port}", key=KEY)   # the GCS link: right key
        assert good.messages("HEARTBEAT")[0]._signed   # telemetry is signed (pymavlink checked)
        start = good.mark()
        for key in (None, WRONG):                      # the API link: no key, a wrong key
            # (accept_unsigned: a wrong-key client still hears the vehicle)
            bad = mavlink(f"udpin:127.0.0.1:{v.api_port}", key=key, accept_unsigned=True)
            since = bad.mark()
            offboard = _try_everything(bad, good)
            assert offboard == M.MAV_RESULT_TEMPORARILY_REJECTED   # no setpoint got through
            # a read-only request is still answered without a key (as telemetry is)
            bad.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
            pv = bad.expect("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT", 3.0, since)
            assert pv.param_value == 2.5                           # the set was not applied
            time.sleep(0.5)   # the vehicle re-requests an upload item every 0.25 s
            # nothing the bad client sent was acted on: no upload began, no command answered
            assert bad.messages(("MISSION_REQUEST_INT", "MISSION_REQUEST", "COMMAND_ACK",
                                 "MISSION_ACK"), since=since) == []
            if key is WRONG:   # the api link's report counts every rejected message
                bad.expect("STATUSTEXT", lambda m: m.text.startswith("Link api:")
                           and _sig_count(bad, since) >= 2 * CHANGES, 5.0, since)
        hb = good.heartbeat(since=good.mark())
        assert not armed(hb) and hb.custom_mode == HOLD                 # not armed, not Land
        assert not any(m.custom_mode == OFFBOARD for m in good.messages("HEARTBEAT"))
        assert good.get_param("MIS_TAKEOFF_ALT") == 2.5
        mark = good.mark()
        good.mav.mission_request_list_send(1, 1, 0)
        assert good.expect("MISSION_COUNT", since=mark).count == 0      # no mission stored
        st = good.expect("SYS_STATUS", since=good.mark())
        assert st.errors_count2 == 2 * CHANGES   # every unsigned / wrongly signed one counted
        assert not any("MISSION" in m.get_type() and m.get_type() != "MISSION_CURRENT"
                       for m in good.messages(since=start, until=mark))
        # the right key: accepted (and the vehicle stays armed on the ground while we look)
        assert good.set_param("COM_DISARM_PRFLT", -1.0).param_value == -1.0
        ack = good.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        good.heartbeat(armed, since=good.index_of(ack))
        # a replay of a correctly signed packet (old timestamp) is rejected
        before = good.expect("SYS_STATUS", since=good.mark()).errors_count2
        disarm = good.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0,
                                              0, 0, 0, 0, 0)
        mark = good.mark()
        good.conn.write(_replay(good, disarm, 100.0))
        good.expect("SYS_STATUS", lambda m: m.errors_count2 == before + 1, 5.0, mark)
        time.sleep(0.3)
        assert good.messages("COMMAND_ACK", since=mark) == []            # not acted on
        assert armed(good.heartbeat(since=good.mark()))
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
