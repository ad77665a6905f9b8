"""What a free-running vehicle puts on the wire: several control periods' packets share one
datagram (at most 1400 bytes), and not one packet is lost or reordered on the way."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading

from pymavlink.dialects.v20 import common as mav

from live_vehicle import free_udp_ports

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


def _free_run(sim_s: float) -> list[bytes]:
    """The datagrams a `sitl run --free-run --duration sim_s` sends to its API port."""
    api, gcs, api_local, gcs_local = free_udp_ports(4)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", api))
    datagrams: list[bytes] = []
    done = threading.Event()
    reader = threading.Thread(target=_collect, args=(sock, api_local, datagrams, done), daemon=True)
    reader.start()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "sitl", "run", "--free-run", "--duration", str(sim_s),
             "--api-port-base", str(api), "--api-local-base", str(api_local),
             "--gcs-port", str(gcs), "--gcs-local-base", str(gcs_local)],
            capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    finally:
        done.set()
        reader.join()
        sock.close()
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
