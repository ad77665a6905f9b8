"""Start a real `sitl run` process on free loopback ports, for tests with real clients."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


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


@dataclass
class LiveVehicle:
    proc: subprocess.Popen
    api_port: int          # MAVSDK listens here: udpin://0.0.0.0:api_port
    gcs_port: int          # pymavlink listens here: udpin:127.0.0.1:gcs_port
    api_local: int
    gcs_local: int
    ready_line: str
    ready_after_s: float

    @property
    def mavsdk_address(self) -> str:
        return f"udpin://0.0.0.0:{self.api_port}"

    @property
    def pymavlink_address(self) -> str:
        return f"udpin:127.0.0.1:{self.gcs_port}"


@contextmanager
def live_vehicle(*extra: str, speed_factor: float = 4.0):
    """A running vehicle; SIGTERM on exit (the exit code is checked by the caller if wanted)."""
    api, gcs, api_local, gcs_local = free_udp_ports(4)
    cmd = [sys.executable, "-m", "sitl", "run", "--speed-factor", str(speed_factor),
           "--api-port-base", str(api), "--api-local-base", str(api_local),
           "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local), *extra]
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    line = proc.stdout.readline()
    ready = time.monotonic() - start
    try:
        if "ready" not in line:
            proc.kill()
            raise RuntimeError(f"sitl run did not start: {line!r} {proc.stderr.read()}")
        yield LiveVehicle(proc, api, gcs, api_local, gcs_local, line.strip(), ready)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
