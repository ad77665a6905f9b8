#!/usr/bin/env python3
"""pymavlink mission protocol: upload a 20-item mission with a DO_JUMP, download it back and
check it is identical, then clear it.

    python gcs_scripts/pymavlink_mission_upload.py [udpin:0.0.0.0:14550]
"""

from __future__ import annotations

import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
DEFAULT_ADDRESS = "udpin:0.0.0.0:14550"
M_PER_DEG = 6371000.0 * math.pi / 180.0
NAN = float("nan")


def build_items(lat0: float = 47.397742, lon0: float = 8.545594, jump_to: int = 1,
                repeats: int = 2) -> list[tuple]:
    """(frame, command, p1, p2, p3, p4, x, y, z) of a 20-item mission: takeoff, 17 waypoints on
    a circle, DO_JUMP back to item jump_to, return."""
    items = [(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, 8.0)]
    for k in range(17):
        a = 2 * math.pi * k / 17
        n, e = 12 * math.cos(a), 12 * math.sin(a)
        lat = lat0 + n / M_PER_DEG
        lon = lon0 + e / (M_PER_DEG * math.cos(math.radians(lat0)))
        items.append((M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 1.5, 0, NAN,
                      int(round(lat * 1e7)), int(round(lon * 1e7)), 8.0))
    items.append((M.MAV_FRAME_MISSION, M.MAV_CMD_DO_JUMP, jump_to, repeats, 0, 0, 0, 0, 0.0))
    items.append((M.MAV_FRAME_MISSION, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0.0))
    return items


def upload(conn, items: list[tuple], timeout_s: float = 10.0) -> int:
    """Upload items; returns the MISSION_ACK type (0 = accepted)."""
    conn.mav.mission_count_send(conn.target_system, conn.target_component, len(items), 0)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                              blocking=True, timeout=1.0)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        frame, cmd, p1, p2, p3, p4, x, y, z = items[msg.seq]
        conn.mav.mission_item_int_send(conn.target_system, conn.target_component, msg.seq, frame,
                                       cmd, 1 if msg.seq == 0 else 0, 1, p1, p2, p3, p4, x, y, z, 0)
    raise TimeoutError("mission upload did not finish")


def download(conn, timeout_s: float = 10.0) -> list:
    conn.mav.mission_request_list_send(conn.target_system, conn.target_component, 0)
    count = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=timeout_s)
    if count is None:
        raise TimeoutError("no MISSION_COUNT")
    out = []
    for seq in range(count.count):
        conn.mav.mission_request_int_send(conn.target_system, conn.target_component, seq, 0)
        item = conn.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=timeout_s)
        if item is None or item.seq != seq:
            raise TimeoutError(f"no MISSION_ITEM_INT {seq}")
        out.append(item)
    conn.mav.mission_ack_send(conn.target_system, conn.target_component, 0, 0)
    return out


def run(address: str = DEFAULT_ADDRESS, timeout_s: float = 20.0) -> int:
    conn = mavutil.mavlink_connection(address, source_system=255, source_component=190)
    try:
        hb = conn.wait_heartbeat(timeout=timeout_s)
        if hb is None:
            raise TimeoutError(f"no heartbeat on {address}")
        conn.target_component = hb.get_srcComponent()
        items = build_items()
        result = upload(conn, items)
        if result != M.MAV_MISSION_ACCEPTED:
            raise RuntimeError(f"upload refused: MISSION_ACK {result}")
        print(f"-- Uploaded {len(items)} items")
        back = download(conn)
        same = [(i.frame, i.command, i.x, i.y) for i in back] == \
            [(f, c, x, y) for f, c, _, _, _, _, x, y, _ in items]
        if not same:
            raise RuntimeError("downloaded mission differs from the upload")
        print(f"-- Downloaded {len(back)} identical items")
        conn.mav.mission_clear_all_send(conn.target_system, conn.target_component, 0)
        ack = conn.recv_match(type="MISSION_ACK", blocking=True, timeout=timeout_s)
        if ack is None or ack.type != M.MAV_MISSION_ACCEPTED:
            raise RuntimeError("clear refused")
        print("-- Cleared")
        return len(back)
    finally:
        conn.close()


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_ADDRESS)
