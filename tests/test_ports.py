"""The testing helper's free ports: out of the kernel's port-0 range, one slice per xdist worker."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

from sitl.testing.ports import free_tcp_port, free_udp_port_blocks, free_udp_ports

EPHEMERAL_RANGE = Path("/proc/sys/net/ipv4/ip_local_port_range")

CHOOSE = """
import json
from sitl.testing.ports import free_tcp_port, free_udp_port_blocks, free_udp_ports
ports = free_udp_ports(200) + [free_tcp_port() for _ in range(50)]
ports += [b + k for b in free_udp_port_blocks(4, 30) for k in range(30)]
print(json.dumps(ports))
"""


def _ephemeral() -> range:
    low, high = (int(v) for v in EPHEMERAL_RANGE.read_text().split())
    return range(low, high + 1)


def _chosen_by(worker: str | None) -> list[int]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_XDIST")}
    if worker is not None:
        env |= {"PYTEST_XDIST_WORKER": worker, "PYTEST_XDIST_WORKER_COUNT": "2"}
    out = subprocess.run([sys.executable, "-c", CHOOSE], env=env, capture_output=True,
                         text=True, check=True, timeout=60)
    return json.loads(out.stdout)


def test_ports_are_never_ones_a_port_zero_bind_could_be_given():
    # a client socket bound to port 0 took a port a test had chosen for its vehicle's peer
    ephemeral = _ephemeral()
    chosen = free_udp_ports(300) + [free_tcp_port() for _ in range(100)]
    assert not [p for p in chosen if p in ephemeral]
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(300)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        assert not {s.getsockname()[1] for s in socks} & set(chosen)
    finally:
        for s in socks:
            s.close()


def test_ports_are_free_distinct_and_not_chosen_again_at_once():
    ports = free_udp_ports(500)
    assert len(set(ports)) == 500
    again = free_udp_ports(500)
    assert not set(again) & set(ports)
    for port in free_udp_ports(20):          # free when chosen: each binds
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.close()


def test_blocks_are_consecutive_free_ports_one_apart():
    bases = free_udp_port_blocks(4, 25)
    assert [b - bases[0] for b in bases] == [0, 26, 52, 78]
    socks = []
    try:
        for port in range(bases[0], bases[-1] + 25):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            s.bind(("127.0.0.1", port))
    finally:
        for s in socks:
            s.close()


def test_the_two_xdist_workers_never_choose_the_same_port():
    # the other worker's test bound the port this worker's test had chosen a moment before
    gw0, gw1 = _chosen_by("gw0"), _chosen_by("gw1")
    assert len(gw0) == len(gw1) == 370
    assert not set(gw0) & set(gw1)
    assert max(gw0) < min(gw1)
    alone = _chosen_by(None)
    assert not [p for p in gw0 + gw1 + alone if p in _ephemeral()]
