"""Start a real `sitl run` process on free loopback ports (for tests with real clients)."""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

STOP_TIMEOUT_S = 10.0


def free_udp_ports(n: int) -> list[int]:
    """n distinct UDP ports free on 127.0.0.1 right now."""
    socks, ports = [], []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        socks.append(s)
        ports.append(s.getsockname()[1])
    for s in socks:
        s.close()
    return ports


def free_udp_port_blocks(n_blocks: int, size: int, attempts: int = 200) -> list[int]:
    """Bases of n_blocks ranges of size consecutive UDP ports, all free on 127.0.0.1 now."""
    rng = random.Random()
    for _ in range(attempts):
        base = rng.randrange(20000, 60000 - n_blocks * (size + 1))
        socks = []
        try:
            for port in range(base, base + n_blocks * (size + 1)):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
        return [base + k * (size + 1) for k in range(n_blocks)]
    raise RuntimeError(f"no {n_blocks} blocks of {size} free UDP ports found")


@dataclass
class LiveVehicle:
    """A running vehicle (or a swarm: vehicle k at instance k) and where to reach it."""

    proc: subprocess.Popen
    api_port: int          # MAVSDK listens here: udpin://0.0.0.0:api_port (+ k for vehicle k)
    gcs_port: int          # pymavlink listens here: udpin:127.0.0.1:gcs_port (all vehicles)
    api_local: int
    gcs_local: int
    ready_line: str
    ready_after_s: float
    log_dir: Path | None
    ready_lines: tuple[str, ...] = ()
    count: int = 1

    @property
    def mavsdk_address(self) -> str:
        return f"udpin://0.0.0.0:{self.api_port}"

    def mavsdk_address_of(self, k: int) -> str:
        """Where MAVSDK listens for vehicle k (system id k+1) of a swarm."""
        return f"udpin://0.0.0.0:{self.api_port + k}"

    @property
    def pymavlink_address(self) -> str:
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def tlog(self) -> Path | None:
        """The telemetry log of every message in and out (when started with a log dir)."""
        return self.log_dir / "vehicle1.tlog" if self.log_dir else None


@contextmanager
def live_vehicle(*extra: str, speed_factor: float = 4.0, log_dir: str | Path | None = None,
                 cwd: str | Path | None = None, count: int = 1) -> Iterator[LiveVehicle]:
    """A running `sitl run` (count vehicles); stopped with SIGTERM on exit (killed if it does
    not stop)."""
    if count == 1:
        api, gcs, api_local, gcs_local = free_udp_ports(4)
    else:
        api, api_local, gcs_local, gcs = free_udp_port_blocks(4, count)
    cmd: Sequence[str] = [sys.executable, "-m", "sitl", "run", "--speed-factor",
                          str(speed_factor), "--api-port-base", str(api), "--api-local-base",
                          str(api_local), "--gcs-port", str(gcs), "--gcs-local-base",
                          str(gcs_local), *(["--log", str(log_dir)] if log_dir else []),
                          *(["--count", str(count)] if count != 1 else []), *extra]
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=cwd or tempfile.gettempdir(),
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert proc.stdout is not None
    lines = [proc.stdout.readline()]
    ready = time.monotonic() - start
    while len(lines) < count and "ready" in lines[-1]:
        lines.append(proc.stdout.readline())
    try:
        if not all("ready" in line for line in lines):
            proc.kill()
            err = proc.stderr.read() if proc.stderr else ""
            raise RuntimeError(f"sitl run did not start: {lines!r} {err}")
        yield LiveVehicle(proc, api, gcs, api_local, gcs_local, lines[0].strip(), ready,
                          Path(log_dir) if log_dir else None,
                          tuple(line.strip() for line in lines), count)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
