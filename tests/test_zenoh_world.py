"""A distributed world with real processes and real Zenoh sessions: `sitl world` coordinator,
`sitl run --world --connect` workers in lockstep; SIGKILL of a worker; a late joiner flies;
the same world across three network namespaces (root only)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import ExitStack

import pytest

from live_vehicle import ROOT
from sitl.testing.ports import free_tcp_port, free_udp_port_blocks
from zenoh_helpers import Watcher, read_until, stopping

# CPU-heavy or timing-sensitive: one xdist worker runs this group in turn (make test uses
# --dist loadgroup), so a 20x clock is never starved by a 12-vehicle world next door
pytestmark = pytest.mark.xdist_group("heavy")

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
PERIOD_US = 20_000


def _popen(args: list[str], netns: str | None = None) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "sitl", *args]
    if netns:
        cmd = ["ip", "netns", "exec", netns, *cmd]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV, cwd=ROOT)


def _worker(stack: ExitStack, world: str, ep: str, ports: list[int], count: int = 4,
            netns: str | None = None, bind: str = "127.0.0.1") -> subprocess.Popen:
    api, api_local, gcs_local, gcs = ports
    p = stack.enter_context(stopping(_popen(
        ["run", "--world", world, "--connect", ep, "--count", str(count), "--bind", bind,
         "--api-port-base", str(api), "--api-local-base", str(api_local), "--gcs-port",
         str(gcs), "--gcs-local-base", str(gcs_local)], netns)))
    read_until(p, "worker ")
    return p


def _in_lock(w: Watcher, ids: list[int], t_from: int, t_to: int) -> int:
    """Every vehicle published exactly the same sim times within [t_from, t_to]."""
    with w.lock:
        sets = {v: {s.t_us for s in w.states[v] if t_from <= s.t_us <= t_to} for v in ids}
    first = sets[ids[0]]
    assert first, f"no states of vehicle {ids[0]} in {t_from}..{t_to}"
    for v in ids:
        assert sets[v] == first, f"vehicle {v} out of lock"
    expected = set(range(-(-t_from // PERIOD_US) * PERIOD_US, t_to + 1, PERIOD_US))
    assert first == expected     # and no step missing
    return len(first)


def _min_t(w: Watcher, ids: list[int]) -> int:
    return min((w.latest(v).t_us if w.latest(v) else -1) for v in ids)


def _world_scenario(ep_listen: str, ep_connect: list[str], netns: list[str | None],
                    binds: list[str]) -> None:
    world = f"w{os.getpid()}x{free_tcp_port()}"
    blocks = free_udp_port_blocks(4, 20)
    with ExitStack() as stack:
        coord = stack.enter_context(stopping(_popen(
            ["world", "--name", world, "--listen", ep_listen])))
        read_until(coord, "ready")
        w = Watcher(ep_listen, world, mode="client")
        stack.callback(w.close)
        workers = [_worker(stack, world, ep_connect[k], blocks, netns=netns[k], bind=binds[k])
                   for k in range(3)]
        ids = list(range(1, 13))
        w.wait(lambda: _min_t(w, ids) >= 0, 120, "12 vehicles")
        joined_all = max(w.states[v][0].t_us for v in ids)
        w.wait(lambda: _min_t(w, ids) >= joined_all + 1_000_000, 120, "1 s more")
        n = _in_lock(w, ids, joined_all, _min_t(w, ids))
        assert n >= 10
        # SIGKILL one worker: dropped at once, an event says so, the world goes on
        victim = workers[2]
        victim.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        got = w.wait(lambda: [e for t, e in w.events if "left" in e["text"]], 5, "left event")
        left_at = next(t for t, e in w.events if "left" in e["text"])
        # wall time: after the kill (the event is about it), and within a second: liveliness
        # ends with the session's TCP connection, a timeout-based detection would take longer
        assert 0.0 <= left_at - killed < 1.0, f"worker dropped after {left_at - killed:.2f} s"
        assert "vehicles 9..12" in got[0]["text"]
        alive = ids[:8]
        t_kill = _min_t(w, alive)
        w.wait(lambda: _min_t(w, alive) >= t_kill + 1_000_000, 60, "the world going on")
        # a new worker joins at the current world time and flies
        t_join = _min_t(w, alive)
        _worker(stack, world, ep_connect[2], blocks, netns=netns[2], bind=binds[2])
        new = list(range(13, 17))
        w.wait(lambda: all(w.latest(v) for v in new), 60, "the new worker's vehicles")
        assert min(w.states[v][0].t_us for v in new) >= t_join
        assert w.command(13, {"cmd": "arm"})["accepted"]
        assert w.command(13, {"cmd": "takeoff", "altitude": 3})["accepted"]
        w.wait(lambda: w.latest(13).pos_ned_m[2] < -2.5, 120, "vehicle 13 climbing")
        everyone = alive + new
        t_new = max(w.states[v][0].t_us for v in new)
        assert _in_lock(w, everyone, t_new, _min_t(w, everyone)) >= 10
        info = w.get_json(f"sitl/{world}/info")
        assert info and len(info[0]["workers"]) == 3 and info[0]["mode"] == "lockstep"


def test_three_workers_in_lockstep_survive_a_kill_and_take_a_joiner():
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    _world_scenario(ep, [ep] * 3, [None] * 3, ["127.0.0.1"] * 3)


def _sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True)


@pytest.mark.skipif(os.geteuid() != 0, reason="network namespaces need root (CI runs as root)")
def test_three_workers_in_three_network_namespaces():
    tag = f"{os.getpid() % 10000}"
    names = [f"sitlw{tag}{k}" for k in range(3)]
    created = []
    try:
        for k, ns in enumerate(names):
            _sh("ip", "netns", "add", ns)
            created.append(ns)
            host, peer = f"vh{tag}{k}", f"vp{tag}{k}"
            _sh("ip", "link", "add", host, "type", "veth", "peer", "name", peer)
            _sh("ip", "link", "set", peer, "netns", ns)
            _sh("ip", "addr", "add", f"10.77.{k}.1/24", "dev", host)
            _sh("ip", "link", "set", host, "up")
            _sh("ip", "netns", "exec", ns, "ip", "addr", "add", f"10.77.{k}.2/24", "dev", peer)
            _sh("ip", "netns", "exec", ns, "ip", "link", "set", peer, "up")
            _sh("ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up")
        port = free_tcp_port()
        # the coordinator listens on every veth address; each worker reaches only its own
        listen = "tcp/0.0.0.0:" + str(port)
        _world_scenario(listen,
                        [f"tcp/10.77.{k}.1:{port}" for k in range(3)], names,
                        [f"10.77.{k}.2" for k in range(3)])
    finally:
        for k, ns in enumerate(created):
            subprocess.run(["ip", "link", "del", f"vh{tag}{k}"], capture_output=True)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_real_time_world_paces_the_world_clock():
    """`sitl world --speed-factor X`: the coordinator paces world time against the wall clock
    (no lockstep waiting); both workers keep up with it."""
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    world = f"rt{os.getpid()}x{free_tcp_port()}"
    blocks = free_udp_port_blocks(4, 20)
    with ExitStack() as stack:
        coord = stack.enter_context(stopping(_popen(
            ["world", "--name", world, "--listen", ep, "--speed-factor", "3"])))
        assert "real time x3" in "".join(read_until(coord, "ready"))
        w = Watcher(ep, world, mode="client")
        stack.callback(w.close)
        for _ in range(2):
            _worker(stack, world, ep, blocks, count=2)
        ids = [1, 2, 3, 4]
        w.wait(lambda: _min_t(w, ids) >= 0, 120, "4 vehicles")
        time.sleep(0.5)
        samples = []
        for _ in range(2):   # world time over wall time, as the subscriber sees it
            t0, w0 = _min_t(w, ids), time.monotonic()
            time.sleep(2.0)
            samples.append((_min_t(w, ids) - t0) * 1e-6 / (time.monotonic() - w0))
            if 2.7 <= samples[-1] <= 3.3:
                break
        # +-10 %: the world clock is paced to 3x of wall time (the upper bound: it never runs
        # ahead); the subscriber's view lags by a state period at each end of a 2 s window
        assert 2.7 <= samples[-1] <= 3.3, samples
        # both workers follow the paced clock (no lockstep: a late state may be skipped)
        latest = [w.latest(v).t_us for v in ids]
        assert max(latest) - min(latest) <= 500_000, latest


def test_zenoh_only_workers_fly_vehicles_beyond_mavlinks_250_ids():
    """`--no-mavlink` workers: no MAVLink links (so no system-id limit), 2 x 130 vehicles in
    one lockstep world, ids 1..260; vehicle 260 obeys a command over the bus and flies."""
    world = f"z{os.getpid()}x{free_tcp_port()}"
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    with ExitStack() as stack:
        coord = stack.enter_context(stopping(_popen(["world", "--name", world, "--listen", ep])))
        read_until(coord, "ready")
        w = Watcher(ep, world, mode="client")
        stack.callback(w.close)
        ready = []
        for _ in range(2):
            p = stack.enter_context(stopping(_popen(
                ["run", "--world", world, "--connect", ep, "--count", "130", "--no-mavlink"])))
            ready += [x for x in read_until(p, "worker ") if " ready (" in x]
        assert len(ready) == 260 and all("no MAVLink links (Zenoh only)" in x for x in ready)
        assert "sitl: vehicle 260 ready (id 260, instance 259" in ready[-1]
        ids = list(range(1, 261))
        w.wait(lambda: _min_t(w, ids) >= 0, 120, "260 vehicles")
        assert w.command(260, {"cmd": "arm"})["accepted"]
        assert w.command(260, {"cmd": "takeoff", "altitude": 3})["accepted"]
        w.wait(lambda: w.latest(260).pos_ned_m[2] < -2.5, 120, "vehicle 260 climbing")
        t = _min_t(w, ids)
        assert _in_lock(w, [1, 130, 131, 260], t - 200_000, t) >= 10   # one clock for all
