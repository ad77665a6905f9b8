"""Telemetry logs (.tlog): each MAVLink packet prefixed by its big-endian unix time in us.

Readable by pymavlink (mavutil.mavlink_connection(path)), mavlogdump.py, MAVProxy and QGC.
Flushed at least once a second; a write error is reported once and logging stops.
"""

from __future__ import annotations

import struct
import sys
import threading
import time
from pathlib import Path

FLUSH_PERIOD_S = 1.0


class TlogWriter:
    """Append-only .tlog, safe to call from several threads."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()
        self._fh = None
        self._last_flush = time.monotonic()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(path, "ab")
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        print(f"sitl: warning: cannot write log {self.path}: {exc.strerror}; "
              "the flight continues without it", file=sys.stderr)
        self._fh = None

    def write(self, packet: bytes) -> None:
        if self._fh is None:
            return
        with self._lock:
            if self._fh is None:
                return
            try:
                self._fh.write(struct.pack(">Q", int(time.time() * 1e6)) + bytes(packet))
                now = time.monotonic()
                if now - self._last_flush >= FLUSH_PERIOD_S:
                    self._fh.flush()
                    self._last_flush = now
            except OSError as exc:
                self._fail(exc)

    def close(self) -> None:
        with self._lock:
            if self._fh is not None:
                try:
                    self._fh.close()
                except OSError:
                    pass
                self._fh = None
