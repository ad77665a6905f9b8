"""Telemetry logs (.tlog): each MAVLink packet prefixed by its big-endian unix time in us.

The time is the flight's: by default the run's wall-clock epoch plus sim time, so the log's time
axis is the simulated one in free run, lockstep or at any speed factor; ``stamp_us=None`` (``sitl
run --tlog-wall-time``) stamps each packet with the wall clock when it was written instead.

Readable by pymavlink (mavutil.mavlink_connection(path)), mavlogdump.py, MAVProxy and QGC.
Every packet in and out of every link of a vehicle goes into that vehicle's file.  Written by
whole records at least every 0.5 s of wall-clock time (sitl.output.logfile): after a SIGKILL the
file is readable up to the last flush; a write error is reported once and logging stops.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from pathlib import Path

from sitl.output.logfile import LogFile

_STAMP = struct.Struct(">Q")


def whole_records(data: bytes | bytearray | memoryview) -> int:
    """Length of the complete (stamp, MAVLink 1 or 2 frame) records at the start of data."""
    i, size = 0, len(data)
    while i + 11 <= size:
        magic = data[i + 8]
        if magic == 0xFD:   # MAVLink 2: 10-byte header, payload, CRC, optional signature
            n = 8 + 12 + data[i + 9] + (13 if data[i + 10] & 1 else 0)
        elif magic == 0xFE:  # MAVLink 1: 6-byte header, payload, CRC
            n = 8 + 8 + data[i + 9]
        else:
            break
        if i + n > size:
            break
        i += n
    return i


def _wall_us() -> int:
    return int(time.time() * 1e6)


class TlogWriter:
    """Append-only .tlog, safe to call from several threads."""

    def __init__(self, path: Path, stamp_us: Callable[[], int] | None = None) -> None:
        self.path = path
        self.file = LogFile(path, "Telemetry log", whole=whole_records)
        self._stamp_us = stamp_us or _wall_us

    def write(self, packet: bytes | bytearray) -> None:
        """Log one packet (a whole MAVLink frame) stamped with the log's clock."""
        if self.file.ok:
            self.file.append(_STAMP.pack(self._stamp_us()) + packet)

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()
