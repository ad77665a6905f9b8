"""One write surface per vehicle: whatever carries a request (MAVLink, Zenoh, the Python API),
the vehicle clamps it alike, says the same words, and every listener hears every notice; a
handler that raises is counted and reported, and the vehicle flies on."""

from __future__ import annotations

import json
import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as M  # noqa: E402

from conftest import joined_texts  # noqa: E402
from live_vehicle import live_vehicle  # noqa: E402
from zenoh_helpers import Watcher  # noqa: E402

from sitl.api import Sim  # noqa: E402
from sitl.autopilot import commands as cmd  # noqa: E402
from sitl.autopilot.modes import FlightMode  # noqa: E402
from sitl.autopilot.setpoint import SP_VEL  # noqa: E402
from sitl.testing.ports import free_tcp_port  # noqa: E402

CLAMP_TEXT = "Offboard setpoint clamped: horizontal velocity (MPC_XY_VEL_MAX)"
VEL_ONLY = 0b110111000111          # SET_POSITION_TARGET_LOCAL_NED: velocity only
PX4_OFFBOARD = 6 << 16             # PX4 custom main mode 6


def _from(sysid: int):
    return lambda m: m.get_srcSystem() == sysid


def _texts(mav, sysid: int) -> list[str]:
    return joined_texts(mav.messages("STATUSTEXT", _from(sysid)))


def _last(mav, kind: str, sysid: int):
    got = mav.messages(kind, _from(sysid))
    return got[-1] if got else None


def _mav_command(mav, sysid: int, command: int, *params: float) -> None:
    p = list(params) + [0.0] * (7 - len(params))
    mav.mav.command_long_send(sysid, 1, command, 0, *p)


def _api_clamp() -> tuple[float, list[str]]:
    sim = Sim(count=1)
    v = sim.vehicle(0)
    v.command(cmd.Arm())
    v.command(cmd.Takeoff(5.0))
    sim.run_until(6.0)
    v.offboard(vel=(30.0, 0.0, 0.0))
    assert v.command(cmd.SetMode(FlightMode.OFFBOARD)).accepted
    for _ in range(10):
        v.offboard(vel=(30.0, 0.0, 0.0))
        sim.run_for(0.02)
    tracked = v.port.snapshot().setpoint[SP_VEL]
    return float(tracked[0]), [n.text for n in v.events()]


def test_an_out_of_limit_setpoint_is_clamped_alike_over_mavlink_zenoh_and_the_api(mavlink):
    api_vx, api_texts = _api_clamp()
    assert api_vx == 12.0 and api_texts.count(CLAMP_TEXT) == 1
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    with live_vehicle("--zenoh", ep, "--world", "clamp", count=2, speed_factor=4.0) as v:
        mav = mavlink(v.pymavlink_address, wait_heartbeat=False)
        w = Watcher(ep, "clamp")
        try:
            mav.until(lambda: _last(mav, "HEARTBEAT", 1) and _last(mav, "HEARTBEAT", 2), 20,
                      "both vehicles")
            _mav_command(mav, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            _mav_command(mav, 1, M.MAV_CMD_NAV_TAKEOFF, *[float("nan")] * 7)
            assert w.command(2, {"cmd": "arm"})["accepted"]
            assert w.command(2, {"cmd": "takeoff", "altitude": 2.5})["accepted"]
            mav.until(lambda: "Takeoff complete" in _texts(mav, 1) and
                      "Takeoff complete" in _texts(mav, 2), 20, "both in the air")
            for k in range(30):                            # streams at ~20 Hz wall
                mav.mav.set_position_target_local_ned_send(
                    0, 1, 1, M.MAV_FRAME_LOCAL_NED, VEL_ONLY, 0, 0, 0, 30.0, 0, 0, 0, 0, 0, 0, 0)
                w.session.put("sitl/clamp/vehicle/2/cmd",
                              json.dumps({"cmd": "setpoint", "vel": [30.0, 0.0, 0.0]}))
                if k == 3:
                    mav.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_OFFBOARD)
                    assert w.command(2, {"cmd": "mode", "mode": "OFFBOARD"})["accepted"]
                time.sleep(0.05)
            targets = {s: _last(mav, "POSITION_TARGET_LOCAL_NED", s) for s in (1, 2)}
            texts = {s: _texts(mav, s) for s in (1, 2)}
            notices = [n["text"] for n in w.notices.get(2, []) if "text" in n]
        finally:
            w.close()
    for s in (1, 2):
        assert targets[s] is not None and targets[s].vx == api_vx      # the same clamp
        assert texts[s].count(CLAMP_TEXT) == 1, texts[s]        # the same words (2 chunks)
    assert CLAMP_TEXT in notices                                         # Zenoh hears it too


def test_a_notice_reaches_a_mavlink_client_a_zenoh_subscriber_and_the_api(mavlink):
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    with live_vehicle("--zenoh", ep, "--world", "hear", speed_factor=2.0) as v:
        mav = mavlink(v.pymavlink_address, wait_heartbeat=False)
        w = Watcher(ep, "hear")
        try:
            mav.until(lambda: _last(mav, "HEARTBEAT", 1), 20, "a heartbeat")
            assert w.command(1, {"cmd": "arm"})["accepted"]            # said over Zenoh ...
            mav.until(lambda: "Armed" in _texts(mav, 1), 10, "Armed over MAVLink")
            w.wait(lambda: any(n.get("text") == "Armed" for n in w.notices.get(1, [])), 10,
                   "Armed over Zenoh")                                 # ... heard by both
        finally:
            w.close()
    sim = Sim(count=1)                  # the API's own reader, beside another reader
    other = sim.vehicle(0).port.notices()
    sim.vehicle(0).command(cmd.Arm())
    assert [n.text for n in sim.vehicle(0).events()] == ["Armed"]
    assert [n.text for n in other.notices()] == ["Armed"]     # nobody took another's


def test_a_command_that_breaks_its_handler_is_counted_and_the_vehicle_flies_on(monkeypatch,
                                                                                mavlink):
    monkeypatch.setenv("SITL_TEST_HOOKS", "1")   # {"cmd": "_raise"} makes the handler raise
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    with live_vehicle("--zenoh", ep, "--world", "oops", speed_factor=4.0) as v:
        mav = mavlink(v.pymavlink_address, wait_heartbeat=False)
        w = Watcher(ep, "oops")
        try:
            assert w.command(1, {"cmd": "arm"})["accepted"]
            assert w.command(1, {"cmd": "takeoff", "altitude": 3.0})["accepted"]
            time.sleep(2.0)
            # (parsing refuses every bad value now: only the test hook can break the handler)
            w.session.put("sitl/oops/vehicle/1/cmd", '{"cmd": "_raise"}')
            said = mav.until(lambda: [t for t in _texts(mav, 1) if "Handler error" in t], 10,
                             "the error reported")
            t_before = w.latest(1).t_us
            assert w.command(1, {"cmd": "land"})["accepted"]           # still answering
            w.wait(lambda: w.latest(1).t_us > t_before + 1_000_000, 10, "time going on")
        finally:
            w.close()
        v.proc.terminate()
        assert v.wait_exit() == 0
        err = v.stderr
    assert said == ["Handler error: zenoh commands: OverflowError"]
    assert "internal error in zenoh commands" in err and "OverflowError" in err
