"""The batched kernels equal the reference curve evaluation (glTF Appendix C)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track, bracket
from tweenkit.model.kernels import (
    Brackets,
    evaluate_linear_many,
    finish_rotations,
    nlerp_inplace,
    slerp_inplace,
)

#: float32 keys and a float32 kernel: ~1e-5 degrees; the spec bound used everywhere is 1e-3.
F32_DEG = 1e-3


def _rot_track(rng, keys, t0=0.0, t1=3.0, dtype=np.float32):
    t = np.sort(rng.uniform(t0, t1, keys))
    t[0], t[-1] = t0, t1
    t = np.unique(t.astype(np.float32)).astype(np.float64)
    q = Q.normalize(rng.normal(size=(len(t), 4)))
    return Track(t, q.astype(dtype), "LINEAR", True)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_slerp_kernel_matches_reference(dtype):
    rng = np.random.default_rng(4)
    a = Q.normalize(rng.normal(size=(20000, 4)))
    b = Q.normalize(rng.normal(size=(20000, 4)))
    keep = np.abs(np.sum(a * b, axis=1)) > 1e-3   # exactly 180 degrees apart has two short arcs
    a, b = a[keep], b[keep]
    s = rng.random(len(a))
    ref = Q.slerp(a, b, s)
    got = slerp_inplace(a.astype(dtype), b.astype(dtype), s)
    tol = F32_DEG if dtype == np.float32 else 1e-9
    assert np.degrees(Q.angle(ref, got.astype(np.float64))).max() < tol
    # Exactly the first key at s = 0, and tiny angles stay finite.
    a32 = a[:100].astype(dtype)
    assert np.array_equal(slerp_inplace(a32.copy(), b[:100].astype(dtype), np.zeros(100)), a32)
    near = Q.normalize(a[:100] + 1e-9)
    out = slerp_inplace(a[:100].astype(dtype), near.astype(dtype), np.full(100, 0.3))
    assert np.all(np.isfinite(out)) and np.allclose(np.linalg.norm(out, axis=1), 1, atol=1e-6)


def test_nlerp_kernel_matches_reference():
    rng = np.random.default_rng(5)
    a = Q.normalize(rng.normal(size=(5000, 4)))
    b = Q.normalize(rng.normal(size=(5000, 4)))
    s = rng.random(5000)
    got = nlerp_inplace(a.copy(), b.copy(), s)
    assert np.degrees(Q.angle(Q.nlerp(a, b, s), got)).max() < 1e-9


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(0, 10_000), st.integers(2, 40), st.integers(1, 6), st.booleans())
def test_batched_rotations_equal_the_spec_curve(seed, keys, channels, shared):
    rng = np.random.default_rng(seed)
    tracks = [_rot_track(rng, keys, t0=rng.uniform(0, 1), t1=rng.uniform(1.5, 4)) for _ in range(channels)]
    if shared:  # channels sharing one time array (one accessor) take the shared path
        base = tracks[0].times
        tracks = [Track(base, Q.normalize(rng.normal(size=(len(base), 4))).astype(np.float32), "LINEAR", True)
                  for _ in range(channels)]
        assert all(tr.times is base for tr in tracks)
    t = np.linspace(-0.5, 4.5, 97)
    for tr, got in zip(tracks, evaluate_linear_many(tracks, t)):
        ref = tr.evaluate(t)
        assert np.degrees(Q.angle(ref, got.astype(np.float64))).max() < F32_DEG


def test_batched_vectors_and_clamping():
    rng = np.random.default_rng(2)
    tracks = [Track(np.array([0.5, 1.0, 2.5]), rng.normal(size=(3, 3)), "LINEAR", False) for _ in range(3)]
    t = np.array([0.0, 0.5, 0.75, 1.0, 2.0, 2.5, 9.0])
    for tr, got in zip(tracks, evaluate_linear_many(tracks, t)):
        assert np.allclose(got, tr.evaluate(t), atol=1e-12)
        assert np.array_equal(got[0], tr.values[0]) and np.array_equal(got[-1], tr.values[-1])
        assert np.array_equal(got[3], tr.values[1])  # a key time returns the key itself
    # Several frames beyond each end, and an unsorted grid, clamp exactly too.
    for grid in (np.array([-3.0, -1.0, 0.5, 1.7, 2.5, 4.0, 9.0]), np.array([9.0, 0.0, 1.7, -1.0, 2.5, 0.5])):
        for tr, got in zip(tracks, evaluate_linear_many(tracks, grid)):
            assert np.allclose(got, tr.evaluate(grid), atol=1e-12)
            ends = (grid <= 0.5) | (grid >= 2.5)
            assert np.array_equal(got[ends], tr.evaluate(grid)[ends])


def test_finish_rotations_unit_and_continuous():
    rng = np.random.default_rng(9)
    q = Q.normalize(rng.normal(size=(5, 50, 4))) * rng.uniform(0.5, 2, size=(5, 50, 1))
    q[:, 1::2] *= -1
    out = finish_rotations(q.copy(), axis=1)
    assert out.dtype == np.float32
    assert np.allclose(np.linalg.norm(out, axis=2), 1, atol=1e-6)
    assert np.all(np.sum(out[:, 1:] * out[:, :-1], axis=2) >= 0)
    assert np.degrees(Q.angle(Q.normalize(q), out.astype(np.float64))).max() < F32_DEG


def _assert_brackets_equal_the_single_track_bracket(times_list, t):
    b = Brackets(times_list, t)
    for i, x in enumerate(times_list):
        k, s = bracket(x, t)
        assert np.array_equal(b.local[i], k)
        assert np.allclose(b.s[i], s, atol=1e-12, rtol=0)
        assert b.first[i] == x[0] and b.last[i] == x[-1]


@settings(max_examples=80, deadline=None, derandomize=True)
@given(st.integers(0, 10_000), st.integers(2, 30), st.integers(1, 8), st.integers(1, 60), st.booleans(),
       st.booleans())
def test_brackets_equal_the_single_track_bracket(seed, keys, arrays, frames, repeats, shuffled):
    """Both counting strategies (few long arrays, many short ones), repeated key times
    (zero-length intervals), frames on keys and outside the range, and unsorted frames."""
    rng = np.random.default_rng(seed)
    times_list = []
    for _ in range(arrays):
        x = np.sort(rng.uniform(-1, 3, keys))
        if repeats:
            x[1::3] = x[::3][:len(x[1::3])]   # zero-length intervals
            x = np.sort(x)
        times_list.append(x)
    t = np.sort(np.concatenate([rng.uniform(-2, 4, frames), rng.choice(np.concatenate(times_list), 3)]))
    if shuffled:
        t = rng.permutation(t)
    _assert_brackets_equal_the_single_track_bracket(times_list, t)


@pytest.mark.parametrize("seed", range(6))
def test_brackets_in_small_row_blocks(monkeypatch, seed):
    """Rows worked a few at a time (a tiny block), long and short rows mixed so blocks
    take both counting strategies: the same result as one row at a time."""
    import tweenkit.model.kernels as K

    monkeypatch.setattr(K, "BRACKET_BLOCK", 24)
    rng = np.random.default_rng(seed)
    times_list = [np.sort(rng.uniform(-1, 3, k)) for k in rng.choice([2, 3, 7, 40, 90], 25)]
    t = np.sort(np.concatenate([rng.uniform(-2, 4, int(rng.integers(1, 12))), times_list[0][:2]]))
    if seed % 2:
        t = rng.permutation(t)
    _assert_brackets_equal_the_single_track_bracket(times_list, t)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(0, 10_000), st.integers(2, 30), st.integers(1, 5), st.booleans(), st.booleans())
def test_evaluate_tracks_equals_the_batched_slerp_bit_for_bit(seed, keys, arrays, shuffled, near):
    """Tracks grouped by shared time array (rotations and vectors, several widths): the same
    bits as evaluate_linear_many, including clamped frames, an unsorted grid and arcs too
    short to divide by; non-batchable tracks evaluate as the spec curve."""
    from tweenkit.model.kernels import evaluate_tracks

    rng = np.random.default_rng(seed)
    tracks = {}
    for a in range(arrays):
        x = np.unique(np.round(np.sort(rng.uniform(0, 3, keys)), 2))
        if len(x) < 2:
            x = np.array([0.0, 1.0])
        for c in range(int(rng.integers(1, 4))):
            q = Q.normalize(rng.normal(size=(len(x), 4)))
            if near:
                q[1::2] = Q.normalize(q[::2][:len(q[1::2])] + 1e-9)   # sin(theta) ~ 0
            tracks[(a, c, "rotation")] = Track(x, q.astype(np.float32), "LINEAR", True)
            tracks[(a, c, "translation")] = Track(x, rng.normal(size=(len(x), 3)).astype(np.float32))
        tracks[(a, "weights")] = Track(x, rng.normal(size=(len(x), 2)))
    tracks["step"] = Track([0.0, 1.0], [[1.0], [2.0]], "STEP")
    tracks["single"] = Track([0.5], [[0.0, 0.0, 0.0, 1.0]], "LINEAR", True)
    t = np.linspace(-0.5, 3.5, 61)
    if shuffled:
        t = rng.permutation(t)
    got = evaluate_tracks(tracks, t)
    assert got.keys() == tracks.keys()
    for key, tr in tracks.items():
        want = evaluate_linear_many([tr], t, dtype=np.float64)[0] if len(tr.times) > 1 and \
            tr.interpolation == "LINEAR" else tr.evaluate(t)
        assert got[key].dtype == np.float64 and got[key].shape == want.shape
        assert np.array_equal(got[key], want) and np.array_equal(np.signbit(got[key]), np.signbit(want)), key
