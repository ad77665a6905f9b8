"""Rotor layouts: each preset reproduces the model's formulas (docs/model.md); the allocation
round-trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reference_model import CM, CT, D, LAYOUTS, gyro_speed_reference
from sitl.physics.kernels import rotor_wrench
from sitl.physics.layout import (
    CCW, CW, LayoutPreset, Rotor, allocation_matrix, gyro_coefficients, mixing_matrix,
    preset_rotors,
)
from sitl_helpers import model

STEMS = list(LAYOUTS)
speeds4 = st.lists(st.floats(0.0, 1200.0, allow_nan=False), min_size=4, max_size=4)


def _check_wrench(stem: str, speeds: list[float]) -> None:
    m = model(stem)
    o = np.asarray(speeds)
    expected = np.array(LAYOUTS[stem][0](o))
    s2 = float(np.sum(o ** 2))
    # relative to the size of each term (a torque may cancel to zero)
    scale = np.array([CT * s2, D * CT * s2, D * CT * s2, CM * s2]) + 1e-300
    by_matrix = m.alloc @ o ** 2
    by_kernel = np.array(rotor_wrench(m.alloc, m.gyro, o)[:4])
    assert np.all(np.abs(by_matrix - expected) <= 1e-12 * scale), (by_matrix, expected)
    assert np.all(np.abs(by_kernel - expected) <= 1e-12 * scale), (by_kernel, expected)


@pytest.mark.parametrize("stem", STEMS)
@settings(max_examples=200, deadline=None, database=None)
@given(speeds=speeds4)
def test_layout_torques_match_the_models_formulas(stem, speeds):
    _check_wrench(stem, speeds)


@pytest.mark.parametrize("stem", ["seed_x", "seed_plus"])
@settings(max_examples=100, deadline=None, database=None)
@given(speeds=speeds4)
def test_gyroscopic_speed_is_the_models(stem, speeds):
    m = model(stem)
    o = np.asarray(speeds)
    om = rotor_wrench(m.alloc, m.gyro, o)[4]
    assert abs(om - gyro_speed_reference(o)) <= 1e-12 * (1.0 + np.abs(o).sum())


@pytest.mark.parametrize("stem,rotor,signs", [
    # one rotor faster than the rest: the sign of (tau_x, tau_y, tau_z) it adds (FRD: +tau_x
    # rolls right, +tau_y pitches nose up, +tau_z yaws right / clockwise seen from above)
    ("seed_x", 0, (+1, +1, +1)),       # 1 front-left, CCW
    ("seed_x", 1, (-1, +1, -1)),       # 2 front-right, CW
    ("seed_x", 2, (-1, -1, +1)),       # 3 rear-right, CCW
    ("seed_x", 3, (+1, -1, -1)),       # 4 rear-left, CW
    ("seed_plus", 0, (0, +1, +1)),     # 1 front
    ("seed_plus", 1, (-1, 0, -1)),     # 2 right
    ("seed_plus", 2, (0, -1, +1)),     # 3 rear
    ("seed_plus", 3, (+1, 0, -1)),     # 4 left
    ("seed_plus_doc002", 0, (0, +1, -1)),    # 1 front, CW
    ("seed_plus_doc002", 1, (+1, 0, +1)),    # 2 left, CCW
    ("seed_plus_doc002", 2, (0, -1, -1)),    # 3 rear, CW
    ("seed_plus_doc002", 3, (-1, 0, +1)),    # 4 right, CCW
])
def test_single_rotor_torque_signs(stem, rotor, signs):
    m = model(stem)
    o = np.full(4, 500.0)
    o[rotor] = 600.0
    tau = m.alloc[1:] @ o ** 2
    tol = 1e-12 * CT * np.sum(o ** 2)
    for value, sign in zip(tau, signs):
        assert (abs(value) <= tol) if sign == 0 else (np.sign(value) == sign and abs(value) > tol)


# the preset each document's formulas describe (reference_model, written from the documents)
DOC_OF_PRESET = {LayoutPreset.X: "seed_x", LayoutPreset.PLUS: "seed_plus",
                 LayoutPreset.PLUS_DOC002: "seed_plus_doc002"}


def _doc_allocation(stem: str) -> np.ndarray:
    """The documents' allocation, column by column: the wrench of one rotor at 1 rad/s."""
    return np.column_stack([LAYOUTS[stem][0](np.eye(4)[k]) for k in range(4)])


@pytest.mark.parametrize("preset", list(LayoutPreset))
def test_allocation_round_trips(preset):
    """The preset's allocation is the document's, and its mix inverts the document's physics:
    wrench (document) -> squared speeds (mix) -> the same wrench, and back."""
    a = allocation_matrix(preset_rotors(preset, D), CT, CM)
    doc = _doc_allocation(DOC_OF_PRESET[preset])
    np.testing.assert_allclose(a, doc, rtol=1e-12, atol=1e-20)
    b = mixing_matrix(a)
    np.testing.assert_allclose(doc @ b, np.eye(4), rtol=0, atol=1e-12)
    # square and invertible: the mix is the exact inverse, on both sides
    np.testing.assert_allclose(b @ doc, np.eye(4), rtol=0, atol=1e-12)


@pytest.mark.parametrize("stem", STEMS)
@settings(max_examples=100, deadline=None, database=None)
@given(speeds=speeds4)
def test_mixer_recovers_rotor_speeds_from_their_wrench(stem, speeds):
    """The vehicle's mix turns the wrench that the document says those speeds make back into
    the speeds."""
    m = model(stem)
    o = np.asarray(speeds)
    s2 = o ** 2
    wrench = np.array(LAYOUTS[stem][0](o))
    np.testing.assert_allclose(m.mix @ wrench, s2, rtol=0, atol=1e-9 * (1.0 + s2.max()))


def test_hexacopter_allocation_round_trips():
    """A custom layout with more rotors than wrench axes: each rotor's column is its geometry
    (thrust cT, roll -y cT, pitch x cT, yaw spin cM), and the pseudo-inverse mix reproduces any
    wrench, sharing a pure thrust equally and a pure yaw between the two spin groups."""
    angles = np.radians(np.arange(6) * 60.0 + 30.0)
    spins = [CCW if k % 2 == 0 else CW for k in range(6)]
    rotors = tuple(Rotor(0.3 * np.cos(a), 0.3 * np.sin(a), s) for a, s in zip(angles, spins))
    a = allocation_matrix(rotors, CT, CM)
    by_hand = np.array([[CT] * 6,
                        [-0.3 * np.sin(x) * CT for x in angles],
                        [0.3 * np.cos(x) * CT for x in angles],
                        [s * CM for s in spins]])
    np.testing.assert_allclose(a, by_hand, rtol=1e-12, atol=1e-20)
    b = mixing_matrix(a)
    np.testing.assert_allclose(by_hand @ b, np.eye(4), rtol=0, atol=1e-12)
    rng = np.random.default_rng(1)
    for wrench in rng.uniform(-1.0, 1.0, (20, 4)) * [20.0, 1.0, 1.0, 0.1]:
        np.testing.assert_allclose(by_hand @ (b @ wrench), wrench, rtol=1e-9, atol=1e-12)
    hover = b @ np.array([14.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(hover, 14.0 / (6 * CT), rtol=1e-12)
    yaw = b @ np.array([0.0, 0.0, 0.0, 0.1])
    np.testing.assert_allclose(yaw, [0.1 / (6 * CM) * s for s in spins], rtol=1e-12)
    np.testing.assert_array_equal(gyro_coefficients(rotors), [-1, 1, -1, 1, -1, 1])


def test_an_unknown_preset_is_refused_by_name():
    with pytest.raises(ValueError, match="^unknown layout preset 'hexa-y'$"):
        preset_rotors("hexa-y", D)   # type: ignore[arg-type]  (a value no enum member has)
