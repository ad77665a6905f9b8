#!/usr/bin/env python3
"""MAVSDK manual control: stream joystick input (as QGroundControl's virtual sticks do, 25 Hz),
fly Position mode forward and back, climb on throttle, then land while still streaming.

    python gcs_scripts/mavsdk_manual_control.py [udpin://0.0.0.0:14540]

Sticks: x pitch (forward +), y roll (right +), z throttle 0..1 (0.5 centre: hold altitude),
r yaw.  Stopping the stream in the air triggers the manual-control-loss failsafe (NAV_RCL_ACT)
after COM_RC_LOSS_T, so the stream runs until the vehicle has landed.
"""

from __future__ import annotations

import asyncio
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect, wait_until


async def _stream(manual, sticks: list[float], stop: asyncio.Event) -> None:
    while not stop.is_set():
        await manual.set_manual_control_input(*sticks)
        await asyncio.sleep(0.04)


async def _main(address: str, timeout_s: float) -> None:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    action, telemetry = ActionAsync(system), TelemetryAsync(system)
    manual = ManualControlAsync(system)
    sticks = [0.0, 0.0, 0.5, 0.0]
    stop = asyncio.Event()
    streaming = asyncio.ensure_future(_stream(manual, sticks, stop))
    await action.set_takeoff_altitude(5.0)
    await action.arm()
    await action.takeoff()

    async def airborne():
        return (await telemetry.position()).relative_altitude_m > 4.5

    await wait_until(airborne, timeout_s, "takeoff")
    print("-- Position mode")
    await manual.start_position_control()
    for name, xyzr in (("forward", [0.6, 0.0, 0.5, 0.0]), ("centred: hold", [0.0, 0.0, 0.5, 0.0]),
                       ("back", [-0.6, 0.0, 0.5, 0.0]), ("throttle up", [0.0, 0.0, 0.8, 0.0]),
                       ("centred: hold", [0.0, 0.0, 0.5, 0.0])):
        sticks[:] = xyzr
        await asyncio.sleep(2.0)
        pv = await telemetry.position_velocity_ned()
        print(f"   {name:14s} north {pv.position.north_m:6.1f} m, up {-pv.position.down_m:5.1f} m,"
              f" north speed {pv.velocity.north_m_s:5.1f} m/s")
    print("-- Landing (the sticks keep streaming until it is down)")
    await action.land()

    async def disarmed():
        return not await telemetry.armed()

    await wait_until(disarmed, timeout_s, "landing")
    stop.set()
    await streaming
    print("-- Manual flight done, landed and disarmed")
    del mavsdk


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 120.0) -> None:
    asyncio.run(_main(address, timeout_s))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
