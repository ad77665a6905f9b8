"""The one place that defines the layout of the physics arrays.

A world of N vehicles keeps its rigid-body state in one float64 array of shape (N, STATE_DIM);
every kernel indexes it through the constants below, never through bare numbers.

Frames: position and velocity in the local NED world frame, attitude as the scalar-first
quaternion q_ned_frd (rotates FRD body vectors into NED) *and* as Z-Y-X Euler angles
(roll, pitch, yaw; yaw is not wrapped), body rates in FRD.  One of the two attitude forms is
integrated (Euler angles by the reference model's scheme, the quaternion by RK4) and the other
one is derived from it after every step, so both are always valid.
"""

from __future__ import annotations

import numpy as np

# --- state columns -------------------------------------------------------------------------
POS_N, POS_E, POS_D = 0, 1, 2          # pos_ned_m
VEL_N, VEL_E, VEL_D = 3, 4, 5          # vel_ned_mps
Q_W, Q_X, Q_Y, Q_Z = 6, 7, 8, 9        # q_ned_frd, scalar first
ROLL, PITCH, YAW = 10, 11, 12          # euler_rad (Z-Y-X), yaw unwrapped
WX, WY, WZ = 13, 14, 15                # omega_frd_radps
STATE_DIM = 16

POS = slice(POS_N, POS_D + 1)
VEL = slice(VEL_N, VEL_D + 1)
QUAT = slice(Q_W, Q_Z + 1)
EULER = slice(ROLL, YAW + 1)
OMEGA = slice(WX, WZ + 1)

# --- vehicle parameter columns (per vehicle, shape (N, PARAM_DIM)) --------------------------
P_MASS = 0        # kg
P_GRAVITY = 1     # m/s^2, acting along +D
P_IXX = 2         # kg m^2 (principal axes = FRD body axes)
P_IYY = 3
P_IZZ = 4
P_JRP = 5         # kg m^2, rotor + propeller inertia of the gyroscopic torque
PARAM_DIM = 6

# --- wrench rows of the allocation matrix ----------------------------------------------------
W_THRUST, W_TX, W_TY, W_TZ = 0, 1, 2, 3   # thrust_n along body -z, torques about FRD x, y, z


def empty_state(n: int) -> np.ndarray:
    """A state array for n vehicles at rest at the origin, level, facing north."""
    state = np.zeros((n, STATE_DIM))
    state[:, Q_W] = 1.0
    return state
