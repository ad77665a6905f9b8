"""pymavlink against a live `sitl run`: heartbeat, parameters, stream rates, commands."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from live_vehicle import ROOT, free_udp_ports, live_vehicle, statustexts  # noqa: E402

M = mavutil.mavlink
NAN = float("nan")


def _connect(address: str):
    c = mavutil.mavlink_connection(address, source_system=255, source_component=190)
    hb = c.wait_heartbeat(timeout=10)
    assert hb is not None
    c.target_component = hb.get_srcComponent()
    return c, hb


def _ack(c, command: int, timeout: float = 3.0):
    return c.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout,
                        condition=f"COMMAND_ACK.command=={command}")


def _long(c, command: int, *p: float) -> None:
    p = list(p) + [0.0] * (7 - len(p))
    c.mav.command_long_send(c.target_system, c.target_component, command, 0, *p)




def test_heartbeat_fields_and_identity():
    with live_vehicle() as v:
        c, hb = _connect(v.pymavlink_address)
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_PX4
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.custom_mode == (4 << 16) | (3 << 24)        # AUTO.LOITER (Hold)
        assert hb.system_status == M.MAV_STATE_STANDBY
        assert c.flightmode == "LOITER"
        _long(c, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert _ack(c, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
        ver = c.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=3)
        assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        st = c.recv_match(type="SYS_STATUS", blocking=True, timeout=3)
        for bit in (M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_3D_MAG,
                    M.MAV_SYS_STATUS_SENSOR_GPS, M.MAV_SYS_STATUS_PREARM_CHECK):
            assert st.onboard_control_sensors_health & bit
        gps = c.recv_match(type="GPS_RAW_INT", blocking=True, timeout=3)
        assert gps.fix_type == 3 and gps.satellites_visible >= 10
        assert v.proc.poll() is None
        v.proc.send_signal(signal.SIGTERM)
        assert v.wait_exit(timeout_s=10) == 0
        assert "Traceback" not in v.stderr


def test_full_parameter_list_is_complete_and_consistent():
    with live_vehicle() as v:
        c, _ = _connect(v.pymavlink_address)
        c.mav.param_request_list_send(c.target_system, c.target_component)
        seen: dict[int, tuple[str, int, float]] = {}
        count = None
        deadline = time.monotonic() + 10
        while (count is None or len(seen) < count) and time.monotonic() < deadline:
            m = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
            if m is None:
                continue
            assert count in (None, m.param_count)
            count = m.param_count
            seen[m.param_index] = (m.param_id, m.param_type, m.param_value)
        assert count and sorted(seen) == list(range(count))
        names = [n for n, _, _ in seen.values()]
        assert len(set(names)) == count
        by_name = {n: (t, val) for n, t, val in seen.values()}
        for name in ("MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "MPC_XY_CRUISE", "COM_OF_LOSS_T",
                     "COM_OBL_RC_ACT", "CAL_GYRO0_ID", "CAL_ACC0_ID", "CAL_MAG0_ID", "SYS_HITL",
                     "MAV_SYS_ID"):
            assert name in by_name, name
        t, raw = by_name["MAV_SYS_ID"]
        assert t == M.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", raw))[0] == 1   # bytewise int encoding
        assert by_name["MIS_TAKEOFF_ALT"] == (M.MAV_PARAM_TYPE_REAL32, 2.5)
        # set: echoed; out of range: refused, old value echoed with a STATUSTEXT
        c.mav.param_set_send(c.target_system, c.target_component, b"MIS_TAKEOFF_ALT", 7.0,
                             M.MAV_PARAM_TYPE_REAL32)
        m = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
        assert m.param_id == "MIS_TAKEOFF_ALT" and m.param_value == 7.0
        c.mav.param_set_send(c.target_system, c.target_component, b"MPC_XY_CRUISE", 500.0,
                             M.MAV_PARAM_TYPE_REAL32)
        m = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
        assert m.param_id == "MPC_XY_CRUISE" and m.param_value == 5.0
        assert any("outside" in t for t in statustexts(c, 1.0))


def _rate_hz(c, msg_type: str, sim_seconds: float) -> float:
    """Rate in sim time (time_boot_ms) over sim_seconds of messages."""
    first = last = None
    n = 0
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        m = c.recv_match(type=msg_type, blocking=True, timeout=1)
        if m is None:
            continue
        if first is None:
            first = m.time_boot_ms
        last = m.time_boot_ms
        n += 1
        if (last - first) / 1000.0 >= sim_seconds:
            break
    return (n - 1) / ((last - first) / 1000.0)


def test_set_message_interval_changes_stops_and_restores_rates():
    with live_vehicle(speed_factor=5.0) as v:
        c, _ = _connect(v.pymavlink_address)
        att = M.MAVLINK_MSG_ID_ATTITUDE
        _long(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, att, 20000)        # 50 Hz
        assert _ack(c, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_ACCEPTED
        assert 47.5 <= _rate_hz(c, "ATTITUDE", 5.0) <= 52.5
        _long(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, att, 8000)         # 125 Hz
        assert _ack(c, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_ACCEPTED
        assert 118.75 <= _rate_hz(c, "ATTITUDE", 5.0) <= 131.25
        _long(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1)           # stop
        assert _ack(c, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_ACCEPTED
        assert c.recv_match(type="ATTITUDE", blocking=True, timeout=1.5) is None
        _long(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, att, 0)            # default (GCS link: 50 Hz)
        assert _ack(c, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_ACCEPTED
        assert c.recv_match(type="ATTITUDE", blocking=True, timeout=3) is not None


def test_unknown_duplicate_and_refused_commands():
    with live_vehicle(speed_factor=5.0) as v:
        c, _ = _connect(v.pymavlink_address)
        _long(c, 31999, 1)
        assert _ack(c, 31999).result == M.MAV_RESULT_UNSUPPORTED
        # takeoff while disarmed: refused with a reason
        _long(c, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
        assert _ack(c, M.MAV_CMD_NAV_TAKEOFF).result == M.MAV_RESULT_TEMPORARILY_REJECTED
        assert any("not armed" in t for t in statustexts(c, 1.0))
        _long(c, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert _ack(c, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_ACCEPTED
        _long(c, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
        assert _ack(c, M.MAV_CMD_NAV_TAKEOFF).result == M.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            m = c.recv_match(type="EXTENDED_SYS_STATE", blocking=True, timeout=1)
            if m is not None and m.landed_state == M.MAV_LANDED_STATE_IN_AIR:
                break
        assert m.landed_state == M.MAV_LANDED_STATE_IN_AIR
        while c.recv_match(type="STATUSTEXT", blocking=False) is not None:
            pass
        # the same COMMAND_LONG twice (a retry): two ACKs, acted on once (one STATUSTEXT)
        for _ in range(2):
            _long(c, M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        acks, texts = [], []
        end = time.monotonic() + 3.0
        while time.monotonic() < end:   # ACKs and STATUSTEXTs interleave: read both together
            m = c.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.2)
            if m is not None and m.get_type() == "STATUSTEXT":
                texts.append(m.text)
            elif m is not None and m.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
                acks.append(m)
        assert [a.result for a in acks] == [M.MAV_RESULT_TEMPORARILY_REJECTED] * 2
        assert all(a.target_system == 255 and a.target_component == 190 for a in acks)
        assert sum("Disarming denied" in t for t in texts) == 1
        hb = c.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED                # still armed
        _long(c, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)                # forced: disarms
        assert _ack(c, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_ACCEPTED


def test_set_mode_takeoff_then_arm_takes_off_as_pymavlink_does_it():
    with live_vehicle(speed_factor=5.0) as v:
        c, _ = _connect(v.pymavlink_address)
        c.set_mode("TAKEOFF")
        assert _ack(c, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
        _long(c, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert _ack(c, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 15
        alt = 0.0
        while time.monotonic() < deadline and alt < 2.0:
            m = c.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1)
            alt = m.relative_alt / 1000.0 if m else alt
        assert alt >= 2.0                                   # climbing to MIS_TAKEOFF_ALT 2.5
        c.set_mode("MANUAL")
        assert _ack(c, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_tcp_link_for_mavproxy_style_clients_and_bad_link_strings():
    (tcp_port,) = free_udp_ports(1)
    with live_vehicle("--link", f"tcpin:127.0.0.1:{tcp_port}") as v:
        assert f"tcpin:127.0.0.1:{tcp_port}" in v.ready_line
        c = mavutil.mavlink_connection(f"tcp:127.0.0.1:{tcp_port}", source_system=255,
                                       source_component=190)
        hb = c.wait_heartbeat(timeout=10)
        assert hb is not None and hb.autopilot == M.MAV_AUTOPILOT_PX4
        c.target_component = 1
        c.mav.param_request_read_send(1, 1, b"MAV_SYS_ID", -1)
        assert c.recv_match(type="PARAM_VALUE", blocking=True, timeout=3) is not None
        c.close()
    res = subprocess.run([sys.executable, "-m", "sitl", "run", "--link", "udp://:14540"],
                         capture_output=True, text=True, cwd=ROOT, timeout=30)
    assert res.returncode == 2 and "unknown link" in res.stderr


def test_sequence_numbers_advance_per_packet():
    with live_vehicle(speed_factor=1.0) as v:
        c, _ = _connect(v.pymavlink_address)
        seqs = []
        while len(seqs) < 200:
            m = c.recv_match(blocking=True, timeout=2)
            assert m is not None
            seqs.append(m.get_seq())
        steps = [(b - a) % 256 for a, b in zip(seqs, seqs[1:])]
        assert sum(s == 1 for s in steps) >= 0.95 * len(steps)   # one link, one counter
