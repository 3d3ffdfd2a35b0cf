"""model.arcs: the exact figures of arc and piecewise-linear curves, against fine dense oracles,
and measure's exact path against its dense reference path (measure(dense=True))."""
from __future__ import annotations

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y
from scipy.spatial.transform import Rotation

import tweenkit as tk
from tweenkit.maths import quat as Q
from tweenkit.measurement.metrics import measure
from tweenkit.model.arcs import angle_averages, largest_angles, largest_differences
from tweenkit.model.curves import Track


def _rotations(rng, keys, duration=2.0, interpolation="LINEAR", step=0.6):
    """A random walk of rotations, ``step`` radians (normal, per axis) between keys."""
    t = np.sort(rng.uniform(0, duration, keys))
    t[0], t[-1] = 0.0, duration
    q = Rotation.from_rotvec(np.cumsum(rng.normal(size=(keys, 3)) * step, axis=0)).as_quat()
    return Track(t, Q.unflip(q), interpolation, True)


def _fine_average(a, b, lo, hi, n=400_001):
    """Time averages of the angle and its square by the trapezoid rule at ``n`` points."""
    t = np.linspace(lo, hi, n)
    th = Q.angle(a.evaluate(t), b.evaluate(t)) if isinstance(a, Track) else Q.angle(np.broadcast_to(a, (n, 4)), b.evaluate(t))
    return np.degrees(np.trapezoid(th, t) / (hi - lo)), np.degrees(np.sqrt(np.trapezoid(th * th, t) / (hi - lo)))


@pytest.mark.parametrize("seed", range(6))
def test_angle_averages_are_time_averages(seed):
    rng = np.random.default_rng(seed)
    a = _rotations(rng, 9, step=0.3)
    b = _rotations(rng, 5, interpolation="STEP" if seed % 3 == 2 else "LINEAR", step=0.3)
    rest = Rotation.from_rotvec(rng.normal(size=3)).as_quat()
    got = angle_averages([(a, b), (rest, b)], 0.0, 2.0)
    for (mean, rms), (ref, cand) in zip(got, [(a, b), (rest, b)]):
        f_mean, f_rms = _fine_average(ref, cand, 0.0, 2.0)
        # Curves tens of degrees apart, turning ~30 deg per key: 3 nodes per interval are within
        # 1e-3 relative (the angle's kinks where it touches 0 or pi are what a fixed rule misses).
        assert mean == pytest.approx(f_mean, rel=1e-3)
        assert rms == pytest.approx(f_rms, rel=1e-3)
        assert mean <= rms


def test_angle_averages_of_a_resample_error_are_close_to_converged():
    """What measure sees: a curve against its own coarser resample (the angle is 0 at the
    shared keys, small between): 3 nodes agree with 24 to 1e-3 relative (measured: 3e-4 on the
    mean, 4e-11 on the RMS, whose integrand stays smooth where the angle touches 0)."""
    rng = np.random.default_rng(11)
    a = _rotations(rng, 60, step=0.1)
    t = np.linspace(0, 2, 13)
    b = Track(t, a.evaluate(t), "LINEAR", True)
    three, many = angle_averages([(a, b)], 0.0, 2.0)[0], angle_averages([(a, b)], 0.0, 2.0, nodes=24)[0]
    assert np.allclose(three, many, rtol=1e-3, atol=0)


def test_largest_difference_is_exact_at_the_breakpoints_and_jumps():
    # A LINEAR translation with a jump at t=1 (two keys at one time) against a STEP one.
    a = Track([0.0, 1.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0], [5, 0, 0], [0, 0, 0]], "LINEAR")
    b = Track([0.0, 0.5, 2.0], [[0, 0, 0], [0, 0.25, 0], [0, 3, 0]], "STEP")
    (value, time), = largest_differences([(a, b)], 0.0, 2.0)
    # Just after the jump: 5 - 0 on x; b holds 0.25 on y from 0.5 s, so max(|5|, |0.25|) = 5.
    assert (value, time) == (5.0, 1.0)
    t = np.linspace(0, 2, 200_001)
    dense = np.abs(a.evaluate(t) - b.evaluate(t)).max()
    assert dense <= value + 1e-12 and dense > value - 1e-3


@pytest.mark.parametrize("seed", range(4))
def test_largest_difference_bounds_random_curves(seed):
    rng = np.random.default_rng(seed)
    ta, tb = np.sort(rng.uniform(0, 2, 12)), np.sort(rng.uniform(0, 2, 5))
    ta[[0, -1]] = tb[[0, -1]] = 0.0, 2.0
    a, b = Track(ta, rng.normal(size=(12, 3)), "LINEAR"), Track(tb, rng.normal(size=(5, 3)), "LINEAR")
    (value, time), = largest_differences([(a, b)], 0.0, 2.0)
    t = np.sort(np.concatenate([np.linspace(0, 2, 100_001), ta, tb]))
    e = np.abs(a.evaluate(t) - b.evaluate(t)).max(axis=1)
    assert value == pytest.approx(e.max(), rel=1e-12)
    assert time == t[np.argmax(e)]


def _clip(tmp_path, name, times, quats, translations, interpolation="LINEAR"):
    b = Builder()
    b.node(name="root")
    t = b.accessor(times, minmax=True)
    b.animation([(0, "rotation", t, b.accessor(quats), interpolation),
                 (0, "translation", t, b.accessor(translations), interpolation)])
    return tk.load(b.write(tmp_path / name))


def test_measure_without_world_samples_no_dense_set_and_agrees_with_the_dense_path(tmp_path, monkeypatch):
    import tweenkit.measurement.metrics as M

    rng = np.random.default_rng(5)
    times = np.linspace(0, 3, 31)
    ref = _clip(tmp_path, "a.glb", times, quats_about_y(np.cumsum(rng.uniform(-40, 40, 31))),
                np.cumsum(rng.normal(size=(31, 3)), axis=0))
    cand, _ = tk.resample(ref, tk.ResampleOptions(fps=4))
    dense = measure(ref, cand, dense=True)
    world = measure(ref, cand)

    def refuse(*a, **k):
        raise AssertionError("a dense set was sampled")

    monkeypatch.setattr(M, "_measure_group", refuse)
    alone = measure(ref, cand, world=False)
    assert [c.max_distance for c in alone.channels] == [None, None] and alone.summary["max_distance"] is None
    for d, w, x in zip(dense.channels, world.channels, alone.channels):
        assert (w.max_distance, w.distance_time) == (d.max_distance, d.distance_time)   # world: as before
        for f in ("max_angle_deg", "mean_angle_deg", "rms_angle_deg", "max_value_error"):
            assert getattr(w, f) == getattr(x, f)
        if d.path == "rotation":
            # Certified max: never below a reached dense sample (minus the 1e-4 deg tolerance).
            assert x.max_angle_deg >= d.max_angle_deg - 1e-4
            assert x.mean_angle_deg == pytest.approx(d.mean_angle_deg, rel=0.05)
            assert x.rms_angle_deg == pytest.approx(d.rms_angle_deg, rel=0.05)
        else:
            assert x.max_value_error == pytest.approx(d.max_value_error, rel=1e-6)


def test_cubic_channels_stay_dense(tmp_path):
    rng = np.random.default_rng(2)
    times = np.linspace(0, 2, 9)
    q = np.repeat(quats_about_y(np.cumsum(rng.uniform(-30, 30, 9))), 3, axis=0)
    q[0::3] = q[2::3] = 0.0   # zero tangents
    tr = np.zeros((27, 3))
    tr[1::3] = np.cumsum(rng.normal(size=(9, 3)), axis=0)
    ref = _clip(tmp_path, "c.glb", times, q, tr, "CUBICSPLINE")
    cand, _ = tk.resample(ref, tk.ResampleOptions(fps=3))
    a, b = measure(ref, cand, dense=True, world=False), measure(ref, cand, world=False)
    for x, y in zip(a.channels, b.channels):
        assert (x.max_angle_deg, x.mean_angle_deg, x.max_value_error) == (y.max_angle_deg, y.mean_angle_deg,
                                                                          y.max_value_error)


def test_largest_angles_still_match_the_dense_reference():
    rng = np.random.default_rng(9)
    a, b = _rotations(rng, 15), _rotations(rng, 6)
    (deg, _), = largest_angles([(a, b)], 0.0, 2.0)
    t = np.linspace(0, 2, 400_001)
    dense = np.degrees(Q.angle(a.evaluate(t), b.evaluate(t))).max()
    assert dense - 1e-4 <= deg <= dense + 1e-3
