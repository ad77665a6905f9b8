"""The simulator against independent solutions of the same equations.

- rk4 against SciPy's DOP853 (rtol = atol = 1e-12) of a quaternion ODE written here from the
  model (reference_model.py), to 1e-6 on every state after 1 s;
- document against a literal transcription of the model's semi-implicit difference equations,
  to 1e-9 on every state at every step.

The wrench comes from the model's per-layout formulas, never from sitl's allocation.
"""

from __future__ import annotations

import numpy as np
import pytest

from reference_model import (
    CM, CT, D, GRAVITY, INERTIA, JRP, MASS, Inputs, document_transcription, quat_from_euler,
    solve_quat, wrap,
)
from sitl.physics.state import QUAT
from sitl_helpers import bodies, model, row12, row16

# (vehicle, rotor speeds, position, velocity, euler, body rates, r, n): unequal speeds, rates on
# all axes, the X and + layouts, and the state-space form's + layout with an external force
# and moment.
CASES = {
    "x": ("seed_x", [580.0, 540.0, 565.0, 550.0], (0.1, -0.2, 0.3), (0.5, -0.3, 0.2),
          (0.2, -0.1, 0.5), (1.2, -0.7, 0.9), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    "plus": ("seed_plus", [530.0, 575.0, 545.0, 560.0], (0.0, 0.0, -2.0), (-0.4, 0.6, -0.1),
             (-0.3, 0.25, -1.0), (-0.9, 1.1, -0.6), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    "plus_statespace_r_n": ("seed_plus_doc002", [570.0, 548.0, 556.0, 561.0], (1.0, 2.0, -3.0),
                   (0.2, 0.1, -0.3), (0.15, 0.2, 2.0), (0.7, 0.8, -1.3), (0.4, -0.3, 0.8),
                   (0.02, -0.015, 0.01)),
    "x_fast_spin": ("seed_x", [600.0, 500.0, 610.0, 520.0], (0.0, 0.0, -10.0), (2.0, 1.0, -1.0),
                    (-0.4, 0.3, -2.5), (3.0, -2.5, 4.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
}


@pytest.mark.parametrize("stem", ["seed_x", "seed_plus", "seed_plus_doc002"])
def test_vehicle_files_carry_the_models_constants(stem):
    m = model(stem)
    assert m.mass_kg == MASS and m.gravity_mps2 == GRAVITY
    assert m.inertia_kgm2 == tuple(INERTIA)
    assert m.ct == CT and abs(m.cm - CM) < 1e-22
    assert m.jrp_kgm2 == (0.0 if stem == "seed_plus_doc002" else JRP)
    assert all(abs(np.hypot(r.x_frd_m, r.y_frd_m) - D) < 1e-15 for r in m.rotors)


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_rk4_matches_dop853_of_the_quaternion_ode(case):
    stem, speeds, pos, vel, euler, w, r, n = CASES[case]
    ref = solve_quat(Inputs(stem, speeds, r, n), pos, vel, euler, w, 1.0)
    b = bodies(stem, "rk4", speeds, pos, vel, euler, w, r, n)
    np.testing.assert_allclose(b.state[0][QUAT], quat_from_euler(*euler), rtol=0, atol=1e-15)
    b.step(1e-3, 1000)
    got = row16(b.state[0])
    diff = got - ref
    diff[13:] = wrap(diff[13:])          # Euler angles: yaw is unwrapped in the simulator
    assert np.abs(diff).max() < 1e-6, diff
    # the case is not trivial: it went somewhere, turned and changed its rates
    assert np.linalg.norm(ref[10:13] - np.asarray(w)) > 0.1
    assert np.linalg.norm(wrap(ref[13:] - np.asarray(euler))) > 0.3


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_document_matches_a_transcription_of_the_difference_equations(case):
    stem, speeds, pos, vel, euler, w, r, n = CASES[case]
    dt, steps = 1e-3, 1000 if case != "x_fast_spin" else 300
    ref = document_transcription(Inputs(stem, speeds, r, n), pos, vel, euler, w, dt, steps)
    b = bodies(stem, "document", speeds, pos, vel, euler, w, r, n)
    got = [row12(b.state[0])]
    for _ in range(steps):
        b.step(dt, 1)
        got.append(row12(b.state[0]))
    got = np.array(got)
    assert np.abs(got - ref).max() < 1e-9
    # the quaternion the scheme carries along is the one of its Euler angles
    np.testing.assert_allclose(b.state[0][QUAT], quat_from_euler(*ref[-1, 6:9]), atol=1e-12)


def test_rk4_has_no_singularity_at_pitch_90():
    """Pitched up through +90 deg and beyond: the quaternion form follows the reference."""
    speeds = [557.0, 557.0, 557.0, 557.0]
    pos, vel, euler, w = (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 1.2, 0.0), (0.0, 2.0, 0.1)
    ref = solve_quat(Inputs("seed_x", speeds), pos, vel, euler, w, 1.0)
    # it went over the top: nose past vertical, so the Z-Y-X angles flipped roll and yaw by pi
    assert abs(ref[13]) > 3.0 and abs(ref[15]) > 3.0 and abs(ref[14]) < 0.2
    b = bodies("seed_x", "rk4", speeds, pos, vel, euler, w)
    b.step(1e-3, 1000)
    got = row16(b.state[0])
    assert np.all(np.isfinite(got))
    # position, velocity, quaternion (the sign of q is fixed by continuity) and rates
    assert np.abs(got[:13] - ref[:13]).max() < 1e-6
