"""CSV output of simulated trajectories."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def write_csv(path: str | Path, columns: Sequence[str], rows: np.ndarray) -> None:
    """Write rows under a header of columns, full float precision (repr round-trips)."""
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write(",".join(columns) + "\n")
        for row in rows:
            fh.write(",".join(repr(float(v)) for v in row) + "\n")


def read_csv(path: str | Path) -> tuple[list[str], np.ndarray]:
    """Read a CSV written by write_csv: (columns, rows)."""
    with open(path, encoding="ascii") as fh:
        columns = fh.readline().strip().split(",")
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return columns, rows
