"""Small asyncio helpers for the tests that drive MAVSDK."""

from __future__ import annotations

import asyncio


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
