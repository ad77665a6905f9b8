"""One `sitl run --zenoh` process and real Zenoh sessions in this (another) process: state
at 50 Hz on sim time equal to the ground-truth log, status, queries, commands and refusals."""

from __future__ import annotations

import csv
import math

from pymavlink.dialects.v20 import common as M

from live_vehicle import live_vehicle
from sitl.testing.ports import free_tcp_port
from zenoh_helpers import Watcher

NAN = math.nan
PERIOD_US = 20_000     # 50 Hz


def test_state_at_50hz_without_gaps_equals_the_truth_log(tmp_path):
    port = free_tcp_port()
    truth = tmp_path / "truth.csv"
    ep = f"tcp/127.0.0.1:{port}"
    with live_vehicle("--zenoh", ep, "--duration", "12", "--truth-log", str(truth),
                      "--truth-rate", "50", speed_factor=3.0) as v:
        # (3x: the publisher drops rather than block the simulation, and at 6x on a loaded
        # machine a subscriber missed 51 of 500 states)
        w = Watcher(ep, "default")
        try:
            w.wait(lambda: (w.latest(1) or None) and w.latest(1).t_us >= 11_500_000, 60,
                   "11.5 s of sim time")
            v.proc.wait(timeout=30)
        finally:
            w.close()
    got = {s.t_us: s for s in w.states[1]}
    first = min(got)
    window = [t for t in sorted(got) if first <= t < first + 10_000_000]
    assert len(window) == 500                      # 50 Hz over 10 s of sim time
    assert all(b - a == PERIOD_US for a, b in zip(window, window[1:]))   # no gaps
    assert all(t % PERIOD_US == 0 for t in window)
    seqs = [got[t].seq for t in window]
    assert seqs == list(range(seqs[0], seqs[0] + 500))
    rows = {int(r["t_us"]): r for r in csv.DictReader(open(truth)) if r["sysid"] == "1"}
    for t in window[::7]:
        s, r = got[t], rows[t]
        assert s.pos_ned_m == (float(r["n_m"]), float(r["e_m"]), float(r["d_m"]))
        assert s.vel_ned_mps == (float(r["vn_mps"]), float(r["ve_mps"]), float(r["vd_mps"]))
        assert s.q_wxyz == tuple(float(r[k]) for k in ("qw", "qx", "qy", "qz"))
        assert s.omega_frd_radps == tuple(float(r[k]) for k in ("p_radps", "q_radps",
                                                                 "r_radps"))
        assert s.rotor_speeds_radps == tuple(float(r[f"rotor{k}_radps"]) for k in range(1, 5))


def test_zenoh_commands_fly_and_refusals_match_mavlink(mavlink):
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    with live_vehicle("--zenoh", ep, "--world", "cmdtest", speed_factor=4.0) as v:
        w = Watcher(ep, "cmdtest")
        try:
            w.wait(lambda: w.latest(1), 20, "a first state")
            info = w.get_json("sitl/cmdtest/vehicle/1/info")
            assert info and info[0]["id"] == 1 and info[0]["state_layout_version"] == 1
            assert w.get_json("sitl/cmdtest/vehicle/1/params?name=MIS_TAKEOFF_ALT") == \
                [{"MIS_TAKEOFF_ALT": 2.5}]
            # the same refusal over MAVLink (STATUSTEXT) and over Zenoh (ack reason)
            c = mavlink(v.pymavlink_address)
            mark = c.mark()
            c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
            c.expect("STATUSTEXT", lambda m: "denied" in m.text, 3.0, mark)
            texts = [t for t in c.texts(mark) if "denied" in t]
            ack = w.command(1, {"cmd": "takeoff", "altitude": 5})
            assert not ack["accepted"] and ack["result"] == "temporarily rejected"
            assert texts and ack["reason"] == texts[0] == "Takeoff denied: not armed"
            bad = w.command(1, {"cmd": "fly-to-the-moon"})
            assert not bad["accepted"] and "unknown command" in bad["reason"]
            assert w.command(1, {"cmd": "mode", "mode": "nonsense"})["accepted"] is False
            # arm + takeoff over Zenoh fly it
            assert w.command(1, {"cmd": "arm"})["accepted"]
            assert w.command(1, {"cmd": "takeoff", "altitude": 5})["accepted"]
            w.wait(lambda: w.latest(1).pos_ned_m[2] < -4.5, 60, "5 m altitude")
            assert any(s["armed"] and s["mode"] == "AUTO.TAKEOFF" for s in w.status)
            # hostile input on the Zenoh path: refused with a reason, the flight goes on
            key = "sitl/cmdtest/vehicle/1/cmd"
            for junk in (b"\xff\x00garbage", b"[1, 2", b"null", b'{"cmd": 7}'):
                w.session.put(key, junk)
            nan_alt = w.command(1, {"cmd": "takeoff", "altitude": NAN})   # JSON NaN token
            assert not nan_alt["accepted"] and "finite" in nan_alt["reason"]
            bad_sp = w.command(1, {"cmd": "setpoint", "pos": [0, 0, math.inf]})
            assert not bad_sp["accepted"] and "finite" in bad_sp["reason"]
            held = w.latest(1)
            w.wait(lambda: w.latest(1).t_us > held.t_us + 2_000_000, 30, "2 s more of flight")
            assert abs(w.latest(1).pos_ned_m[2] + 5.0) < 0.2   # at its takeoff altitude
            assert w.command(1, {"cmd": "land"})["accepted"]
            w.wait(lambda: any(s["mode"] == "AUTO.LAND" for s in w.status), 10, "land mode")
        finally:
            w.close()


def test_monitor_prints_every_vehicle_and_records(tmp_path):
    import json
    import subprocess
    import sys

    from live_vehicle import ROOT

    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    rec = tmp_path / "world.jsonl"
    with live_vehicle("--zenoh", ep, count=3, speed_factor=4.0):
        out = subprocess.run([sys.executable, str(ROOT / "gcs_scripts" / "zenoh_monitor.py"),
                              "--connect", ep, "--once", "--period", "1.0", "--record",
                              str(rec)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines()[1:]]
    assert [r[0] for r in rows] == ["1", "2", "3"]
    assert all(r[5] == "AUTO.LOITER" and r[7] == "100" for r in rows)
    assert float(rows[1][3]) == 3.0          # vehicle 2 spawned 3 m east
    kinds = {json.loads(line)["kind"] for line in rec.read_text().splitlines()}
    assert {"state", "status"} <= kinds
