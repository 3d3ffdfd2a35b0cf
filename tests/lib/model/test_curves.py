"""tweenkit.model.curves: evaluation exactly as glTF 2.0 Appendix C defines it.

Every interpolation is checked against a straightforward per-sample reference
written here from the spec (loops are fine in tests), and LINEAR rotations
against scipy's Slerp.
"""
from __future__ import annotations

import numpy as np
import pytest
from _rot import ANGLE_TOL, NORM_TOL, PROPS, axis_quat, max_angle, sp, unit_quats
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Slerp

from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track, bracket, evaluate

#: Vector curves computed two algebraically equal ways (a + s (b - a) vs
#: (1 - s) a + s b, Horner vs expanded Hermite): a few ulps of the largest
#: magnitude involved; values and tangents here are <= 10, intervals <= 2 s.
VALUE_TOL = 1e-12


# --- references from the spec -------------------------------------------------------

def ref_interval(times, t):
    """(k, s) for one time, by a linear scan: t_k <= t < t_{k+1}; None outside the range."""
    if t <= times[0] or t >= times[-1]:
        return None
    for k in range(len(times) - 1):
        if times[k] <= t < times[k + 1]:
            return k, (t - times[k]) / (times[k + 1] - times[k])
    raise AssertionError("unreachable")


def ref_step(times, values, t):
    k = 0
    for i, tk in enumerate(times):
        if tk <= t:
            k = i
    return values[k]


def ref_linear(times, values, t):
    hit = ref_interval(times, t)
    if hit is None:
        return values[0] if t <= times[0] else values[-1]
    k, s = hit
    return (1 - s) * values[k] + s * values[k + 1]


def ref_cubic(times, values, in_tan, out_tan, t, rotation=False):
    """glTF Appendix C: p(s) = (2s3-3s2+1) v_k + t_d (s3-2s2+s) b_k + (-2s3+3s2) v_k+1 + t_d (s3-s2) a_k+1."""
    hit = ref_interval(times, t)
    if hit is None:
        p = values[0] if t <= times[0] else values[-1]
    else:
        k, s = hit
        td = times[k + 1] - times[k]
        p = ((2 * s**3 - 3 * s**2 + 1) * values[k]
             + td * (s**3 - 2 * s**2 + s) * out_tan[k]
             + (-2 * s**3 + 3 * s**2) * values[k + 1]
             + td * (s**3 - s**2) * in_tan[k + 1])
    return p / np.linalg.norm(p) if rotation else p


def probe_times(times):
    """Key times, midpoints, points just either side of each key, and beyond both ends."""
    times = np.asarray(times, dtype=np.float64)
    mids = (times[:-1] + times[1:]) / 2
    thirds = times[:-1] + (times[1:] - times[:-1]) / 3
    below = np.nextafter(times, -np.inf)
    above = np.nextafter(times, np.inf)
    return np.concatenate([times, mids, thirds, below, above, [times[0] - 1.0, times[-1] + 1.0]])


# --- strategies ---------------------------------------------------------------------

value = st.floats(-10.0, 10.0, allow_nan=False, allow_subnormal=False)


@st.composite
def key_times(draw, min_keys=1, max_keys=6):
    n = draw(st.integers(min_keys, max_keys))
    start = draw(st.floats(-5.0, 5.0, allow_subnormal=False))
    gaps = draw(st.lists(st.floats(0.01, 2.0), min_size=n - 1, max_size=n - 1))
    return np.concatenate([[start], start + np.cumsum(gaps)]) if gaps else np.array([start])


@st.composite
def vector_tracks(draw, interpolation, width=3, min_keys=1):
    times = draw(key_times(min_keys))
    shape = (len(times), width)
    vals = np.array(draw(st.lists(value, min_size=shape[0] * width, max_size=shape[0] * width))).reshape(shape)
    tangents = {}
    if interpolation == "CUBICSPLINE":
        for name in ("in_tangents", "out_tangents"):
            tangents[name] = np.array(draw(st.lists(value, min_size=vals.size, max_size=vals.size))).reshape(shape)
    return Track(times, vals, interpolation, False, **tangents)


@st.composite
def rotation_tracks(draw, interpolation, min_keys=1):
    times = draw(key_times(min_keys))
    vals = np.array([draw(unit_quats) for _ in times])
    tangents = {}
    if interpolation == "CUBICSPLINE":
        for name in ("in_tangents", "out_tangents"):
            tangents[name] = np.array(draw(st.lists(st.floats(-2, 2), min_size=vals.size,
                                                    max_size=vals.size))).reshape(vals.shape)
    return Track(times, vals, interpolation, True, **tangents)


# --- bracket -------------------------------------------------------------------------

def test_bracket_maps_key_times_to_s_zero_and_the_end_to_one():
    times = np.array([0.0, 0.5, 2.0])
    k, s = bracket(times, np.array([-1.0, 0.0, 0.25, 0.5, 1.25, 2.0, 3.0]))
    assert k.tolist() == [0, 0, 0, 1, 1, 1, 1]
    np.testing.assert_array_equal(s, [0.0, 0.0, 0.5, 0.0, 0.5, 1.0, 1.0])


# --- STEP ------------------------------------------------------------------------------

def test_step_holds_on_half_open_intervals():
    times = np.array([0.0, 0.5, 1.25, 2.0])
    vals = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0], [10.0, 11.0, 12.0]])
    tr = Track(times, vals, "STEP")
    t = np.array([-1.0, 0.0, 0.49, 0.5, 1.0, 1.2499, 1.25, 1.99, 2.0, 5.0])
    expect = vals[[0, 0, 0, 1, 1, 1, 2, 2, 3, 3]]
    np.testing.assert_array_equal(tr.evaluate(t), expect)


@pytest.mark.parametrize("t0, t1", [(0.1, 0.7), (-46.04265724722594, 27.39233746429086), (0.3, 100.0),
                                    (1.0 / 3.0, 2.0 / 3.0)])
def test_step_holds_until_the_very_last_float_before_the_next_key(t0, t1):
    # The largest time below t1 is still in [t0, t1); (t - t0) / (t1 - t0) may round to 1.0 there.
    tr = Track([t0, t1, t1 + 1.0], [[0.0], [1.0], [2.0]], "STEP")
    just_below = np.nextafter(t1, -np.inf)
    assert tr.evaluate(just_below)[0, 0] == 0.0
    assert tr.evaluate(t1)[0, 0] == 1.0
    assert tr.evaluate(np.nextafter(t1 + 1.0, -np.inf))[0, 0] == 1.0


@PROPS
@given(vector_tracks("STEP"), st.lists(st.floats(-10, 20, allow_subnormal=False), max_size=10))
def test_step_matches_reference(track, extra):
    t = np.concatenate([probe_times(track.times), extra])
    out = track.evaluate(t)
    for ti, o in zip(t, out):
        np.testing.assert_array_equal(o, ref_step(track.times, track.values, ti))


@PROPS
@given(rotation_tracks("STEP", min_keys=2))
def test_step_rotation_returns_keys_themselves(track):
    t = probe_times(track.times)
    out = track.evaluate(t)
    for ti, o in zip(t, out):
        np.testing.assert_array_equal(o, ref_step(track.times, track.values, ti))


# --- LINEAR, vectors -----------------------------------------------------------------------

@PROPS
@given(vector_tracks("LINEAR"), st.lists(st.floats(-10, 20, allow_subnormal=False), max_size=10))
def test_linear_vector_matches_reference_and_hits_keys_exactly(track, extra):
    out = track.evaluate(track.times)
    np.testing.assert_array_equal(out, track.values)  # bit-exact at key times
    t = np.concatenate([probe_times(track.times), extra])
    ref = np.array([ref_linear(track.times, track.values, ti) for ti in t])
    np.testing.assert_allclose(track.evaluate(t), ref, rtol=0, atol=VALUE_TOL)
    # np.interp per component is a third opinion.
    for c in range(track.values.shape[1]):
        np.testing.assert_allclose(track.evaluate(t)[:, c], np.interp(t, track.times, track.values[:, c]),
                                   rtol=0, atol=VALUE_TOL)


def test_linear_vector_non_uniform_spacing_and_clamping():
    tr = Track([0.0, 0.1, 1.1, 1.2], [[0.0], [1.0], [3.0], [-1.0]], "LINEAR")
    t = np.array([-5.0, 0.0, 0.05, 0.1, 0.6, 1.1, 1.15, 1.2, 7.0])
    np.testing.assert_allclose(tr.evaluate(t)[:, 0], [0.0, 0.0, 0.5, 1.0, 2.0, 3.0, 1.0, -1.0, -1.0],
                               atol=VALUE_TOL)


# --- LINEAR, rotations -------------------------------------------------------------------

def _unflipped(track):
    """The same rotation keys, made hemisphere-continuous (scipy's Slerp is sign-blind anyway)."""
    return Q.unflip(track.values)


@PROPS
@given(rotation_tracks("LINEAR", min_keys=2))
def test_linear_rotation_keys_exact_and_slerp_matches_scipy(track):
    # Key times give the key itself, bit for bit.
    np.testing.assert_array_equal(track.evaluate(track.times), track.values)
    # Between keys: scipy's Slerp (shortest rotation per interval). Half-turn
    # intervals have two equally short ways round, so skip those tracks.
    if np.any(Q.angle(track.values[:-1], track.values[1:]) > np.pi - 1e-6):
        return
    t = probe_times(track.times)
    ref = Slerp(track.times, sp(track.values))(np.clip(t, track.times[0], track.times[-1])).as_quat()
    out = track.evaluate(t)
    assert max_angle(out, ref) <= ANGLE_TOL
    np.testing.assert_allclose(Q.norm(out), 1.0, atol=NORM_TOL)


@PROPS
@given(rotation_tracks("LINEAR", min_keys=2), st.lists(st.booleans(), min_size=6, max_size=6))
def test_linear_rotation_takes_the_short_arc_whatever_the_key_signs(track, negate):
    flipped = track.values * np.where(np.array(negate[:track.keys]), -1.0, 1.0)[:, None]
    other = Track(track.times, flipped, "LINEAR", True)
    t = probe_times(track.times)
    assert max_angle(track.evaluate(t), other.evaluate(t)) <= ANGLE_TOL
    # Short arc: inside an interval the curve never turns further than the keys are apart.
    a = track.evaluate(t)
    for ti, q in zip(t, a):
        hit = ref_interval(track.times, ti)
        if hit:
            k, s = hit
            gap = Q.angle(track.values[k], track.values[k + 1])
            assert abs(Q.angle(track.values[k], q) - s * gap) <= 1e-8


def test_linear_rotation_second_key_negated_gives_same_curve():
    q0 = axis_quat([0, 0, 1], 0.0)
    q1 = axis_quat([0, 0, 1], np.radians(120.0))
    t = np.linspace(0.0, 1.0, 21)
    a = Track([0.0, 1.0], [q0, q1], "LINEAR", True).evaluate(t)
    b = Track([0.0, 1.0], [q0, -q1], "LINEAR", True).evaluate(t)
    assert max_angle(a, b) <= ANGLE_TOL
    # ... and it is the 120 degree short way, not the 240 degree long way.
    assert np.degrees(Q.angle(q0, a[10])) == pytest.approx(60.0, abs=1e-9)
    assert np.degrees(Q.angle(q0, b[10])) == pytest.approx(60.0, abs=1e-9)


def test_linear_rotation_hemisphere_flips_are_a_constant_curve():
    q = axis_quat([0.3, -0.5, 0.8], 1.3)
    keys = np.array([q, -q, q, -q, q])
    tr = Track([0.0, 0.4, 1.0, 1.1, 2.0], keys, "LINEAR", True)
    t = np.linspace(-0.5, 2.5, 61)
    out = tr.evaluate(t)
    assert max_angle(out, np.broadcast_to(q, out.shape)) <= ANGLE_TOL
    np.testing.assert_allclose(Q.norm(out), 1.0, atol=NORM_TOL)


def test_linear_rotation_float32_keys_returned_as_stored():
    keys = axis_quat([1, 2, 3], np.array([0.1, 1.0, 2.5])).astype(np.float32).astype(np.float64)
    tr = Track([0.0, 1.0, 2.0], keys, "LINEAR", True)
    np.testing.assert_array_equal(tr.evaluate([0.0, 1.0, 2.0]), keys)


# --- CUBICSPLINE ---------------------------------------------------------------------------

@PROPS
@given(vector_tracks("CUBICSPLINE"), st.lists(st.floats(-10, 20, allow_subnormal=False), max_size=10))
def test_cubic_vector_matches_reference(track, extra):
    t = np.concatenate([probe_times(track.times), extra])
    ref = np.array([ref_cubic(track.times, track.values, track.in_tangents, track.out_tangents, ti)
                    for ti in t])
    np.testing.assert_allclose(track.evaluate(t), ref, rtol=0, atol=VALUE_TOL * 10)
    np.testing.assert_array_equal(track.evaluate(track.times), track.values)


@PROPS
@given(rotation_tracks("CUBICSPLINE", min_keys=2))
def test_cubic_rotation_matches_normalized_reference(track):
    t = probe_times(track.times)
    out = track.evaluate(t)
    np.testing.assert_allclose(Q.norm(out), 1.0, atol=NORM_TOL)
    for ti, o in zip(t, out):
        ref = ref_cubic(track.times, track.values, track.in_tangents, track.out_tangents, ti, rotation=True)
        assert Q.angle(o, ref) <= 1e-8


def test_cubic_uses_the_interval_length_factor():
    # One 4-second interval, zero values, unit out-tangent at the start: p(s) = t_d (s^3 - 2 s^2 + s).
    zero = np.zeros((2, 1))
    tr = Track([0.0, 4.0], zero, "CUBICSPLINE", in_tangents=zero, out_tangents=[[1.0], [0.0]])
    s = 0.5
    assert tr.evaluate(4.0 * s)[0, 0] == pytest.approx(4.0 * (s**3 - 2 * s**2 + s), abs=VALUE_TOL)
    # The tangent is a slope per second: near the start the curve rises at 1 unit/s.
    assert tr.evaluate(1e-6)[0, 0] == pytest.approx(1e-6, rel=1e-5)


def test_cubic_non_uniform_spacing_known_values():
    # Tangents equal to the secant slopes of v = t^2 samples... a cubic Hermite with exact derivatives
    # reproduces any cubic exactly: v = t^3 with a = b = 3 t^2.
    times = np.array([0.0, 0.3, 1.5, 1.6, 3.0])
    v = (times**3)[:, None]
    d = (3 * times**2)[:, None]
    tr = Track(times, v, "CUBICSPLINE", in_tangents=d, out_tangents=d)
    t = np.linspace(0.0, 3.0, 31)
    np.testing.assert_allclose(tr.evaluate(t)[:, 0], t**3, atol=1e-12)


def test_cubic_rotation_clamps_to_normalized_end_keys():
    q0 = axis_quat([1, 0, 0], 0.5) * 1.5   # non-unit keys are allowed in cubic tracks
    q1 = axis_quat([0, 1, 0], 1.0) * 0.5
    tan = np.zeros((2, 4))
    tr = Track([1.0, 2.0], [q0, q1], "CUBICSPLINE", True, in_tangents=tan, out_tangents=tan)
    out = tr.evaluate([0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(Q.norm(out), 1.0, atol=NORM_TOL)
    assert Q.angle(out[0], q0 / 1.5) <= ANGLE_TOL and Q.angle(out[1], q0 / 1.5) <= ANGLE_TOL
    assert Q.angle(out[2], q1 / 0.5) <= ANGLE_TOL and Q.angle(out[3], q1 / 0.5) <= ANGLE_TOL


# --- single keys, shapes and validation ------------------------------------------------------

@pytest.mark.parametrize("interpolation", ["STEP", "LINEAR", "CUBICSPLINE"])
def test_single_key_tracks_are_constant(interpolation):
    tan = {"in_tangents": [[5.0, 5.0, 5.0]], "out_tangents": [[5.0, 5.0, 5.0]]} if interpolation == "CUBICSPLINE" else {}
    tr = Track([0.7], [[1.0, -2.0, 3.0]], interpolation, **tan)
    out = tr.evaluate([-1.0, 0.7, 9.0])
    np.testing.assert_array_equal(out, [[1.0, -2.0, 3.0]] * 3)
    qtan = {k: [[1.0, 1.0, 1.0, 1.0]] for k in tan}
    rot = Track([0.7], [[0.0, 0.0, 2.0, 0.0]], interpolation, True, **qtan)
    np.testing.assert_allclose(rot.evaluate([-1.0, 0.7, 9.0]), [[0.0, 0.0, 1.0, 0.0]] * 3, atol=0)


def test_scalar_time_and_weights_width():
    tr = Track([0.0, 1.0], [[0.0, 1.0, 2.0, 3.0, 4.0], [1.0, 1.0, 1.0, 1.0, 1.0]], "LINEAR")
    out = evaluate(tr, 0.5)
    assert out.shape == (1, 5)
    np.testing.assert_allclose(out[0], [0.5, 1.0, 1.5, 2.0, 2.5])
    assert (tr.keys, tr.start, tr.end) == (2, 0.0, 1.0)


def test_track_validation():
    with pytest.raises(ValueError, match="interpolation"):
        Track([0.0], [[0.0]], "CUBIC")
    with pytest.raises(ValueError, match="at least one key"):
        Track([], np.zeros((0, 3)))
    with pytest.raises(ValueError, match="Expected 2 values, got 3"):
        Track([0.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="tangents"):
        Track([0.0, 1.0], np.zeros((2, 3)), "CUBICSPLINE")
