"""The screened gimbal analysis (tweenkit.measurement.gimbal_screen) against the dense reference.

:func:`gimbal._analyze_screened` (what :func:`gimbal.analyze_track` runs on tracks that
are not chains of unit slerp arcs) works the exact figures only on the samples the float32
screens keep; :func:`gimbal.analyze_dense` works them on every dense sample. The two must
agree exactly (every field, every bit), and the pieces the screened path relies on are
checked on their own: exact values on a subset are the same bits as on the whole set, the
screens' float32 error is far below their slack, and the counting shortcuts give the same
integers as the binary searches they replace.
"""
from __future__ import annotations

import numpy as np
import pytest
from helpers import make_scene
from scipy.spatial.transform import Rotation

import tweenkit as tk
from tweenkit.maths import quat as Q
from tweenkit.maths.euler import ORDERS
from tweenkit.measurement import gimbal as G
from tweenkit.measurement import gimbal_arcs as A
from tweenkit.measurement import gimbal_screen as S
from tweenkit.model.arrays import count_below, sorted_unique
from tweenkit.model.curves import Track
from tweenkit.model.sampling import GRID_MERGE, _anchors, dense_times
from tweenkit.model.track_grid import euler_keys, resample_track


def fields(results) -> list[dict]:
    return [{k: v for k, v in vars(r).items() if k != "samples"} for r in results]


def screened(track: Track, orders=ORDERS, margin_deg: float = 10.0, window: float = G.FLIP_WINDOW):
    """The screened path on any track (analyze_track takes it for tracks the closed form of
    :mod:`tweenkit.measurement.gimbal_arcs` does not apply to), the dense one where it cannot."""
    t = dense_times([track.times])
    curve = S.Curve(track, t)
    if curve.q is None:
        return G.analyze_dense(track, t, tuple(orders), margin_deg, window)
    return G._analyze_screened(curve, tuple(orders), margin_deg, window)


def assert_same(track: Track, orders=ORDERS, margin_deg: float = 10.0, window: float = G.FLIP_WINDOW):
    t = dense_times([track.times])
    ref = G.analyze_dense(track, t, tuple(orders), margin_deg, window)
    assert fields(screened(track, orders, margin_deg, window)) == fields(ref)
    if not A.closed_form_applies(track):   # analyze_track takes the screened path itself
        got = G.analyze_track(track, G.GimbalOptions(orders=orders, margin_deg=margin_deg, flip_window=window))
        assert fields(got) == fields(ref)


def wandering(seed: int) -> Track:
    """A rotation track of a random kind: wandering, through lock, constant, hemisphere flips."""
    r = np.random.default_rng(seed)
    keys = int(r.integers(2, 60))
    t = np.sort(r.uniform(0, r.uniform(0.1, 5), keys))
    t[0] = 0.0
    if seed % 5 == 0:   # through XYZ's lock and back
        q = Rotation.from_euler("xyz", np.c_[r.normal(size=keys), np.linspace(-100, 100, keys),
                                             r.normal(size=keys)], degrees=True).as_quat()
    else:
        q = Rotation.from_rotvec(np.cumsum(r.normal(scale=r.choice([0.05, 0.35, 1.5]), size=(keys, 3)),
                                           axis=0)).as_quat()
    if seed % 3 == 0:
        q[::2] *= -1
    if seed % 7 == 0:
        q[:] = q[0]
    interp = ("LINEAR", "LINEAR", "STEP", "CUBICSPLINE")[seed % 4]
    kw = {}
    if interp == "CUBICSPLINE":
        kw = dict(in_tangents=r.normal(scale=0.1, size=q.shape), out_tangents=r.normal(scale=0.1, size=q.shape))
    return Track(t, q.astype(np.float32) if seed % 2 else q, interp, rotation=True, **kw)


@pytest.mark.parametrize("seed", range(60))
def test_screened_equals_dense_on_random_tracks(seed):
    assert_same(wandering(seed), margin_deg=(0.0, 1.0, 10.0, 45.0, 89.0, 90.0)[seed % 6])


@pytest.mark.parametrize("window", [1e-4, 1 / 30, 1.0])
def test_screened_equals_dense_for_flip_windows(window):
    for seed in (1, 5, 10):
        assert_same(wandering(seed), window=window)


def test_screened_equals_dense_at_and_through_exact_lock():
    """Keys exactly at ±90° (singular frames, whose first angle is read from another matrix)."""
    b = np.array([0.0, 90.0, 90.0, -90.0, 45.0, -90.0, 90.0])
    q = Rotation.from_euler("xyz", np.c_[np.linspace(0, 50, 7), b, np.linspace(0, -80, 7)], degrees=True).as_quat()
    tr = Track(np.linspace(0, 2, 7), q, "LINEAR", rotation=True)
    for margin in (0.0, 10.0):
        assert_same(tr, margin_deg=margin)


def test_screened_equals_dense_on_short_tracks():
    q = Rotation.from_euler("xyz", [[10, 89.9, 0], [0, 0, 30]], degrees=True).as_quat()
    assert_same(Track([0.0], q[:1], "LINEAR", rotation=True))
    assert_same(Track([0.0, 1e-3], q, "LINEAR", rotation=True))
    assert_same(Track([0.0, 0.0, 1.0], np.r_[q, q[:1]], "LINEAR", rotation=True))   # a repeated key time


def test_unscreenable_keys_use_the_dense_path():
    """Keys far from unit length are not screened (and still agree); a curve that is not
    finite is not screened either (the loaders refuse such keys before the analysis)."""
    q = Rotation.from_euler("xyz", [[10, 80, 0], [0, 0, 30], [5, -70, 3]], degrees=True).as_quat()
    t = np.array([0.0, 0.5, 1.0])
    scaled = Track(t, q * np.array([[1.0], [3.0], [0.5]]), "LINEAR", rotation=True)
    assert not S.Curve(scaled, dense_times([t])).linear
    assert_same(scaled)
    nan = Track(t, np.where(np.arange(4) == 0, np.nan, q), "STEP", rotation=True)
    assert S.Curve(nan, dense_times([t])).q is None


@pytest.fixture(scope="module")
def flips_scene(tmp_path_factory):
    path = make_scene(tmp_path_factory.mktemp("screen"), "f.glb", "--nodes", "12", "--keys", "120",
                      "--duration", "6", "--flips", "--gimbal-every", "3", "--translations")
    return tk.load(path)


def test_screened_equals_dense_on_a_flips_and_lock_scene(flips_scene):
    tracks = [c.track for c in flips_scene.animations[0].channels if c.path == "rotation"]
    assert tracks
    for tr in tracks:
        assert_same(tr)
        assert_same(tr, orders=("ZXY",), margin_deg=30.0)


# --- the pieces -------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_exact_on_a_subset_is_the_same_bits(seed):
    tr = wandering(seed)
    t = dense_times([tr.times])
    full = Q.normalize(tr.evaluate(t), return_mask=True)[0]
    idx = np.sort(np.random.default_rng(seed).choice(len(t), size=min(len(t), 37), replace=False))
    sub = S.Curve(tr, t).exact(idx)
    assert sub.tobytes() == full[idx].tobytes()


@pytest.mark.parametrize("seed", [1, 3, 5, 9, 11, 15])
def test_float32_curve_error_is_far_below_the_slack(seed):
    tr = wandering(seed)
    t = dense_times([tr.times])
    exact = Q.normalize(tr.evaluate(t), return_mask=True)[0]
    approx = S.Curve(tr, t).q.T.astype(np.float64)
    err = np.minimum(np.abs(approx - exact).max(axis=1), np.abs(approx + exact).max(axis=1)).max()
    assert err < S.SLACK / 10


def test_matrix_entries_match_the_rotation_matrix():
    q = Rotation.random(500, random_state=4).as_quat()
    m = Q.to_matrix(q)
    entries = S.Entries(q.T.astype(np.float32))
    for r in range(3):
        for c in range(3):
            np.testing.assert_allclose(entries[r, c], m[:, r, c], atol=1e-6)


def window_reference(t, window):
    return np.minimum(np.searchsorted(t, t[1:] - window, side="left"), np.arange(len(t) - 1))


@pytest.mark.parametrize("n", [1, 2, 3, 10, 100, 2000])
def test_window_start_counts_as_the_binary_search(n):
    rng = np.random.default_rng(n)
    for t in (np.sort(rng.uniform(0, 3, n)), np.round(np.sort(rng.uniform(0, 1, n)), 2), np.linspace(0, 1, n)):
        for window in (1e-9, 1 / 30, 0.5, 100.0):      # 0.5 s of 2000 samples: past WINDOW_SHIFTS
            assert np.array_equal(G._window_start(t, window), window_reference(t, window))


def test_count_below_is_searchsorted():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = np.sort(np.round(rng.uniform(0, 1, rng.integers(1, 40)), 2))
        q = np.sort(np.round(rng.uniform(-0.1, 1.1, rng.integers(1, 90)), 2))
        assert np.array_equal(count_below(a, q), np.searchsorted(a, q))


def dense_reference(key_times, rate):
    """dense_times as it was: binary searches and the default sort."""
    anchors, lo, hi, n = _anchors(key_times, None, None, rate)
    grid = np.linspace(lo, hi, n + 1)
    right = np.searchsorted(anchors, grid)
    gap = np.minimum(np.abs(grid - anchors[np.maximum(right - 1, 0)]),
                     np.abs(anchors[np.minimum(right, len(anchors) - 1)] - grid))
    t = sorted_unique(np.concatenate([anchors, grid[gap > GRID_MERGE / rate]]))
    return t[(t >= lo) & (t <= hi)]


def test_dense_times_unchanged():
    rng = np.random.default_rng(2)
    for i in range(300):
        k = int(rng.integers(1, 200))
        if i % 3 == 0:
            t = np.sort(rng.uniform(0, rng.uniform(1e-3, 20), k))
        elif i % 3 == 1:
            t = (np.arange(k) / rng.choice([24, 30, 60])).astype(np.float32).astype(np.float64)
        else:
            t = np.full(k, 1.5)
        keys = [t] if i % 2 else [t, np.sort(rng.uniform(t.min(), t.max(), 5))]
        rate = float(rng.choice([240.0, 30.0, 7.3]))
        assert dense_times(keys, rate=rate).tobytes() == dense_reference(keys, rate).tobytes()


def test_euler_keys_passed_in_change_nothing():
    tr = wandering(1)
    t = dense_times([tr.times])
    for order in ("XYZ", "ZXY"):
        a = resample_track(tr, t, "euler", order)[0].values
        b = resample_track(tr, t, "euler", order, euler_keys(tr, order))[0].values
        assert a.tobytes() == b.tobytes()
