#!/usr/bin/env python3
"""MAVSDK mission: upload 4 waypoints with return after the mission, start from the ground,
follow the progress, pause and resume, wait for the landing at home.

    python gcs_scripts/mavsdk_mission.py [udpin://0.0.0.0:14540]
"""

from __future__ import annotations

import asyncio
import math
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect, wait_until

M_PER_DEG = 6371000.0 * math.pi / 180.0


async def _main(address: str, timeout_s: float) -> list[tuple[int, int]]:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    action, mission, telemetry = ActionAsync(system), MissionAsync(system), TelemetryAsync(system)
    async def position_known():  # the getter returns NaN until a position has arrived
        p = await telemetry.position()
        return p if math.isfinite(p.latitude_deg) else None

    home = await wait_until(position_known, timeout_s, "a global position")
    lat0, lon0 = home.latitude_deg, home.longitude_deg
    dlon = M_PER_DEG * math.cos(math.radians(lat0))
    corners = [(15.0, 0.0), (15.0, 15.0), (0.0, 15.0), (5.0, 5.0)]
    items = [MissionItem(latitude_deg=lat0 + n / M_PER_DEG, longitude_deg=lon0 + e / dlon,
                         relative_altitude_m=10.0, speed_m_s=5.0, is_fly_through=False,
                         acceptance_radius_m=1.0) for n, e in corners]
    await mission.set_return_to_launch_after_mission(True)
    await action.set_return_to_launch_altitude(12.0)
    print("-- Uploading 4 waypoints")
    await mission.upload_mission(MissionPlan(items))
    progress: list[tuple[int, int]] = []

    async def follow():
        async for p in mission.subscribe_mission_progress():
            if not progress or progress[-1] != (p.current, p.total):
                progress.append((p.current, p.total))
                print(f"-- Mission progress: {p.current}/{p.total}")

    watcher = asyncio.create_task(follow())
    await action.arm()
    print("-- Starting the mission")
    await mission.start_mission()

    async def at_second():
        return any(cur >= 2 for cur, _ in progress)

    await wait_until(at_second, timeout_s, "waypoint 2")
    print("-- Pausing")
    await mission.pause_mission()
    await asyncio.sleep(1.0)
    print("-- Resuming")
    await mission.start_mission()
    await wait_until(mission.is_mission_finished, timeout_s, "mission finished")
    print("-- Mission finished, returning")

    async def disarmed():
        return not await telemetry.armed()

    await wait_until(disarmed, timeout_s, "landing at home")
    print("-- Landed at home")
    watcher.cancel()
    del mavsdk
    return progress


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 120.0) -> list[tuple[int, int]]:
    return asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
