"""A one-line progress bar on a terminal; silent when stderr is not a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO

WIDTH = 30
MIN_PERIOD_S = 0.1


class Progress:
    """Call with the done fraction (0..1); draws at most 10 times a second, then a newline."""

    def __init__(self, label: str, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty()
        self.label = label
        self._last = 0.0

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < MIN_PERIOD_S and fraction < 1.0:
            return
        self._last = now
        filled = int(round(WIDTH * min(1.0, max(0.0, fraction))))
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (WIDTH - filled)}] "
                          f"{100 * fraction:5.1f} %")
        if fraction >= 1.0:
            self.stream.write("\n")
        self.stream.flush()
