"""`sitl run --processes P`: one swarm over several worker processes under one world clock,
with real processes, real UDP links, real MAVSDK and pymavlink clients."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import mavsdk_mission
import pytest
from pymavlink import mavutil

from live_vehicle import ROOT, live_vehicle
from sitl.app.shards import split
from sitl.app.truth_merge import TruthMerger
from sitl.testing.ports import free_tcp_port, free_udp_port_blocks

# CPU-heavy: one xdist worker runs this group in turn (make test uses --dist loadgroup)
pytestmark = pytest.mark.xdist_group("heavy")

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
SWARM4 = ROOT / "configs" / "scenarios" / "swarm4.toml"


def _ports(count: int) -> list[str]:
    api, api_local, gcs_local, gcs = free_udp_port_blocks(4, count)
    return ["--api-port-base", str(api), "--api-local-base", str(api_local),
            "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local)]


def _sitl(*args: str, count: int = 4, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl", "run", *args, *_ports(count)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, env=ENV, **kw)


def _start(*args: str, count: int = 4) -> tuple[subprocess.Popen, list[str], list[str]]:
    """A sharded run, its ports, and its stdout up to the worker-processes line."""
    ports = _ports(count)
    p = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--count", str(count), *args,
                          *ports],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                         env=ENV)
    lines = []
    while True:
        line = p.stdout.readline()
        assert line, f"sitl run ended: {lines} {p.stderr.read()}"
        lines.append(line.rstrip())
        if "worker processes" in line:
            return p, ports, lines


def test_shards_are_even_and_cover_the_fleet():
    assert split(100, 2) == [(0, 50), (50, 100)]
    assert split(5, 3) == [(0, 1), (1, 3), (3, 5)]
    for n, p in ((7, 7), (250, 4), (9, 2)):
        shards = split(n, p)
        assert shards[0][0] == 0 and shards[-1][1] == n and len(shards) == p
        assert all(a < b for a, b in shards) and all(
            shards[k][1] == shards[k + 1][0] for k in range(p - 1))
        sizes = [b - a for a, b in shards]
        assert max(sizes) - min(sizes) <= 1


def test_merged_truth_log_grows_in_time_then_system_id_order(tmp_path):
    head = b"t_us,sysid,n_m\n"
    a, b, out = tmp_path / "a", tmp_path / "b", tmp_path / "t.csv"
    a.write_bytes(head + b"0,1,0.5\n0,2,0.25\n1000,1,1\n1000,2,2\n2000,1,")  # (a half row)
    b.write_bytes(head + b"0,3,3\n")
    merger = TruthMerger(str(out), [str(a), str(b)], period_s=3600)
    merger.merge()   # b has passed nothing yet: only what both have passed is written
    assert out.read_bytes() == head
    with b.open("ab") as f:
        f.write(b"1000,3,4\n")
    merger.merge()   # both are past t = 0
    assert out.read_bytes() == head + b"0,1,0.5\n0,2,0.25\n0,3,3\n"
    merger.lost(1)   # b's worker died: a goes on alone (its whole rows only)
    merger.merge()
    assert out.read_bytes().endswith(b"0,3,3\n")
    with a.open("ab") as f:
        f.write(b"9\n3000,1,1\n")
    merger.merge()
    assert out.read_bytes().endswith(b"0,3,3\n1000,1,1\n1000,2,2\n1000,3,4\n2000,1,9\n")
    merger.close()
    assert out.read_bytes() == head + (b"0,1,0.5\n0,2,0.25\n0,3,3\n1000,1,1\n1000,2,2\n"
                                       b"1000,3,4\n2000,1,9\n3000,1,1\n")
    assert not a.exists() and not b.exists()


def test_lockstep_over_two_processes_on_one_control_channel(tmp_path):
    from sitl.links.control import ControlClient
    from sitl.testing.ports import free_udp_ports

    control = free_udp_ports(1)[0]
    truth = tmp_path / "truth.csv"
    p, _, lines = _start("--processes", "2", "--lockstep", "--control-port", str(control),
                         "--truth-log", str(truth))
    try:
        assert any(f"control udp 127.0.0.1:{control} (clock lockstep" in x for x in lines)
        clock = ControlClient(control)
        assert clock.status()["t_us"] == 0
        time.sleep(0.5)
        assert clock.status()["t_us"] == 0                # nothing moves until told
        assert clock.step(8)["t_us"] == 8000              # two control periods
        assert clock.step(1)["t_us"] == 12000             # ends on the next period
        assert clock.run_until(2.0)["t_us"] == 2_000_000
        clock.pause()
        clock.set_mode("free-run")
        t_paused = clock.status()["t_us"]
        time.sleep(0.3)
        assert clock.status()["t_us"] == t_paused
        clock.resume()
        time.sleep(1.0)
        assert clock.status()["t_us"] > t_paused + 1_000_000   # free run: far beyond 1x
        clock.close()
    finally:
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    rows = [r.split(",")[:2] for r in truth.read_text().splitlines()[1:]]
    last = rows[-1][0]
    assert [int(s) for t, s in rows if t == last] == [1, 2, 3, 4]   # every vehicle, in step
    assert [int(s) for t, s in rows if t == "2000000"] == [1, 2, 3, 4]


def test_two_processes_write_the_truth_log_of_one(tmp_path):
    """The four-vehicle scenario (arm, takeoff, a goto for vehicle 3 only) in free run: the
    same bytes from one process and from two workers in lockstep on the world clock."""
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    r1 = _sitl("--config", str(SWARM4), "--free-run", "--duration", "9", "--truth-log", str(one))
    r2 = _sitl("--config", str(SWARM4), "--free-run", "--duration", "9", "--truth-log", str(two),
               "--processes", "2")
    assert r1.returncode == 0 and r2.returncode == 0, r2.stderr
    data = two.read_bytes()
    assert data == one.read_bytes()
    rows = [line.split(",") for line in data.decode().splitlines()[1:]]
    assert len(rows) == 4 * 9001                      # every vehicle, every physics step
    alt = {sysid: -float(r[4]) for r in rows if (sysid := int(r[1])) and r[0] == "9000000"}
    assert all(a > 3.0 for a in alt.values()), alt    # all four took off
    assert alt[4] > alt[1] + 1.5                     # and vehicle 3 (sysid 4) climbs on
    assert not list(tmp_path.glob("two.csv.*"))       # the workers' parts are gone
    # the same ready lines as one process, then one line for the workers
    ready1 = [line for line in r1.stdout.splitlines() if " ready " in line]
    ready2 = [line for line in r2.stdout.splitlines() if " ready " in line]
    assert len(ready1) == 4 and [re.sub(r"\d{4,5}", "P", x) for x in ready2] == \
        [re.sub(r"\d{4,5}", "P", x) for x in ready1]
    assert "2 worker processes" in r2.stdout and r2.stdout.splitlines()[-1].startswith(
        "sitl: stopped at t = 9.000 s")


def _lockstep_truth(path, *extra: str) -> bytes:
    """swarm4's truth log of 6 s stepped over a lockstep control channel (run_until 6.0),
    then SIGTERM; with extra (e.g. --processes 2)."""
    from sitl.links.control import ControlClient
    from sitl.testing.ports import free_udp_ports

    control = free_udp_ports(1)[0]
    args = [sys.executable, "-m", "sitl", "run", "--config", str(SWARM4), "--lockstep",
            "--control-port", str(control), "--truth-log", str(path), *extra, *_ports(4)]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=ROOT, env=ENV)
    try:
        while f"control udp 127.0.0.1:{control}" not in (line := p.stdout.readline()):
            assert line, p.stderr.read()
        clock = ControlClient(control)
        assert clock.run_until(6.0)["t_us"] == 6_000_000
        clock.close()
    finally:
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    return path.read_bytes()


def test_two_processes_in_lockstep_write_the_truth_log_of_one(tmp_path):
    """The acceptance case as stated: the four-vehicle scenario under a lockstep clock (one
    control channel, run_until), one process against two workers: the same bytes."""
    one = _lockstep_truth(tmp_path / "one.csv")
    two = _lockstep_truth(tmp_path / "two.csv", "--processes", "2")
    assert two == one
    rows = [line.split(",") for line in one.decode().splitlines()[1:]]
    assert len(rows) == 4 * 6001 and rows[-1][0] == "6000000"
    assert {int(r[1]) for r in rows} == {1, 2, 3, 4}
    assert min(-float(r[4]) for r in rows if r[0] == "6000000") > 1.0   # all four took off


def test_a_mavsdk_mission_on_vehicle_37_of_100_over_two_processes():
    with live_vehicle("--processes", "2", count=100, speed_factor=2.0) as v:
        assert len(v.ready_lines) == 100
        assert "sitl: vehicle 37 ready (sysid 37, component 1, instance 36" in v.ready_lines[36]
        assert f"-> 127.0.0.1:{v.api_port + 36} " in v.ready_lines[36]
        progress = mavsdk_mission.run(v.mavsdk_address_of(36), 240.0)
        assert progress[-1] == (4, 4) and [c for c, _ in progress] == sorted(
            c for c, _ in progress)


def _listen(conn, seconds: float) -> tuple[dict[int, int], dict[int, list[int]], list]:
    """What a GCS port heard within seconds: HEARTBEATs per system id, each system's
    ATTITUDE times (sim ms), and the STATUSTEXTs as (system id, text)."""
    beats: dict[int, int] = {}
    times: dict[int, list[int]] = {}
    texts = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = conn.recv_match(type=["HEARTBEAT", "STATUSTEXT", "ATTITUDE"], blocking=True,
                            timeout=0.2)
        if m is None:
            continue
        sysid = m.get_srcSystem()
        if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
            beats[sysid] = beats.get(sysid, 0) + 1
        elif m.get_type() == "ATTITUDE":
            times.setdefault(sysid, []).append(m.time_boot_ms)
        elif m.get_type() == "STATUSTEXT":
            texts.append((sysid, m.text))
    return beats, times, texts


def test_a_killed_worker_goes_silent_and_the_others_fly_on():
    p, ports, lines = _start("--processes", "2", "--speed-factor", "2")
    gcs = int(ports[ports.index("--gcs-port") + 1])
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs}")
    try:
        pids = dict(re.findall(r"(p\d) pid (\d+)", lines[-1]))
        assert set(pids) == {"p0", "p1"}
        before, _, _ = _listen(conn, 2.0)
        assert set(before) == {1, 2, 3, 4}, before
        os.kill(int(pids["p1"]), signal.SIGKILL)    # vehicles 3..4
        _, _, texts = _listen(conn, 1.5)             # (what was on the way still arrives)
        after, times, more = _listen(conn, 3.0)
        assert set(after) == {1, 2}, after           # 3 and 4 silent, 1 and 2 fly on
        assert set(times) == {1, 2}
        assert times[1][-1] - times[1][0] >= 2000    # >= 2 s of sim time in 3 s (at 2x: 6)
        said = [t for s, t in texts + more if s in (1, 2) and "worker p1 left" in t]
        assert said, texts + more                    # a STATUSTEXT on the others' links
    finally:
        conn.close()
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=30)
    assert f"worker p1 (pid {pids['p1']}, vehicles 3..4) exited with signal SIGKILL" in err
    assert p.returncode == 1                         # a worker was lost: not a clean run


def test_sigterm_stops_every_worker_cleanly_and_closes_their_logs(tmp_path):
    truth = tmp_path / "truth.csv"
    p, _, lines = _start("--processes", "2", "--speed-factor", "4", "--log", str(tmp_path),
                         "--truth-log", str(truth), "--truth-rate", "10")
    pids = [int(x) for x in re.findall(r"pid (\d+)", lines[-1])]
    time.sleep(2.0)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    assert err == ""
    assert out.splitlines()[-1].startswith("sitl: stopped at t = ")
    for pid in pids:   # every worker has ended (no process of that id is left)
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    for sysid in (1, 2, 3, 4):   # each tlog whole: every record parses to its end
        log = mavutil.mavlink_connection(str(tmp_path / f"vehicle{sysid}.tlog"))
        msgs = []
        while (m := log.recv_match()) is not None:
            msgs.append(m)
        assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == sysid for m in msgs)
    rows = truth.read_text().splitlines()[1:]
    assert {int(r.split(",")[1]) for r in rows} == {1, 2, 3, 4}
    times = [int(r.split(",")[0]) for r in rows]
    assert times == sorted(times) and times[-1] >= 1_000_000
    assert not list(tmp_path.glob("truth.csv.*"))


@pytest.mark.parametrize("args, says", [
    (("--processes", "5", "--count", "4"), "more processes than vehicles (4)"),
    (("--processes", "2", "--connect", "tcp/127.0.0.1:9"), "drop --connect"),
])
def test_what_a_sharded_run_cannot_do_is_one_line_and_exit_2(args, says):
    r = subprocess.run([sys.executable, "-m", "sitl", "run", *args], capture_output=True,
                       text=True, timeout=60, cwd=ROOT, env=ENV)
    assert r.returncode == 2 and says in r.stderr and len(r.stderr.splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""


def test_worker_ids_set_aside_are_the_ones_a_join_gets():
    from sitl.config.untrusted import Refused
    from sitl.world.ids import VehicleIds

    ids = VehicleIds()
    ids.assign("p0", 5, 3)
    ids.assign("p1", 8, 2)
    assert ids.assigned("p0", 3) == 5 and ids.assigned("p1", 2) == 8
    assert ids.assigned("p0", 4) is None            # another count: not this reservation
    assert ids.reserve("other", 5) == 0             # the ids below stay free for others
    with pytest.raises(Refused):
        ids.assign("p2", 6, 1)                      # taken
    ids.confirm("p0")
    assert ids.of("p0") == (6, 3)



def test_workers_end_when_the_run_that_started_them_is_killed():
    p, _, lines = _start("--processes", "2", "--speed-factor", "2")
    pids = [int(x) for x in re.findall(r"pid (\d+)", lines[-1])]
    started = {pid: _start_time(pid) for pid in pids}
    assert all(started.values()), started
    p.kill()
    p.wait()
    deadline = time.monotonic() + 15.0
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [pid for pid in pids if _start_time(pid) == started[pid]]
    assert not alive, f"workers {alive} outlived their parent"


def _start_time(pid: int) -> str | None:
    """When process pid started (clock ticks since boot), None once it ended (or is a
    zombie).  The start time tells the worker from a later process or thread that got its
    number: this machine's 32 768 ids wrap within a test run that starts many threads."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rpartition(")")[2].split()   # (after the command's name)
    except FileNotFoundError:
        return None
    return None if fields[0] == "Z" else fields[19]


def test_zenoh_only_vehicles_beyond_250_over_two_processes():
    """`--no-mavlink --zenoh EP --processes 2`: 300 vehicles (ids past MAVLink's 250) on the
    bus at EP, each worker's share flying under the one clock."""
    from zenoh_helpers import Watcher

    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    p = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--count", "300", "--processes",
                          "2", "--no-mavlink", "--zenoh", ep, "--free-run", "--duration", "4"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                         env=ENV)
    lines = []
    while "worker processes" not in (line := p.stdout.readline()):
        assert line, p.stderr.read()
        lines.append(line)
    w = Watcher(ep, "default")
    try:
        w.wait(lambda: w.latest(300) and w.latest(1) and w.latest(151), 60, "states of 1, 151, 300")
    finally:
        w.close()
        out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    ready = [x for x in lines if " ready (" in x]
    assert len(ready) == 300 and "sitl: vehicle 300 ready (id 300, instance 299" in ready[-1]
    assert "stopped at t = 4.000 s" in out


@pytest.mark.parametrize("processes", ["1", "2"])
def test_a_burst_of_signals_still_stops_the_run(processes):
    """SIGTERM after SIGTERM (as a sharded worker gets one per thread of its dying parent, or
    a user's impatient Ctrl-C): each handler only asks to stop, so none waits for a lock an
    interrupted one holds, and the run ends with exit 0."""
    p, _, _ = _start("--processes", processes, "--speed-factor", "2") if processes == "2" \
        else _start_one("--speed-factor", "2")
    for _ in range(300):
        p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    assert "sitl: stopped at t = " in out


def _start_one(*args: str) -> tuple[subprocess.Popen, list[str], list[str]]:
    """One `sitl run` process (4 vehicles), up to its last ready line."""
    ports = _ports(4)
    p = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--count", "4", *args, *ports],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                         env=ENV)
    lines = []
    while len(lines) < 4:
        line = p.stdout.readline()
        assert line, p.stderr.read()
        if " ready (" in line:
            lines.append(line)
    return p, ports, lines


def test_a_burst_of_signals_still_stops_a_world():

    p = subprocess.Popen([sys.executable, "-m", "sitl", "world", "--name", "burst", "--listen",
                          f"tcp/127.0.0.1:{free_tcp_port()}"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV)
    while "ready" not in (line := p.stdout.readline()):
        assert line, p.stderr.read()
    for _ in range(300):
        p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
