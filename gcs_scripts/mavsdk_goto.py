#!/usr/bin/env python3
"""MAVSDK: take off, fly 20 m north with goto_location, return to launch.

    python gcs_scripts/mavsdk_goto.py [udpin://0.0.0.0:14540]
"""

from __future__ import annotations

import asyncio
import math
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect, wait_until

METRES_PER_DEG_LAT = 6371000.0 * math.pi / 180.0


async def _main(address: str, timeout_s: float) -> None:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    action, telemetry = ActionAsync(system), TelemetryAsync(system)
    await action.set_takeoff_altitude(8.0)
    await action.set_return_to_launch_altitude(12.0)
    await action.arm()
    await action.takeoff()

    async def airborne():
        return (await telemetry.position()).relative_altitude_m > 7.5

    await wait_until(airborne, timeout_s, "takeoff")
    home = await telemetry.position()
    target_lat = home.latitude_deg + 20.0 / METRES_PER_DEG_LAT
    print("-- Going 20 m north")
    await action.goto_location(target_lat, home.longitude_deg, home.absolute_altitude_m, 0.0)

    async def arrived():
        return abs((await telemetry.position_velocity_ned()).position.north_m - 20.0) < 1.0

    await wait_until(arrived, timeout_s, "arrival 20 m north")
    print("-- Arrived, returning to launch")
    await action.return_to_launch()

    async def disarmed():
        return not await telemetry.armed()

    await wait_until(disarmed, timeout_s, "return and landing")
    print("-- Back home and disarmed")
    del mavsdk


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 90.0) -> None:
    asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
