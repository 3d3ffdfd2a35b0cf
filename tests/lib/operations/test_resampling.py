"""tweenkit.operations.resample core: the frame grid, per-track resampling, rotation finishing.

File I/O is tested elsewhere (tests/lib/io); everything here is arrays in, arrays out.
"""
from __future__ import annotations

import numpy as np
import pytest
from _rot import F32_ANGLE_TOL, F32_NORM_TOL, PROPS, axis_quat, max_angle
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tweenkit.errors import UsageError
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.model.sampling import GRID_MERGE
from tweenkit.model.track_grid import finish_rotations, resample_track
from tweenkit.operations.resample import frame_times

#: Vector (translation) resampling is float64 evaluation, not quantized: a few ulps.
VALUE_TOL = 1e-12

#: lerp (nlerp) and slerp must be told apart on a wide arc: at t = 1/4 of a
#: 170 degree interval they differ by ~6.7 degrees; 1 degree is a safe floor.
METHODS_DIFFER_DEG = 1.0

f32 = np.float32


def f32_ulp(x) -> float:
    """Spacing of float32 numbers at |x|."""
    return float(np.spacing(f32(abs(x))))


def assert_grid(t, t0, t1, fps):
    """Everything frame_times promises, checked for one grid."""
    assert t.dtype == np.float64 and t.ndim == 1
    np.testing.assert_array_equal(t, t.astype(f32))  # float32 numbers, carried as float64
    assert t[0] == f32(t0)
    assert t[-1] == f32(t1)
    if len(t) == 1:
        return
    d = np.diff(t)
    assert np.all(d > 0)
    tol = 2 * f32_ulp(max(abs(t0), abs(t1)))  # each end of an interval rounds by <= half an ulp
    np.testing.assert_allclose(d[:-1], 1.0 / fps, rtol=0, atol=tol)
    assert d[-1] <= 1.0 / fps * (1 + GRID_MERGE) + tol  # an end this close to a frame replaced it
    if f32(t1) - f32(t0) > GRID_MERGE / fps:  # else the two ends are all there is
        assert d.min() > GRID_MERGE / fps
    # Interior frames are exactly the float32 grid t0 + k / fps.
    k = np.arange(len(t) - 1)
    np.testing.assert_array_equal(t[:-1], (t0 + k / fps).astype(f32))


# --- frame_times ----------------------------------------------------------------------

@pytest.mark.parametrize("t0, t1, fps, frames", [
    (0.0, 1.0, 30, 31),               # ends on the grid
    (0.0, 1.01, 30, 32),              # ends between grid points: last interval is short
    (0.1, 2.0, 24, 47),               # does not start at 0
    (-1.0, 1.0, 7, 15),               # negative times, 1/7 is not a float
    (0.0, 10.0 / 3.0, 3, 11),         # t1 is the float64 nearest 10/3, the grid point 10 * (1/3) too
    (0.0, 1.0 + 1e-8, 30, 31),        # within 0.1% of a frame of a grid point: that point is the end
    (0.0, 1.0 - 1e-8, 30, 31),        # ... from below
    (0.0, 1.0 + 1e-7, 30, 31),        # 3e-6 frame past, float32-distinct: still the end, not one more
    (0.0, 1.0 - 1e-7, 30, 31),
    (0.0, 1.0 + 4e-5, 30, 32),        # 1.2e-3 frame past: a separate last frame
    (0.0, 1.0 - 4e-5, 30, 31),        # 1.2e-3 frame short: frames 0..29, then the end
    (0.0, 1.0 + 3e-5, 30, 31),        # 0.9e-3 frame past: the end
    (0.0, 1.0 - 3e-5, 30, 31),
    (0.0, 1e-5, 30, 2),               # a whole range under the tolerance: its two ends
    (100.0, 101.0 + 1e-7, 30, 31),    # float32 cannot tell 101 from 101 + 1e-7: one frame, not two
    (1000.0, 1001.0 + 2e-5, 30, 31),  # 6e-4 frame past the grid, but the same float32 number
    (0.0, 1.0, 1e6, 1_000_001),       # fine but legal: 1 us frames, float32 resolves them near 1 s
])
def test_frame_times_table(t0, t1, fps, frames):
    t = frame_times(t0, t1, fps)
    assert len(t) == frames
    assert_grid(t, t0, t1, fps)


@PROPS
@given(st.floats(-100.0, 100.0, allow_subnormal=False), st.floats(0.0, 60.0, allow_subnormal=False),
       st.sampled_from([1.0, 12.0, 23.976, 24.0, 25.0, 29.97, 30.0, 48.0, 60.0, 120.0, 240.0]))
def test_frame_times_properties(t0, span, fps):
    t1 = t0 + span
    t = frame_times(t0, t1, fps)
    assert_grid(t, t0, t1, fps)
    # As many frames as grid points below the end, plus the end (give or take the snap at the end).
    assert abs(len(t) - (np.ceil(span * fps) + 1)) <= 1


def f32_steps(x, n: int) -> float:
    """The float32 number ``n`` steps from float32(x) (negative: below)."""
    v = f32(x)
    for _ in range(abs(n)):
        v = np.nextafter(v, f32(np.inf if n > 0 else -np.inf))
    return float(v)


def assert_end_replaces(t, t0, t1, fps, frames):
    """Issue #20: strictly increasing float32 times ending exactly at float32(t1), no two
    within GRID_MERGE of a frame, and exactly the grid's ``frames``."""
    np.testing.assert_array_equal(t, t.astype(f32))
    assert t[0] == f32(t0) and t[-1] == f32(t1)
    assert np.all(np.diff(t) > GRID_MERGE / fps)
    assert len(t) == frames


@pytest.mark.parametrize("fps", [24.0, 30.0, 60.0])
@pytest.mark.parametrize("k", [1, 7, 24, 100, 101, 127, 1000, 7201])
@pytest.mark.parametrize("steps", [-3, -2, -1, 0, 1, 2, 3])
@pytest.mark.parametrize("t0", [0.0, 0.25, -1.5])
def test_end_a_float32_rounding_off_a_frame_replaces_it(t0, k, fps, steps):
    # Exporters accumulating frame times in float32 end a few float32 steps off frame k
    # (gltfpack's Robot_Dance ends at 3.3333335, frame 100 at 30 fps is 3.3333333).
    # Past 5 minutes (k = 7201 at 24 fps) a float32 step is 3e-5 s, 0.7 of the tolerance at
    # 24 fps: two steps past frame k are a frame of their own.
    t0 = float(f32(t0))
    grid_k = float(f32(t0 + k / fps))
    t1 = f32_steps(grid_k, steps)
    past = t1 - grid_k > GRID_MERGE / fps
    assert past == (k == 7201 and (steps == 3 or steps == 2 and fps == 24.0))  # the table is what it says
    t = frame_times(t0, t1, fps)
    assert_end_replaces(t, t0, t1, fps, k + 1 + past)
    np.testing.assert_array_equal(t[:-1], (t0 + np.arange(k + past) / fps).astype(f32))


def test_robot_dance_end_of_issue_20():
    t = frame_times(0.0, float(f32(3.3333335)), 30.0)
    assert len(t) == 101 and t[-1] == f32(3.3333335) and t[-2] == f32(99 / 30)


@PROPS
@given(st.floats(-100.0, 100.0, allow_subnormal=False), st.floats(0.0, 60.0, allow_subnormal=False),
       st.one_of(st.sampled_from([24.0, 30.0, 60.0]), st.floats(1.0, 240.0)),
       st.integers(-3, 3))
def test_frame_times_end_near_a_frame_properties(t0, span, fps, steps):
    # Random ranges and rates, the end nudged a few float32 steps: exactly the grid points
    # more than GRID_MERGE of a frame below the end, then the end.
    t0 = float(f32(t0))
    t1 = f32_steps(t0 + span, steps)
    if t1 < t0:
        t1 = t0
    t = frame_times(t0, t1, fps)
    assert_grid(t, t0, t1, fps)
    if f32(t1) == f32(t0):
        assert len(t) == 1
        return
    x = (t1 - t0) * fps - GRID_MERGE  # grid points k < x are kept
    slack = 4 * f32_ulp(max(abs(t0), abs(t1))) * fps  # float32 rounding of t_k and the end
    expected = {max(int(np.ceil(x)), 1) + 1}
    if abs(x - round(x)) < slack:  # on the boundary: either side of it is right
        expected |= {max(int(round(x)), 1) + 1, max(int(round(x)) + 1, 1) + 1}
    assert len(t) in expected


@pytest.mark.parametrize("t0, t1", [(0.5, 0.5), (-3.0, -3.0), (0.0, 0.0)])
def test_frame_times_zero_length_range_is_one_frame(t0, t1):
    np.testing.assert_array_equal(frame_times(t0, t1, 30), [f32(t0)])


@pytest.mark.parametrize("t0, t1, fps", [
    (0.0, 1.0, 1e9), (0.0, 1.0, 1e12), (0.0, 10.0, 1e8), (-10.0, 1.0, 1e8),
    (1000.0, 1000.0001, 1e15), (1e6, 1e6 + 1.0, 1000.0),
])
def test_frame_times_absurd_fps_is_a_usage_error(t0, t1, fps):
    # Also quick: the check must come before a grid of 1e12 frames is allocated.
    with pytest.raises(UsageError, match="too fine for float32"):
        frame_times(t0, t1, fps)


@pytest.mark.parametrize("fps", [0, -24, float("nan"), float("inf"), "thirty"])
def test_frame_times_rejects_non_positive_fps(fps):
    with pytest.raises(UsageError, match="fps"):
        frame_times(0.0, 1.0, fps)


# --- sources ----------------------------------------------------------------------------

#: Key times exactly on a 20 fps grid (multiples of 0.05 that float32 holds exactly
#: after t0 + k / fps rounding), non-uniform spacing.
GRID_KEY_TIMES = np.array([0.0, 0.5, 0.75, 1.25, 2.0])
GRID_FPS = 20.0


def linear_rotation_track(times, keys):
    return Track(times, keys, "LINEAR", True)


def mixed_keys():
    """Keys with a wide interval (170 deg), a sign flip, a small step and a half-turn-ish step."""
    return np.array([
        axis_quat([0, 0, 1], 0.0),
        axis_quat([0, 0, 1], np.radians(170.0)),
        -axis_quat([0.2, 1.0, 0.1], 2.0),          # opposite hemisphere
        -axis_quat([0.2, 1.0, 0.1], 2.05),
        axis_quat([1.0, -0.3, 0.4], 2.8),
    ])


def gimbal_keys(n=40, seed=3):
    """The bench's near-gimbal path as arrays: XYZ pitch up to 89.5 deg, yaw and roll swinging."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 8.0, n))
    t[0] = 0.0
    ang = np.stack([1.5 * np.sin(1.3 * t + 0.4), np.radians(89.5) * np.sin(0.5 * t + 1.0),
                    2.0 * np.sin(0.7 * t + 2.0)], axis=-1)
    return t.astype(f32).astype(np.float64), Rotation.from_euler("xyz", ang).as_quat()


def assert_finished(q):
    """Unit length and hemisphere-continuous, as every resampled rotation track must be. Neighbours
    whose dot product is zero within float32 rounding (rotations 180 degrees apart) lie in both
    hemispheres at once: either sign is continuous."""
    assert np.all(np.abs(Q.norm(q) - 1.0) < F32_NORM_TOL)
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) >= -np.finfo(np.float32).eps)


# --- resample_track: auto -----------------------------------------------------------------

@pytest.mark.parametrize("keys_and_times", ["mixed", "gimbal", "flips"])
@pytest.mark.parametrize("fps", [24.0, 60.0])
def test_auto_linear_rotation_equals_source_curve(keys_and_times, fps):
    if keys_and_times == "mixed":
        times, keys = np.array([0.0, 0.3, 0.71, 1.0, 1.9]), mixed_keys()
    elif keys_and_times == "gimbal":
        times, keys = gimbal_keys()
    else:  # q, -q alternating: a constant curve that naive interpolation spins through 360 deg
        q = axis_quat([0.3, -0.5, 0.8], 1.3)
        times, keys = np.arange(6) * 0.37, np.array([q, -q] * 3)
    src = linear_rotation_track(times, keys)
    t = frame_times(src.start, src.end, fps)
    out, how = resample_track(src, t)
    assert how == "slerp"
    assert out.interpolation == "LINEAR" and out.rotation
    np.testing.assert_array_equal(out.times, t)
    assert max_angle(out.values, src.evaluate(t)) <= F32_ANGLE_TOL
    assert_finished(out.values)
    assert out.meta["source_interpolation"] == "LINEAR" and out.meta["keys_in"] == len(times)


def test_auto_flips_resample_to_one_rotation():
    q = axis_quat([0.3, -0.5, 0.8], 1.3)
    src = linear_rotation_track([0.0, 0.5, 1.0, 1.5], np.array([q, -q, q, -q]))
    out, _ = resample_track(src, frame_times(0.0, 1.5, 30))
    assert max_angle(out.values, np.broadcast_to(q, out.values.shape)) <= F32_ANGLE_TOL
    assert_finished(out.values)


# --- resample_track: explicit methods ----------------------------------------------------

@pytest.mark.parametrize("method", ["slerp", "lerp", "euler"])
def test_methods_agree_with_source_at_key_times(method):
    src = linear_rotation_track(GRID_KEY_TIMES, mixed_keys())
    t = frame_times(src.start, src.end, GRID_FPS)
    assert set(GRID_KEY_TIMES) <= set(t)  # the keys are grid points
    out, how = resample_track(src, t, method, "XYZ")
    assert how == method
    on_key = np.isin(t, GRID_KEY_TIMES)
    assert max_angle(out.values[on_key], src.values) <= F32_ANGLE_TOL
    assert_finished(out.values)


@pytest.mark.parametrize("method", ["slerp", "lerp", "euler"])
def test_methods_on_a_near_gimbal_path(method):
    times, keys = gimbal_keys()
    src = linear_rotation_track(times, keys)
    t = np.union1d(frame_times(src.start, src.end, 30.0), times)  # grid plus the key times
    out, _ = resample_track(src, t, method, "XYZ")
    assert np.all(np.isfinite(out.values))
    assert_finished(out.values)
    on_key = np.isin(t, times)
    assert max_angle(out.values[on_key], keys) <= F32_ANGLE_TOL


def test_slerp_method_equals_auto():
    src = linear_rotation_track([0.0, 0.3, 0.71, 1.0, 1.9], mixed_keys())
    t = frame_times(src.start, src.end, 30.0)
    a, _ = resample_track(src, t, "auto")
    s, _ = resample_track(src, t, "slerp")
    assert max_angle(a.values, s.values) <= F32_ANGLE_TOL


def test_lerp_is_nlerp_and_differs_from_slerp_on_a_wide_arc():
    q0, q1 = axis_quat([0, 0, 1], 0.0), axis_quat([0, 0, 1], np.radians(170.0))
    src = linear_rotation_track([0.0, 1.0], np.array([q0, -q1]))  # second key in the other hemisphere
    t = frame_times(0.0, 1.0, 4.0)  # 0, 1/4, 1/2, 3/4, 1
    lerp, _ = resample_track(src, t, "lerp")
    slerp, _ = resample_track(src, t, "slerp")
    # Per-sample reference: normalize((1 - s) q0 + s q1) along the short arc.
    ref = np.array([((1 - s) * q0 + s * q1) / np.linalg.norm((1 - s) * q0 + s * q1) for s in t])
    assert max_angle(lerp.values, ref) <= F32_ANGLE_TOL
    gap = np.degrees(Q.angle(lerp.values, slerp.values))
    assert gap[0] <= 1e-3 and gap[-1] <= 1e-3 and gap[2] <= 1e-3  # ends and midpoint agree
    assert gap[1] > METHODS_DIFFER_DEG and gap[3] > METHODS_DIFFER_DEG


@pytest.mark.parametrize("order", ["XYZ", "ZXY"])
def test_euler_method_interpolates_unwrapped_angles(order):
    # Yaw (the last axis in XYZ, the first in ZXY) runs past 180 degrees, so unwrapping matters;
    # the middle angle stays far from lock.
    deg = np.array([[10.0, 20.0, 30.0], [40.0, -10.0, 170.0], [-20.0, 30.0, 250.0], [0.0, 0.0, 300.0]])
    if order == "ZXY":
        deg = deg[:, [2, 0, 1]]
    keys = Rotation.from_euler(order.lower(), deg, degrees=True).as_quat()
    times = np.array([0.0, 0.5, 1.0, 2.0])
    src = linear_rotation_track(times, keys)
    t = frame_times(0.0, 2.0, 10.0)
    out, how = resample_track(src, t, "euler", order)
    assert how == "euler"
    # Reference: scipy's angles, unwrapped, interpolated linearly per sample, recomposed.
    ang = np.unwrap(Rotation.from_quat(keys).as_euler(order.lower()), axis=0)
    ref_ang = np.stack([np.interp(t, times, ang[:, i]) for i in range(3)], axis=-1)
    ref = Rotation.from_euler(order.lower(), ref_ang).as_quat()
    assert max_angle(out.values, ref) <= F32_ANGLE_TOL
    # And it is a different path from slerp between keys.
    slerp, _ = resample_track(src, t, "slerp")
    assert np.degrees(Q.angle(out.values, slerp.values)).max() > METHODS_DIFFER_DEG


def test_single_key_rotation_with_a_method():
    q = axis_quat([1, 1, 0], 0.4)
    src = linear_rotation_track([0.5], q[None])
    for method in ("auto", "slerp", "lerp", "euler"):
        out, _ = resample_track(src, np.array([0.5]), method)
        assert out.keys == 1 and Q.angle(out.values[0], q) <= F32_ANGLE_TOL


# --- resample_track: other interpolations and paths ------------------------------------------

@pytest.mark.parametrize("method", ["auto", "slerp", "lerp", "euler"])
def test_step_stays_step(method):
    keys = mixed_keys()
    src = Track([0.0, 0.3, 0.71, 1.0, 1.9], keys, "STEP", True)
    t = frame_times(0.0, 1.9, 30.0)
    out, how = resample_track(src, t, method)
    assert how == "step" and out.interpolation == "STEP"
    assert max_angle(out.values, src.evaluate(t)) <= F32_ANGLE_TOL
    assert_finished(out.values)
    vec = Track([0.0, 0.3, 1.9], [[0.0, 0, 0], [1.0, 2, 3], [4.0, 5, 6]], "STEP")
    vout, vhow = resample_track(vec, t, method)
    assert vhow == "step" and vout.interpolation == "STEP"
    np.testing.assert_array_equal(vout.values, vec.evaluate(t))


@pytest.mark.parametrize("method", ["auto", "slerp"])
def test_cubicspline_becomes_linear(method):
    rng = np.random.default_rng(11)
    times = np.array([0.0, 0.4, 1.0, 1.7])
    keys = Q.unflip(Q.normalize(rng.normal(size=(4, 4))))
    tan_in, tan_out = rng.normal(size=(2, 4, 4)) * 0.5
    src = Track(times, keys, "CUBICSPLINE", True, in_tangents=tan_in, out_tangents=tan_out)
    t = frame_times(0.0, 1.7, 30.0)
    out, how = resample_track(src, t, method)
    assert how == "cubicspline"
    assert out.interpolation == "LINEAR" and out.in_tangents is None and out.out_tangents is None
    # The grid values are the (normalized) Hermite curve, written from the spec here.
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    td = times[k + 1] - times[k]
    s = ((t - times[k]) / td)[:, None]
    p = ((2 * s**3 - 3 * s**2 + 1) * keys[k] + td[:, None] * (s**3 - 2 * s**2 + s) * tan_out[k]
         + (-2 * s**3 + 3 * s**2) * keys[k + 1] + td[:, None] * (s**3 - s**2) * tan_in[k + 1])
    assert max_angle(out.values, p / np.linalg.norm(p, axis=-1, keepdims=True)) <= F32_ANGLE_TOL
    assert_finished(out.values)


@pytest.mark.parametrize("method", ["auto", "slerp", "euler"])
def test_translation_is_lerped(method):
    times = np.array([0.0, 0.25, 1.0, 1.1])
    vals = np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 0.5], [3.0, 3.0, 3.0], [-1.0, 0.0, 10.0]])
    src = Track(times, vals, "LINEAR", False)
    t = frame_times(0.0, 1.1, 24.0)
    out, how = resample_track(src, t, method)
    assert how == "lerp" and out.interpolation == "LINEAR" and not out.rotation
    ref = np.stack([np.interp(t, times, vals[:, i]) for i in range(3)], axis=-1)
    np.testing.assert_allclose(out.values, ref, rtol=0, atol=VALUE_TOL)


# --- finish_rotations ------------------------------------------------------------------------

@PROPS
@given(st.lists(st.tuples(*[st.floats(-2.0, 2.0, allow_subnormal=False)] * 4), min_size=1, max_size=20)
       .map(np.array))
def test_finish_rotations(q):
    out = finish_rotations(q)
    assert out.shape == q.shape
    assert_finished(out)
    n = np.linalg.norm(q, axis=-1)
    ok = n >= 1e-6
    assert max_angle(out[ok], q[ok] / n[ok, None]) <= F32_ANGLE_TOL if ok.any() else True
    # Zero-length input becomes the identity (reported upstream as data, never raised here).
    assert np.all(np.abs(out[n == 0.0]) == [0.0, 0.0, 0.0, 1.0])


def test_finish_rotations_survives_float32_round_trip():
    q = Q.unflip(Q.normalize(np.random.default_rng(2).normal(size=(50, 4))))
    out = finish_rotations(q * np.where(np.arange(50) % 3, 1.0, -1.0)[:, None])
    stored = out.astype(f32).astype(np.float64)  # what a writer puts in the file
    assert_finished(stored)
    assert max_angle(stored, q) <= F32_ANGLE_TOL
