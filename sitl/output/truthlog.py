"""Ground-truth log: every vehicle's true state as CSV rows, exact to the last bit.

Floats are written with 17 significant digits (they read back to the same doubles), so two
runs can be compared byte for byte.  Rows are buffered and written as whole lines at least every
0.5 s of wall-clock time (sitl.output.logfile): after a SIGKILL the file holds complete rows
only; a write error is reported once and the log stops, the flight goes on."""

from __future__ import annotations

import io
import threading
from pathlib import Path

import numpy as np

from sitl.output.logfile import LogFile, whole_lines
from sitl.physics.state import OMEGA, POS, QUAT, VEL
from sitl.engine.simulation import Simulation

STATE_COLUMNS = ("n_m", "e_m", "d_m", "vn_mps", "ve_mps", "vd_mps", "qw", "qx", "qy", "qz")
RATE_COLUMNS = ("p_radps", "q_radps", "r_radps")


class TruthLog:
    """Writes one row per vehicle every `every_steps` physics steps."""

    def __init__(self, path: str | Path, sim: Simulation, sysids: list[int],
                 every_steps: int = 1) -> None:
        self.path = Path(path)
        self._rows: list[np.ndarray] = []
        self._lock = threading.Lock()
        self.file = LogFile(self.path, "Truth log", truncate=True, whole=whole_lines)
        self.file.pre_flush = self._format   # rows become text on the flusher thread
        self._sysids = np.array(sysids, dtype=float)[:, None]
        self._every = max(1, every_steps)
        self._n_rot = sim.bodies.rotor_speed_radps.shape[1]
        cols = ["t_us", "sysid", *STATE_COLUMNS, *RATE_COLUMNS,
                *(f"rotor{k + 1}_radps" for k in range(self._n_rot))]
        self.file.append((",".join(cols) + "\n").encode("ascii"))
        self.record(sim)

    def record(self, sim: Simulation) -> None:
        """Hook for every physics step; keeps every `every_steps`-th."""
        if sim.physics_steps % self._every or not self.file.ok:
            return
        s = sim.bodies.state
        block = np.hstack((np.full((sim.n, 1), float(sim.t_us)), self._sysids, s[:, POS],
                           s[:, VEL], s[:, QUAT], s[:, OMEGA], sim.bodies.rotor_speed_radps))
        with self._lock:
            self._rows.append(block)

    def _format(self) -> None:
        """The buffered rows as whole CSV lines, queued for the file in one record."""
        with self._lock:
            rows, self._rows = self._rows, []
        if rows:
            data = np.vstack(rows)
            text = io.StringIO()
            fmt = ["%d", "%d"] + ["%.17g"] * (data.shape[1] - 2)
            np.savetxt(text, data, fmt=fmt, delimiter=",")
            self.file.append(text.getvalue().encode("ascii"))

    def flush(self) -> None:
        """Write every buffered row now."""
        self.file.flush()

    def close(self) -> None:
        self.file.close()
