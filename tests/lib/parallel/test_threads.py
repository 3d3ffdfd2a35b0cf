"""Independent parts on threads: the results in order, whatever the thread count."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from helpers import make_scene

import tweenkit as tk
from tweenkit.measurement.metrics import measure
from tweenkit.operations.reduce import ReduceOptions, reduce_scene
from tweenkit.parallel import threads, workers


def test_in_threads_keeps_the_order_and_uses_several_threads(monkeypatch):
    monkeypatch.setattr(threads, "THREADS", 3)
    seen = set()

    def work(x):
        seen.add(threading.get_ident())
        time.sleep(0.02 * (5 - x))   # the first parts finish last
        return x * x

    assert threads.in_threads(work, range(6)) == [x * x for x in range(6)]
    assert len(seen) > 1


def test_in_threads_raises_what_a_part_raised(monkeypatch):
    monkeypatch.setattr(threads, "THREADS", 2)

    def work(x):
        if x == 1:
            raise ValueError("part 1")
        return x

    with pytest.raises(ValueError, match="part 1"):
        threads.in_threads(work, range(4))


def test_one_thread_runs_in_this_thread(monkeypatch):
    monkeypatch.setattr(threads, "THREADS", 1)
    assert threads.in_threads(lambda _: threading.get_ident(), range(3)) == [threading.get_ident()] * 3


@pytest.mark.parametrize("env, want", [("3", 3), ("0", None), ("x", None), ("", None)])
def test_the_environment_sets_the_thread_count(monkeypatch, env, want):
    monkeypatch.setenv("TWEENKIT_THREADS", env)
    got = threads._default_threads()
    assert got == want if want is not None else 1 <= got <= threads.MAX_THREADS


def test_measure_and_reduce_give_the_same_results_on_one_thread_and_two(tmp_path, monkeypatch):
    """Root subtrees measured and reduced on threads: the same figures and keys as one by one."""
    import tweenkit.measurement.metrics as M

    src = tk.load(make_scene(tmp_path, "three.glb", "--nodes", "60", "--keys", "80", "--duration", "3",
                             "--seed", "5", "--translations"))
    monkeypatch.setattr(M, "SPLIT_BUDGET", 0)
    runs = []
    for n in (1, 2):
        monkeypatch.setattr(threads, "THREADS", n)
        new, summary = reduce_scene(src, ReduceOptions(max_angle_deg=0.1, max_distance=0.01))
        runs.append((measure(src, new, skinned=False).to_dict(), [vars(c) for c in summary.channels],
                     [(c.track.times.tolist(), c.track.values.tolist()) for c in new.animations[0].channels]))
    assert runs[0] == runs[1]


def test_a_batch_worker_runs_its_file_on_one_thread(monkeypatch):
    monkeypatch.setattr(threads, "THREADS", 4)
    assert workers.call(lambda _: threads.THREADS, "item", None) == 1


def test_ordered_map_is_lazy_in_order_and_bounded(monkeypatch):
    monkeypatch.setattr(threads, "THREADS", 2)
    started = []

    def items():
        for x in range(20):
            started.append(x)
            yield x

    out = threads.ordered_map(lambda x: (x, threading.get_ident()), items())
    assert next(out)[0] == 0 and len(started) == 1            # the first runs before any other starts
    rest = list(out)
    assert [x for x, _ in rest] == list(range(1, 20))


def test_no_threads_of_threads(monkeypatch):
    monkeypatch.setattr(threads, "THREADS", 2)
    here = threading.get_ident()

    def part(x):
        inner = {ident for _, ident in threads.ordered_map(lambda y: (y, threading.get_ident()), range(4))}
        return inner == {threading.get_ident()} and threading.get_ident() != here

    assert all(threads.in_threads(part, range(2)))


def test_measure_on_one_thread_and_two_without_subtrees(tmp_path, monkeypatch):
    """One chain, many chunks: the chunks on threads give the very figures of one thread."""
    import tweenkit.measurement.metrics as M

    src = tk.load(make_scene(tmp_path, "chain.glb", "--nodes", "6", "--keys", "400", "--duration", "20",
                             "--seed", "2", "--translations"))
    new, _ = tk.resample(src, tk.ResampleOptions(fps=12))
    monkeypatch.setattr(M, "CHUNK", 256)
    monkeypatch.setattr(M, "SAMPLE_BUDGET", 256 * 6)
    got = []
    for n in (1, 2):
        monkeypatch.setattr(threads, "THREADS", n)
        got.append(measure(src, new, skinned=False).to_dict())
    assert got[0] == got[1] and got[0]["summary"]["max_angle_deg"] > 0


def test_small_work_stays_in_this_thread(monkeypatch):
    monkeypatch.setattr(threads, "THREADS", 2)
    here = threading.get_ident()
    small = threads.in_threads(lambda _: threading.get_ident(), range(4), work=threads.MIN_WORK - 1)
    assert small == [here] * 4
    big = threads.in_threads(lambda _: (time.sleep(0.01), threading.get_ident())[1], range(4),
                             work=threads.MIN_WORK)
    assert here not in big


@pytest.mark.parametrize("runner", ["in_threads", "ordered_map"])
def test_the_parts_see_the_callers_sample_limit(monkeypatch, runner):
    """--max-samples is a context variable: a part on a pool thread must see it, or a raised
    limit would refuse there and a lowered one would not be enforced."""
    from tweenkit import budget

    monkeypatch.setattr(threads, "THREADS", 2)

    def part(_):
        time.sleep(0.01)
        return budget.max_samples(), threading.get_ident()

    with budget.limit(1234):
        got = (threads.in_threads(part, range(4), work=threads.MIN_WORK) if runner == "in_threads"
               else list(threads.ordered_map(part, range(4))))
    assert {limit for limit, _ in got} == {1234}
    assert any(ident != threading.get_ident() for _, ident in got)
