#!/usr/bin/env python3
"""MAVSDK offboard, attitude and attitude rate: roll 10 deg right, then a yaw rate.

    python gcs_scripts/mavsdk_offboard_attitude.py [udpin://0.0.0.0:14540]
"""

from __future__ import annotations

import asyncio
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect, wait_until


async def _main(address: str, timeout_s: float) -> dict[str, float]:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import Attitude, AttitudeRate, OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    action, offboard, telemetry = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
    await action.set_takeoff_altitude(10.0)
    await action.arm()
    await action.takeoff()

    async def airborne():
        return (await telemetry.position()).relative_altitude_m > 9.5

    await wait_until(airborne, timeout_s, "takeoff to 10 m")
    hover = 0.5    # the seed vehicle (thrust_to_weight 2) hovers at 50 % of its maximum thrust
    await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, hover))
    await offboard.start()
    print("-- Rolling 10 deg right")
    await offboard.set_attitude(Attitude(10.0, 0.0, 0.0, hover / 0.985))
    await asyncio.sleep(1.5)
    euler = await telemetry.attitude_euler()
    v = (await telemetry.position_velocity_ned()).velocity
    result = {"roll_deg": euler.roll_deg, "east_m_s": v.east_m_s}
    print(f"-- Roll {euler.roll_deg:.1f} deg, east velocity {v.east_m_s:.2f} m/s")
    print("-- Level, then yawing at 30 deg/s with an attitude-rate setpoint")
    await offboard.set_attitude(Attitude(0.0, 0.0, euler.yaw_deg, hover))
    await asyncio.sleep(1.5)
    await offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 30.0, hover))
    await asyncio.sleep(1.0)
    result["yaw_rate_deg_s"] = (await telemetry.attitude_angular_velocity_body()).yaw_rad_s * 57.2958
    print(f"-- Yaw rate {result['yaw_rate_deg_s']:.1f} deg/s")
    await offboard.stop()
    await action.land()
    del mavsdk
    return result


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 60.0) -> dict[str, float]:
    return asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
