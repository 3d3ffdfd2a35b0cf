"""The closed form of the middle Euler angle along slerp arcs (tweenkit.measurement.gimbal_arcs)
against the dense reference (:func:`gimbal.analyze_dense`, every 240 Hz sample, key and midpoint).

The closed form works the continuous curve, the dense reference its samples, so they may
differ only in the direction and by the amount the grid allows (:func:`within_tolerance`):

* every minimum margin is at most the dense one (a deeper point can only be found) and at
  least the dense one minus what the grid can miss (``Arcs.dense_miss``: the largest
  rotation speed times half the largest step), the recommendation likewise;
* the worst time is a point whose margin (evaluated there) is the reported minimum;
* intervals: every dense sample below the threshold lies in a closed-form interval, every
  dense sample inside one is below it (to rounding), and an interval holding no such sample
  fits between two neighbouring samples (a dip the grid stepped over);
* the Euler flips and the euler-vs-slerp figure are the dense ones exactly.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import CORPUS
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import tweenkit as tk
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.maths.euler import ORDERS
from tweenkit.measurement import gimbal as G
from tweenkit.measurement import gimbal_arcs as A
from tweenkit.model.curves import Track
from tweenkit.model.sampling import dense_times

#: Rounding allowance of a margin (degrees) and of a time (seconds).
ROUND_DEG = 1e-9
ROUND_S = 1e-9


def margin_deg_at(track: Track, times, order: str) -> np.ndarray:
    q = Q.normalize(track.evaluate(np.asarray(times, dtype=float)), return_mask=True)[0]
    return np.degrees(E.lock_distance(E.middle_angle(Q.to_matrix(q), order)))


def within_tolerance(track: Track, orders=ORDERS, thr: float = 10.0, window: float = G.FLIP_WINDOW) -> list:
    """The closed-form results of ``track``, after asserting them against the dense reference."""
    assert A.closed_form_applies(track)
    t = dense_times([track.times])
    ref = G.analyze_dense(track, t, tuple(orders), thr, window)
    got = G.analyze_track(track, G.GimbalOptions(orders=orders, margin_deg=thr, flip_window=window))
    miss = np.degrees(A.Arcs(track).dense_miss(t))
    h = float(np.max(np.diff(t))) if len(t) > 1 else 0.0
    for r, g in zip(ref, got):
        for o in ORDERS:
            assert r.margins_deg[o] - miss - ROUND_DEG <= g.margins_deg[o] <= r.margins_deg[o] + ROUND_DEG, (o, track.values.tolist(), track.times.tolist())
        assert r.min_margin_deg - miss - ROUND_DEG <= g.min_margin_deg <= r.min_margin_deg + ROUND_DEG
        assert g.margins_deg[g.order] == g.min_margin_deg
        assert track.start <= g.worst_time <= track.end
        # The curve there (or just before: at a repeated key time the first key is a left limit).
        there = margin_deg_at(track, [g.worst_time, max(g.worst_time - 1e-10, track.start)], g.order)
        assert np.min(np.abs(there - g.min_margin_deg)) < 1e-6
        assert g.recommended_margin_deg == max(g.margins_deg.values()) or \
            g.recommended_margin_deg >= max(g.margins_deg.values()) - G.TIE_DEG
        assert g.flagged == (g.min_margin_deg < thr)
        assert g.euler_flips == r.euler_flips
        assert (g.euler_vs_slerp_deg, g.euler_method_applies) == (r.euler_vs_slerp_deg, r.euler_method_applies)
        m = margin_deg_at(track, t, g.order)
        inside = np.zeros(len(t), dtype=bool)
        for t0, t1 in g.intervals:
            assert t0 <= t1
            strictly = (t > t0 + ROUND_S) & (t < t1 - ROUND_S)
            assert np.all(m[strictly] < thr + ROUND_DEG)
            inside |= (t >= t0 - ROUND_S) & (t <= t1 + ROUND_S)
            if not np.any(m[(t >= t0 - ROUND_S) & (t <= t1 + ROUND_S)] < thr - ROUND_DEG):
                assert t1 - t0 <= h + ROUND_S          # a dip between two samples
        assert np.all(inside[m < thr - ROUND_DEG])
        starts = [a for a, _ in g.intervals]
        assert starts == sorted(starts) and all(b < c for (_, b), (c, _) in zip(g.intervals, g.intervals[1:]))
    return got


# --- strategies --------------------------------------------------------------------------

unit = st.lists(st.floats(-1, 1, allow_nan=False, allow_subnormal=False), min_size=4, max_size=4).map(
    np.array).filter(lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))


@st.composite
def slerp_tracks(draw, min_keys=2, max_keys=8):
    n = draw(st.integers(min_keys, max_keys))
    q = np.array([draw(unit) for _ in range(n)])
    dt = draw(st.lists(st.floats(0.005, 1.0), min_size=n - 1, max_size=n - 1))
    return Track(np.concatenate([[0.0], np.cumsum(dt)]), q, "LINEAR", rotation=True)


@st.composite
def near_lock_tracks(draw):
    """Two or three keys whose slerp passes within ``δ <= 1e-6`` rad of the lock of ``order``,
    at the midpoint of the first arc (``q_mid exp(∓v)``) or off it."""
    order = draw(st.sampled_from(ORDERS))
    delta = draw(st.floats(0.0, 1e-6))
    sign = draw(st.sampled_from([1.0, -1.0]))
    a, c = draw(st.floats(-3, 3)), draw(st.floats(-3, 3))
    q_mid = E.to_quat(np.array([a, sign * (np.pi / 2 - delta), c]), order)
    v = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
    assume(np.linalg.norm(v) > 1e-3)
    half = v / np.linalg.norm(v) * draw(st.floats(1e-3, 1.2))
    at = draw(st.floats(0.05, 0.95))            # where along the arc the lock point lies
    r0 = Rotation.from_rotvec(-2 * at * half).as_quat()
    r1 = Rotation.from_rotvec(2 * (1 - at) * half).as_quat()
    keys = [Q.mul(q_mid, r0), Q.mul(q_mid, r1)]
    if draw(st.booleans()):
        keys.append(draw(unit))
    dts = [draw(st.floats(0.01, 2.0)) for _ in keys[1:]]
    track = Track(np.concatenate([[0.0], np.cumsum(dts)]), np.array(keys), "LINEAR", rotation=True)
    lock_time = at * dts[0]
    return track, order, delta, lock_time


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --- properties -----------------------------------------------------------------------------

@SETTINGS
@given(slerp_tracks(), st.sampled_from([0.0, 5.0, 10.0, 45.0, 89.0]))
def test_closed_form_within_the_dense_tolerance_on_random_arcs(track, thr):
    within_tolerance(track, thr=thr)


@SETTINGS
@given(near_lock_tracks(), st.sampled_from([1e-4, 1.0, 10.0]))
def test_arcs_passing_within_1e_6_of_lock(case, thr):
    track, order, delta, lock_time = case
    got = within_tolerance(track, thr=thr)
    r = got[ORDERS.index(order)]
    # The closed form finds the pass itself (to the keys' float64 rounding), wherever it falls.
    assert r.min_margin_deg <= np.degrees(delta) + 1e-6
    assert r.flagged and r.intervals


@SETTINGS
@given(slerp_tracks(min_keys=3), st.lists(st.booleans(), min_size=8, max_size=8))
def test_sign_flips_of_keys_change_nothing(track, flips):
    flipped = track.values * np.where(np.array(flips[:track.keys]), -1.0, 1.0)[:, None]
    other = Track(track.times, flipped, "LINEAR", rotation=True)
    a = within_tolerance(track)
    b = within_tolerance(other)
    for x, y in zip(a, b):
        assert x.min_margin_deg == pytest.approx(y.min_margin_deg, abs=1e-9)
        assert x.worst_time == pytest.approx(y.worst_time, abs=1e-9)
        assert x.euler_flips == y.euler_flips
        assert len(x.intervals) == len(y.intervals)


@SETTINGS
@given(slerp_tracks(min_keys=2, max_keys=4), st.sampled_from([1e-3, 1 / 30, 0.5]))
def test_flips_are_the_dense_ones_for_any_window(track, window):
    within_tolerance(track, window=window)


# --- analytic cases -------------------------------------------------------------------------

def test_yaw_through_lock_is_exact():
    """About +Y from 0 to 180° in one second: XYZ's margin is 90° - |yaw|, below 10° for yaw
    in (80°, 100°), zero at t = 0.5 s: the roots and the minimum land on those times."""
    q = Rotation.from_euler("y", [[0.0], [90.0], [180.0]], degrees=True).as_quat()
    track = Track([0.0, 0.5, 1.0], q, "LINEAR", rotation=True)
    (r,) = within_tolerance(track, orders=("XYZ",))
    ((t0, t1),) = r.intervals
    assert t0 == pytest.approx(80 / 180, abs=1e-12) and t1 == pytest.approx(100 / 180, abs=1e-12)
    assert r.min_margin_deg < 1e-6 and r.worst_time == pytest.approx(0.5, abs=1e-12)


def test_a_dip_between_samples_is_found():
    """One fast arc whose lock pass falls between two 240 Hz samples: the grid sees a margin
    above the threshold, the closed form the pass."""
    q_mid = E.to_quat(np.array([0.3, np.pi / 2, -0.2]), "XYZ")
    v = np.array([0.0, 0.0, 1.2])
    q = [Q.mul(q_mid, Rotation.from_rotvec(-0.3 * v).as_quat()), Q.mul(q_mid, Rotation.from_rotvec(0.7 * v).as_quat())]
    # Lock at 30% of an interval of 2.3 steps: 0.69 steps, 0.31 from the sample at 1 step
    # (and far from the interval's midpoint, also a sample).
    track = Track([0.0, 1.0 / 240 * 2.3], np.array(q), "LINEAR", rotation=True)
    t = dense_times([track.times])
    dense = G.analyze_dense(track, t, ("XYZ",), 1.0, G.FLIP_WINDOW)[0]
    (r,) = within_tolerance(track, orders=("XYZ",), thr=1.0)
    assert r.min_margin_deg < 1e-6 < dense.min_margin_deg
    assert r.worst_time == pytest.approx(0.3 * track.end, abs=1e-12)


def test_repeated_key_times_and_constant_arcs():
    q = Rotation.from_euler("xyz", [[10, 85, 0], [0, 0, 30], [5, -89, 3], [5, -89, 3]], degrees=True).as_quat()
    within_tolerance(Track([0.0, 0.5, 0.5, 1.0], q, "LINEAR", rotation=True))
    within_tolerance(Track([0.0, 1.0], np.r_[q[:1], q[:1]], "LINEAR", rotation=True), thr=10.0)


def test_closed_form_applies_to_unit_slerp_tracks_only():
    q = Rotation.from_euler("xyz", [[10, 80, 0], [0, 0, 30]], degrees=True).as_quat()
    assert A.closed_form_applies(Track([0.0, 1.0], q, "LINEAR", rotation=True))
    assert A.closed_form_applies(Track([0.0, 1.0], q * (1 + 0.9 * A.UNIT_TOL), "LINEAR", rotation=True))
    assert not A.closed_form_applies(Track([0.0, 1.0], q * (1 + 2 * A.UNIT_TOL), "LINEAR", rotation=True))
    assert not A.closed_form_applies(Track([0.0, 1.0], q, "STEP", rotation=True))
    assert not A.closed_form_applies(Track([0.0], q[:1], "LINEAR", rotation=True))


def test_keep_samples_keeps_the_closed_form_figures():
    q = Rotation.from_euler("xyz", [[10, 60, 0], [0, 89, 30], [5, -70, 3]], degrees=True).as_quat()
    track = Track([0.0, 0.4, 1.0], q, "LINEAR", rotation=True)
    plain = G.analyze_track(track, G.GimbalOptions(orders="all"))
    kept = G.analyze_track(track, G.GimbalOptions(orders="all", keep_samples=True))
    strip = [{k: v for k, v in vars(r).items() if k != "samples"} for r in plain]
    assert strip == [{k: v for k, v in vars(r).items() if k != "samples"} for r in kept]
    assert all(r.samples is not None and len(r.samples.times) == len(dense_times([track.times])) for r in kept)


# --- the corpus: every slerp rotation channel within the tolerance --------------------------

SAMPLES = Path(__file__).resolve().parents[3] / "samples"


def corpus_files():
    """Every corpus glTF and USD file and the samples: the inputs of tests/bench/differential.py."""
    files = sorted(SAMPLES.glob("*.gltf"))
    if (CORPUS / "gltf").is_dir():
        files += sorted(p for d in ("gltf", "gltf-compressed", "usd") for p in (CORPUS / d).rglob("*")
                        if p.suffix.lower() in (".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz"))
    return files


@pytest.mark.corpus
def test_every_corpus_channel_is_within_the_tolerance(corpus):
    checked = 0
    for path in corpus_files():
        try:
            scene = tk.load(path)
        except (tk.TweenkitError, ImportError):
            continue          # unreadable on purpose, or USD without pxr: not this test's subject
        for anim in scene.animations:
            for ch in anim.channels:
                if ch.path == "rotation" and A.closed_form_applies(ch.track) and ch.track.keys <= 5000:
                    within_tolerance(ch.track, orders=("XYZ",))   # margins_deg: all six
                    checked += 1
    assert checked >= 10
