"""Rotor layouts as data, and the allocation matrix computed from them.

A rotor is its position in the FRD body plane and its spin direction.  Thrust u_k = cT * Omega_k**2
acts along body -z at (x_k, y_k), so it produces tau_x = -y_k u_k and tau_y = x_k u_k; its drag
torque on the body is spin_k * cM * Omega_k**2 about body z (spin +1 = counter-clockwise seen from
above).  The gyroscopic speed is Om = sum(-spin_k * Omega_k).

Presets (the vehicle files' rotor numbering, NED/FRD; docs/model.md):
- ``x``: X layout: 1 front-left, 2 front-right, 3 rear-right, 4 rear-left;
  1 and 3 counter-clockwise.
- ``plus``: + layout: 1 front, 2 right, 3 rear, 4 left; 1 and 3 counter-clockwise.
- ``plus_doc002``: the state-space form's + layout: 1 front, 2 left, 3 rear, 4 right;
  1 and 3 clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from sitl.physics.state import W_THRUST, W_TX, W_TY, W_TZ

CCW = 1
CW = -1


class LayoutPreset(str, Enum):
    """Named rotor layouts (docs/model.md)."""

    X = "x"
    PLUS = "plus"
    PLUS_DOC002 = "plus_doc002"


@dataclass(frozen=True)
class Rotor:
    """One rotor: position in the FRD body plane (m) and spin (+1 CCW / -1 CW seen from above)."""

    x_frd_m: float
    y_frd_m: float
    spin: int


def preset_rotors(preset: LayoutPreset, arm_length_m: float) -> tuple[Rotor, ...]:
    """The rotors of a named layout with the given centre-to-rotor distance."""
    d = arm_length_m
    if preset is LayoutPreset.X:
        a = d * math.sqrt(2.0) / 2.0
        return (Rotor(a, -a, CCW), Rotor(a, a, CW), Rotor(-a, a, CCW), Rotor(-a, -a, CW))
    if preset is LayoutPreset.PLUS:
        return (Rotor(d, 0.0, CCW), Rotor(0.0, d, CW), Rotor(-d, 0.0, CCW), Rotor(0.0, -d, CW))
    if preset is LayoutPreset.PLUS_DOC002:
        return (Rotor(d, 0.0, CW), Rotor(0.0, -d, CCW), Rotor(-d, 0.0, CW), Rotor(0.0, d, CCW))
    raise ValueError(f"unknown layout preset {preset!r}")


def allocation_matrix(rotors: tuple[Rotor, ...], ct: float, cm: float) -> np.ndarray:
    """A (4, R): [thrust_n, tau_x, tau_y, tau_z] = A @ Omega**2."""
    a = np.zeros((4, len(rotors)))
    for k, r in enumerate(rotors):
        a[W_THRUST, k] = ct
        a[W_TX, k] = -r.y_frd_m * ct
        a[W_TY, k] = r.x_frd_m * ct
        a[W_TZ, k] = r.spin * cm
    return a


def gyro_coefficients(rotors: tuple[Rotor, ...]) -> np.ndarray:
    """g (R,): the gyroscopic speed Om = g @ Omega."""
    return np.array([-float(r.spin) for r in rotors])


def mixing_matrix(alloc: np.ndarray) -> np.ndarray:
    """B (R, 4): rotor thrusts-squared-speeds for a wrench, the (pseudo-)inverse of A.

    A layout of full row rank (every layout that can fly) gets A^T (A A^T)^-1 computed with
    correctly rounded sums and a fixed order of operations, so its bits do not depend on the
    machine: LAPACK's SVD (np.linalg.pinv) gives different last bits with each CPU's BLAS
    kernels, and every closed-loop flight inherits them."""
    a = [[float(v) for v in row] for row in np.asarray(alloc, dtype=float)]
    rows, cols = len(a), len(a[0])
    gram = [[math.fsum(a[i][k] * a[j][k] for k in range(cols)) for j in range(rows)]
            for i in range(rows)]
    inv = _inverse(gram)
    if inv is None:   # rank-deficient: no flying layout is; the SVD's answer
        return np.linalg.pinv(alloc)
    return np.array([[math.fsum(a[i][k] * inv[i][j] for i in range(rows)) for j in range(rows)]
                     for k in range(cols)])


def _inverse(m: list[list[float]]) -> list[list[float]] | None:
    """Gauss-Jordan inverse with partial pivoting (None when m is near singular)."""
    n = len(m)
    aug = [list(row) + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(m)]
    scale = max(abs(v) for row in m for v in row) or 1.0
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(aug[r][col]))
        if abs(aug[pivot][col]) <= 1e-12 * scale:
            return None
        aug[col], aug[pivot] = aug[pivot], aug[col]
        p = aug[col][col]
        aug[col] = [v / p for v in aug[col]]
        for r in range(n):
            if r != col and aug[r][col] != 0.0:
                f = aug[r][col]
                aug[r] = [v - f * w for v, w in zip(aug[r], aug[col])]
    return [row[n:] for row in aug]
