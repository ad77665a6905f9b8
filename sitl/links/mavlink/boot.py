"""The first HEARTBEAT, sent while the simulator is still loading (standard library only).

PX4 announces itself with MAV_STATE_BOOT before its modules are up; we do the same: bind each
vehicle's link sockets and say hello within ~0.1 s of launch, then hand the sockets to the real
links (datagrams that arrive meanwhile wait in the socket buffers, nothing is lost).
"""

from __future__ import annotations

import socket
import struct

Address = tuple[str, int]
HEARTBEAT_CRC_EXTRA = 50
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_STATE_BOOT = 1


def _x25(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        tmp = byte ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def boot_heartbeat(sysid: int, compid: int = 1) -> bytes:
    """A MAVLink 2 HEARTBEAT of a booting PX4 quadrotor."""
    payload = struct.pack("<IBBBBB", 0, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, 0, MAV_STATE_BOOT,
                          3)
    header = struct.pack("<BBBBBBBHB", len(payload), 0, 0, 0, sysid, compid, 0, 0, 0)[:9]
    crc = _x25(header + payload + bytes([HEARTBEAT_CRC_EXTRA]))
    return b"\xfd" + header + payload + struct.pack("<H", crc)


class BootBeacon:
    """Bound UDP sockets that already said hello, waiting to be taken over by the links."""

    def __init__(self) -> None:
        self._socks: dict[Address, socket.socket] = {}

    def announce(self, local: Address, remote: Address, sysid: int) -> None:
        """Bind local (best effort: the link reports bind errors later) and greet remote."""
        try:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(local)
        except OSError:
            sock.close()
            return
        try:
            sock.sendto(boot_heartbeat(sysid), remote)
        except OSError:
            pass
        self._socks[local] = sock

    def take(self, local: Address) -> socket.socket | None:
        """The socket bound to local, if the beacon has it (the caller now owns it)."""
        return self._socks.pop(local, None)

    def close(self) -> None:
        for sock in self._socks.values():
            sock.close()
        self._socks.clear()
