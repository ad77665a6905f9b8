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
    """B (R, 4): rotor thrusts-squared-speeds for a wrench, the (pseudo-)inverse of A."""
    return np.linalg.pinv(alloc)
