"""An independent transcription of the reference model (docs/model.md), in plain numpy and Python.

Nothing here imports ``sitl``: the tests compare the simulator against these formulas, written
term by term as the model states them, per layout, never through sitl's allocation matrix.

Frames: NED world, FRD body, thrust along body -z.  The state-space form's + layout is used in
FRD: tau_x = l(u2 - u4), tau_y = l(u1 - u3), tau_z = sigma(-u1 + u2 - u3 + u4),
u_i = cT Omega_i^2, sigma = cM / cT.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
VEHICLES = CONFIGS / "vehicles"
SEED_HOVER = CONFIGS / "scenarios" / "seed_hover.toml"

# --- the reference vehicle's constants (docs/model.md, "Constants") -----------------------------
CT = 1.105e-5                 # N / (rad/s)^2
CM = 2 * 1.779e-7             # N m / (rad/s)^2
D = 0.225                     # m
MASS = 1.4                    # kg
GRAVITY = 9.8                 # m/s^2
INERTIA = np.array([0.0211, 0.0219, 0.0366])   # Ixx, Iyy, Izz
JRP = 0.0001287               # kg m^2
HOVER_SPEED = math.sqrt(MASS * GRAVITY / (4 * CT))
SQ = math.sqrt(2.0) / 2.0


# --- rotor wrenches: the model's per-layout formulas, term by term ------------------------------
def wrench_x(o: np.ndarray) -> tuple[float, float, float, float]:
    """X layout: (f, tau_x, tau_y, tau_z)."""
    o1, o2, o3, o4 = (float(v) ** 2 for v in o)
    f = CT * (o1 + o2 + o3 + o4)
    tx = D * CT * (SQ * o1 - SQ * o2 - SQ * o3 + SQ * o4)
    ty = D * CT * (SQ * o1 + SQ * o2 - SQ * o3 - SQ * o4)
    tz = CM * (o1 - o2 + o3 - o4)
    return f, tx, ty, tz


def wrench_plus(o: np.ndarray) -> tuple[float, float, float, float]:
    """+ layout: (f, tau_x, tau_y, tau_z)."""
    o1, o2, o3, o4 = (float(v) ** 2 for v in o)
    f = CT * (o1 + o2 + o3 + o4)
    tx = D * CT * (-o2 + o4)
    ty = D * CT * (o1 - o3)
    tz = CM * (o1 - o2 + o3 - o4)
    return f, tx, ty, tz


def wrench_doc002(o: np.ndarray) -> tuple[float, float, float, float]:
    """The state-space form's + layout in FRD; thrust inputs u_i = cT Omega_i^2, sigma = cM/cT."""
    u1, u2, u3, u4 = (CT * float(v) ** 2 for v in o)
    sigma = CM / CT
    f = u1 + u2 + u3 + u4
    tx = D * (u2 - u4)
    ty = D * (u1 - u3)
    tz = sigma * (-u1 + u2 - u3 + u4)
    return f, tx, ty, tz


def gyro_speed_reference(o: np.ndarray) -> float:
    """The gyroscopic speed: Omega = -Omega1 + Omega2 - Omega3 + Omega4."""
    return -float(o[0]) + float(o[1]) - float(o[2]) + float(o[3])


# vehicle file stem -> (wrench formula, J_RP of that model).  The state-space form has no
# gyroscopic term.
LAYOUTS = {
    "seed_x": (wrench_x, JRP),
    "seed_plus": (wrench_plus, JRP),
    "seed_plus_doc002": (wrench_doc002, 0.0),
}


# --- rotations ---------------------------------------------------------------------------------
def rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Z(psi) Y(theta) X(phi), FRD to NED, as the product of the three matrices."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    z = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
    y = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
    x = np.array([[1.0, 0.0, 0.0], [0.0, cf, -sf], [0.0, sf, cf]])
    return z @ y @ x


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product, scalar first."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """q of Z(yaw) Y(pitch) X(roll): the product of the three axis rotations."""
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qy = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])
    return quat_mul(quat_mul(qz, qy), qx)


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> world) of a quaternion (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


def rot_to_euler(r: np.ndarray) -> np.ndarray:
    """Z-Y-X angles (roll, pitch, yaw) read off the matrix entries."""
    return np.array([
        math.atan2(r[2, 1], r[2, 2]),
        -math.asin(max(-1.0, min(1.0, r[2, 0]))),
        math.atan2(r[1, 0], r[0, 0]),
    ])


def euler_rate_matrix(roll: float, pitch: float) -> np.ndarray:
    """M^-1: Euler-angle rates from body rates."""
    sf, cf = math.sin(roll), math.cos(roll)
    tt, ct = math.tan(pitch), math.cos(pitch)
    return np.array([[1.0, tt * sf, tt * cf], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def wrap(a):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# --- the ODE, two attitude forms ------------------------------------------------------------------
class Inputs:
    """Constant inputs of one run: rotor wrench, gyroscopic speed, r and n (FRD)."""

    def __init__(self, layout: str, speeds, r=(0.0, 0.0, 0.0), n=(0.0, 0.0, 0.0),
                 mass: float = MASS, gravity: float = GRAVITY, inertia=INERTIA) -> None:
        wrench, jrp = LAYOUTS[layout]
        speeds = np.asarray(speeds, dtype=float)
        self.f, tx, ty, tz = wrench(speeds)
        self.tau = np.array([tx, ty, tz])
        self.om = gyro_speed_reference(speeds)
        self.jrp = jrp
        self.r = np.asarray(r, dtype=float)
        self.n = np.asarray(n, dtype=float)
        self.m = mass
        self.g = gravity
        self.inertia = np.asarray(inertia, dtype=float)

    def accel(self, rot: np.ndarray) -> np.ndarray:
        """vel' = g e3 + R (-f e3 + r) / m."""
        return np.array([0.0, 0.0, self.g]) + rot @ (np.array([0.0, 0.0, -self.f]) + self.r) / self.m

    def alpha(self, w: np.ndarray) -> np.ndarray:
        """w' = I^-1 (tau + G + n - w x I w), G = (-J_RP w_y Om, J_RP w_x Om, 0)."""
        gyro = np.array([-self.jrp * w[1] * self.om, self.jrp * w[0] * self.om, 0.0])
        return (self.tau + gyro + self.n - np.cross(w, self.inertia * w)) / self.inertia


def quat_rhs(inp: Inputs):
    """y = [pos(3), vel(3), q(4), w(3)];  q' = q (x) (0, w) / 2."""

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        q = y[6:10]
        w = y[10:13]
        dq = 0.5 * quat_mul(q, np.array([0.0, w[0], w[1], w[2]]))
        return np.concatenate((y[3:6], inp.accel(quat_to_rot(q)), dq, inp.alpha(w)))

    return rhs


def euler_rhs(inp: Inputs):
    """y = [pos(3), vel(3), euler(3), w(3)];  euler' = M^-1 w."""

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        e = y[6:9]
        w = y[9:12]
        return np.concatenate((y[3:6], inp.accel(rot_zyx(*e)), euler_rate_matrix(e[0], e[1]) @ w,
                               inp.alpha(w)))

    return rhs


def solve_quat(inp: Inputs, pos, vel, euler, w, t_end: float, rtol: float = 1e-12,
               atol: float = 1e-12) -> np.ndarray:
    """High-accuracy solution (SciPy DOP853) of the quaternion form at t_end:
    [pos, vel, q, w, euler] (16 values, euler read off the quaternion's matrix)."""
    from scipy.integrate import solve_ivp

    y0 = np.concatenate((pos, vel, quat_from_euler(*euler), w)).astype(float)
    sol = solve_ivp(quat_rhs(inp), (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=atol)
    assert sol.success, sol.message
    y = sol.y[:, -1]
    q = y[6:10] / np.linalg.norm(y[6:10])
    return np.concatenate((y[0:6], q, y[10:13], rot_to_euler(quat_to_rot(q))))


def solve_euler(inp: Inputs, pos, vel, euler, w, t_eval, rtol: float = 1e-12,
                atol: float = 1e-12) -> np.ndarray:
    """High-accuracy solution (SciPy DOP853) of the Euler-angle form at t_eval: (len, 12)."""
    from scipy.integrate import solve_ivp

    y0 = np.concatenate((pos, vel, euler, w)).astype(float)
    t_eval = np.asarray(t_eval, dtype=float)
    sol = solve_ivp(euler_rhs(inp), (0.0, float(t_eval[-1])), y0, method="DOP853",
                    t_eval=t_eval, rtol=rtol, atol=atol)
    assert sol.success, sol.message
    return sol.y.T


# --- the semi-implicit difference equations, literally ------------------------------------------
def document_transcription(inp: Inputs, pos, vel, euler, w, dt: float, n_steps: int) -> np.ndarray:
    """Step the model's difference equations; returns (n_steps + 1, 12) rows of
    [x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz].

    Velocities and body rates from step n; positions from the new velocities; angles from the
    new rates and the old angles.  The external r and n enter as R r / m and n / I.
    """
    x, y, z = (float(v) for v in pos)
    vx, vy, vz = (float(v) for v in vel)
    phi, theta, psi = (float(v) for v in euler)
    wx, wy, wz = (float(v) for v in w)
    f, m, g = inp.f, inp.m, inp.g
    tx, ty, tz = (float(v) for v in inp.tau)
    r1, r2, r3 = (float(v) for v in inp.r)
    n1, n2, n3 = (float(v) for v in inp.n)
    ixx, iyy, izz = (float(v) for v in inp.inertia)
    jrp, om = inp.jrp, inp.om
    rows = [[x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz]]
    for _ in range(n_steps):
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        # R r of the external force (zero without one)
        ex = ct * cp * r1 + (cp * st * sf - sp * cf) * r2 + (cp * st * cf + sp * sf) * r3
        ey = ct * sp * r1 + (sp * st * sf + cp * cf) * r2 + (sp * st * cf - cp * sf) * r3
        ez = -st * r1 + sf * ct * r2 + cf * ct * r3
        vx1 = vx - dt * f / m * (cp * st * cf + sp * sf) + dt * ex / m
        vy1 = vy - dt * f / m * (sp * st * cf - cp * sf) + dt * ey / m
        vz1 = vz + dt * g - dt * f / m * cf * ct + dt * ez / m
        wx1 = wx + dt / ixx * (tx + wy * wz * (iyy - izz) - jrp * wy * om + n1)
        wy1 = wy + dt / iyy * (ty + wz * wx * (izz - ixx) + jrp * wx * om + n2)
        wz1 = wz + dt / izz * (tz + wx * wy * (ixx - iyy) + n3)
        x = x + dt * vx1
        y = y + dt * vy1
        z = z + dt * vz1
        phi1 = phi + dt * (wx1 + wy1 * math.tan(theta) * sf + wz1 * math.tan(theta) * cf)
        theta1 = theta + dt * (wy1 * cf - wz1 * sf)
        psi1 = psi + dt * (wy1 * sf / ct + wz1 * cf / ct)
        vx, vy, vz, wx, wy, wz = vx1, vy1, vz1, wx1, wy1, wz1
        phi, theta, psi = phi1, theta1, psi1
        rows.append([x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz])
    return np.array(rows)
