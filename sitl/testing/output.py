"""A child process's stdout and stderr, read on threads as they come (a chatty vehicle never
blocks on a full pipe), kept as lines; `sync()` waits until everything written so far is read."""

from __future__ import annotations

import os
import select
import subprocess
import threading
import time
from collections.abc import Callable

from sitl.output.console import ConsoleLine, parse_line

_CHUNK = 65536
_CAN_SELECT = os.name == "posix"   # select() on pipes: POSIX only


class _Stream:
    """One pipe, drained by its own thread into whole lines."""

    def __init__(self, pipe, name: str, changed: threading.Condition) -> None:
        self.fd = pipe.fileno()
        self.lines: list[str] = []
        self.eof = False
        self._partial = b""
        self._pipe = pipe
        self._changed = changed
        self._thread = threading.Thread(target=self._pump, name=f"sitl-{name}", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        while True:
            if _CAN_SELECT:
                ready, _, _ = select.select([self.fd], [], [], 0.2)
                if not ready:
                    continue
                with self._changed:   # read and keep under the lock: see sync()
                    data = self._read()
                    self._feed(data)
                    self._changed.notify_all()
            else:   # a blocking read: never while holding the lock
                data = self._read()
                with self._changed:
                    self._feed(data)
                    self._changed.notify_all()
            if not data:
                return

    def _read(self) -> bytes:
        try:
            return os.read(self.fd, _CHUNK)
        except OSError:
            return b""

    def _feed(self, data: bytes) -> None:
        if not data:
            self.eof = True
            if self._partial:
                self.lines.append(self._partial.decode("utf-8", "replace"))
                self._partial = b""
            return
        *whole, self._partial = (self._partial + data).split(b"\n")
        self.lines += [line.decode("utf-8", "replace").rstrip("\r") for line in whole]

    def drained(self) -> bool:
        """True when nothing written to the pipe is left unread (call with the lock held)."""
        if self.eof:
            return True
        if not _CAN_SELECT:
            return False
        ready, _, _ = select.select([self.fd], [], [], 0)
        return not ready

    def join(self, timeout_s: float) -> None:
        self._thread.join(timeout_s)


class ProcessOutput:
    """stdout and stderr of proc (opened with stdout=PIPE, stderr=PIPE, bytes)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self._changed = threading.Condition()
        self._out = _Stream(proc.stdout, "stdout", self._changed)
        self._err = _Stream(proc.stderr, "stderr", self._changed)

    @property
    def stdout_lines(self) -> list[str]:
        with self._changed:
            return list(self._out.lines)

    @property
    def stderr_lines(self) -> list[str]:
        with self._changed:
            return list(self._err.lines)

    def wait_for(self, done: Callable[[list[str]], bool], timeout_s: float) -> bool:
        """Wait until done(stdout lines) is true, or stdout ends, or timeout_s; returns done's
        last answer."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while True:
                if done(self._out.lines):
                    return True
                left = deadline - time.monotonic()
                if self._out.eof or left <= 0:
                    return False
                self._changed.wait(min(left, 0.2))

    def sync(self, timeout_s: float = 2.0) -> None:
        """Return once every byte the process wrote before this call has been read into lines
        (on POSIX exactly; elsewhere after a short grace period)."""
        if not _CAN_SELECT:
            time.sleep(0.05)
            return
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._changed:
                if self._out.drained() and self._err.drained():
                    return
            time.sleep(0.001)

    def console(self) -> list[ConsoleLine]:
        """The `sitl run -v` console lines so far, parsed."""
        parsed = (parse_line(line) for line in self.stdout_lines)
        return [c for c in parsed if c is not None]

    def close(self, timeout_s: float = 5.0) -> None:
        """Wait for both pipes to end (call once the process has exited)."""
        self._out.join(timeout_s)
        self._err.join(timeout_s)

    @property
    def stdout(self) -> str:
        return "".join(line + "\n" for line in self.stdout_lines)

    @property
    def stderr(self) -> str:
        return "".join(line + "\n" for line in self.stderr_lines)
