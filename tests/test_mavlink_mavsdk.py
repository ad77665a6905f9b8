"""The real `mavsdk` 4.x client (native binding) flies `sitl run` over loopback UDP."""

from __future__ import annotations

import asyncio
import math

from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from mavsdk.logging import log_subscribe

from async_helpers import connect_autopilot, negate, poll
from live_vehicle import live_vehicle

log_subscribe(lambda level, msg, file, line: True)
M_PER_DEG = 6371000.0 * math.pi / 180.0




async def _fly(address: str) -> None:
    mavsdk, system = await connect_autopilot(address)
    tel, act, par = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    await poll(tel.health_all_ok, 3.0)
    # wall time, from the connection: health comes with the first streams (a few hundred ms);
    # 3 s is what a user waits before calling a vehicle unhealthy
    assert 0.0 <= loop.time() - t0 <= 3.0
    assert (await tel.health()).is_armable

    # parameters: an int and a float round-trip
    assert await par.get_param_int("MAV_SYS_ID") == 1
    await par.set_param_int("COM_OBL_RC_ACT", 4)
    assert await par.get_param_int("COM_OBL_RC_ACT") == 4
    await par.set_param_float("MPC_XY_CRUISE", 6.5)
    assert abs(await par.get_param_float("MPC_XY_CRUISE") - 6.5) < 1e-6

    await act.arm()
    await poll(tel.armed, 3.0)
    await act.set_takeoff_altitude(10.0)
    assert abs(await act.get_takeoff_altitude() - 10.0) < 1e-6
    await act.set_return_to_launch_altitude(15.0)
    await act.takeoff()
    await poll(tel.in_air, 5.0)

    async def at_altitude():
        return abs((await tel.position()).relative_altitude_m - 10.0) < 0.5 and \
            await tel.flight_mode() == FlightMode.HOLD

    await poll(at_altitude, 20.0)
    start = await tel.position()
    await act.goto_location(start.latitude_deg + 20.0 / M_PER_DEG, start.longitude_deg,
                            start.absolute_altitude_m, 0.0)

    async def arrived():
        pv = (await tel.position_velocity_ned()).position
        return math.hypot(pv.north_m - 20.0, pv.east_m) < 1.0 and \
            math.hypot(*(lambda v: (v.north_m_s, v.east_m_s))(
                (await tel.position_velocity_ned()).velocity)) < 0.2

    await poll(arrived, 20.0)
    assert await tel.flight_mode() == FlightMode.HOLD
    await act.return_to_launch()
    await poll(lambda: negate(tel.armed), 60.0)
    pv = (await tel.position_velocity_ned()).position
    assert math.hypot(pv.north_m, pv.east_m) < 2.0
    assert abs(pv.down_m) < 0.1
    del mavsdk




def test_mavsdk_health_arm_takeoff_goto_return_params():
    with live_vehicle(speed_factor=5.0) as v:
        asyncio.run(asyncio.wait_for(_fly(v.mavsdk_address), 120.0))
        assert v.proc.poll() is None   # still running after the flight
