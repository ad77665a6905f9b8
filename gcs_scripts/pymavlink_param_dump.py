#!/usr/bin/env python3
"""pymavlink: request the full parameter list and print it (name, type, value).

    python gcs_scripts/pymavlink_param_dump.py [udpin:0.0.0.0:14550]
"""

from __future__ import annotations

import os
import struct
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
DEFAULT_ADDRESS = "udpin:0.0.0.0:14550"


def _value(msg) -> float:
    """PX4 sends INT32 parameters bytewise in the float field."""
    if msg.param_type == M.MAV_PARAM_TYPE_INT32:
        return struct.unpack("<i", struct.pack("<f", msg.param_value))[0]
    return msg.param_value


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 20.0) -> dict[str, float]:
    conn = mavutil.mavlink_connection(address, source_system=255, source_component=190)
    try:
        hb = conn.wait_heartbeat(timeout=timeout_s)
        if hb is None:
            raise TimeoutError(f"no heartbeat on {address}")
        conn.mav.param_request_list_send(conn.target_system, hb.get_srcComponent())
        params: dict[str, float] = {}
        count = None
        deadline = time.monotonic() + timeout_s
        while count is None or len(params) < count:
            msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
            if msg is not None:
                count = msg.param_count
                params[msg.param_id] = _value(msg)
            if time.monotonic() > deadline:
                raise TimeoutError(f"got {len(params)} of {count} parameters")
        for name in sorted(params):
            print(f"{name:<18} {params[name]}")
        print(f"-- {len(params)} parameters")
        return params
    finally:
        conn.close()


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
