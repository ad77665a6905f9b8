"""Helpers for users' test suites: a live vehicle on free ports, and its pytest plugin.

Imported lazily, so that loading the pytest plugin costs nothing until a test uses it."""

from __future__ import annotations

from typing import Any

__all__ = ["LiveVehicle", "TruthState", "free_tcp_port", "free_udp_port_blocks", "free_udp_ports",
           "live_vehicle"]


def __getattr__(name: str) -> Any:
    if name in ("LiveVehicle", "live_vehicle"):
        from sitl.testing import vehicle

        return getattr(vehicle, name)
    if name in ("free_tcp_port", "free_udp_port_blocks", "free_udp_ports"):
        from sitl.testing import ports

        return getattr(ports, name)
    if name == "TruthState":
        from sitl.testing.truth import TruthState

        return TruthState
    raise AttributeError(f"module 'sitl.testing' has no attribute {name!r}")
