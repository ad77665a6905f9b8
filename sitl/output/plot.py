"""One PNG with position, velocity, attitude and body rates (and rotor speeds) against time."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

GROUPS = (
    ("position (m, NED)", ("x", "y", "z")),
    ("velocity (m/s, NED)", ("vx", "vy", "vz")),
    ("attitude (rad)", ("roll", "pitch", "yaw")),
    ("body rates (rad/s, FRD)", ("wx", "wy", "wz")),
    ("rotor speeds (rad/s)", ("rotor1", "rotor2", "rotor3", "rotor4", "rotor5", "rotor6",
                              "rotor7", "rotor8")),
)


def plot_columns(path: str | Path, columns: Sequence[str], rows: np.ndarray,
                 title: str = "") -> None:
    """Draw every known column group present in columns into one PNG at path."""
    try:
        import matplotlib
    except ImportError as exc:  # plotting is an optional extra
        raise RuntimeError("plotting needs matplotlib: pip install 'sitl[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    index = {c: i for i, c in enumerate(columns)}
    t = rows[:, index["t"]]
    groups = [(label, [c for c in cols if c in index]) for label, cols in GROUPS]
    groups = [g for g in groups if g[1]]
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 2.4 * len(groups)), sharex=True)
    for ax, (label, cols) in zip(np.atleast_1d(axes), groups):
        for c in cols:
            ax.plot(t, rows[:, index[c]], label=c, linewidth=1.2)
            sp = "sp_" + c
            if sp in index:
                ax.plot(t, rows[:, index[sp]], "--", linewidth=0.9, label=sp)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
