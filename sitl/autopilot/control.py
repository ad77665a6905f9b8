"""PX4-shaped cascade: position P -> velocity PID -> thrust vector and attitude -> attitude P
(roll/pitch before yaw) -> rate PID -> mixer.  One compiled kernel for 1 or N vehicles.

Shapes and columns are defined in :mod:`sitl.autopilot.setpoint` and :mod:`sitl.physics.state`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl.autopilot.mixer import MIX_WORK_ROWS, mix_into
from sitl.autopilot.setpoint import (
    C_DIM, C_PREV_VALID, G_ATT_P, G_POS_P, G_RATE_D, G_RATE_I, G_RATE_INT_LIM, G_RATE_MAX,
    G_RATE_P, G_THR_MAX, G_THR_MIN, G_TILT_MAX, G_VEL_D, G_VEL_I, G_VEL_MAX_DN, G_VEL_MAX_UP,
    G_VEL_MAX_XY, G_VEL_P, O_ACC, O_DIM, O_Q, O_RATES, O_SAT_RP, O_SAT_YAW, O_THRUST_N,
    O_TORQUE, O_VEL, SP_ACC, SP_KIND, SP_POS, SP_Q, SP_RATES, SP_ROTORS, SP_THRUST, SP_VEL,
    SP_YAW, SP_YAWRATE, SetpointKind,
)
from sitl.physics.state import (
    P_GRAVITY, P_IXX, P_IYY, P_IZZ, P_MASS, Q_W, Q_X, Q_Y, Q_Z, VEL_N, WX, YAW, POS_N,
)

K_OFF = int(SetpointKind.OFF)
K_IDLE = int(SetpointKind.IDLE)
K_TRAJ = int(SetpointKind.TRAJECTORY)
K_ATT = int(SetpointKind.ATTITUDE)
K_RATES = int(SetpointKind.RATES)
K_ROTORS = int(SetpointKind.ROTORS)

# column starts (numba cannot index with slices stored in globals cheaply)
_SP_POS, _SP_VEL, _SP_ACC = SP_POS.start, SP_VEL.start, SP_ACC.start
_SP_Q, _SP_RATES, _SP_ROT = SP_Q.start, SP_RATES.start, SP_ROTORS.start
_G_RP, _G_RI, _G_RD, _G_RL = G_RATE_P.start, G_RATE_I.start, G_RATE_D.start, G_RATE_INT_LIM.start
_G_AP, _G_RM, _G_PP = G_ATT_P.start, G_RATE_MAX.start, G_POS_P.start
_G_VP, _G_VI, _G_VD = G_VEL_P.start, G_VEL_I.start, G_VEL_D.start
_O_Q, _O_RATES, _O_ACC, _O_VEL, _O_TQ = O_Q.start, O_RATES.start, O_ACC.start, O_VEL.start, O_TORQUE.start
_C_VI, _C_RI, _C_PR, _C_PV = 0, 3, 6, 9


@njit(cache=True)
def quat_mul(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a * b of scalar-first quaternions."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True)
def dcm_to_quat(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Unit quaternion of a rotation matrix (Shepperd's method), scalar first, w >= 0."""
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    return w, x, y, z


@njit(cache=True)
def _body_z(w, x, y, z):
    """Third column of R_ned_frd: the body z axis in NED."""
    return 2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def _quat_between(u0, u1, u2, v0, v1, v2):
    """Shortest rotation taking unit vector u to unit vector v."""
    c0 = u1 * v2 - u2 * v1
    c1 = u2 * v0 - u0 * v2
    c2 = u0 * v1 - u1 * v0
    d = u0 * v0 + u1 * v1 + u2 * v2
    w = 1.0 + d
    if w < 1e-9:  # opposite vectors: 180 deg about any axis orthogonal to u
        if abs(u0) < 0.9:
            c0, c1, c2 = 0.0, u2, -u1
        else:
            c0, c1, c2 = -u2, 0.0, u0
        w = 0.0
    n = math.sqrt(w * w + c0 * c0 + c1 * c1 + c2 * c2)
    return w / n, c0 / n, c1 / n, c2 / n


@njit(cache=True)
def attitude_rates(q, qd, att_p, yawrate_ff, out_rates):
    """PX4's attitude controller: rate demand for attitude q to reach qd, yaw de-prioritised."""
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    dw, dx, dy, dz = qd[0], qd[1], qd[2], qd[3]
    ez0, ez1, ez2 = _body_z(qw, qx, qy, qz)
    ed0, ed1, ed2 = _body_z(dw, dx, dy, dz)
    rw, rx, ry, rz = _quat_between(ez0, ez1, ez2, ed0, ed1, ed2)
    if abs(rx) > 1.0 - 1e-5 or abs(ry) > 1.0 - 1e-5:
        rw, rx, ry, rz = dw, dx, dy, dz
    else:
        rw, rx, ry, rz = quat_mul(rw, rx, ry, rz, qw, qx, qy, qz)
    # the remaining yaw rotation, scaled by the yaw weight
    mw, mx, my, mz = quat_mul(rw, -rx, -ry, -rz, dw, dx, dy, dz)
    if mw < 0.0:
        mw, mz = -mw, -mz
    mw = min(1.0, max(-1.0, mw))
    mz = min(1.0, max(-1.0, mz))
    rp_gain = 0.5 * (att_p[0] + att_p[1])
    yaw_w = min(1.0, max(0.0, att_p[2] / rp_gain)) if rp_gain > 0.0 else 0.0
    yw, yz = math.cos(yaw_w * math.acos(mw)), math.sin(yaw_w * math.asin(mz))
    fw, fx, fy, fz = quat_mul(rw, rx, ry, rz, yw, 0.0, 0.0, yz)
    ew, ex, ey, ez = quat_mul(qw, -qx, -qy, -qz, fw, fx, fy, fz)
    if ew < 0.0:
        ex, ey, ez = -ex, -ey, -ez
    out_rates[0] = att_p[0] * 2.0 * ex
    out_rates[1] = att_p[1] * 2.0 * ey
    out_rates[2] = rp_gain * 2.0 * ez
    # yaw-rate feed-forward about the world down axis, seen in the body frame
    out_rates[0] += yawrate_ff * 2.0 * (qx * qz - qw * qy)
    out_rates[1] += yawrate_ff * 2.0 * (qy * qz + qw * qx)
    out_rates[2] += yawrate_ff * (1.0 - 2.0 * (qx * qx + qy * qy))


@njit(cache=True)
def _finite(v):
    return not math.isnan(v) and not math.isinf(v)


@njit(cache=True)
def _direct_rotors(kind: int, s: np.ndarray, c: np.ndarray, nr: int, speed_min: float,
                   speed_max: float, rotor_out: np.ndarray) -> None:
    """Off, idle or raw rotor speeds: no cascade, its memory cleared."""
    for j in range(C_DIM):
        c[j] = 0.0
    for k in range(nr):
        if kind == K_OFF:
            rotor_out[k] = 0.0
        elif kind == K_IDLE:
            rotor_out[k] = speed_min
        else:
            v = s[_SP_ROT + k]
            rotor_out[k] = min(speed_max, max(0.0, v)) if _finite(v) else 0.0


@njit(cache=True)
def _velocity_demand(x: np.ndarray, s: np.ndarray, g: np.ndarray, vsp: np.ndarray) -> None:
    """Position P + velocity feed-forward -> velocity demand, within the speed limits."""
    for j in range(3):
        ps = s[_SP_POS + j]
        vf = s[_SP_VEL + j]
        if _finite(ps):
            vsp[j] = (vf if _finite(vf) else 0.0) + g[_G_PP + j] * (ps - x[POS_N + j])
        else:
            vsp[j] = vf if _finite(vf) else math.nan
    if _finite(vsp[0]) and _finite(vsp[1]):
        h = math.sqrt(vsp[0] ** 2 + vsp[1] ** 2)
        if h > g[G_VEL_MAX_XY]:
            vsp[0] *= g[G_VEL_MAX_XY] / h
            vsp[1] *= g[G_VEL_MAX_XY] / h
    if _finite(vsp[2]):
        vsp[2] = min(g[G_VEL_MAX_DN], max(-g[G_VEL_MAX_UP], vsp[2]))


@njit(cache=True)
def _acceleration_demand(x: np.ndarray, s: np.ndarray, g: np.ndarray, c: np.ndarray,
                         o: np.ndarray, vsp: np.ndarray, valid: bool, dt_s: float,
                         acc: np.ndarray, err: np.ndarray) -> None:
    """Velocity PID (D on the measured acceleration) -> acceleration demand."""
    for j in range(3):
        af = s[_SP_ACC + j]
        a = af if _finite(af) else 0.0
        if _finite(vsp[j]):
            err[j] = vsp[j] - x[VEL_N + j]
            a += g[_G_VP + j] * err[j] + c[_C_VI + j]
            if valid:
                a -= g[_G_VD + j] * (x[VEL_N + j] - c[_C_PV + j]) / dt_s
        acc[j] = a
        o[_O_VEL + j] = vsp[j]


@njit(cache=True)
def _velocity_integrators(g: np.ndarray, c: np.ndarray, vsp: np.ndarray, err: np.ndarray,
                          tilt_limited: bool, sat_hi: bool, sat_lo: bool, grav: float,
                          dt_s: float) -> None:
    """Velocity integrators with anti-windup."""
    for j in range(3):
        if not _finite(vsp[j]):
            continue
        if j < 2 and tilt_limited:
            continue
        if j == 2 and ((sat_hi and err[2] < 0.0) or (sat_lo and err[2] > 0.0)):
            continue
        # integrate less for large errors (steps), so a step does not wind it up
        f = 1.0 - err[j] * err[j]
        if f <= 0.0:
            continue
        c[_C_VI + j] += f * g[_G_VI + j] * err[j] * dt_s
        lim = grav if j == 2 else grav * math.tan(g[G_TILT_MAX])
        c[_C_VI + j] = min(lim, max(-lim, c[_C_VI + j]))


@njit(cache=True)
def _attitude_from_thrust(x: np.ndarray, s: np.ndarray, bz0: float, bz1: float, bz2: float,
                          qd: np.ndarray) -> None:
    """Attitude setpoint from the thrust direction (body z) and the yaw demand."""
    ys = s[SP_YAW]
    yaw = ys if _finite(ys) else x[YAW]
    yc0, yc1 = -math.sin(yaw), math.cos(yaw)
    xb0 = yc1 * bz2
    xb1 = -yc0 * bz2
    xb2 = yc0 * bz1 - yc1 * bz0
    nx = math.sqrt(xb0 * xb0 + xb1 * xb1 + xb2 * xb2)
    xb0, xb1, xb2 = xb0 / nx, xb1 / nx, xb2 / nx
    yb0 = bz1 * xb2 - bz2 * xb1
    yb1 = bz2 * xb0 - bz0 * xb2
    yb2 = bz0 * xb1 - bz1 * xb0
    qd[0], qd[1], qd[2], qd[3] = dcm_to_quat(xb0, yb0, bz0, xb1, yb1, bz1, xb2, yb2, bz2)


@njit(cache=True)
def _trajectory(x: np.ndarray, s: np.ndarray, g: np.ndarray, c: np.ndarray, o: np.ndarray,
                m: float, grav: float, t_max: float, valid: bool, dt_s: float,
                qd: np.ndarray, work: np.ndarray) -> float:
    """Position/velocity/acceleration setpoint -> attitude setpoint (into qd) and the
    collective thrust (returned, N); work: three scratch rows of 3."""
    vsp, acc, err = work[0], work[1], work[2]
    _velocity_demand(x, s, g, vsp)
    err[:] = 0.0
    _acceleration_demand(x, s, g, c, o, vsp, valid, dt_s, acc, err)
    # --- acceleration -> thrust direction (tilt-limited) and collective thrust
    bz0, bz1, bz2 = -acc[0], -acc[1], grav
    nrm = math.sqrt(bz0 * bz0 + bz1 * bz1 + bz2 * bz2)
    bz0, bz1, bz2 = bz0 / nrm, bz1 / nrm, bz2 / nrm
    tilt_limited = False
    tilt = math.acos(min(1.0, bz2))
    if tilt > g[G_TILT_MAX]:
        hn = math.sqrt(bz0 * bz0 + bz1 * bz1)
        st = math.sin(g[G_TILT_MAX])
        bz0, bz1, bz2 = bz0 / hn * st, bz1 / hn * st, math.cos(g[G_TILT_MAX])
        tilt_limited = True
    thrust = m * (grav - acc[2]) / bz2
    thr_lo = g[G_THR_MIN] * t_max
    thr_hi = g[G_THR_MAX] * t_max
    sat_hi = thrust >= thr_hi
    sat_lo = thrust <= thr_lo
    thrust = min(thr_hi, max(thr_lo, thrust))
    _velocity_integrators(g, c, vsp, err, tilt_limited, sat_hi, sat_lo, grav, dt_s)
    for j in range(3):
        o[_O_ACC + j] = acc[j]
    _attitude_from_thrust(x, s, bz0, bz1, bz2, qd)
    return thrust


@njit(cache=True)
def _rate_control(x: np.ndarray, g: np.ndarray, c: np.ndarray, p: np.ndarray,
                  rates_sp: np.ndarray, valid: bool, dt_s: float, mix_m: np.ndarray, nr: int,
                  thrust: float, speed_min: float, speed_max: float, rotor_out: np.ndarray,
                  o: np.ndarray, work: np.ndarray, mix_work: np.ndarray) -> None:
    """Rate PID (D on the measured rate) -> torque demand -> mixer -> rotor speeds; work:
    two scratch rows of 3, mix_work the mixer's."""
    ang, rerr = work[3], work[4]
    for j in range(3):
        w = x[WX + j]
        rerr[j] = rates_sp[j] - w
        a = g[_G_RP + j] * rerr[j] + c[_C_RI + j]
        if valid:
            a -= g[_G_RD + j] * (w - c[_C_PR + j]) / dt_s
        ang[j] = a
    tx = ang[0] * p[P_IXX]
    ty = ang[1] * p[P_IYY]
    tz = ang[2] * p[P_IZZ]
    sat_rp, sat_yaw = mix_into(mix_m, nr, thrust, tx, ty, tz, speed_min, speed_max, rotor_out,
                               mix_work)
    for j in range(3):
        if (j < 2 and sat_rp) or (j == 2 and sat_yaw):
            continue  # anti-windup: do not integrate into saturation
        # PX4's i-factor: integrate less for large errors (from 400 deg/s on)
        f = 1.0 - (rerr[j] / 6.98) ** 2
        if f > 0.0:
            c[_C_RI + j] += f * g[_G_RI + j] * rerr[j] * dt_s
            lim = g[_G_RL + j]
            c[_C_RI + j] = min(lim, max(-lim, c[_C_RI + j]))
    for j in range(3):
        c[_C_PR + j] = x[WX + j]
        c[_C_PV + j] = x[VEL_N + j]
    c[C_PREV_VALID] = 1.0
    o[O_THRUST_N] = thrust
    o[_O_TQ] = tx
    o[_O_TQ + 1] = ty
    o[_O_TQ + 2] = tz
    o[O_SAT_RP] = 1.0 if sat_rp else 0.0
    o[O_SAT_YAW] = 1.0 if sat_yaw else 0.0


@njit(cache=True)
def update(est: np.ndarray, sp: np.ndarray, gains: np.ndarray, params: np.ndarray,
           mix_m: np.ndarray, n_rotors: np.ndarray, speed_min: np.ndarray,
           speed_max: np.ndarray, thrust_max: np.ndarray, mem: np.ndarray, dt_s: float,
           rotor_out: np.ndarray, out: np.ndarray) -> None:
    """One control tick for every vehicle: rotor speeds into rotor_out, targets into out."""
    rates_sp = np.empty(3)
    q = np.empty(4)
    qd = np.empty(4)
    work = np.empty((5, 3))   # scratch of the cascade, reused by every vehicle
    mix_work = np.empty((MIX_WORK_ROWS, mix_m.shape[1]))
    for i in range(est.shape[0]):
        x = est[i]
        s = sp[i]
        g = gains[i]
        c = mem[i]
        o = out[i]
        nr = n_rotors[i]
        kind = int(s[SP_KIND])
        for j in range(O_DIM):
            o[j] = math.nan
        o[O_SAT_RP] = 0.0
        o[O_SAT_YAW] = 0.0
        if kind == K_OFF or kind == K_IDLE or kind == K_ROTORS:
            _direct_rotors(kind, s, c, nr, speed_min[i], speed_max[i], rotor_out[i])
            continue
        t_max = thrust_max[i]
        q[0], q[1], q[2], q[3] = x[Q_W], x[Q_X], x[Q_Y], x[Q_Z]
        valid = c[C_PREV_VALID] > 0.5
        thrust = 0.0
        yawrate_ff = 0.0
        if kind == K_TRAJ:
            thrust = _trajectory(x, s, g, c, o, params[i, P_MASS], params[i, P_GRAVITY], t_max,
                                 valid, dt_s, qd, work)
            yr = s[SP_YAWRATE]
            yawrate_ff = yr if _finite(yr) else 0.0
        elif kind == K_ATT:
            for j in range(4):
                qd[j] = s[_SP_Q + j]
            thrust = min(1.0, max(0.0, s[SP_THRUST])) * t_max
            yr = s[SP_YAWRATE]
            yawrate_ff = yr if _finite(yr) else 0.0
        if kind == K_TRAJ or kind == K_ATT:
            attitude_rates(q, qd, g[_G_AP:_G_AP + 3], yawrate_ff, rates_sp)
            for j in range(4):
                o[_O_Q + j] = qd[j]
        else:  # K_RATES
            for j in range(3):
                v = s[_SP_RATES + j]
                rates_sp[j] = v if _finite(v) else 0.0
            thrust = min(1.0, max(0.0, s[SP_THRUST])) * t_max
        for j in range(3):
            rates_sp[j] = min(g[_G_RM + j], max(-g[_G_RM + j], rates_sp[j]))
            o[_O_RATES + j] = rates_sp[j]
        _rate_control(x, g, c, params[i], rates_sp, valid, dt_s, mix_m[i], nr, thrust,
                      speed_min[i], speed_max[i], rotor_out[i], o, work, mix_work)
