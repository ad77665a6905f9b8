"""Free loopback ports for tests, where nothing else takes them before the vehicle binds them.

A port that was free when a test chose it is taken by the time the vehicle binds it in two ways:
the kernel hands it to some socket bound to port 0 (a client's, another test's), or the test in
the other pytest-xdist worker chooses it too.  So ports come from below the kernel's ephemeral
range (never handed out for port 0), each xdist worker takes them from its own slice, and each
process steps through its slice, so a port the last test's vehicle just freed is not chosen again
at once.
"""

from __future__ import annotations

import os
import random
import socket
import threading
from pathlib import Path

LOW_PORT = 20000                     # clear of well-known services and PX4's 14540-14580, 18570
EPHEMERAL_RANGE = Path("/proc/sys/net/ipv4/ip_local_port_range")
MIN_RANGE_PORTS = 4096               # a narrower range left below the ephemeral one is not used


def _candidate_range() -> range:
    """The ports the kernel never gives out for port 0, as large a range as is clear of them."""
    try:
        eph_low, eph_high = (int(v) for v in EPHEMERAL_RANGE.read_text().split())
    except (OSError, ValueError):
        eph_low, eph_high = 32768, 60999          # Linux's default
    if eph_low - LOW_PORT >= MIN_RANGE_PORTS:
        return range(LOW_PORT, eph_low)
    if 65536 - (eph_high + 1) >= MIN_RANGE_PORTS:
        return range(eph_high + 1, 65536)
    return range(LOW_PORT, 65536)                 # no clear range: chance decides, as before


def _worker_slice(ports: range) -> range:
    """This pytest-xdist worker's share of ports (all of them outside xdist)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = os.environ.get("PYTEST_XDIST_WORKER_COUNT", "")
    if not (worker.startswith("gw") and worker[2:].isdigit() and count.isdigit()
            and int(count) > 0):
        return ports
    index, n = int(worker[2:]) % int(count), int(count)
    size = len(ports) // n
    return range(ports.start + index * size, ports.start + (index + 1) * size)


class _Cursor:
    """Steps through one slice of ports from a random start, wrapping, under a lock."""

    def __init__(self, ports: range) -> None:
        self.ports = ports
        self.lock = threading.Lock()
        self.offset = random.randrange(len(ports))

    def take(self, count: int) -> int:
        """The first of count consecutive ports of the slice, which is then moved past."""
        with self.lock:
            if self.offset + count > len(self.ports):
                self.offset = 0
            base = self.ports.start + self.offset
            self.offset += count
            return base


_cursor: _Cursor | None = None


def _the_cursor() -> _Cursor:
    global _cursor
    if _cursor is None:
        _cursor = _Cursor(_worker_slice(_candidate_range()))
    return _cursor


def _all_free(base: int, count: int, kind: int) -> bool:
    socks: list[socket.socket] = []
    try:
        for port in range(base, base + count):
            s = socket.socket(socket.AF_INET, kind)
            socks.append(s)
            s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        for s in socks:
            s.close()


def _free_run(count: int, kind: int, attempts: int = 400) -> int:
    cursor = _the_cursor()
    if count > len(cursor.ports):
        raise RuntimeError(f"{count} ports asked; this process chooses among {len(cursor.ports)}")
    for _ in range(attempts):
        base = cursor.take(count)
        if _all_free(base, count, kind):
            return base
    raise RuntimeError(f"no {count} consecutive free ports found on 127.0.0.1")


def free_udp_ports(n: int) -> list[int]:
    """n distinct UDP ports free on 127.0.0.1 now, which no port-0 bind will take."""
    return [_free_run(1, socket.SOCK_DGRAM) for _ in range(n)]


def free_udp_port_blocks(n_blocks: int, size: int) -> list[int]:
    """Bases of n_blocks ranges of size consecutive UDP ports, all free on 127.0.0.1 now
    (the ranges one apart)."""
    base = _free_run(n_blocks * (size + 1), socket.SOCK_DGRAM)
    return [base + k * (size + 1) for k in range(n_blocks)]


def free_tcp_port() -> int:
    """A TCP port free on 127.0.0.1 now (for a Zenoh endpoint), which no port-0 bind will take."""
    return _free_run(1, socket.SOCK_STREAM)
