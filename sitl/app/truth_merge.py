"""The truth log of a sharded run: the workers' parts merged into one file while they grow.

Each worker writes the rows of its vehicles (time, system id, state; whole lines).  The merged
file has the header and every row in (t_us, sysid) order, exactly as one process writes it, and
it grows while the run flies (tests follow it): rows are written up to the newest time every
live part has passed, the rest once the workers stopped.  A part whose worker died no longer
holds the others back.
"""

from __future__ import annotations

import heapq
import os
import threading
from collections import deque
from typing import BinaryIO

PERIOD_S = 0.2
Row = tuple[int, int, bytes]


class TruthMerger:
    """Follows the parts on a thread of its own; `close()` writes the rest and removes them."""

    def __init__(self, path: str, parts: list[str], period_s: float = PERIOD_S) -> None:
        self.path, self.parts = path, parts
        self._out = open(path, "wb")
        self._files: list[BinaryIO | None] = [None] * len(parts)
        self._tails = [b""] * len(parts)
        self._header: list[bool] = [False] * len(parts)
        self._rows: list[deque[Row]] = [deque() for _ in parts]
        self._last_t: list[int | None] = [None] * len(parts)
        self._dead: set[int] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._period_s = period_s
        self._thread = threading.Thread(target=self._run, name="truth merge", daemon=True)
        self._thread.start()

    def lost(self, k: int) -> None:
        """Part k's worker died: its rows are merged, but the others no longer wait for it."""
        with self._lock:
            self._dead.add(k)

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            self.merge()

    def _read(self, k: int) -> None:
        """Part k's new whole lines (its header, then rows), once the file exists."""
        f = self._files[k]
        if f is None:
            try:
                f = self._files[k] = open(self.parts[k], "rb")
            except FileNotFoundError:
                return
        data = self._tails[k] + f.read()
        *lines, self._tails[k] = data.split(b"\n")
        for line in lines:
            if not self._header[k]:
                self._header[k] = True
                if k == 0:
                    self._out.write(line + b"\n")
                continue
            t, sysid, _ = line.split(b",", 2)
            self._rows[k].append((int(t), int(sysid), line + b"\n"))
            self._last_t[k] = int(t)

    def merge(self, final: bool = False) -> None:
        """Read every part; write the rows every live part has passed (final: all)."""
        with self._lock:
            for k in range(len(self.parts)):
                self._read(k)
            if not self._header[0]:
                return
            live = [self._last_t[k] for k in range(len(self.parts)) if k not in self._dead]
            if not final and (not live or None in live):
                return
            horizon = None if final else min(t for t in live if t is not None)
            ready = []
            for rows in self._rows:
                out = []
                while rows and (horizon is None or rows[0][0] < horizon):
                    out.append(rows.popleft())   # (rows at the horizon may be incomplete)
                ready.append(out)
            self._out.writelines(line for _, _, line in heapq.merge(*ready))
            self._out.flush()

    def close(self) -> None:
        """Merge the rest (the workers stopped), close the file, remove the parts."""
        self._stop.set()
        self._thread.join()
        self.merge(final=True)
        self._out.close()
        for f in self._files:
            if f is not None:
                f.close()
        for p in self.parts:
            if os.path.exists(p):
                os.remove(p)
