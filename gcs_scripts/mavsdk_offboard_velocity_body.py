#!/usr/bin/env python3
"""MAVSDK offboard, body velocity: climb, fly forward, then turn while flying right.

    python gcs_scripts/mavsdk_offboard_velocity_body.py [udpin://0.0.0.0:14540]
"""

from __future__ import annotations

import asyncio
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect


async def _main(address: str, timeout_s: float) -> dict[str, float]:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityBodyYawspeed
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    action, offboard, telemetry = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
    await action.arm()
    await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
    await offboard.start()
    print("-- Climbing at 2 m/s")
    await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, -2.0, 0.0))
    await asyncio.sleep(2.0)
    print("-- Forward at 3 m/s")
    await offboard.set_velocity_body(VelocityBodyYawspeed(3.0, 0.0, 0.0, 0.0))
    await asyncio.sleep(2.0)
    v = (await telemetry.position_velocity_ned()).velocity
    forward = {"north_m_s": v.north_m_s, "east_m_s": v.east_m_s, "down_m_s": v.down_m_s}
    print(f"-- Velocity NED {v.north_m_s:.2f} {v.east_m_s:.2f} {v.down_m_s:.2f} m/s")
    print("-- Right at 2 m/s, turning at 30 deg/s")
    await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 2.0, 0.0, 30.0))
    await asyncio.sleep(2.0)
    await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
    await asyncio.sleep(1.0)
    await offboard.stop()
    await action.land()
    del mavsdk
    return forward


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 60.0) -> dict[str, float]:
    return asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
