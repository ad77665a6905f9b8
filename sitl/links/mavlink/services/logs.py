"""Log download (MAVLink's log protocol, as PX4's mavlink_log_handler answers it):
LOG_REQUEST_LIST -> LOG_ENTRY per log (ids from 0, oldest first, size, UTC time of the file),
LOG_REQUEST_DATA -> LOG_DATA chunks of 90 bytes (one with count 0 past the end), LOG_REQUEST_END
stops a transfer, LOG_ERASE removes every log but the one being written.  The logs are the
vehicle's ULogs (``<vehicle dir>/log/<date>/<time>.ulg``, ``sitl.output.ulog``).

Data goes out on the simulation thread, at most ``BURST`` messages when the request arrives and
per control period after, several to a datagram, so a transfer never stalls the flight and a
10 MB log still comes down in seconds on loopback (MAVSDK asks a chunk at a time).
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.modes import CommandResult, Refusal
from sitl.links.mavlink.services.base import SnapshotFn
from sitl.output.log_dirs import is_open, log_files

if TYPE_CHECKING:
    from sitl.links.mavlink.link import MavlinkLink

DATA_LEN = 90          # LOG_DATA's payload
BURST = 512            # LOG_DATA messages per control period at most
_DATA_HEAD = struct.Struct("<IHB")   # LOG_DATA's wire order: ofs, id, count, then data[90]


class LogService:
    """The vehicle's logs over one link."""

    name = "logs"
    messages = (mav.MAVLINK_MSG_ID_LOG_REQUEST_LIST, mav.MAVLINK_MSG_ID_LOG_REQUEST_DATA,
                mav.MAVLINK_MSG_ID_LOG_REQUEST_END, mav.MAVLINK_MSG_ID_LOG_ERASE)

    def __init__(self, link: "MavlinkLink") -> None:
        self.link = link
        self.root: Path | None = link.ctx.log_root
        self._entries: list[Path] | None = None   # the list the ids of LOG_ENTRY index
        self._file = None                          # (id, open file) of the transfer
        self._ofs = 0
        self._end = 0

    def handle(self, msg: mav.MAVLink_message) -> None:
        """One request of the log protocol."""
        mid = msg.get_msgId()
        if mid == mav.MAVLINK_MSG_ID_LOG_REQUEST_LIST:
            self._list(msg.start, msg.end)
        elif mid == mav.MAVLINK_MSG_ID_LOG_REQUEST_DATA:
            self._request(msg.id, msg.ofs, msg.count)
        elif mid == mav.MAVLINK_MSG_ID_LOG_REQUEST_END:
            self._close()
        else:
            self._erase()

    def _logs(self) -> list[Path]:
        return log_files(self.root) if self.root is not None else []

    def _list(self, start: int, end: int) -> None:
        """LOG_ENTRY for ids start..end (clamped); with no logs one entry, num_logs 0."""
        self._entries = logs = self._logs()
        if not logs:
            self.link.send(mav.MAVLink_log_entry_message(0, 0, 0, 0, 0))
            return
        last = min(end, len(logs) - 1)
        for i in range(min(start, last), last + 1):
            try:
                st = logs[i].stat()
            except OSError:   # removed meanwhile: still an entry, empty
                size, when = 0, 0
            else:
                size, when = st.st_size, int(st.st_mtime)
            self.link.send(mav.MAVLink_log_entry_message(i, len(logs), last, when, size))

    def _request(self, log_id: int, ofs: int, count: int) -> None:
        """Start sending [ofs, ofs + count) of a listed log (past its end: one empty chunk)."""
        logs = self._entries if self._entries is not None else self._logs()
        if log_id >= len(logs):
            self.link.refused()
            self.link.port.refuse(CommandResult.refuse(
                Refusal.DENIED, f"Log download: no log {log_id} (list them first)"))
            return
        if self._file is None or self._file[0] != log_id:
            self._close()
            try:
                self._file = (log_id, open(logs[log_id], "rb"))
            except OSError as exc:
                self.link.refused()
                self.link.port.refuse(CommandResult.refuse(
                    Refusal.DENIED, f"Log download: {exc.strerror or exc}"))
                return
        self._ofs, self._end = ofs, ofs + count
        self.link.ticking(self._tick)
        self._tick(0, None)   # the first burst at once: MAVSDK waits for it to ask the next

    def _tick(self, t_us: int, snapshot: SnapshotFn | None) -> None:
        """Send up to BURST chunks of the transfer."""
        if self._file is None:
            self.link.ticking(self._tick, False)
            return
        log_id, f = self._file
        want = max(0, min(self._end - self._ofs, BURST * DATA_LEN))
        f.seek(self._ofs)
        data = f.read(want)
        chunks = [(self._ofs + k, data[k:k + DATA_LEN]) for k in range(0, len(data), DATA_LEN)]
        self._ofs += len(data)
        if not data:   # at or past the end of the file: say so with an empty chunk
            chunks.append((self._ofs, b""))
        self._send(log_id, chunks)
        if len(data) < want or not want:
            self.link.ticking(self._tick, False)
        elif self._ofs >= self._end:
            self.link.ticking(self._tick, False)

    def _send(self, log_id: int, chunks: list[tuple[int, bytes]]) -> None:
        """LOG_DATA of (offset, bytes) chunks: packed in bulk, or as messages when signing."""
        if self.link.signing_key is None:
            self.link.send_payloads(
                mav.MAVLINK_MSG_ID_LOG_DATA, mav.MAVLink_log_data_message.crc_extra,
                [_DATA_HEAD.pack(ofs, log_id, len(c)) + c.ljust(DATA_LEN, b"\0")
                 for ofs, c in chunks])
            return
        for ofs, c in chunks:
            self.link.send(mav.MAVLink_log_data_message(log_id, ofs, len(c),
                                                        c.ljust(DATA_LEN, b"\0")))

    def _close(self) -> None:
        """LOG_REQUEST_END: the transfer stops, the file is closed."""
        if self._file is not None:
            self._file[1].close()
            self._file = None
        self.link.ticking(self._tick, False)

    def _erase(self) -> None:
        """LOG_ERASE: every log but one still being written, and the empty date folders."""
        self._close()
        self._entries = None
        for path in self._logs():
            if is_open(path):
                continue
            try:
                path.unlink()
                os.rmdir(path.parent)
            except OSError:
                pass   # another log still in the folder, or already gone
