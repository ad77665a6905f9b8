#!/usr/bin/env python3
"""MAVSDK offboard, position NED: take off in offboard and fly a 10 m square at 10 m.

    python gcs_scripts/mavsdk_offboard_position_ned.py [udpin://0.0.0.0:14540]
"""

from __future__ import annotations

import asyncio
import math
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect, wait_until

SQUARE = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0), (0.0, 0.0)]


async def _main(address: str, timeout_s: float) -> list[tuple[float, float, float]]:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, OffboardError, PositionNedYaw
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    action, offboard, telemetry = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
    print("-- Arming")
    await action.arm()
    print("-- Setting the initial setpoint, then starting offboard")
    await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -10.0, 0.0))
    try:
        await offboard.start()
    except OffboardError as error:
        await action.disarm()
        raise RuntimeError(f"offboard start failed: {error.result}") from error
    visited = []
    for north, east in SQUARE:
        print(f"-- Going to {north:.0f} m north, {east:.0f} m east")
        await offboard.set_position_ned(PositionNedYaw(north, east, -10.0, 0.0))

        async def there(north=north, east=east):
            p = (await telemetry.position_velocity_ned()).position
            return p if math.hypot(p.north_m - north, p.east_m - east) < 0.5 and \
                abs(p.down_m + 10.0) < 0.5 else None

        p = await wait_until(there, timeout_s, f"corner {north:.0f}, {east:.0f}")
        visited.append((p.north_m, p.east_m, p.down_m))
    print("-- Stopping offboard (the vehicle holds)")
    await offboard.stop()
    await action.land()
    del mavsdk
    return visited


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 60.0) -> list[tuple[float, float, float]]:
    return asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
