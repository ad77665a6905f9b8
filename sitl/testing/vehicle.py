"""Start a real `sitl run` process on free loopback ports (for tests with real clients)."""

from __future__ import annotations

import os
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


@dataclass
class LiveVehicle:
    """A running vehicle and where to reach it."""

    proc: subprocess.Popen
    api_port: int          # MAVSDK listens here: udpin://0.0.0.0:api_port
    gcs_port: int          # pymavlink listens here: udpin:127.0.0.1:gcs_port
    api_local: int
    gcs_local: int
    ready_line: str
    ready_after_s: float
    log_dir: Path | None

    @property
    def mavsdk_address(self) -> str:
        return f"udpin://0.0.0.0:{self.api_port}"

    @property
    def pymavlink_address(self) -> str:
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def tlog(self) -> Path | None:
        """The telemetry log of every message in and out (when started with a log dir)."""
        return self.log_dir / "vehicle1.tlog" if self.log_dir else None


@contextmanager
def live_vehicle(*extra: str, speed_factor: float = 4.0, log_dir: str | Path | None = None,
                 cwd: str | Path | None = None) -> Iterator[LiveVehicle]:
    """A running `sitl run`; stopped with SIGTERM on exit (killed if it does not stop)."""
    api, gcs, api_local, gcs_local = free_udp_ports(4)
    cmd: Sequence[str] = [sys.executable, "-m", "sitl", "run", "--speed-factor",
                          str(speed_factor), "--api-port-base", str(api), "--api-local-base",
                          str(api_local), "--gcs-port", str(gcs), "--gcs-local-base",
                          str(gcs_local), *(["--log", str(log_dir)] if log_dir else []), *extra]
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=cwd or tempfile.gettempdir(),
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert proc.stdout is not None
    line = proc.stdout.readline()
    ready = time.monotonic() - start
    try:
        if "ready" not in line:
            proc.kill()
            err = proc.stderr.read() if proc.stderr else ""
            raise RuntimeError(f"sitl run did not start: {line!r} {err}")
        yield LiveVehicle(proc, api, gcs, api_local, gcs_local, line.strip(), ready,
                          Path(log_dir) if log_dir else None)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
