"""Ground-truth log: every vehicle's true state as CSV rows, exact to the last bit.

Floats are written with 17 significant digits (they read back to the same doubles), so two
runs can be compared byte for byte.  Rows are buffered and flushed at least once a second."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TextIO

import numpy as np

from sitl.physics.state import OMEGA, POS, QUAT, VEL
from sitl.sim.simulation import Simulation

STATE_COLUMNS = ("n_m", "e_m", "d_m", "vn_mps", "ve_mps", "vd_mps", "qw", "qx", "qy", "qz")
RATE_COLUMNS = ("p_radps", "q_radps", "r_radps")
FLUSH_S = 1.0


class TruthLog:
    """Writes one row per vehicle every `every_steps` physics steps."""

    def __init__(self, path: str | Path, sim: Simulation, sysids: list[int],
                 every_steps: int = 1) -> None:
        self.path = Path(path)
        self._fh: TextIO = open(self.path, "w", encoding="ascii", newline="\n")
        self._sysids = np.array(sysids, dtype=float)[:, None]
        self._every = max(1, every_steps)
        self._n_rot = sim.bodies.rotor_speed_radps.shape[1]
        cols = ["t_us", "sysid", *STATE_COLUMNS, *RATE_COLUMNS,
                *(f"rotor{k + 1}_radps" for k in range(self._n_rot))]
        self._fh.write(",".join(cols) + "\n")
        self._rows: list[np.ndarray] = []
        self._last_flush = time.monotonic()
        self.record(sim)

    def record(self, sim: Simulation) -> None:
        """Hook for every physics step; keeps every `every_steps`-th."""
        if sim.physics_steps % self._every:
            return
        s = sim.bodies.state
        block = np.hstack((np.full((sim.n, 1), float(sim.t_us)), self._sysids, s[:, POS],
                           s[:, VEL], s[:, QUAT], s[:, OMEGA], sim.bodies.rotor_speed_radps))
        self._rows.append(block)
        if time.monotonic() - self._last_flush >= FLUSH_S:
            self.flush()

    def flush(self) -> None:
        if self._rows and not self._fh.closed:
            data = np.vstack(self._rows)
            self._rows.clear()
            fmt = ["%d", "%d"] + ["%.17g"] * (data.shape[1] - 2)
            np.savetxt(self._fh, data, fmt=fmt, delimiter=",")
            self._fh.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        self.flush()
        self._fh.close()
