"""The suite's live vehicles come from the package's own testing helper."""

from __future__ import annotations

from pathlib import Path

from sitl.testing.ports import free_udp_ports
from sitl.testing.vehicle import LiveVehicle, live_vehicle

ROOT = Path(__file__).resolve().parent.parent

__all__ = ["ROOT", "LiveVehicle", "free_udp_ports", "live_vehicle"]
