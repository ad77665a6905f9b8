"""Append-only log files that lose nothing a reader could use.

Writers append whole records to a memory buffer; a background thread writes the buffer out at
least every ``FLUSH_PERIOD_S`` of wall-clock time (and ``close`` does once more).  Only whole
records ever reach the file, so after a SIGKILL the file ends on a record boundary (a kill in the
middle of the write system call itself aside, a window of microseconds per flush).  A write that
fails (full disk, unwritable place) is cut back to its last whole record, reported once on stderr
and to ``LogAlarm`` (which turns it into a STATUSTEXT), and the log stops: the flight goes on.
"""

from __future__ import annotations

import errno
import os
import sys
import threading
import weakref
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from sitl.autopilot.modes import Severity

if TYPE_CHECKING:
    from sitl.engine.port import VehiclePort

FLUSH_PERIOD_S = 0.5   # the flusher's period: data reaches the file within about this


class LogFile:
    """One log file, written by whole records from any thread."""

    failures = 0   # logs stopped by an error in this process (LogAlarm's cheap check)

    def __init__(self, path: str | Path, kind: str, *, truncate: bool = False,
                 whole: Callable[[bytes | bytearray | memoryview], int] | None = None) -> None:
        self.path = Path(path)
        self.kind = kind                  # "Telemetry log", "Truth log": for the reports
        self.error: str | None = None     # why logging stopped (None while it works)
        self.bytes_written = 0
        self._whole = whole   # length of the whole records at the start of some bytes
        self.pre_flush: Callable[[], None] | None = None   # turns pending data into records
        self._buf = bytearray()
        self._lock = threading.Lock()     # the buffer
        self._io = threading.Lock()       # the descriptor (flusher thread vs close)
        self._fd: int | None = None
        self._good_size = 0               # file size after the last whole flush
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if truncate else os.O_APPEND)
            self._fd = os.open(self.path, flags, 0o644)
            self._good_size = os.lseek(self._fd, 0, os.SEEK_END)
        except FileExistsError:   # mkdir met a file where the directory should be
            self._fail(NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR)))
            return
        except OSError as exc:
            self._fail(exc)
            return
        _FLUSHER.add(self)

    @property
    def ok(self) -> bool:
        return self.error is None

    def append(self, record: bytes | bytearray | memoryview) -> None:
        """Queue one whole record (it reaches the file whole, or not at all)."""
        if self._fd is None:
            return
        with self._lock:
            self._buf += record

    def flush(self) -> None:
        """Write every queued record now (called by the flusher thread and by close)."""
        with self._io:
            if self._fd is None:
                return
            if self.pre_flush is not None:
                self.pre_flush()
            with self._lock:
                data, self._buf = self._buf, bytearray()
            if not data:
                return
            view = memoryview(data)
            done = 0
            try:
                while done < len(data):
                    n = os.write(self._fd, view[done:])
                    if n <= 0:
                        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                    done += n
            except OSError as exc:
                kept = self._whole(view[:done]) if self._whole is not None and done else 0
                self._good_size += kept
                self.bytes_written += kept
                self._cut_back()
                self._close_fd()
                self._fail(exc)
                return
            self._good_size += len(data)
            self.bytes_written += len(data)

    def close(self) -> None:
        """Flush and close (idempotent)."""
        _FLUSHER.discard(self)
        self.flush()
        with self._io:
            self._close_fd()

    def _cut_back(self) -> None:
        """A short write left part of a record: cut the file back to the last whole record."""
        try:
            os.ftruncate(self._fd, self._good_size)
        except OSError:
            pass   # /dev/full and pipes cannot be truncated; nothing was written there anyway

    def _close_fd(self) -> None:
        if self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
            self._fd = None

    def _fail(self, exc: OSError) -> None:
        self._buf = bytearray()
        if self.error is not None:
            return
        self.error = exc.strerror or str(exc)
        LogFile.failures += 1
        print(f"sitl: warning: cannot write {self.kind.lower()} {self.path}: {self.error}; "
              "the flight continues without it", file=sys.stderr, flush=True)

    def notice_text(self) -> str:
        """The STATUSTEXT (at most 50 characters) that reports the failure."""
        return f"{self.kind} stopped: {self.error}"[:50]


def whole_lines(data: bytes | bytearray | memoryview) -> int:
    """Length of the complete lines at the start of data (text logs)."""
    return bytes(data).rfind(b"\n") + 1


class LogAlarm:
    """Tick hook (simulation thread): a log that stopped is told once, as a STATUSTEXT, to the
    clients of the vehicles it was logging, as soon as a client has spoken to the vehicle (a
    failure at start-up would otherwise go out before anyone listens)."""

    def __init__(self, watched: Sequence[tuple[LogFile, Sequence[int]]],
                 ports: Sequence[VehiclePort],
                 heard: Callable[[int], bool] = lambda k: True) -> None:
        self._watched = [(f, list(vehicles)) for f, vehicles in watched]
        self._ports = ports
        self._heard = heard     # has a client spoken to vehicle k yet?
        self._seen = 0

    def __call__(self, sim: object) -> None:
        if LogFile.failures == self._seen:
            return   # the usual case: one integer compare per control tick
        pending = False
        for f, vehicles in self._watched:
            if f.error is None or not vehicles:
                continue
            for k in list(vehicles):
                if not self._heard(k):
                    pending = True   # nobody to tell yet
                    continue
                vehicles.remove(k)
                self._ports[k].notify(f.notice_text(), Severity.CRITICAL)
        if not pending:
            self._seen = LogFile.failures


class _Flusher:
    """One daemon thread that flushes every open LogFile every FLUSH_PERIOD_S."""

    def __init__(self) -> None:
        self._files: weakref.WeakSet[LogFile] = weakref.WeakSet()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._wake = threading.Event()

    def add(self, f: LogFile) -> None:
        with self._lock:
            self._files.add(f)
            if self._thread is None:
                self._thread = threading.Thread(target=self._loop, name="sitl-log-flush",
                                                daemon=True)
                self._thread.start()

    def discard(self, f: LogFile) -> None:
        with self._lock:
            self._files.discard(f)

    def _loop(self) -> None:
        while True:
            self._wake.wait(FLUSH_PERIOD_S)
            with self._lock:
                files = list(self._files)
            for f in files:
                f.flush()


_FLUSHER = _Flusher()
