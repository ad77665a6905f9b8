#!/usr/bin/env python3
"""MAVSDK: arm, take off to 5 m, hover, land and wait until disarmed.

    python gcs_scripts/mavsdk_takeoff_land.py [udpin://0.0.0.0:14540]
"""

from __future__ import annotations

import asyncio
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect, wait_until


async def _main(address: str, timeout_s: float) -> None:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    action, telemetry = ActionAsync(system), TelemetryAsync(system)
    await action.set_takeoff_altitude(5.0)
    print("-- Arming")
    await action.arm()
    print("-- Taking off")
    await action.takeoff()

    async def high_enough():
        return (await telemetry.position()).relative_altitude_m > 4.5

    await wait_until(high_enough, timeout_s, "5 m altitude")
    print(f"-- At {(await telemetry.position()).relative_altitude_m:.1f} m, landing")
    await action.land()

    async def disarmed():
        return not await telemetry.armed()

    await wait_until(disarmed, timeout_s, "landing and disarm")
    print("-- Landed and disarmed")
    del mavsdk


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 60.0) -> None:
    asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
