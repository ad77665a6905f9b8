"""Physics invariants: free fall, torque-free rotation, convergence orders, attitude forms."""

from __future__ import annotations

import numpy as np
import pytest

from reference_model import (
    GRAVITY, HOVER_SPEED, INERTIA, Inputs, quat_to_rot, solve_euler, solve_quat, wrap,
)
from sitl.physics.bodies import Integrator, RigidBodies
from sitl.physics.state import EULER, OMEGA, P_GRAVITY, POS, QUAT, VEL
from sitl_helpers import bodies, model, row12


# --- free fall ---------------------------------------------------------------------------------
@pytest.mark.parametrize("integrator", ["rk4", "document"])
def test_free_fall(integrator):
    """No thrust: z = z0 + g t^2 / 2 (rk4, exact for a parabola).  The semi-implicit scheme moves
    the position with the new velocity v_n = n g dt, so z_n = z0 + g dt^2 n (n + 1) / 2
    = z0 + g t^2 / 2 + g t dt / 2: exactly that O(dt) error, nothing else."""
    dt, n, z0 = 1e-3, 2000, -100.0
    b = bodies("seed_x", integrator, (0.0,) * 4, pos=(1.0, 2.0, z0), euler=(0.3, -0.2, 1.0))
    z = np.empty(n)
    vz = np.empty(n)
    for k in range(n):
        b.step(dt, 1)
        z[k], vz[k] = b.state[0][POS][2], b.state[0][VEL][2]
    t = dt * np.arange(1, n + 1)
    expected = z0 + 0.5 * GRAVITY * t ** 2
    if integrator == "document":
        expected += 0.5 * GRAVITY * t * dt
    np.testing.assert_allclose(z, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(vz, GRAVITY * t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(b.state[0][POS][:2], [1.0, 2.0])
    np.testing.assert_array_equal(b.state[0][VEL][:2], [0.0, 0.0])
    np.testing.assert_allclose(b.state[0][EULER], [0.3, -0.2, 1.0], atol=1e-15)


# --- torque-free rotation ----------------------------------------------------------------------
def _torque_free(w0, euler0, integrator=Integrator.RK4) -> RigidBodies:
    """A vehicle with g = 0 (set in its parameter row; configs require g > 0), rotors stopped."""
    b = RigidBodies([model("seed_x")], integrator)
    b.params[0, P_GRAVITY] = 0.0
    b.set_state(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), euler0, w0)
    return b


@pytest.mark.parametrize("w0", [(1.0, 0.5, -0.8), (0.05, 3.0, 0.4)])
def test_torque_free_rotation_conserves_momentum_and_energy(w0):
    b = _torque_free(w0, (0.3, -0.4, 1.0))

    def invariants(x):
        w = x[OMEGA]
        return quat_to_rot(x[QUAT]) @ (INERTIA * w), 0.5 * w @ (INERTIA * w)

    l0, e0 = invariants(b.state[0])
    dl = de = 0.0
    for _ in range(10000):                       # 10 s at dt = 1e-3
        b.step(1e-3, 1)
        lw, e = invariants(b.state[0])
        dl = max(dl, float(np.linalg.norm(lw - l0)))
        de = max(de, abs(e - e0))
    assert dl / np.linalg.norm(l0) < 1e-9
    assert de / e0 < 1e-9
    x = b.state[0]
    assert np.array_equal(x[POS], [0.0, 0.0, 0.0]) and np.array_equal(x[VEL], [0.0, 0.0, 0.0])
    # it did tumble: the body rates moved (Euler's equation at work, not a frozen state)
    assert np.linalg.norm(x[OMEGA] - np.asarray(w0)) > 0.1


# --- convergence orders ------------------------------------------------------------------------
DYNAMIC = ("seed_x", [580.0, 540.0, 565.0, 550.0], (0.1, -0.2, 0.3), (0.5, -0.3, 0.2),
           (0.2, -0.1, 0.5), (1.2, -0.7, 0.9))


def _error(integrator: str, dt: float, ref12: np.ndarray, t_end: float = 1.0) -> float:
    stem, speeds, pos, vel, euler, w = DYNAMIC
    b = bodies(stem, integrator, speeds, pos, vel, euler, w)
    b.step(dt, int(round(t_end / dt)))
    d = row12(b.state[0]) - ref12
    d[6:9] = wrap(d[6:9])
    return float(np.abs(d).max())


@pytest.fixture(scope="module")
def dynamic_reference() -> np.ndarray:
    stem, speeds, pos, vel, euler, w = DYNAMIC
    ref = solve_quat(Inputs(stem, speeds), pos, vel, euler, w, 1.0, rtol=1e-13, atol=1e-13)
    return np.concatenate((ref[0:6], ref[13:16], ref[10:13]))


def test_halving_dt_shrinks_rk4_error_16x(dynamic_reference):
    e1 = _error("rk4", 0.02, dynamic_reference)
    e2 = _error("rk4", 0.01, dynamic_reference)
    assert e2 > 1e-10                            # well above rounding: the ratio means something
    assert 12.0 <= e1 / e2 <= 20.0, (e1, e2)


def test_halving_dt_shrinks_document_error_2x(dynamic_reference):
    e1 = _error("document", 0.002, dynamic_reference)
    e2 = _error("document", 0.001, dynamic_reference)
    assert 1.7 <= e1 / e2 <= 2.3, (e1, e2)


# --- quaternion form and Euler form ------------------------------------------------------------
def test_quaternion_and_euler_forms_agree_through_a_60_degree_roll():
    """rk4 integrates a quaternion; the reference integrates the model's Euler-angle ODE
    (angle rates = M^-1 w); both compared every 10 ms while the roll goes past 60 deg.
    The semi-implicit scheme (Euler angles) at a small dt follows the same solution."""
    stem = "seed_x"
    speeds = [HOVER_SPEED + 3.0, HOVER_SPEED - 3.0, HOVER_SPEED - 3.0, HOVER_SPEED + 3.0]
    pos, vel, euler, w = (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.05, 0.3), (1.5, 0.2, -0.3)
    ts = np.linspace(0.0, 1.0, 101)
    ref = solve_euler(Inputs(stem, speeds), pos, vel, euler, w, ts)
    assert ref[:, 6].max() > np.radians(60.0)            # the roll does pass 60 deg
    assert np.abs(ref[:, 7]).max() < 0.5                 # far from the pitch singularity
    for integrator, dt, tol_att, tol_all in (("rk4", 1e-3, 1e-9, 1e-9),
                                             ("document", 1e-4, 2e-4, 1e-3)):
        b = bodies(stem, integrator, speeds, pos, vel, euler, w)
        got = [row12(b.state[0])]
        for _ in range(100):
            b.step(dt, int(round(0.01 / dt)))
            got.append(row12(b.state[0]))
        d = np.array(got) - ref
        d[:, 6:9] = wrap(d[:, 6:9])
        assert np.abs(d[:, 6:12]).max() < tol_att, integrator
        assert np.abs(d).max() < tol_all, integrator


# --- one implementation for 1 and N vehicles ---------------------------------------------------
@pytest.mark.parametrize("integrator", ["rk4", "document"])
def test_parallel_blocks_give_the_serial_result_bit_for_bit(integrator):
    """Large fleets run the same per-vehicle code in blocks on numba's threads."""
    from sitl.physics.kernels import step, step_parallel

    n = 301
    runs = []
    for kernel in ("serial", "parallel"):
        b = RigidBodies([model("seed_x")] * n, Integrator(integrator))
        r = np.random.default_rng(5)
        for i in range(n):
            b.set_state(i, r.normal(size=3), r.normal(size=3), r.normal(size=3) * 0.3,
                        r.normal(size=3))
        b.rotor_speed_radps[:] = r.uniform(300, 700, size=b.rotor_speed_radps.shape)
        b.ground_d_m[:] = np.where(np.arange(n) % 2 == 0, 0.5, np.nan)
        args = (b.state, b.params, b.alloc, b.gyro, b.rotor_speed_radps, b.ext_force_frd_n,
                b.ext_moment_frd_nm, 1e-3, 50, b.integrator.code, b.ground_d_m, b.contact)
        if kernel == "serial":
            step(*args)
        else:
            step_parallel(*args, 7)
        runs.append((b.state.copy(), b.contact.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
