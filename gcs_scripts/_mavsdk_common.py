"""Shared start of the MAVSDK example scripts: connect, wait for the autopilot and its health."""

from __future__ import annotations

import asyncio
import sys
import time

try:
    from mavsdk.asyncio import Configuration, ComponentType, Mavsdk
    from mavsdk.logging import log_subscribe
except ImportError:   # one line and the command that fixes it, not a traceback
    print("error: the MAVSDK examples need the mavsdk package (4.x): "
          "pip install 'sitl-quadcopter[examples]'", file=sys.stderr)
    raise SystemExit(2) from None

DEFAULT_ADDRESS = "udpin://0.0.0.0:14540"

# MAVSDK prints its C++ log to stdout unless a subscriber takes it; keep the output readable
log_subscribe(lambda level, msg, file, line: True)


async def connect(address: str, timeout_s: float):
    """(mavsdk, system) once the autopilot is discovered and healthy; raises TimeoutError."""
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    mavsdk = Mavsdk(cfg)
    mavsdk._sitl_cfg = cfg  # keep the configuration alive as long as mavsdk
    await mavsdk.add_any_connection(address)
    print(f"-- Waiting for a vehicle on {address}")
    system = await mavsdk.first_autopilot(timeout_s=timeout_s)
    if system is None:
        raise TimeoutError(f"no autopilot on {address} within {timeout_s} s")
    telemetry = TelemetryAsync(system)
    deadline = time.monotonic() + timeout_s
    while not await telemetry.health_all_ok():
        if time.monotonic() > deadline:
            raise TimeoutError("vehicle not healthy (global position, home) in time")
        await asyncio.sleep(0.1)
    print("-- Connected, global position and home OK")
    return mavsdk, system


async def wait_until(predicate, timeout_s: float, what: str, period_s: float = 0.1):
    """Poll an async predicate until it is true; raises TimeoutError naming what."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = await predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out waiting for {what}")
        await asyncio.sleep(period_s)
