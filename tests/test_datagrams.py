"""What a free-running (or lockstep) vehicle puts on the wire: several control periods' packets
share one datagram (at most 1400 bytes), not one packet is lost or reordered on the way, and
nothing waits in a buffer once the lockstep clock stops."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav

from live_vehicle import free_udp_ports
from sitl.links.control import ControlClient

MAX_DATAGRAM = 1400
SIM_S = 6.0


def _collect(sock: socket.socket, source_port: int, out: list[bytes],
             done: threading.Event) -> None:
    sock.settimeout(0.2)
    while not done.is_set():
        try:
            data, peer = sock.recvfrom(65535)
        except TimeoutError:
            continue
        if peer[1] == source_port:   # the link's own socket (not the booting HEARTBEAT's)
            out.append(data)


def _listen(port: int, source_port: int) -> tuple[list[bytes], Callable[[], None]]:
    """The datagrams arriving on port from source_port (collected on a thread) and the
    function that stops collecting."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    datagrams: list[bytes] = []
    done = threading.Event()
    reader = threading.Thread(target=_collect, args=(sock, source_port, datagrams, done),
                              daemon=True)
    reader.start()

    def stop() -> None:
        done.set()
        reader.join()
        sock.close()

    return datagrams, stop


def _free_run(sim_s: float) -> list[bytes]:
    """The datagrams a `sitl run --free-run --duration sim_s` sends to its API port."""
    api, gcs, api_local, gcs_local = free_udp_ports(4)
    datagrams, stop = _listen(api, api_local)
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "sitl", "run", "--free-run", "--duration", str(sim_s),
             "--api-port-base", str(api), "--api-local-base", str(api_local),
             "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local)],
            capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    finally:
        stop()
    return datagrams


def test_free_run_packs_control_periods_together_and_loses_nothing():
    datagrams = _free_run(SIM_S)
    parser = mav.MAVLink(None)
    seqs: list[int] = []
    periods_per_datagram: list[int] = []
    for data in datagrams:
        assert len(data) <= MAX_DATAGRAM
        msgs = parser.parse_buffer(data) or []
        assert msgs and all(m.get_type() != "BAD_DATA" for m in msgs)
        seqs += [m.get_seq() for m in msgs]
        stamps = {m.time_boot_ms for m in msgs if hasattr(m, "time_boot_ms")}
        periods_per_datagram.append(len(stamps))
    # about 400 messages per simulated second on the API link (its onboard rates)
    assert len(seqs) >= 300 * SIM_S, len(seqs)
    # every packet, in order: each sequence number follows the one before
    skips = [(a, b) for a, b in zip(seqs, seqs[1:]) if (b - a) % 256 != 1]
    assert not skips, skips[:5]
    # free run: a datagram waits ~1 ms of wall time, so it carries several control periods
    # (one datagram per control period would give one time stamp each)
    assert max(periods_per_datagram) >= 3, periods_per_datagram[:20]
    assert len(datagrams) < 250 * SIM_S / 2, len(datagrams)


def test_lockstep_packs_a_chunks_periods_together_and_sends_all_when_it_stops():
    api, gcs, api_local, gcs_local, control = free_udp_ports(5)
    datagrams, stop = _listen(api, api_local)
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl", "run", "--lockstep", "--control-port", str(control),
         "--api-port-base", str(api), "--api-local-base", str(api_local),
         "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while "control udp" not in (line := proc.stdout.readline()):
            assert line, proc.stderr.read()
        clock = ControlClient(control)
        parser = mav.MAVLink(None)
        for t_s in (2.0, 4.0):
            assert clock.run_until(t_s)["t_us"] == int(t_s * 1e6)
            time.sleep(0.5)   # (the clock stands still: nothing more is sent)
            n = len(datagrams)
            msgs = [m for d in datagrams[:n] for m in parser.parse_buffer(d) or []]
            stamps = [m.time_boot_ms for m in msgs if hasattr(m, "time_boot_ms")]
            # the chunk's last control period is on the wire, not held for the next one
            assert max(stamps) >= t_s * 1000 - 4, (t_s, max(stamps))
        clock.close()
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)   # (reads the rest of stdout too)
        stop()
    assert proc.returncode == 0, err
    parser = mav.MAVLink(None)
    seqs, periods_per_datagram = [], []
    for data in datagrams:
        msgs = parser.parse_buffer(data) or []
        assert len(data) <= MAX_DATAGRAM and msgs
        seqs += [m.get_seq() for m in msgs]
        periods_per_datagram.append(len({m.time_boot_ms for m in msgs
                                         if hasattr(m, "time_boot_ms")}))
    skips = [(a, b) for a, b in zip(seqs, seqs[1:]) if (b - a) % 256 != 1]
    assert not skips, skips[:5]
    # a lockstep chunk runs as fast as the CPU allows: its datagrams wait ~1 ms of wall
    # time, like free run's, so each carries several control periods
    assert max(periods_per_datagram) >= 3, periods_per_datagram[:20]
    assert len(datagrams) < 250 * 4.0 / 2, len(datagrams)
