"""Where a vehicle's ULogs live and which are still being written (standard library only, so
`sitl run` without --log and the log download service need nothing of the ULog writer)."""

from __future__ import annotations

import os
import threading
from pathlib import Path

_OPEN: set[Path] = set()          # logs being written now (log download lists, never erases)
_OPEN_LOCK = threading.Lock()


def vehicle_dir(log_dir: Path, sysid: int) -> Path:
    """A vehicle's directory under the run's log directory (its ULogs go to <it>/log/)."""
    return Path(os.fspath(log_dir)) / f"vehicle{sysid}"


def log_files(root: Path) -> list[Path]:
    """Every ULog under a vehicle's directory, oldest first (PX4's log/<date>/<time>.ulg)."""
    return sorted((root / "log").glob("*/*.ulg"))


def is_open(path: Path) -> bool:
    """Is this log still being written?"""
    with _OPEN_LOCK:
        return path in _OPEN


def opened(path: Path) -> None:
    """A writer started this log."""
    with _OPEN_LOCK:
        _OPEN.add(path)


def closed(path: Path) -> None:
    """A writer finished this log."""
    with _OPEN_LOCK:
        _OPEN.discard(path)
