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
    import warnings

    try:
        with open(path, encoding="ascii") as fh:
            columns = fh.readline().strip().split(",")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # an empty file is reported below, once
            rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not a CSV of numbers under a header line ({exc})") from None
    if rows.size == 0:
        raise ValueError(f"{path}: no rows under the header line")
    return columns, rows
