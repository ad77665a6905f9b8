#!/usr/bin/env python3
"""pymavlink: raw COMMAND_LONGs: arm, NAV_TAKEOFF to 5 m, NAV_LAND, wait for the disarm.

    python gcs_scripts/pymavlink_arm_takeoff_land.py [udpin:0.0.0.0:14550]
"""

from __future__ import annotations

import os
import sys
import time

os.environ["MAVLINK20"] = "1"  # before importing pymavlink: speak MAVLink 2 from the start
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
DEFAULT_ADDRESS = "udpin:0.0.0.0:14550"
NAN = float("nan")


def _command(conn, command: int, *params: float, timeout_s: float = 3.0) -> int:
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, conn.target_component, command, 0, *p)
    ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout_s,
                          condition=f"COMMAND_ACK.command=={command}")
    if ack is None:
        raise TimeoutError(f"no COMMAND_ACK for command {command}")
    return ack.result


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 60.0) -> None:
    conn = mavutil.mavlink_connection(address, source_system=255, source_component=190)
    try:
        hb = conn.wait_heartbeat(timeout=timeout_s)
        if hb is None:
            raise TimeoutError(f"no heartbeat on {address}")
        conn.target_component = hb.get_srcComponent()
        print(f"-- Heartbeat from system {conn.target_system}, component {conn.target_component}")
        home = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=timeout_s)
        if _command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
            raise RuntimeError("arming refused")
        print("-- Armed")
        takeoff_amsl = home.alt / 1000.0 + 5.0   # param 7 is AMSL for PX4
        result = _command(conn, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, takeoff_amsl)
        if result != M.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"takeoff refused ({result})")
        deadline = time.monotonic() + timeout_s
        while True:
            pos = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1.0)
            if pos is not None and pos.relative_alt > 4500:
                break
            if time.monotonic() > deadline:
                raise TimeoutError("takeoff did not reach 4.5 m")
        print(f"-- At {pos.relative_alt / 1000:.1f} m, landing")
        if _command(conn, M.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN) != M.MAV_RESULT_ACCEPTED:
            raise RuntimeError("land refused")
        while True:
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
            if hb is not None and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
                break
            if time.monotonic() > deadline + timeout_s:
                raise TimeoutError("vehicle did not land and disarm")
        print("-- Landed and disarmed")
    finally:
        conn.close()


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
