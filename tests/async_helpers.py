"""Small asyncio helpers for the tests that drive MAVSDK."""

from __future__ import annotations

import asyncio

# every MAVSDK a test made, destroyed when the test ends (conftest): one left to the garbage
# collector is destroyed on whichever thread collects it, and MAVSDK's C++ core may abort there
# (a test that failed half-way keeps its instance alive in the traceback)
OPEN_MAVSDKS: list = []


async def poll(predicate, timeout_s: float, period_s: float = 0.1):
    """Await predicate() every period_s until it is truthy (returned) or timeout_s passes."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    while True:
        value = await predicate()
        if value:
            return value
        assert asyncio.get_running_loop().time() < deadline, "timed out"
        await asyncio.sleep(period_s)


async def negate(coro_fn):
    """not await coro_fn() (for poll(lambda: negate(tel.armed), ...))."""
    return not await coro_fn()


async def connect_autopilot(address: str, timeout_s: float = 10.0):
    """(mavsdk, system): a ground-station MAVSDK on address and the first autopilot it sees.
    Keep `mavsdk` referenced while using `system` (its __del__ frees the C handles)."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    OPEN_MAVSDKS.append(mavsdk)
    await mavsdk.add_any_connection(address)
    system = await mavsdk.first_autopilot(timeout_s=timeout_s)
    assert system is not None, f"no autopilot on {address}"
    return mavsdk, system


def destroy_mavsdks() -> None:
    """Destroy every MAVSDK made by connect_autopilot (idempotent), on the calling thread."""
    while OPEN_MAVSDKS:
        OPEN_MAVSDKS.pop().destroy()
