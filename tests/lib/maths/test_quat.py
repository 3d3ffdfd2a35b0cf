"""tweenkit.maths.quat: Hamilton algebra, conversions, distances, continuity and interpolation.

Rotations are compared by angle (see ``_rot.py`` for the tolerances and why);
scipy's Rotation and Slerp are the independent oracle.
"""
from __future__ import annotations

import numpy as np
import pytest
from _rot import (
    ANGLE_TOL,
    MATRIX_TOL,
    NORM_TOL,
    PROPS,
    axis_quat,
    max_angle,
    quat_sequences,
    sp,
    sp_angle,
    unit_quats,
    unit_t,
)
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from tweenkit.errors import TweenkitError
from tweenkit.maths import quat as Q

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])

#: Relative accuracy asked of angles far below ANGLE_TOL (the tiny-angle cases):
#: atan2-based angles keep full relative precision, acos-based ones would not.
TINY_REL_TOL = 1e-6


# --- Hamilton algebra ---------------------------------------------------------

@pytest.mark.parametrize("a, b, expected", [
    # Hamilton's i j = k (not JPL's i j = -k), written x, y, z, w. This is an
    # identity of the algebra, so components are compared (the sign matters).
    ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0)),
    ((0, 1, 0, 0), (0, 0, 1, 0), (1, 0, 0, 0)),
    ((0, 0, 1, 0), (1, 0, 0, 0), (0, 1, 0, 0)),
    ((0, 1, 0, 0), (1, 0, 0, 0), (0, 0, -1, 0)),
    ((1, 0, 0, 0), (1, 0, 0, 0), (0, 0, 0, -1)),
    ((0, 0, 0, 1), (0.5, -0.5, 0.5, 0.5), (0.5, -0.5, 0.5, 0.5)),
])
def test_mul_basis_table(a, b, expected):
    np.testing.assert_allclose(Q.mul(a, b), expected, atol=0)


@PROPS
@given(unit_quats, unit_quats, unit_quats)
def test_mul_associative(a, b, c):
    left = Q.mul(Q.mul(a, b), c)
    right = Q.mul(a, Q.mul(b, c))
    assert Q.angle(left, right) <= ANGLE_TOL
    # Associativity is an algebraic identity, sign included.
    np.testing.assert_allclose(left, right, atol=1e-14)


@PROPS
@given(unit_quats, st.floats(0.01, 100.0))
def test_inverse(q, scale):
    assert Q.angle(Q.mul(q, Q.inv(q)), IDENTITY) <= ANGLE_TOL
    assert Q.angle(Q.mul(Q.inv(q), q), IDENTITY) <= ANGLE_TOL
    # inv works for any non-zero quaternion, not only unit ones.
    p = q * scale
    np.testing.assert_allclose(Q.mul(p, Q.inv(p)), IDENTITY, atol=1e-12)
    # conj is the inverse of a unit quaternion.
    assert Q.angle(Q.conj(q), Q.inv(q)) <= ANGLE_TOL


@PROPS
@given(unit_quats, unit_quats)
def test_matrix_of_product_is_product_of_matrices(a, b):
    # mul(a, b) applies b first, then a, exactly like A @ B.
    np.testing.assert_allclose(Q.to_matrix(Q.mul(a, b)), Q.to_matrix(a) @ Q.to_matrix(b), atol=MATRIX_TOL)


def test_mul_order_is_b_first():
    # 90 deg about X, then 90 deg about Z: the Y axis goes to Z, then stays on Z.
    qx = axis_quat([1, 0, 0], np.pi / 2)
    qz = axis_quat([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(Q.rotate(Q.mul(qz, qx), [0, 1, 0]), [0, 0, 1], atol=1e-15)
    # The other order: Y goes to -X first (about Z), then stays -X (about X).
    np.testing.assert_allclose(Q.rotate(Q.mul(qx, qz), [0, 1, 0]), [-1, 0, 0], atol=1e-15)


# --- rotate and matrices ----------------------------------------------------------

def test_rotation_is_active_and_right_handed():
    qz = axis_quat([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(Q.rotate(qz, [1, 0, 0]), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(Q.to_matrix(qz), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


@PROPS
@given(unit_quats, st.tuples(*[st.floats(-1e3, 1e3)] * 3))
def test_rotate_matches_matrix_and_preserves_length(q, v):
    v = np.array(v)
    r = Q.rotate(q, v)
    scale = max(1.0, np.linalg.norm(v))
    np.testing.assert_allclose(r, Q.to_matrix(q) @ v, atol=MATRIX_TOL * scale)
    np.testing.assert_allclose(r, sp(q).apply(v), atol=MATRIX_TOL * scale)
    assert abs(np.linalg.norm(r) - np.linalg.norm(v)) <= MATRIX_TOL * scale


def test_rotate_broadcasts():
    q = np.array([axis_quat([0, 0, 1], a) for a in (0.0, np.pi / 2, np.pi)])
    v = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(Q.rotate(q, v), [[1, 0, 0], [0, 1, 0], [-1, 0, 0]], atol=1e-15)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        Q.rotate(q, [1.0, 0.0])


@PROPS
@given(unit_quats)
def test_to_matrix_matches_scipy_and_is_a_rotation(q):
    m = Q.to_matrix(q)
    np.testing.assert_allclose(m, sp(q).as_matrix(), atol=MATRIX_TOL)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=MATRIX_TOL)
    assert np.linalg.det(m) == pytest.approx(1.0, abs=MATRIX_TOL)


@PROPS
@given(unit_quats)
def test_from_matrix_round_trip_and_scipy(q):
    m = Q.to_matrix(q)
    back = Q.from_matrix(m)
    assert back[3] >= 0.0
    assert abs(Q.norm(back) - 1.0) <= NORM_TOL
    assert Q.angle(back, q) <= ANGLE_TOL
    assert sp_angle(back, Rotation.from_matrix(m).as_quat()) <= ANGLE_TOL


def test_from_matrix_stacks_and_every_pivot():
    # One rotation per Shepperd branch: w, x, y, z largest (the 180 degree
    # turns have w = 0 and need the x/y/z pivots), in a (2, 2) stack.
    q = np.array([[axis_quat([1, 2, 3], 0.3), axis_quat([1, 0, 0], np.pi)],
                  [axis_quat([0, 1, 0], 3.0), axis_quat([0.1, 0.2, 1], 3.1)]])
    back = Q.from_matrix(Q.to_matrix(q))
    assert back.shape == (2, 2, 4)
    assert max_angle(back, q) <= ANGLE_TOL
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3, 3\)"):
        Q.from_matrix(np.eye(4))


# --- axis-angle and rotation vectors ----------------------------------------------------

@PROPS
@given(unit_quats)
def test_axis_angle_round_trip(q):
    axis, ang = Q.to_axis_angle(q)
    assert 0.0 <= ang <= np.pi
    assert abs(np.linalg.norm(axis) - 1.0) <= NORM_TOL
    assert Q.angle(Q.from_axis_angle(axis, ang), q) <= ANGLE_TOL
    assert abs(ang - Q.angle(q)) <= ANGLE_TOL


@PROPS
@given(st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3),
       st.floats(1e-6, np.pi - 1e-6))
def test_from_axis_angle_then_back(axis, ang):
    q = Q.from_axis_angle(axis, ang)
    assert abs(Q.norm(q) - 1.0) <= NORM_TOL
    assert Q.angle(q, axis_quat(axis, ang)) <= ANGLE_TOL
    n, a = Q.to_axis_angle(q)
    np.testing.assert_allclose(n, np.array(axis) / np.linalg.norm(axis), atol=1e-9)
    assert abs(a - ang) <= ANGLE_TOL


def test_axis_angle_identity_and_zero_axis():
    axis, ang = Q.to_axis_angle(IDENTITY)
    assert ang == 0.0 and np.array_equal(axis, [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="non-zero"):
        Q.from_axis_angle([0.0, 0.0, 0.0], 1.0)


@PROPS
@given(unit_quats)
def test_rotvec_round_trip_and_scipy(q):
    v = Q.as_rotvec(q)
    assert np.linalg.norm(v) <= np.pi + ANGLE_TOL
    assert Q.angle(Q.from_rotvec(v), q) <= ANGLE_TOL
    assert sp_angle(Q.from_rotvec(v), Rotation.from_rotvec(v).as_quat()) <= ANGLE_TOL
    # At exactly pi the sign of the rotation vector is arbitrary; elsewhere it must match scipy.
    if Q.angle(q) < np.pi - 1e-6:
        np.testing.assert_allclose(v, sp(q).as_rotvec(), atol=1e-9)


@pytest.mark.parametrize("v", [[0.0, 0.0, 0.0], [1e-12, 0.0, 0.0], [0.0, -3e-9, 2e-9]])
def test_from_rotvec_is_stable_at_zero(v):
    q = Q.from_rotvec(v)
    assert np.all(np.isfinite(q))
    assert abs(Q.norm(q) - 1.0) <= NORM_TOL
    assert Q.angle(q) == pytest.approx(np.linalg.norm(v), rel=TINY_REL_TOL, abs=1e-300)


# --- angle -------------------------------------------------------------------------------

@PROPS
@given(unit_quats, unit_quats)
def test_angle_symmetric_sign_blind_and_matches_scipy(a, b):
    d = Q.angle(a, b)
    assert 0.0 <= d <= np.pi
    assert abs(d - Q.angle(b, a)) <= ANGLE_TOL
    assert abs(d - Q.angle(-a, b)) <= ANGLE_TOL
    assert abs(d - Q.angle(a, -b)) <= ANGLE_TOL
    assert abs(d - sp_angle(a, b)) <= ANGLE_TOL
    assert Q.angle(a, -a) <= ANGLE_TOL
    assert abs(Q.angle(a) - Q.angle(IDENTITY, a)) <= ANGLE_TOL


@pytest.mark.parametrize("tiny", [1e-9, 1e-12, 1e-15])
def test_angle_keeps_precision_for_tiny_angles(tiny):
    a = axis_quat([0.3, -0.2, 0.9], 1.2)
    b = Q.mul(a, axis_quat([1, 1, 0], tiny))
    assert Q.angle(a, b) == pytest.approx(tiny, rel=TINY_REL_TOL)


def test_as_quat_error_names_shape():
    with pytest.raises(ValueError, match=r"Expected `quat` to have shape \(\.\.\., 4\), got \(3,\)\."):
        Q.as_quat([0.0, 0.0, 1.0])


# --- normalize -----------------------------------------------------------------------------

@PROPS
@given(unit_quats, st.floats(1e-9, 1e9))
def test_normalize_scaled(q, scale):
    n = Q.normalize(q * scale)
    assert abs(Q.norm(n) - 1.0) <= NORM_TOL
    assert Q.angle(n, q) <= ANGLE_TOL
    n2, mask = Q.normalize(q * scale, return_mask=True)
    assert not mask and Q.angle(n2, q) <= ANGLE_TOL


def test_normalize_zero_raises_with_indices():
    q = np.array([[0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 0.0, 0.0], [1e-13, 0.0, 0.0, 0.0]])
    with pytest.raises(Q.DegenerateQuaternionError) as info:
        Q.normalize(q)
    err = info.value
    assert isinstance(err, TweenkitError) and isinstance(err, ValueError)
    assert [int(i[0]) for i in err.indices] == [1, 2]
    assert "1" in str(err) and "2" in str(err)


def test_normalize_zero_with_mask_gives_identity():
    q = np.array([[0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 0.0, 0.0], [0.0, 3.0, 0.0, 4.0]])
    out, mask = Q.normalize(q, return_mask=True)
    assert mask.tolist() == [False, True, False]
    assert np.array_equal(out[1], IDENTITY)
    assert Q.angle(out[0], IDENTITY) <= ANGLE_TOL
    np.testing.assert_allclose(out[2], [0.0, 0.6, 0.0, 0.8], atol=1e-15)
    # Just above the threshold is still a direction.
    tiny = np.array([0.0, 0.0, 1e-11, 0.0])
    assert Q.angle(Q.normalize(tiny), [0.0, 0.0, 1.0, 0.0]) <= ANGLE_TOL


# --- unflip ------------------------------------------------------------------------------

@PROPS
@given(quat_sequences(1, 16), st.lists(st.booleans(), min_size=16, max_size=16))
def test_unflip_keeps_rotations_and_makes_neighbours_agree(q, negate):
    q = np.where(np.array(negate[:len(q)])[:, None], -q, q)
    u = Q.unflip(q)
    assert u.shape == q.shape
    # Each row is q or -q, exactly (only signs change).
    assert np.array_equal(np.abs(u), np.abs(q))
    assert max_angle(u, q) <= ANGLE_TOL
    assert np.array_equal(u[0], q[0])
    assert np.all(np.sum(u[1:] * u[:-1], axis=-1) >= 0.0)


def test_unflip_alternating_signs_and_other_axis():
    q = axis_quat([0.2, 1.0, -0.4], np.linspace(0.0, 1.0, 7))
    alternating = q * np.where(np.arange(7) % 2, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(Q.unflip(alternating), q, atol=0)
    # axis=1: continuity along the second axis of a (2, 7, 4) stack, per row.
    stack = np.stack([alternating, -alternating])
    u = Q.unflip(stack, axis=1)
    np.testing.assert_allclose(u[0], q, atol=0)
    np.testing.assert_allclose(u[1], -q, atol=0)


# --- slerp and nlerp ------------------------------------------------------------------------

@PROPS
@given(unit_quats, unit_quats)
def test_slerp_endpoints(a, b):
    # t = 0 returns the key itself, bit for bit, even when b is flipped for the short arc.
    assert np.array_equal(Q.slerp(a, b, 0.0), a)
    assert np.array_equal(Q.slerp(a, -b, 0.0), a)
    assert Q.angle(Q.slerp(a, b, 1.0), b) <= ANGLE_TOL
    assert Q.angle(Q.slerp(a, -b, 1.0), b) <= ANGLE_TOL


@PROPS
@given(unit_quats, unit_quats, unit_t)
def test_slerp_constant_angular_velocity_short_arc_unit(a, b, t):
    total = Q.angle(a, b)
    s = Q.slerp(a, b, t)
    assert abs(Q.norm(s) - 1.0) <= NORM_TOL
    assert abs(Q.angle(a, s) - t * total) <= ANGLE_TOL
    assert abs(Q.angle(s, b) - (1.0 - t) * total) <= ANGLE_TOL
    assert Q.angle(a, s) <= total + ANGLE_TOL
    # Sign-blind: the other representative of b gives the same curve.
    assert Q.angle(s, Q.slerp(a, -b, t)) <= ANGLE_TOL
    assert Q.angle(s, Q.slerp(-a, b, t)) <= ANGLE_TOL


@PROPS
@given(unit_quats, unit_quats, st.lists(unit_t, min_size=1, max_size=8))
def test_slerp_matches_scipy(a, b, ts):
    # Half-turn apart, both ways round are equally short; scipy and tweenkit may choose differently.
    assume(Q.angle(a, b) < np.pi - 1e-6)
    ts = np.array(ts)
    ref = Slerp([0.0, 1.0], sp(np.stack([a, b])))(ts).as_quat()
    assert max_angle(Q.slerp(a, b, ts), ref) <= ANGLE_TOL


@pytest.mark.parametrize("tiny", [1e-9, 1e-12, 0.0])
def test_slerp_stable_for_tiny_angles(tiny):
    a = axis_quat([0.6, -0.3, 0.2], 2.0)
    b = Q.mul(a, axis_quat([0.0, 0.0, 1.0], tiny))
    t = np.linspace(0.0, 1.0, 11)
    s = Q.slerp(a, b, t)
    assert np.all(np.isfinite(s))
    np.testing.assert_allclose(Q.norm(s), 1.0, atol=NORM_TOL)
    # Correct: the rotation a * Rz(t * tiny), to full relative precision.
    expected = Q.mul(a, axis_quat([0.0, 0.0, 1.0], t * tiny))
    assert max_angle(s, expected) <= max(tiny * TINY_REL_TOL, 1e-15)
    np.testing.assert_allclose(Q.angle(a, s), t * tiny, rtol=TINY_REL_TOL, atol=1e-15)


def test_slerp_long_way_when_asked():
    a = IDENTITY
    b = -axis_quat([0, 0, 1], np.pi / 2)  # same rotation as +90 deg about Z, opposite hemisphere
    short = Q.slerp(a, b, 0.5)
    long = Q.slerp(a, b, 0.5, shortest=False)
    assert Q.angle(short, axis_quat([0, 0, 1], np.pi / 4)) <= ANGLE_TOL
    assert Q.angle(long, axis_quat([0, 0, 1], -3 * np.pi / 4)) <= ANGLE_TOL


def test_slerp_broadcasts():
    a = IDENTITY
    b = np.array([axis_quat([1, 0, 0], 1.0), axis_quat([0, 1, 0], 2.0)])
    s = Q.slerp(a, b, np.array([0.5, 0.25]))
    assert s.shape == (2, 4)
    assert abs(Q.angle(a, s[0]) - 0.5) <= ANGLE_TOL
    assert abs(Q.angle(a, s[1]) - 0.5) <= ANGLE_TOL


@PROPS
@given(unit_quats, unit_quats, unit_t)
def test_nlerp_unit_endpoints_and_midpoint(a, b, t):
    assume(abs(np.dot(a, b)) > 1e-6)  # exactly antipodal-in-4D pairs have no nlerp midpoint
    n = Q.nlerp(a, b, t)
    assert abs(Q.norm(n) - 1.0) <= NORM_TOL
    # nlerp renormalizes, so at t = 0 it returns a to within an ulp (not bit-exact, unlike slerp).
    np.testing.assert_allclose(Q.nlerp(a, b, 0.0), a, rtol=0, atol=4e-16)
    assert Q.angle(Q.nlerp(a, b, 1.0), b) <= ANGLE_TOL
    assert Q.angle(n, Q.nlerp(a, -b, t)) <= ANGLE_TOL
    # By symmetry nlerp and slerp agree at the midpoint (and only there, in general).
    assert Q.angle(Q.nlerp(a, b, 0.5), Q.slerp(a, b, 0.5)) <= ANGLE_TOL


def test_nlerp_differs_from_slerp_off_midpoint():
    a = IDENTITY
    b = axis_quat([0, 0, 1], np.radians(170.0))
    # nlerp moves slower near the ends of a wide arc: at t = 1/4 it has turned
    # about 36 degrees where slerp has turned 42.5.
    assert np.degrees(Q.angle(a, Q.slerp(a, b, 0.25))) == pytest.approx(42.5, abs=1e-9)
    assert np.degrees(Q.angle(a, Q.nlerp(a, b, 0.25))) == pytest.approx(35.76, abs=0.05)
