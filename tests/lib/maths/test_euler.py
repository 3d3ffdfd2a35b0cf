"""tweenkit.maths.euler: the six Tait-Bryan orders both ways, lock as data, unwrapping.

tweenkit order "XYZ" (X first, fixed axes, matrix Rz Ry Rx) is scipy's
lowercase extrinsic "xyz", with angles packed in the same sequence.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from _rot import (
    ANGLE_TOL,
    MATRIX_TOL,
    PROPS,
    axis_matrix,
    max_angle,
    sp_angle,
    unit_quats,
)
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q

ORDERS = E.ORDERS
AXIS = {"X": 0, "Y": 1, "Z": 2}

#: Angles of float64 decompositions away from lock: atan2 of matrix entries
#: with ~1e-16 error, divided by cos(b) >= 1e-3 (the filter below) -> <= 1e-13.
EULER_ANGLE_TOL = 1e-9

#: Keep scipy angle comparisons this far (radians) from lock, where first and
#: last angle are ill-conditioned (and undefined at lock itself).
AWAY_FROM_LOCK = 1e-3

#: Accuracy of the margin near lock: pi/2 - |b| with b from atan2; a few ulps of pi/2.
MARGIN_TOL = 1e-12

angle_component = st.floats(-2 * np.pi, 2 * np.pi, allow_nan=False, allow_subnormal=False)
angle_triples = st.tuples(angle_component, angle_component, angle_component).map(np.array)


def near_lock_tol(margin: float) -> float:
    """Recomposition tolerance for a frame ``margin`` radians from lock.

    Two effects near lock, on either side of :data:`tweenkit.maths.euler.SINGULAR_MARGIN`:

    * inside it tweenkit *chooses* the last angle instead of measuring it, which
      is exact at lock and off by up to ~2 * margin just before it, since
      R_C(c) R_B(b) = R_B(b) R_A(+-c) + O(margin) (so < 2e-7 rad);
    * outside it the first and last angles come from atan2 of matrix entries of
      size cos(b) ~ margin, each with ~1 ulp of error: ~eps / margin rad, which
      is ~2e-9 rad just outside the band and negligible beyond 1e-5.
    """
    if margin < E.SINGULAR_MARGIN:
        return ANGLE_TOL + 2.0 * margin
    return ANGLE_TOL + 8.0 * np.finfo(float).eps / margin


def wrapped(x):
    """Difference of angles folded into [-pi, pi)."""
    return (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi


def sp_euler_quat(angles, order):
    return Rotation.from_euler(order.lower(), angles).as_quat()


# --- composition: tweenkit -> rotation ----------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_order_means_first_axis_first_about_fixed_axes(order):
    a, b, c = 0.3, -1.1, 2.4
    i, j, k = (AXIS[ch] for ch in order)
    expected = axis_matrix(k, c) @ axis_matrix(j, b) @ axis_matrix(i, a)
    np.testing.assert_allclose(Q.to_matrix(E.to_quat([a, b, c], order)), expected, atol=MATRIX_TOL)


@pytest.mark.parametrize("order", ORDERS)
@PROPS
@given(angles=angle_triples)
def test_to_quat_matches_scipy_extrinsic(order, angles):
    assert sp_angle(E.to_quat(angles, order), sp_euler_quat(angles, order)) <= ANGLE_TOL


@pytest.mark.parametrize("order", ORDERS)
@PROPS
@given(q=unit_quats)
def test_from_quat_matches_scipy_and_recomposes(order, q):
    ang = E.from_quat(q, order)
    assert ang.shape == (3,)
    assert -np.pi / 2 <= ang[1] <= np.pi / 2
    assert np.all(np.abs(ang) <= np.pi)
    margin = float(E.margin(ang))
    assert Q.angle(E.to_quat(ang, order), q) <= near_lock_tol(margin)
    assert Q.angle(E.to_quat(ang, order), -q) <= near_lock_tol(margin)  # sign-blind
    if margin > AWAY_FROM_LOCK:
        ref = Rotation.from_quat(q).as_euler(order.lower())
        assert np.max(np.abs(wrapped(ang - ref))) <= EULER_ANGLE_TOL


@pytest.mark.parametrize("order", ORDERS)
def test_from_quat_stacks(order):
    rng = np.random.default_rng(5)
    ang = rng.uniform(-1.4, 1.4, size=(2, 5, 3))
    ang[0, 0, 1] = np.pi / 2  # one locked entry inside a stack
    q = E.to_quat(ang, order)
    back = E.from_quat(q, order)
    assert back.shape == (2, 5, 3)
    assert max_angle(E.to_quat(back, order), q) <= ANGLE_TOL
    np.testing.assert_allclose(back[1], ang[1], atol=EULER_ANGLE_TOL)


def test_bad_order_and_shapes():
    assert E.check_order("zyx") == "ZYX"
    with pytest.raises(ValueError, match="XYZ, XZY, YXZ, YZX, ZXY, ZYX"):
        E.check_order("XYX")
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        E.to_quat([0.1, 0.2], "XYZ")
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        E.decompose(np.array([0.0, 0.0, 0.0, 1.0]), "XYZ")


# --- the fixed table of singular cases ------------------------------------------------------

#: (first, last) angle pairs tried at lock: zero, generic, large, both near pi.
_SPLITS = [(0.0, 0.0), (0.3, -1.1), (2.9, 2.5), (-3.1, 0.7)]
#: Distances from lock of the middle angle (radians); 0 is exactly +-90 degrees.
_OFFSETS = [0.0, 1e-12, 1e-9, -1e-9]

SINGULAR_TABLE = [(order, sign, off, a, c)
                  for order in ORDERS for sign in (1.0, -1.0) for off in _OFFSETS for a, c in _SPLITS]


@pytest.mark.parametrize("order, sign, off, a, c", SINGULAR_TABLE)
def test_singular_table(order, sign, off, a, c):
    # Built by scipy, independent of tweenkit. A negative offset is just past lock.
    q = sp_euler_quat([a, sign * (np.pi / 2 - off), c], order)
    expected_margin = abs(off)
    ang = E.from_quat(q, order)
    # Compare rotations, not angles: at lock only a +- c is defined.
    assert Q.angle(E.to_quat(ang, order), q) <= near_lock_tol(expected_margin)
    assert np.sign(ang[1]) == sign
    d = E.decompose(q[None], order)
    assert bool(d.singular[0]) is True
    assert abs(d.margin[0] - expected_margin) <= MARGIN_TOL
    assert Q.angle(E.to_quat(d.angles[0], order), q) <= near_lock_tol(expected_margin)
    assert abs(float(E.margin(ang)) - expected_margin) <= MARGIN_TOL


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("off", [1e-6, 1e-4])
def test_just_outside_the_singular_band(order, off):
    a, c = 0.4, -2.0
    q = sp_euler_quat([a, np.pi / 2 - off, c], order)
    d = E.decompose(q[None], order)
    assert not d.singular[0]
    assert abs(d.margin[0] - off) <= MARGIN_TOL
    assert Q.angle(E.to_quat(d.angles[0], order), q) <= ANGLE_TOL
    # Measured, not chosen: the split is the authored one (conditioning 1e-16 / off).
    np.testing.assert_allclose(d.angles[0], [a, np.pi / 2 - off, c], atol=1e-16 / off * 100)


def test_scipy_agrees_that_these_are_locked():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Rotation.from_euler("xyz", [0.3, np.pi / 2, -1.1]).as_euler("xyz")
    assert any("Gimbal lock" in str(w.message) for w in caught)


# --- margin, pack / unpack --------------------------------------------------------------------

@pytest.mark.parametrize("b_deg, margin_deg", [
    (0.0, 90.0), (30.0, 60.0), (-30.0, 60.0), (90.0, 0.0), (-90.0, 0.0), (89.0, 1.0),
    # Unwrapped middle angles fold back: 100 is the twin of 80, 180 of 0, -260 of 80.
    (100.0, 10.0), (-100.0, 10.0), (180.0, 90.0), (-260.0, 10.0), (450.0, 0.0),
])
def test_margin_is_ninety_minus_middle(b_deg, margin_deg):
    m = E.margin(np.radians([[0.7, b_deg, -0.2]]))
    assert m.shape == (1,)
    assert np.degrees(m[0]) == pytest.approx(margin_deg, abs=1e-9)


@PROPS
@given(angle_triples, st.sampled_from(ORDERS))
def test_margin_matches_formula(angles, order):
    angles = angles.copy()
    angles[1] = np.clip(angles[1], -np.pi / 2, np.pi / 2)
    assert float(E.margin(angles)) == pytest.approx(np.pi / 2 - abs(angles[1]), abs=1e-15)


@PROPS
@given(st.floats(-np.pi / 2, np.pi / 2), st.integers(-3, 3))
def test_margin_is_the_same_for_twins_and_turns(b, k):
    # pi - b (with a + pi, c + pi) and b + 2 k pi are the same middle angle as far as lock goes.
    m = float(E.margin([0.0, b, 0.0]))
    assert m == pytest.approx(np.pi / 2 - abs(b), abs=1e-15)
    assert float(E.margin([0.0, np.pi - b, 0.0])) == pytest.approx(m, abs=1e-14)
    assert float(E.margin([0.0, b + 2 * k * np.pi, 0.0])) == pytest.approx(m, abs=1e-14)


@pytest.mark.parametrize("m", [1e-6, 1e-9, 1e-12])
def test_margin_keeps_precision_near_lock(m):
    for b in (np.pi / 2 - m, -np.pi / 2 + m, np.pi / 2 + m):
        assert float(E.margin([0.0, b, 0.0])) == pytest.approx(m, rel=1e-3)


@pytest.mark.parametrize("order", ORDERS)
def test_pack_unpack_xyz(order):
    ang = np.array([[0.1, 0.2, 0.3], [-1.0, 2.0, -3.0]])
    xyz = E.pack_xyz(ang, order)
    for n, ch in enumerate(order):
        np.testing.assert_array_equal(xyz[:, AXIS[ch]], ang[:, n])
    np.testing.assert_array_equal(E.unpack_xyz(xyz, order), ang)
    np.testing.assert_array_equal(E.pack_xyz(E.unpack_xyz(ang, order), order), ang)


def test_pack_xyz_known_value():
    # ZXY: angles are (about Z, about X, about Y); USD stores them as X, Y, Z.
    np.testing.assert_array_equal(E.pack_xyz([1.0, 2.0, 3.0], "ZXY"), [2.0, 3.0, 1.0])


# --- decompose: continuity through lock and unwrapping ------------------------------------------

def _sweep(n=201):
    """Middle angle -100..+100 degrees in 1 degree steps (hits +-90 exactly), others drifting."""
    u = np.linspace(0.0, 1.0, n)
    return np.stack([0.3 + 0.4 * u, np.radians(np.linspace(-100.0, 100.0, n)), -0.5 + 0.6 * u], axis=-1)


@pytest.mark.parametrize("order", ORDERS)
def test_decompose_through_lock_is_continuous_and_recomposes(order):
    path = _sweep()
    q = sp_euler_quat(path, order)
    d = E.decompose(q, order)
    assert d.angles.shape == path.shape
    # The locked frames are exactly the two at +-90 degrees.
    assert np.flatnonzero(d.singular).tolist() == [10, 190]
    # No jumps: neighbours differ by at most a few input steps (1 degree in b,
    # 0.12 / 0.17 degrees in a, c); a branch bounce or a 2 pi wrap would be >= 160 degrees.
    step = np.abs(np.diff(path, axis=0)).max()
    assert np.abs(np.diff(d.angles, axis=0)).max() <= 2.0 * step
    # Every frame recomposes to its input.
    for k in range(len(q)):
        assert Q.angle(E.to_quat(d.angles[k], order), q[k]) <= near_lock_tol(float(d.margin[k]))
    # The middle angle continues past +-90 instead of bouncing back, as authored.
    np.testing.assert_allclose(d.angles[:, 1], path[:, 1], atol=EULER_ANGLE_TOL)
    regular = ~d.singular
    np.testing.assert_allclose(d.angles[regular], path[regular], atol=EULER_ANGLE_TOL)
    # margin is that of the principal solution: 90 - |b| folded.
    np.testing.assert_allclose(d.margin, np.pi / 2 - np.abs(np.arcsin(np.sin(path[:, 1]))), atol=MARGIN_TOL)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("which", [0, 2])
def test_decompose_unwraps_a_two_turn_spin(order, which):
    # 0..720 degrees about the first (or last) axis of the order, 7.5 degree steps.
    theta = np.linspace(0.0, 4 * np.pi, 97)
    path = np.zeros((97, 3))
    path[:, which] = theta
    q = sp_euler_quat(path, order)
    ang = E.decompose(q, order).angles
    assert np.all(np.diff(ang[:, which]) > 0)
    assert ang[-1, which] - ang[0, which] == pytest.approx(4 * np.pi, abs=EULER_ANGLE_TOL)
    np.testing.assert_allclose(ang, path, atol=EULER_ANGLE_TOL)


@pytest.mark.parametrize("order", ORDERS)
def test_decompose_middle_axis_spin_is_continuous(order):
    # A full pitch spin passes lock four times; whichever twin is chosen, there are no jumps.
    theta = np.linspace(0.0, 4 * np.pi, 97)
    path = np.zeros((97, 3))
    path[:, 1] = theta
    q = sp_euler_quat(path, order)
    d = E.decompose(q, order)
    assert np.abs(np.diff(d.angles, axis=0)).max() <= 2.0 * (theta[1] - theta[0])
    assert abs(d.angles[-1, 1] - d.angles[0, 1]) == pytest.approx(4 * np.pi, abs=EULER_ANGLE_TOL)
    assert max_angle(E.to_quat(d.angles, order), q) <= ANGLE_TOL


@pytest.mark.parametrize("order", ORDERS)
def test_decompose_is_sign_blind(order):
    path = _sweep(61)
    q = sp_euler_quat(path, order)
    flipped = q * np.where(np.arange(len(q)) % 2, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(E.decompose(flipped, order).angles, E.decompose(q, order).angles, atol=1e-12)


def test_decompose_near_gimbal_path_recomposes():
    # Pitch swings to within 0.5 degree of lock while yaw and roll move freely
    # (the bench's "gimbal" scene, built directly as arrays).
    t = np.linspace(0.0, 20.0, 801)
    path = np.stack([1.5 * np.sin(1.3 * t + 0.4), np.radians(89.5) * np.sin(0.5 * t + 1.0),
                     2.0 * np.sin(0.7 * t + 2.0)], axis=-1)
    q = sp_euler_quat(path, "XYZ")
    d = E.decompose(q, "XYZ")
    assert max_angle(E.to_quat(d.angles, "XYZ"), q) <= ANGLE_TOL
    assert d.margin.min() == pytest.approx(np.radians(0.5), abs=np.radians(0.01))
    assert not d.singular.any()
    # Authored path never crosses lock, so it comes back exactly (up to 2 pi per angle).
    offset = np.round((d.angles - path) / (2 * np.pi))
    assert np.all(offset == offset[0])
    np.testing.assert_allclose(d.angles - 2 * np.pi * offset, path, atol=1e-9)


@PROPS
@given(st.lists(unit_quats, min_size=2, max_size=20).map(np.array), st.sampled_from(ORDERS))
def test_decompose_random_sequences_recompose(q, order):
    d = E.decompose(q, order)
    assert d.angles.shape == (len(q), 3)
    for k in range(len(q)):
        assert Q.angle(E.to_quat(d.angles[k], order), q[k]) <= near_lock_tol(float(d.margin[k]))
    assume(len(q) > 1)
    # Each angle is unwrapped: neighbours never differ by more than pi.
    assert np.all(np.abs(np.diff(d.angles, axis=0)) <= np.pi + 1e-12)


def test_unwrap():
    a = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, -3.0], [0.0, 0.0, -0.5]])
    u = E.unwrap(a)
    np.testing.assert_allclose(u[:, 2], [3.0, 2 * np.pi - 3.0, 2 * np.pi - 0.5])
