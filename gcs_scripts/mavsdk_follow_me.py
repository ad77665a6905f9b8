#!/usr/bin/env python3
"""MAVSDK follow-me: configure Follow Target (FLW_TGT_* parameters), start it, walk a target
east at 2 m/s of this script's clock, stop (the vehicle holds), return to launch.

    python gcs_scripts/mavsdk_follow_me.py [udpin://0.0.0.0:14540]

The target is where a ground station's own GPS would be; MAVSDK sends it as FOLLOW_TARGET.
"""

from __future__ import annotations

import asyncio
import math
import sys
import time

from _mavsdk_common import DEFAULT_ADDRESS, connect, wait_until

METRES_PER_DEG_LAT = 6371000.0 * math.pi / 180.0


async def _main(address: str, timeout_s: float) -> None:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.follow_me import FollowMeAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.follow_me import Config, TargetLocation

    mavsdk, system = await connect(address, timeout_s)
    action, telemetry = ActionAsync(system), TelemetryAsync(system)
    follow = FollowMeAsync(system)
    await action.arm()
    await action.takeoff()

    async def airborne():
        return (await telemetry.position()).relative_altitude_m > 2.0

    await wait_until(airborne, timeout_s, "takeoff")
    home = await telemetry.home()
    m_per_deg_lon = METRES_PER_DEG_LAT * math.cos(math.radians(home.latitude_deg))
    await follow.set_config(Config(follow_height_m=10.0, follow_distance_m=8.0,
                                   responsiveness=0.1,
                                   altitude_mode=Config.FollowAltitudeMode.CONSTANT,
                                   max_tangential_vel_m_s=5.0, follow_angle_deg=180.0))
    print("-- Follow me: 8 m behind, 10 m up")
    await follow.start()
    # MAVSDK sends targets once the vehicle's heartbeat shows Follow Target
    await wait_until(follow.is_active, timeout_s, "Follow Target mode")
    start = time.monotonic()
    east_m = 0.0
    while (elapsed := time.monotonic() - start) < 12.0:
        east_m = 10.0 + 2.0 * elapsed
        await follow.set_target_location(TargetLocation(
            home.latitude_deg, home.longitude_deg + east_m / m_per_deg_lon,
            home.absolute_altitude_m, 0.0, 0.0, 0.0))
        await asyncio.sleep(0.1)
    pv = (await telemetry.position_velocity_ned()).position
    print(f"   target {east_m:5.1f} m east; vehicle {pv.east_m:5.1f} m east, "
          f"{-pv.down_m:4.1f} m up")
    print("-- Stopping: the vehicle holds")
    await follow.stop()
    await asyncio.sleep(1.0)
    await action.return_to_launch()

    async def disarmed():
        return not await telemetry.armed()

    await wait_until(disarmed, timeout_s, "return and landing")
    print("-- Follow me done, back home and disarmed")
    del mavsdk


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 120.0) -> None:
    asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
