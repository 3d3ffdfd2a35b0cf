"""The lockstep key search (reduce_lockstep) keeps exactly the keys of the one-test-at-a-time
search, and the greedy generator drives like the plain loop."""
from __future__ import annotations

import numpy as np
import pytest
from helpers import make_scene

import tweenkit as tk
from tweenkit.operations import reduce_lockstep
from tweenkit.operations.reduce import ReduceOptions, reduce_scene
from tweenkit.operations.reduce_channel import ChannelSearch, _greedy, greedy_steps


def _one_by_one(works, keep_constant):
    for w in works:
        w.solve(keep_constant)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    d = tmp_path_factory.mktemp("lockstep")
    # Two root subtrees of chains, rotation and translation channels with their own key
    # times, sign flips and near-lock paths: every batched path and the midpoint test.
    return {"plain": make_scene(d, "plain.glb", "--nodes", "24", "--keys", "150", "--duration", "5",
                                "--seed", "11", "--translations"),
            "flips": make_scene(d, "flips.glb", "--nodes", "12", "--keys", "90", "--duration", "3",
                                "--seed", "4", "--flips", "--gimbal-every", "3")}


@pytest.mark.parametrize("name", ["plain", "flips"])
@pytest.mark.parametrize("opts", [ReduceOptions(), ReduceOptions(max_angle_deg=0.5, max_translation=1e-3),
                                  ReduceOptions(max_distance=0.01)])
def test_lockstep_keeps_the_keys_of_the_one_by_one_search(scenes, monkeypatch, name, opts):
    scene = tk.load(scenes[name])
    batched, s1 = reduce_scene(scene, opts)
    monkeypatch.setattr("tweenkit.operations.reduce.solve_all", _one_by_one)
    single, s2 = reduce_scene(scene, opts)
    for a, b in zip(batched.animations[0].channels, single.animations[0].channels):
        assert (a.node, a.path) == (b.node, b.path)
        assert np.array_equal(a.track.times, b.track.times)
        assert np.array_equal(a.track.values, b.track.values)
    assert [vars(c) for c in s1.channels] == [vars(c) for c in s2.channels]


def test_the_batched_test_answers_as_ok_does(scenes):
    """Every segment test of a few channels, batched against ChannelSearch._ok."""
    scene = tk.load(scenes["plain"])
    anim = scene.animations[0]
    s0 = np.unique(np.concatenate([c.track.times for c in anim.channels]).astype(np.float64))
    for path in ("rotation", "translation"):
        chans = [c for c in anim.channels if c.path == path][:4]
        works = [ChannelSearch(c, c.track, None, s0, 0.02 if path == "rotation" else 2e-4) for c in chans]
        lanes = []
        for w in works:
            w.pos = np.searchsorted(w.st, w.ct)
            lanes.append(reduce_lockstep._Lane(w, None))
        group = reduce_lockstep._Group(lanes)
        rng = np.random.default_rng(0)
        for _ in range(30):
            ii = np.array([rng.integers(0, len(w.ct) - 2) for w in works])
            jj = np.array([min(i + 1 + rng.integers(0, 12), len(w.ct) - 1) for i, w in zip(ii, works)])
            got = group.answer(np.arange(len(works)), ii, jj).tolist()
            want = [w.test(int(i), int(j)) for w, i, j in zip(works, ii, jj)]
            assert got == want


def test_the_greedy_generator_is_the_plain_search():
    rng = np.random.default_rng(3)
    table = rng.random((40, 40)) < 0.6          # not monotone on purpose
    ok = lambda i, j: bool(table[i, j] or j == i + 1)   # noqa: E731
    kept = _greedy(40, ok)
    assert kept[0] == 0 and kept[-1] == 39 and all(ok(a, b) for a, b in zip(kept, kept[1:]))
    steps, asked = greedy_steps(40), []
    try:
        i, j = next(steps)
        while True:
            asked.append((i, j))
            i, j = steps.send(ok(i, j))
    except StopIteration as stop:
        assert stop.value == kept
    assert len(asked) == len(set(asked))
