"""The sample budget: one limit, its override, the boundary, and the dense set in chunks."""
from __future__ import annotations

import numpy as np
import pytest
from helpers import rotation_file

from tweenkit import budget
from tweenkit.errors import InputError, UsageError


def test_count_equal_to_the_limit_passes_and_one_more_is_refused():
    with budget.limit(1000):
        budget.check("f.gltf", "/animations/0", 1000, "work", "do less")
        with pytest.raises(InputError) as info:
            budget.check("f.gltf", "/animations/0", 1001, "work", "do less")
    e = info.value
    assert (e.file, e.where) == ("f.gltf", "/animations/0")
    assert "1,001" in e.message and "1,000" in e.message and "`max_samples`" in e.message
    assert budget.ENV in e.message


def test_held_work_gets_a_quarter_of_the_limit():
    with budget.limit(4 * 1000):
        budget.check("f", "", 1000, "work", "do less", held=True)
        with pytest.raises(InputError, match="4,000 / 4"):
            budget.check("f", "", 1001, "work", "do less", held=True)


def test_environment_variable_and_context_manager(monkeypatch):
    monkeypatch.delenv(budget.ENV, raising=False)
    assert budget.max_samples() == budget.MAX_SAMPLES
    monkeypatch.setenv(budget.ENV, "1234")
    assert budget.max_samples() == 1234
    with budget.limit(99):
        assert budget.max_samples() == 99
        with budget.limit(None):
            assert budget.max_samples() == 99
    assert budget.max_samples() == 1234
    monkeypatch.setenv(budget.ENV, "lots")
    with pytest.raises(UsageError, match=budget.ENV):
        budget.max_samples()


@pytest.mark.parametrize("bad", [0, -1, 1.5, "x", "", True, float("inf")])
def test_the_limit_is_a_positive_whole_number(bad):
    with pytest.raises(UsageError, match="positive whole number"):
        with budget.limit(bad):
            pass


def test_dense_count_bounds_the_dense_set():
    from tweenkit.model.sampling import dense_times

    rng = np.random.default_rng(1)
    for _ in range(50):
        keys = [np.sort(rng.uniform(0, rng.uniform(0, 20), rng.integers(1, 50))) for _ in range(3)]
        for rate in (240.0, 0.0, 30.0):
            assert len(dense_times(keys, rate=rate)) <= budget.dense_count(keys, rate=rate)


def test_dense_chunks_are_the_dense_set_in_pieces(monkeypatch):
    import tweenkit.model.sampling as S

    rng = np.random.default_rng(2)
    for case in range(100):
        base = float(rng.choice([0.0, 1e4]))  # far from 0: float32 keys a rounding off the grid
        keys = [(base + np.arange(rng.integers(1, 40)) / rng.choice([24, 30, 60])).astype(np.float32)
                .astype(np.float64) for _ in range(2)] + [base + np.sort(rng.uniform(0, 5, 7))]
        rate = float(rng.choice([240.0, 0.0, 13.0]))
        kw = {} if case % 3 else {"start": base - 0.25, "end": float(max(k.max() for k in keys)) + 0.5}
        size = int(rng.choice([1, 5, 64, 4096]))
        monkeypatch.setattr(S, "GRID_BLOCK", int(rng.choice([1, 7, 1 << 16])))
        pieces = list(S.dense_chunks(keys, size, rate=rate, **kw))
        assert all(len(p) == size for p in pieces[:-1])
        got, want = np.concatenate(pieces), S.dense_times(keys, rate=rate, **kw)
        assert np.array_equal(got.view(np.int64), want.view(np.int64))


LONG = (0.0, 1e7)


@pytest.fixture
def long_scene(tmp_path):
    from tweenkit import load

    return load(rotation_file(tmp_path, "long.gltf", times=LONG))


def test_every_library_entry_point_refuses_the_long_clip_before_allocating(long_scene):
    import tracemalloc

    from tweenkit.measurement.gimbal import GimbalOptions, find_gimbal
    from tweenkit.measurement.metrics import measure
    from tweenkit.operations.reduce import reduce_scene
    from tweenkit.operations.resample import ResampleOptions, resample

    calls = [lambda: measure(long_scene, long_scene), lambda: find_gimbal(long_scene),
             lambda: find_gimbal(long_scene, GimbalOptions(keep_samples=True)), lambda: reduce_scene(long_scene),
             lambda: resample(long_scene, ResampleOptions(fps=30))]
    for call in calls:
        tracemalloc.start()
        with pytest.raises(InputError) as info:
            call()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 20 * 2 ** 20
        assert info.value.file.endswith("long.gltf") and info.value.where.startswith("/animations/0")
        assert "over the limit" in info.value.message


def test_a_raised_limit_lets_a_long_clip_through_with_memory_bounded_by_the_chunk(tmp_path):
    """A 2-hour clip (1.7 M dense samples) is over a limit of 1 M; raised, the chunked measure
    keeps its memory at the chunk's size, far below what the dense set would need (14 MB)."""
    import tracemalloc

    from tweenkit import load
    from tweenkit.measurement.metrics import measure

    from tweenkit.parallel import threads

    scene = load(rotation_file(tmp_path, "two_hours.gltf", times=(0.0, 7200.0)))
    with budget.limit(1_000_000), pytest.raises(InputError, match="over the limit of 1,000,000"):
        measure(scene, scene)

    def peak_of(s, n_threads):
        with budget.limit(10_000_000), pytest.MonkeyPatch.context() as mp:
            mp.setattr(threads, "THREADS", n_threads)
            tracemalloc.start()
            report = measure(s, s)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
        assert report.summary["max_angle_deg"] == 0.0
        return peak

    assert peak_of(scene, 1) < 8 * 2 ** 20
    # On threads a few chunks are in flight at once: still a few chunks' worth, whatever the
    # clip's length (half the clip peaks as high).
    half = load(rotation_file(tmp_path, "one_hour.gltf", times=(0.0, 3600.0)))
    assert peak_of(scene, 2) < 1.25 * peak_of(half, 2)


def test_plot_curves_refuse_what_they_would_hold(long_scene):
    from tweenkit.measurement.plot_curves import gimbal_curves, rotation_curves

    with pytest.raises(InputError, match="over the limit"):
        rotation_curves(long_scene, long_scene, 0, 0)
    with pytest.raises(InputError, match="over the limit"):
        gimbal_curves(long_scene, 0, long_scene.animations[0].channels[0].where, "XYZ")


def test_nodes_are_counted_before_one_is_built(tmp_path):
    """A file of more nodes than the limit reads is refused at /nodes, naming the count;
    raising the limit reads it."""
    import json

    import tweenkit as tk
    from tweenkit.errors import LimitError

    path = rotation_file(tmp_path)
    doc = json.loads(path.read_text())
    doc["nodes"] += [{} for _ in range(999)]
    path.write_text(json.dumps(doc))
    with budget.limit(1000 * budget.NODE_SAMPLES - 1), pytest.raises(LimitError) as info:
        tk.load(path)
    assert info.value.where == "/nodes" and "1,000 nodes" in info.value.message
    with budget.limit(1000 * budget.NODE_SAMPLES):
        assert len(tk.load(path).nodes) == 1000


def test_prim_paths_in_proportion_to_the_file():
    """16 names per input byte at the default limit, scaled with the limit; unknown size: the
    held limit."""
    budget.check_paths("f", 10, 10, 16 * 1000, 1000)
    with pytest.raises(InputError, match="out of proportion to the file") as info:
        budget.check_paths("f", 10, 10, 16 * 1000 + 1, 1000)
    assert info.value.where == "/nodes"
    with budget.limit(2 * budget.MAX_SAMPLES):
        budget.check_paths("f", 10, 10, 32 * 1000, 1000)
    with budget.limit(400):
        budget.check_paths("f", 10, 10, 100, None)
        with pytest.raises(InputError, match="held in memory"):
            budget.check_paths("f", 10, 10, 101, None)
