"""Issue 27 §1: the measurement counts the work it will really do (the union of times), its
default limit scales with what the input holds, and the skinned-vertex metric is streamed."""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from helpers import make_scene, rotation_file
from skin_builder import skinned_character

import tweenkit as tk
from tweenkit import budget
from tweenkit.errors import LimitError
from tweenkit.measurement import metrics as M
from tweenkit.model.sampling import dense_size, dense_times


@pytest.fixture(scope="module")
def character(tmp_path_factory):
    """30,000 skinned vertices, 18 channels with their own accessors of the same 300 times."""
    return tk.load(skinned_character(tmp_path_factory.mktemp("char") / "char.glb", times=300))


def test_dense_size_is_the_length_of_the_dense_set(monkeypatch):
    import tweenkit.model.sampling as S

    rng = np.random.default_rng(7)
    for case in range(300):
        base = float(rng.choice([0.0, 1e4, -3.7]))
        keys = [(base + np.arange(rng.integers(1, 40)) / rng.choice([24, 30, 60])).astype(np.float32)
                .astype(np.float64) for _ in range(2)] + [base + np.sort(rng.uniform(0, rng.choice([1e-3, 5, 500]), 7))]
        keys.append(keys[0].copy())    # the same times in another array: counted once
        rate = float(rng.choice([240.0, 0.0, 13.0]))
        kw = {} if case % 3 else {"start": base - 0.25, "end": float(max(k.max() for k in keys)) + 0.5}
        monkeypatch.setattr(S, "GRID_BLOCK", int(rng.choice([1, 1 << 16])))   # both counting paths
        assert dense_size(keys, rate=rate, **kw) == len(dense_times(keys, rate=rate, **kw))
    assert dense_size([np.array([0.0, 1e7])]) == 2_400_000_001   # without building the grid


def test_channels_sharing_their_times_count_the_union(character):
    """18 accessors of the same 300 times: 599 vertex-metric times, not 18 x 2 x 599 (which put
    a 30,000-vertex character over the limit)."""
    report = M.measure(character, character)
    assert report.skins and report.skins[0].vertices == 30_000 and report.skins[0].max_vertex_error < 1e-9


def test_the_vertex_metric_is_streamed_with_the_figures_of_one_pass(character, monkeypatch):
    other, _ = tk.resample(character, tk.ResampleOptions(fps=8, method="lerp"))
    tracemalloc.start()
    streamed = M.measure(character, other).skins
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    # The whole set at once: (30,000 vertices x ~540 times x 3) float64 displacements = 390 MB.
    assert peak < 150 * 2 ** 20
    monkeypatch.setattr(M, "SKIN_SAMPLES", 1 << 40)
    whole = M.measure(character, other).skins
    assert [(s.node_index, s.max_vertex_error, s.time) for s in streamed] == \
        [(s.node_index, s.max_vertex_error, s.time) for s in whole]
    assert streamed[0].max_vertex_error > 1e-4


def test_the_default_limit_scales_with_the_keys(tmp_path, monkeypatch):
    """A take with its own key times per channel, over a (lowered) base limit, runs on what it
    holds; without the allowance it is refused, and the two-key clip over 1e7 s stays refused."""
    take = tk.load(make_scene(tmp_path, "take.glb", "--nodes", "40", "--keys", "300", "--duration", "10",
                              "--seed", "5", "--translations"))
    monkeypatch.delenv(budget.ENV, raising=False)
    monkeypatch.setattr(budget, "MAX_SAMPLES", 1_000_000)
    report = M.measure(take, take)     # ~3.5 M samples for 48,000 key values
    assert report.summary["max_angle_deg"] == 0.0
    long_clip = tk.load(rotation_file(tmp_path, "long.gltf", times=(0.0, 1e7)))
    with pytest.raises(LimitError, match="over the limit of 1,000,000"):
        M.measure(long_clip, long_clip)
    monkeypatch.setattr(budget, "SAMPLES_PER_KEY", 0)
    with pytest.raises(LimitError, match="over the limit of 1,000,000"):
        M.measure(take, take)


def test_a_refusal_over_the_allowance_says_so():
    """The allowance scales with the limit in force; over it, the message names what was held."""
    holds = budget.Holdings(keys=15_000_000, vertices=1)  # 1,500,050,000 samples at the default limit
    with budget.limit(budget.MAX_SAMPLES // 100):          # 1/100 of it: 15,000,500
        budget.check("f", "/animations/0", 15_000_500, "work", "do less", holds=holds)
        with pytest.raises(LimitError, match=r"what the input holds, 15,000,500 \(15,000,000 key values"):
            budget.check("f", "/animations/0", 15_000_501, "work", "do less", holds=holds)
        with pytest.raises(LimitError, match=r"held in memory"):   # held work is not scaled
            budget.check("f", "/animations/0", 15_000_500, "work", "do less", held=True, holds=holds)
