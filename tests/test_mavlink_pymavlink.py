"""pymavlink against a live `sitl run`: heartbeat, parameters, stream rates, commands."""

from __future__ import annotations

import signal
import struct
import subprocess
import sys

from pymavlink import mavutil

from conftest import HOLD, armed
from live_vehicle import ROOT, free_udp_ports, live_vehicle

M = mavutil.mavlink
NAN = float("nan")


def test_heartbeat_fields_and_identity(mavlink):
    with live_vehicle() as v:
        c = mavlink(v.pymavlink_address)
        hb = c.heartbeat(since=0)
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_PX4
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not armed(hb)
        assert hb.custom_mode == HOLD                          # AUTO.LOITER (Hold)
        assert hb.system_status == M.MAV_STATE_STANDBY
        assert c.conn.flightmode == "LOITER"
        ack = c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        ver = c.expect("AUTOPILOT_VERSION", since=c.index_of(ack))
        assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        st = c.latest("SYS_STATUS")
        for bit in (M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_3D_MAG,
                    M.MAV_SYS_STATUS_SENSOR_GPS, M.MAV_SYS_STATUS_PREARM_CHECK):
            assert st.onboard_control_sensors_health & bit
        gps = c.latest("GPS_RAW_INT")
        assert gps.fix_type == 3 and gps.satellites_visible >= 10
        assert v.proc.poll() is None
        v.proc.send_signal(signal.SIGTERM)
        assert v.wait_exit(timeout_s=10) == 0
        assert "Traceback" not in v.stderr


def test_full_parameter_list_is_complete_and_consistent(mavlink):
    with live_vehicle() as v:
        c = mavlink(v.pymavlink_address)
        mark = c.mark()
        c.mav.param_request_list_send(*c.target)
        first = c.expect("PARAM_VALUE", since=mark)
        count = first.param_count
        c.until(lambda: len(c.messages("PARAM_VALUE", since=mark)) >= count, 10.0,
                "the whole parameter list")
        values = c.messages("PARAM_VALUE", since=mark)
        assert len(values) == count                      # each parameter once, no repeats
        assert {m.param_count for m in values} == {count}
        assert sorted(m.param_index for m in values) == list(range(count))
        by_name = {m.param_id: (m.param_type, m.param_value) for m in values}
        assert len(by_name) == count
        for name in ("MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "MPC_XY_CRUISE", "COM_OF_LOSS_T",
                     "COM_OBL_RC_ACT", "CAL_GYRO0_ID", "CAL_ACC0_ID", "CAL_MAG0_ID", "SYS_HITL",
                     "MAV_SYS_ID"):
            assert name in by_name, name
        t, raw = by_name["MAV_SYS_ID"]
        assert t == M.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", raw))[0] == 1   # bytewise int encoding
        assert by_name["MIS_TAKEOFF_ALT"] == (M.MAV_PARAM_TYPE_REAL32, 2.5)
        # set: echoed; out of range: refused, old value echoed with a STATUSTEXT
        assert c.set_param("MIS_TAKEOFF_ALT", 7.0).param_value == 7.0
        assert c.get_param("MIS_TAKEOFF_ALT") == 7.0
        mark = c.mark()
        assert c.set_param("MPC_XY_CRUISE", 500.0).param_value == 5.0
        c.expect("STATUSTEXT", lambda m: "outside" in m.text, 3.0, mark)
        assert c.get_param("MPC_XY_CRUISE") == 5.0


def _rate_hz(c, msg_type: str, sim_seconds: float, since: int) -> float:
    """Rate in sim time (time_boot_ms) of msg_type over sim_seconds, from index since."""
    def spanned():
        got = c.messages(msg_type, since=since)
        return len(got) > 1 and (got[-1].time_boot_ms - got[0].time_boot_ms) >= sim_seconds * 1e3

    c.until(spanned, 30.0, f"{sim_seconds} s of {msg_type}")
    got = c.messages(msg_type, since=since)
    end = next(k for k, m in enumerate(got)
               if m.time_boot_ms - got[0].time_boot_ms >= sim_seconds * 1e3)
    return end / ((got[end].time_boot_ms - got[0].time_boot_ms) / 1e3)


def test_set_message_interval_changes_stops_and_restores_rates(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        att = M.MAVLINK_MSG_ID_ATTITUDE
        for interval_us, lo, hi in ((20000, 47.5, 52.5), (8000, 118.75, 131.25)):
            ack = c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, att, interval_us)
            assert ack.result == M.MAV_RESULT_ACCEPTED
            # from the stream's next sample on (one in flight may predate the change)
            assert lo <= _rate_hz(c, "ATTITUDE", 5.0, c.index_of(ack) + 2) <= hi
        ack = c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1)                 # stop
        assert ack.result == M.MAV_RESULT_ACCEPTED
        t_stop = c.sim_s(ack)
        # 5 s of sim time later (the other streams go on) no ATTITUDE stamped after the stop
        # (sim_s of the ACK trails it by at most one 50 Hz period)
        c.expect("LOCAL_POSITION_NED", lambda m: m.time_boot_ms / 1e3 > t_stop + 5.0, 10.0,
                 c.index_of(ack))
        late = [m.time_boot_ms / 1e3 for m in c.messages("ATTITUDE", since=c.index_of(ack))]
        assert all(t <= t_stop + 0.02 for t in late), (t_stop, late)
        ack = c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, att, 0)    # default (GCS link: 50 Hz)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert 47.5 <= _rate_hz(c, "ATTITUDE", 2.0, c.index_of(ack)) <= 52.5


def test_unknown_duplicate_and_refused_commands(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        assert c.command(31999, 1).result == M.MAV_RESULT_UNSUPPORTED
        # takeoff while disarmed: refused with a reason
        mark = c.mark()
        ack = c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
        c.expect("STATUSTEXT", lambda m: "not armed" in m.text, 3.0, mark)
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        ack = c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        c.expect("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR,
                 20.0, c.index_of(ack))
        # the same COMMAND_LONG twice (a retry): two ACKs, acted on once (one STATUSTEXT)
        mark = c.mark()
        for _ in range(2):
            c.mav.command_long_send(*c.target, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0,
                                    0, 0, 0)
        c.until(lambda: len(c.messages("COMMAND_ACK", since=mark)) >= 2, 3.0, "two ACKs")
        acks = c.messages("COMMAND_ACK", since=mark)
        assert [(a.command, a.result) for a in acks] == [
            (M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_RESULT_TEMPORARILY_REJECTED)] * 2
        assert all(a.target_system == 255 and a.target_component == 190 for a in acks)
        c.expect("HEARTBEAT", since=c.index_of(acks[-1]))            # a while after both
        assert sum("Disarming denied" in t for t in c.texts(mark)) == 1
        assert armed(c.heartbeat(since=c.mark()))                    # still armed
        ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)    # forced: disarms
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert not armed(c.heartbeat(since=c.index_of(ack)))


def test_set_mode_takeoff_then_arm_takes_off_as_pymavlink_does_it(mavlink):
    with live_vehicle(speed_factor=5.0) as v:
        c = mavlink(v.pymavlink_address)
        mark = c.mark()
        c.conn.set_mode("TAKEOFF")
        ack = c.expect("COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE, 3.0, mark)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        up = c.expect("GLOBAL_POSITION_INT", lambda m: m.relative_alt >= 2000, 15.0, mark)
        assert up.relative_alt < 3000                         # climbing to MIS_TAKEOFF_ALT 2.5
        mark = c.mark()
        c.conn.set_mode("MANUAL")
        ack = c.expect("COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE, 3.0, mark)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_tcp_link_for_mavproxy_style_clients_and_bad_link_strings(mavlink):
    (tcp_port,) = free_udp_ports(1)
    with live_vehicle("--link", f"tcpin:127.0.0.1:{tcp_port}") as v:
        assert f"tcpin:127.0.0.1:{tcp_port}" in v.ready_line
        c = mavlink(f"tcp:127.0.0.1:{tcp_port}")
        assert c.heartbeat(since=0).autopilot == M.MAV_AUTOPILOT_PX4
        assert c.get_param("MAV_SYS_ID") == 1
    res = subprocess.run([sys.executable, "-m", "sitl", "run", "--link", "udp://:14540"],
                         capture_output=True, text=True, cwd=ROOT, timeout=30)
    assert res.returncode == 2 and "unknown link" in res.stderr


def test_sequence_numbers_advance_per_packet(mavlink):
    with live_vehicle(speed_factor=1.0) as v:
        c = mavlink(v.pymavlink_address)
        c.until(lambda: len(c.log) >= 201, 10.0, "201 messages")
        seqs = [m.get_seq() for m in c.messages()[:201]]
        steps = [(b - a) % 256 for a, b in zip(seqs, seqs[1:])]
        assert sum(s == 1 for s in steps) >= 0.95 * len(steps)   # one link, one counter
