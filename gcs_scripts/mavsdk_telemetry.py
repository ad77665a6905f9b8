#!/usr/bin/env python3
"""MAVSDK: print position, attitude, battery, flight mode and landed state a few times.

    python gcs_scripts/mavsdk_telemetry.py [udpin://0.0.0.0:14540]
"""

from __future__ import annotations

import asyncio
import math
import sys

from _mavsdk_common import DEFAULT_ADDRESS, connect


async def _main(address: str, timeout_s: float, samples: int) -> dict:
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    mavsdk, system = await connect(address, timeout_s)
    telemetry = TelemetryAsync(system)
    last = {}
    for _ in range(samples):
        p = await telemetry.position()
        e = await telemetry.attitude_euler()
        b = await telemetry.battery()
        last = {"lat": p.latitude_deg, "lon": p.longitude_deg, "alt": p.absolute_altitude_m,
                "yaw": e.yaw_deg, "voltage": b.voltage_v, "battery": b.remaining_percent,
                "mode": str(await telemetry.flight_mode()),
                "landed": str(await telemetry.landed_state())}
        print(f"lat {p.latitude_deg:.7f} lon {p.longitude_deg:.7f} alt {p.absolute_altitude_m:.1f} m"
              f" | roll {e.roll_deg:.1f} pitch {e.pitch_deg:.1f} yaw {e.yaw_deg:.1f} deg"
              f" | {b.voltage_v:.2f} V {b.remaining_percent:.0f} %"
              f" | {last['mode']} {last['landed']}")
        await asyncio.sleep(0.5)
    if any(isinstance(v, float) and math.isnan(v) for v in last.values()):
        raise RuntimeError(f"telemetry incomplete: {last}")
    del mavsdk
    return last


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 30.0, samples: int = 5) -> dict:
    return asyncio.run(_main(address, timeout_s, samples))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
