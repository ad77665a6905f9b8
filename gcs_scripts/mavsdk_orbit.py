#!/usr/bin/env python3
"""MAVSDK: take off, orbit a point 30 m north (radius 10 m, 2 m/s, facing the centre), then
return to launch.

    python gcs_scripts/mavsdk_orbit.py [udpin://0.0.0.0:14540]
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
    from mavsdk.plugins.action import OrbitYawBehavior

    mavsdk, system = await connect(address, timeout_s)
    action, telemetry = ActionAsync(system), TelemetryAsync(system)
    await action.set_takeoff_altitude(10.0)
    await action.arm()
    await action.takeoff()

    async def airborne():
        return (await telemetry.position()).relative_altitude_m > 9.5

    await wait_until(airborne, timeout_s, "takeoff")
    home = await telemetry.position()
    centre_lat = home.latitude_deg + 30.0 / METRES_PER_DEG_LAT
    print("-- Orbiting a point 30 m north: radius 10 m, 2 m/s")
    await action.do_orbit(10.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                          centre_lat, home.longitude_deg, home.absolute_altitude_m)

    async def on_circle():
        p = (await telemetry.position_velocity_ned()).position
        return abs(math.hypot(p.north_m - 30.0, p.east_m) - 10.0) < 1.0

    await wait_until(on_circle, timeout_s, "the circle")
    for _ in range(5):
        p = (await telemetry.position_velocity_ned()).position
        bearing = math.degrees(math.atan2(p.east_m, p.north_m - 30.0))
        print(f"   {math.hypot(p.north_m - 30.0, p.east_m):5.1f} m from the centre, "
              f"bearing {bearing:6.1f} deg")
        await asyncio.sleep(1.0)
    print("-- Returning to launch")
    await action.return_to_launch()

    async def disarmed():
        return not await telemetry.armed()

    await wait_until(disarmed, timeout_s, "return and landing")
    print("-- Orbit done, back home and disarmed")
    del mavsdk


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 120.0) -> None:
    asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
