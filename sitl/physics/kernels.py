"""The rigid body of docs/model.md (with its external force r and moment n), stepped in place.

One implementation serves one vehicle and N vehicles: every kernel loops over the rows of the
(N, STATE_DIM) state array defined in :mod:`sitl.physics.state`.

Equations (NED world, FRD body, thrust along body -z):
    pos' = vel
    vel' = g e3 + R (-f e3 + r) / m                       (Newton; r in FRD)
    I w' = tau + G + n - w x I w,  G = (-J_RP w_y Om, J_RP w_x Om, 0)   (Euler + gyroscopic term)
with f, tau = A @ Omega_k**2 (the layout's allocation) and Om = sum(gyro_k * Omega_k)
(four-rotor presets: Om = -Om1 + Om2 - Om3 + Om4).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sitl.physics.rotation import euler_to_dcm, euler_to_quat, quat_to_dcm, quat_to_euler, wrap_pi
from sitl.physics.state import (
    P_GRAVITY, P_IXX, P_IYY, P_IZZ, P_JRP, P_MASS, PITCH, POS_D, POS_E, POS_N, Q_W, Q_X, Q_Y,
    Q_Z, ROLL, STATE_DIM, VEL_D, VEL_E, VEL_N, W_THRUST, W_TX, W_TY, W_TZ, WX, WY, WZ, YAW,
)

INTEGRATOR_DOCUMENT = 0
INTEGRATOR_RK4 = 1


@njit(cache=True)
def rotor_wrench(alloc: np.ndarray, gyro: np.ndarray, rotor_speed: np.ndarray) -> tuple:
    """(thrust_n, tau_x, tau_y, tau_z, gyro_speed_radps) of one vehicle's rotor speeds."""
    f = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    om = 0.0
    for k in range(rotor_speed.shape[0]):
        s2 = rotor_speed[k] * rotor_speed[k]
        f += alloc[W_THRUST, k] * s2
        tx += alloc[W_TX, k] * s2
        ty += alloc[W_TY, k] * s2
        tz += alloc[W_TZ, k] * s2
        om += gyro[k] * rotor_speed[k]
    return f, tx, ty, tz, om


@njit(cache=True)
def angular_acceleration(p: np.ndarray, wx: float, wy: float, wz: float,
                         tx: float, ty: float, tz: float, om: float,
                         nx: float, ny: float, nz: float) -> tuple:
    """Euler's equation with the gyroscopic term, plus the external moment n."""
    ixx, iyy, izz, jrp = p[P_IXX], p[P_IYY], p[P_IZZ], p[P_JRP]
    ax = (tx + wy * wz * (iyy - izz) - jrp * wy * om + nx) / ixx
    ay = (ty + wz * wx * (izz - ixx) + jrp * wx * om + ny) / iyy
    az = (tz + wx * wy * (ixx - iyy) + nz) / izz
    return ax, ay, az


@njit(cache=True)
def _derivative(p, x, f, tx, ty, tz, om, fext, mext, dcm, out):
    """out = d/dt of the quaternion-form state x (13 used columns, layout of state.py)."""
    w, qx, qy, qz = x[Q_W], x[Q_X], x[Q_Y], x[Q_Z]
    quat_to_dcm(w, qx, qy, qz, dcm)
    m = p[P_MASS]
    # body force: thrust along -z plus the external force r, both in FRD
    bx = fext[0]
    by = fext[1]
    bz = fext[2] - f
    out[POS_N] = x[VEL_N]
    out[POS_E] = x[VEL_E]
    out[POS_D] = x[VEL_D]
    out[VEL_N] = (dcm[0, 0] * bx + dcm[0, 1] * by + dcm[0, 2] * bz) / m
    out[VEL_E] = (dcm[1, 0] * bx + dcm[1, 1] * by + dcm[1, 2] * bz) / m
    out[VEL_D] = p[P_GRAVITY] + (dcm[2, 0] * bx + dcm[2, 1] * by + dcm[2, 2] * bz) / m
    wx, wy, wz = x[WX], x[WY], x[WZ]
    out[Q_W] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    out[Q_X] = 0.5 * (w * wx + qy * wz - qz * wy)
    out[Q_Y] = 0.5 * (w * wy - qx * wz + qz * wx)
    out[Q_Z] = 0.5 * (w * wz + qx * wy - qy * wx)
    ax, ay, az = angular_acceleration(p, wx, wy, wz, tx, ty, tz, om, mext[0], mext[1], mext[2])
    out[WX] = ax
    out[WY] = ay
    out[WZ] = az
    out[ROLL] = 0.0  # Euler angles are derived from q after the step
    out[PITCH] = 0.0
    out[YAW] = 0.0


@njit(cache=True)
def _step_rk4(p, x, f, tx, ty, tz, om, fext, mext, dt, k1, k2, k3, k4, tmp, dcm):
    """Classic RK4 on position, velocity, quaternion and rates; Euler angles derived after."""
    _derivative(p, x, f, tx, ty, tz, om, fext, mext, dcm, k1)
    for j in range(STATE_DIM):
        tmp[j] = x[j] + 0.5 * dt * k1[j]
    _derivative(p, tmp, f, tx, ty, tz, om, fext, mext, dcm, k2)
    for j in range(STATE_DIM):
        tmp[j] = x[j] + 0.5 * dt * k2[j]
    _derivative(p, tmp, f, tx, ty, tz, om, fext, mext, dcm, k3)
    for j in range(STATE_DIM):
        tmp[j] = x[j] + dt * k3[j]
    _derivative(p, tmp, f, tx, ty, tz, om, fext, mext, dcm, k4)
    for j in range(STATE_DIM):
        if j < ROLL or j > YAW:  # Euler columns are derived, not integrated here
            x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    norm = math.sqrt(x[Q_W] ** 2 + x[Q_X] ** 2 + x[Q_Y] ** 2 + x[Q_Z] ** 2)
    x[Q_W] /= norm
    x[Q_X] /= norm
    x[Q_Y] /= norm
    x[Q_Z] /= norm
    roll, pitch, yaw = quat_to_euler(x[Q_W], x[Q_X], x[Q_Y], x[Q_Z])
    x[ROLL] = roll
    x[PITCH] = pitch
    x[YAW] = x[YAW] + wrap_pi(yaw - x[YAW])  # keep yaw continuous (unwrapped)


@njit(cache=True)
def _step_document(p, x, f, tx, ty, tz, om, fext, mext, dt, dcm):
    """The reference model's semi-implicit difference equations (docs/model.md), term by term.

    Velocities and rates from step n; positions from the new velocities; Euler angles from the
    new rates and the old angles.  The quaternion is derived from the new angles.
    """
    roll, pitch, yaw = x[ROLL], x[PITCH], x[YAW]
    euler_to_dcm(roll, pitch, yaw, dcm)
    m = p[P_MASS]
    bx = fext[0]
    by = fext[1]
    bz = fext[2] - f
    wx, wy, wz = x[WX], x[WY], x[WZ]
    ax, ay, az = angular_acceleration(p, wx, wy, wz, tx, ty, tz, om, mext[0], mext[1], mext[2])
    x[VEL_N] += dt * (dcm[0, 0] * bx + dcm[0, 1] * by + dcm[0, 2] * bz) / m
    x[VEL_E] += dt * (dcm[1, 0] * bx + dcm[1, 1] * by + dcm[1, 2] * bz) / m
    x[VEL_D] += dt * p[P_GRAVITY] + dt * (dcm[2, 0] * bx + dcm[2, 1] * by + dcm[2, 2] * bz) / m
    x[WX] = wx + dt * ax
    x[WY] = wy + dt * ay
    x[WZ] = wz + dt * az
    x[POS_N] += dt * x[VEL_N]
    x[POS_E] += dt * x[VEL_E]
    x[POS_D] += dt * x[VEL_D]
    wx, wy, wz = x[WX], x[WY], x[WZ]
    sf, cf = math.sin(roll), math.cos(roll)
    tt, ct = math.tan(pitch), math.cos(pitch)
    x[ROLL] = roll + dt * (wx + wy * tt * sf + wz * tt * cf)
    x[PITCH] = pitch + dt * (wy * cf - wz * sf)
    x[YAW] = yaw + dt * (wy * sf / ct + wz * cf / ct)
    qw, qx, qy, qz = euler_to_quat(x[ROLL], x[PITCH], x[YAW])
    x[Q_W] = qw
    x[Q_X] = qx
    x[Q_Y] = qy
    x[Q_Z] = qz


@njit(cache=True)
def _ground_contact(p, x, f, ground_d, prev):
    """Flat ground at ground_d (NED down of the contact plane): no sinking, no jitter, no drift.

    Touching or below the plane, the vehicle is put back on it and cannot move downwards.
    While the thrust cannot lift it, it rests: level, motionless, yaw kept.  prev is the state
    before this step: a vehicle that was already resting keeps its horizontal position and yaw
    (the step's rotor torques and tilt must not creep it along or around the ground).
    Returns True while in contact.
    """
    if x[POS_D] < ground_d:
        return False
    x[POS_D] = ground_d
    if x[VEL_D] > 0.0:
        x[VEL_D] = 0.0
    # lift-off needs the thrust's upward component to beat the weight
    up = f * (1.0 - 2.0 * (x[Q_X] ** 2 + x[Q_Y] ** 2))
    if up <= p[P_MASS] * p[P_GRAVITY]:
        x[VEL_N] = 0.0
        x[VEL_E] = 0.0
        x[VEL_D] = 0.0
        x[WX] = 0.0
        x[WY] = 0.0
        x[WZ] = 0.0
        if prev[POS_D] >= ground_d:  # was resting already: stay exactly where it was
            x[POS_N] = prev[POS_N]
            x[POS_E] = prev[POS_E]
            x[YAW] = prev[YAW]
        x[ROLL] = 0.0
        x[PITCH] = 0.0
        qw, qx, qy, qz = euler_to_quat(0.0, 0.0, x[YAW])
        x[Q_W] = qw
        x[Q_X] = qx
        x[Q_Y] = qy
        x[Q_Z] = qz
    return True


@njit(cache=True)
def _step_block(lo: int, hi: int, state: np.ndarray, params: np.ndarray, alloc: np.ndarray,
                gyro: np.ndarray, rotor_speed: np.ndarray, ext_force_frd: np.ndarray,
                ext_moment_frd: np.ndarray, dt_s: float, n_steps: int, integrator: int,
                ground_d: np.ndarray, contact: np.ndarray) -> None:
    """Vehicles lo..hi-1 of `step` (its own scratch space, so blocks may run in parallel)."""
    k1 = np.empty(STATE_DIM)
    k2 = np.empty(STATE_DIM)
    k3 = np.empty(STATE_DIM)
    k4 = np.empty(STATE_DIM)
    tmp = np.empty(STATE_DIM)
    prev = np.empty(STATE_DIM)
    dcm = np.empty((3, 3))
    for i in range(lo, hi):
        x = state[i]
        p = params[i]
        f, tx, ty, tz, om = rotor_wrench(alloc[i], gyro[i], rotor_speed[i])
        fext = ext_force_frd[i]
        mext = ext_moment_frd[i]
        use_ground = not math.isnan(ground_d[i])
        touching = False
        for _ in range(n_steps):
            if use_ground:
                prev[:] = x
            if integrator == INTEGRATOR_RK4:
                _step_rk4(p, x, f, tx, ty, tz, om, fext, mext, dt_s, k1, k2, k3, k4, tmp, dcm)
            else:
                _step_document(p, x, f, tx, ty, tz, om, fext, mext, dt_s, dcm)
            if use_ground:
                touching = _ground_contact(p, x, f, ground_d[i], prev)
        contact[i] = touching


@njit(cache=True, nogil=True)
def step(state: np.ndarray, params: np.ndarray, alloc: np.ndarray, gyro: np.ndarray,
         rotor_speed: np.ndarray, ext_force_frd: np.ndarray, ext_moment_frd: np.ndarray,
         dt_s: float, n_steps: int, integrator: int, ground_d: np.ndarray,
         contact: np.ndarray) -> None:
    """Advance every vehicle n_steps of dt_s in place, rotor speeds and r, n held constant.

    ground_d[i] is vehicle i's ground plane (NED down); NaN disables the ground for it.
    contact[i] is set to whether vehicle i touches its ground after the last step.
    """
    _step_block(0, state.shape[0], state, params, alloc, gyro, rotor_speed, ext_force_frd,
                ext_moment_frd, dt_s, n_steps, integrator, ground_d, contact)


@njit(cache=True, nogil=True, parallel=True)
def step_parallel(state: np.ndarray, params: np.ndarray, alloc: np.ndarray, gyro: np.ndarray,
                  rotor_speed: np.ndarray, ext_force_frd: np.ndarray,
                  ext_moment_frd: np.ndarray, dt_s: float, n_steps: int, integrator: int,
                  ground_d: np.ndarray, contact: np.ndarray, n_blocks: int) -> None:
    """`step` with the vehicles cut into n_blocks blocks run on numba's threads (same results:
    vehicles are independent)."""
    n = state.shape[0]
    for b in prange(n_blocks):
        _step_block(b * n // n_blocks, (b + 1) * n // n_blocks, state, params, alloc, gyro,
                    rotor_speed, ext_force_frd, ext_moment_frd, dt_s, n_steps, integrator,
                    ground_d, contact)
