"""The suite's live vehicles come from the package's own testing helper."""

from __future__ import annotations

import time
from pathlib import Path

from sitl.testing.vehicle import LiveVehicle, free_udp_ports, live_vehicle

ROOT = Path(__file__).resolve().parent.parent

__all__ = ["ROOT", "LiveVehicle", "free_udp_ports", "live_vehicle", "statustexts"]


def statustexts(conn, seconds: float) -> list[str]:
    """Every STATUSTEXT a pymavlink connection receives within seconds (other messages are
    read and dropped)."""
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        m = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
        if m is not None:
            out.append(m.text)
    return out
