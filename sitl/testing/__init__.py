"""Helpers for users' test suites: a live vehicle on free ports, and its pytest plugin."""

from sitl.testing.vehicle import LiveVehicle, free_udp_ports, live_vehicle

__all__ = ["LiveVehicle", "free_udp_ports", "live_vehicle"]
