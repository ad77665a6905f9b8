"""Start a real `sitl run` process on free loopback ports (for tests with real clients).

`live_vehicle(...)` is a context manager giving a `LiveVehicle`: where to connect, and, when
started with ``instrumented=True`` (what the pytest fixture does), what a mission test wants
besides its own client: the ground truth, the STATUSTEXTs so far, fault injection and the clock
(see `sitl.testing.harness.Harness`).  The vehicle's stdout and stderr are read on threads as
they come, so a chatty vehicle never blocks on a full pipe.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from sitl.testing.harness import Harness
from sitl.testing.output import ProcessOutput
from sitl.testing.ports import free_udp_port_blocks, free_udp_ports

STOP_TIMEOUT_S = 10.0
READY_TIMEOUT_S = 180.0    # the first run after installing compiles every kernel
TRUTH_RATE_HZ = 50.0       # ground-truth rows per second of an instrumented vehicle


@dataclass
class LiveVehicle(Harness):
    """A running vehicle (or a swarm: vehicle k at instance k) and where to reach it."""

    proc: subprocess.Popen | None = None
    api_port: int = 0      # MAVSDK listens here: udpin://0.0.0.0:api_port (+ k for vehicle k)
    gcs_port: int = 0      # pymavlink listens here: udpin:127.0.0.1:gcs_port (all vehicles)
    api_local: int = 0
    gcs_local: int = 0
    ready_line: str = ""
    ready_after_s: float = 0.0
    log_dir: Path | None = None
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

    @property
    def stdout(self) -> str:
        """Everything the vehicle printed so far (all of it once it has exited)."""
        return self.output.stdout if self.output is not None else ""

    @property
    def stderr(self) -> str:
        return self.output.stderr if self.output is not None else ""

    def wait_exit(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """Wait for the process to end and its output to be read; returns the exit code."""
        assert self.proc is not None
        rc = self.proc.wait(timeout=timeout_s)
        if self.output is not None:
            self.output.close()
        return rc


def _command(speed_factor: float, ports: tuple[int, int, int, int], log_dir, count: int,
             extra: Sequence[str]) -> list[str]:
    api, gcs, api_local, gcs_local = ports
    return [sys.executable, "-m", "sitl", "run", "--speed-factor", str(speed_factor),
            "--api-port-base", str(api), "--api-local-base", str(api_local), "--gcs-port",
            str(gcs), "--gcs-local-base", str(gcs_local),
            *(["--log", str(log_dir)] if log_dir else []),
            *(["--count", str(count)] if count != 1 else []), *extra]


def _instrumentation(count: int, work_dir: Path, lockstep: bool) -> tuple[list[str], dict]:
    """The options that give a harness its views (truth log, console, clock, command link)."""
    control = free_udp_ports(1)[0]
    link = free_udp_ports(1)[0] if count == 1 else free_udp_port_blocks(1, count)[0]
    truth = work_dir / "truth.csv"
    args = ["-v", "--truth-log", str(truth), "--truth-rate", f"{TRUTH_RATE_HZ:g}",
            "--control-port", str(control), "--link", f"udpin:127.0.0.1:{link}",
            *(["--lockstep"] if lockstep else [])]
    return args, dict(control_port=control, command_port=link, truth_path=truth,
                      truth_period_us=int(round(1e6 / TRUTH_RATE_HZ)), lockstep=lockstep)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextmanager
def live_vehicle(*extra: str, speed_factor: float = 4.0, log_dir: str | Path | None = None,
                 cwd: str | Path | None = None, count: int = 1, instrumented: bool = False,
                 lockstep: bool = False) -> Iterator[LiveVehicle]:
    """A running `sitl run` (count vehicles); stopped with SIGTERM on exit (killed if it does
    not stop).  instrumented: also the ground truth, the console, the clock control channel
    and a command link (lockstep: the clock advances only when told)."""
    if count == 1:
        api, gcs, api_local, gcs_local = free_udp_ports(4)
    else:
        api, api_local, gcs_local, gcs = free_udp_port_blocks(4, count)
    with tempfile.TemporaryDirectory(prefix="sitl-") as scratch:
        views: dict = {}
        args = list(extra)
        if instrumented or lockstep:
            more, views = _instrumentation(count, Path(log_dir or scratch), lockstep)
            args = more + args
        cmd = _command(speed_factor, (api, gcs, api_local, gcs_local), log_dir, count, args)
        start = time.monotonic()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                cwd=cwd or tempfile.gettempdir(),
                                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        output = ProcessOutput(proc)
        vehicle = LiveVehicle(proc=proc, api_port=api, gcs_port=gcs, api_local=api_local,
                              gcs_local=gcs_local, log_dir=Path(log_dir) if log_dir else None,
                              count=count)
        try:
            yield _ready(proc, output, start, count, views, vehicle)
        finally:
            _stop(proc)
            output.close()
            vehicle.close_views()


def _ready(proc: subprocess.Popen, output: ProcessOutput, start: float, count: int,
           views: dict, vehicle: LiveVehicle) -> LiveVehicle:
    """Wait for the ready lines (one per vehicle) and fill in the vehicle's views."""
    def ready(lines: list[str]) -> bool:
        return sum("ready" in line for line in lines) >= count or \
            any(not line.startswith("sitl:") for line in lines)

    output.wait_for(ready, READY_TIMEOUT_S)
    lines = output.stdout_lines
    ready_lines = [line.strip() for line in lines if " ready " in line][:count]
    if len(ready_lines) < count:
        proc.kill()
        proc.wait()
        output.close()
        raise RuntimeError(f"sitl run did not start: {lines!r} {output.stderr}")
    vehicle.ready_line = ready_lines[0]
    vehicle.ready_lines = tuple(ready_lines)
    vehicle.ready_after_s = time.monotonic() - start
    vehicle.output = output
    vehicle.attach_views(**views)
    return vehicle
