"""tweenkit.parallel.batch: the per-file runner (in process, local worker processes, a real Dask cluster)
and the mirrored resample tree.

Worker processes are started with ``spawn``: the functions they run live at
module level here (or in the library), and each pool costs about half a
second, so the tests share few of them.
"""
from __future__ import annotations

import json
import os
import socket
import sys
import time
from functools import partial
from pathlib import Path

import pytest
from helpers import sample_tree

from tweenkit.errors import MissingDependencyError, UsageError
from tweenkit.operations.resample import ResampleOptions
from tweenkit.parallel import batch
from tweenkit.pipelines.check import CheckOptions, check_file
from tweenkit.pipelines.request import Request, run
from tweenkit.pipelines.resample import ResampleJob, plan_tree


def resample_tree(inputs, out, job=ResampleJob(), *, suffix=None, jobs=None, scheduler=None):
    """The results of one request of the resample pipeline over a tree."""
    from dataclasses import replace

    request = Request(tuple(inputs), replace(job, suffix=suffix), output=out, jobs=jobs, scheduler=scheduler)
    return run(request).results

ROOT = Path(__file__).resolve().parents[3]
SAMPLES = ROOT / "samples"


# module-level work for the workers --------------------------------------------------------------


def slow_square(x):
    """Finishes in reverse order of submission, so order is the runner's doing."""
    time.sleep(0.02 * (5 - x % 5))
    return {"x": x, "square": x * x}


def picky(x):
    if x == 3:
        raise ValueError(f"three is bad ({x})")
    return x * 10


def crash_on_four(x):
    if x == 4:
        os._exit(9)  # what a segfault in native code looks like from outside
    return x + 100


def as_error(item, exc):
    return f"error {item}: {type(exc).__name__}: {exc}"


# fixtures ---------------------------------------------------------------------------------------


@pytest.fixture
def assets(tmp_path):
    """samples in a tree (two levels), a broken file and an unrelated file."""
    d = sample_tree(tmp_path)
    (d / "README.txt").write_text("not an asset")
    return d


# run / Runner -----------------------------------------------------------------------------------


def test_results_keep_the_input_order_in_process_and_in_workers():
    items = list(range(9))
    serial = batch.run(slow_square, items)
    stats = batch.BatchStats()
    seen = []
    parallel = batch.run(slow_square, items, jobs=2, stats=stats,
                         progress=lambda done, total, item: seen.append((done, total, item)))
    assert serial == parallel == [{"x": x, "square": x * x} for x in items]
    assert stats.backend == "processes" and stats.workers == 2 and stats.items == 9 and stats.elapsed > 0
    assert [d for d, _, _ in seen] == list(range(10)) and {t for _, t, _ in seen} == {9}
    assert seen[0][2] is None and sorted(i for _, _, i in seen[1:]) == items


def test_check_file_results_are_identical_with_two_workers(assets, monkeypatch):
    from tweenkit.pipelines.inputs import expand

    monkeypatch.setattr(batch, "WORKER_BYTES", 1)   # small files: workers all the same

    files, missing = expand([assets])
    assert len(files) == 4 and not missing
    opts = CheckOptions(ResampleOptions(fps=5, method="slerp"), max_angle_deg=0.5)
    one = batch.run(partial(check_file, options=opts), files)
    two = batch.run(partial(check_file, options=opts), files, jobs=2)
    assert [r.to_dict() for r in one] == [r.to_dict() for r in two]
    assert [r.summary for r in one] == [r.summary for r in two]
    assert [Path(r.file).name for r in one] == ["broken.gltf", "flip_demo.gltf", "gimbal_demo.gltf", "tank.gltf"]
    assert one[0].status == "error" and one[3].status == "failed"  # 5 fps costs the tank 9 degrees
    assert json.dumps([r.to_dict() for r in one]) == json.dumps([r.to_dict() for r in two])


def test_workers_are_sized_to_the_work(assets, monkeypatch):
    from tweenkit.pipelines.inputs import expand

    files, _ = expand([assets])
    assert batch.workers_for(files, 2) == 1          # a few KB: one process is faster
    assert batch.workers_for(list(range(9)), 2) == 2  # cost unknown: as asked
    assert batch.workers_for([files[0]], 4) == 1
    monkeypatch.setattr(batch, "WORKER_BYTES", 1)
    assert batch.workers_for(files, 2) == 2 and batch.workers_for(files, 8) == len(files)
    stats = batch.BatchStats()
    monkeypatch.undo()
    batch.run(batch.file_cost, files, jobs=2, stats=stats)
    assert stats.backend == "serial" and stats.workers == 1


@pytest.mark.parametrize("jobs", [1, 2])
def test_an_exception_is_a_result_with_on_error_and_raised_without(jobs):
    out = batch.run(picky, range(6), jobs=jobs, on_error=as_error)
    assert out == [0, 10, 20, "error 3: ValueError: three is bad (3)", 40, 50]
    with pytest.raises(ValueError, match="three is bad"):
        batch.run(picky, range(6), jobs=jobs)


def test_a_worker_that_dies_costs_only_its_own_item():
    stats = batch.BatchStats()
    out = batch.run(crash_on_four, range(8), jobs=2, on_error=as_error, stats=stats)
    assert out[:4] == [100, 101, 102, 103] and out[5:] == [105, 106, 107]
    assert out[4].startswith("error 4: WorkerCrashedError: 4: the worker process died")
    assert stats.crashes >= 2  # in the pool, then alone in a fresh process
    with pytest.raises(batch.WorkerCrashedError):
        batch.run(crash_on_four, [3, 4], jobs=2)


def test_a_runner_reuses_its_workers_and_adds_up_the_stats():
    with batch.Runner(jobs=2) as r:
        a = r.map(picky, [0, 1, 2], on_error=as_error)
        b = list(r.imap(slow_square, [4, 5]))
        assert r._pool is not None
    assert a == [0, 10, 20] and [x["square"] for x in b] == [16, 25]
    assert r.stats.items == 5 and r._pool is None


def test_jobs_and_scheduler_are_checked():
    assert batch.resolve_jobs(None) == 1 and batch.resolve_jobs(3) == 3
    assert batch.resolve_jobs(0) == (os.cpu_count() or 1)
    for bad in (-1, 2.5, "many"):
        with pytest.raises(UsageError, match="`jobs`"):
            batch.resolve_jobs(bad)
    with pytest.raises(UsageError, match="exclude each other"):
        batch.Runner(jobs=2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(UsageError, match="tcp://HOST:PORT"):
        batch.Runner(scheduler="localhost")
    # A single item, or one job, runs here: no pool is started.
    assert batch.run(picky, [1], jobs=4) == [10]


def test_missing_distributed_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'tweenkit\[dask\]'"):
        batch.run(picky, [1, 2], scheduler="tcp://127.0.0.1:8786")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_a_cluster_error():
    t0 = time.perf_counter()
    with pytest.raises(batch.ClusterError, match="did not answer within 1 s"):
        with batch.Runner(scheduler=f"tcp://127.0.0.1:{_free_port()}", timeout=1.0) as r:
            r.map(picky, [1, 2])
    assert time.perf_counter() - t0 < 15


# a real Dask cluster on loopback (the `cluster` fixture is in conftest.py) -------------------


def test_dask_results_are_identical(cluster, assets):
    from tweenkit.pipelines.inputs import expand

    files, _ = expand([assets])
    opts = CheckOptions(ResampleOptions(fps=5, method="slerp"), max_angle_deg=0.5)
    stats = batch.BatchStats()
    seen = []
    on_dask = batch.run(partial(check_file, options=opts), files, scheduler=cluster, stats=stats,
                        progress=lambda d, n, i: seen.append(d))
    here = batch.run(partial(check_file, options=opts), files)
    assert json.dumps([r.to_dict() for r in on_dask]) == json.dumps([r.to_dict() for r in here])
    assert stats.backend == "dask" and stats.workers == 2 and seen == [0, 1, 2, 3, 4]
    # Errors raised on a worker come back as results with on_error, or are raised.
    assert batch.run(int, ["1", "x", "3"], scheduler=cluster, on_error=lambda i, e: type(e).__name__) == \
        [1, "ValueError", 3]
    with pytest.raises(ValueError):
        batch.run(int, ["1", "x"], scheduler=cluster)


def test_dask_resample_tree_writes_the_same_files(cluster, assets, tmp_path):
    local = resample_tree([assets], tmp_path / "local", ResampleJob(ResampleOptions(fps=12)))
    remote = resample_tree([assets], tmp_path / "remote", ResampleJob(ResampleOptions(fps=12)), scheduler=cluster)
    assert [(r.input, r.status, r.keys_out) for r in local] == [(r.input, r.status, r.keys_out) for r in remote]
    for r in local:
        if r.status == "ok":
            twin = Path(str(r.output).replace(str(tmp_path / "local"), str(tmp_path / "remote")))
            assert Path(r.output).read_bytes() == twin.read_bytes()


# resample_tree ----------------------------------------------------------------------------------


def test_resample_tree_mirrors_the_folders(assets, tmp_path):
    from tweenkit import load

    out = tmp_path / "out"
    results = resample_tree([assets], out, ResampleJob(ResampleOptions(fps=10)))
    by_name = {Path(r.input).name: r for r in results}
    assert [Path(r.input).name for r in results] == ["broken.gltf", "flip_demo.gltf", "gimbal_demo.gltf", "tank.gltf"]
    assert by_name["broken.gltf"].status == "error" and "invalid JSON" in by_name["broken.gltf"].message
    assert by_name["broken.gltf"].message.startswith(str(assets / "demos" / "broken.gltf"))
    written = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert written == ["demos/flip_demo.bin", "demos/flip_demo.gltf", "demos/gimbal_demo.bin",
                       "demos/gimbal_demo.gltf", "vehicles/tracked/tank.bin", "vehicles/tracked/tank.gltf"]
    tank = by_name["tank.gltf"]
    assert tank.status == "ok" and tank.output == str(out / "vehicles" / "tracked" / "tank.gltf")
    assert tank.animations == 1 and tank.channels == 6 and tank.keys_in == 42 and tank.fps == 10.0
    back = load(out / "vehicles" / "tracked" / "tank.gltf")
    assert back.animations[0].channels[0].track.keys == 21  # 0..2 s at 10 fps


def test_resample_tree_suffix_jobs_and_globs(assets, tmp_path):
    a = resample_tree([assets], tmp_path / "a", ResampleJob(ResampleOptions(fps=10)), suffix=".glb")
    b = resample_tree([assets], tmp_path / "b", ResampleJob(ResampleOptions(fps=10)), suffix="glb", jobs=2)
    assert [(r.status, Path(r.output).name) for r in a] == [(r.status, Path(r.output).name) for r in b]
    for r in a:
        if r.status == "ok":
            assert r.output.endswith(".glb")
            assert Path(r.output).read_bytes() == (tmp_path / "b" / Path(r.output).relative_to(tmp_path / "a")).read_bytes()
    # A pattern mirrors below its fixed folders; a named file goes to the top.
    c = resample_tree([str(assets / "**" / "t*.gltf"), SAMPLES / "flip_demo.gltf"], tmp_path / "c",
                      ResampleJob(ResampleOptions(fps=10)), suffix=".glb")
    assert sorted(p.relative_to(tmp_path / "c").as_posix() for p in (tmp_path / "c").rglob("*.glb")) == \
        ["flip_demo.glb", "vehicles/tracked/tank.glb"]
    assert all(r.status == "ok" for r in c)
    with pytest.raises(UsageError, match="`suffix` must be one of .glb, .gltf"):
        resample_tree([assets], tmp_path / "d", suffix=".usd")


def test_resample_tree_refuses_collisions_and_its_own_input(assets, tmp_path):
    (assets / "demos" / "flip_demo.glb").write_bytes((assets / "demos" / "flip_demo.gltf").read_bytes())
    results = resample_tree([assets / "demos"], tmp_path / "o", ResampleJob(ResampleOptions(fps=10)), suffix=".glb")
    clash = [r for r in results if r.status == "error" and "also the output of" in (r.message or "")]
    # Sorted by path, flip_demo.glb comes first and keeps the name; flip_demo.gltf is refused.
    assert len(clash) == 1 and clash[0].input.endswith("flip_demo.gltf") and "flip_demo.glb" in clash[0].message
    for bad_out in (assets, assets / "demos" / "out"):
        with pytest.raises(UsageError, match="input folder"):
            resample_tree([assets], bad_out)
    # An output that would replace an input of the batch is an error result.
    pairs, errors = plan_tree([str(assets / "demos" / "*.gltf")], assets / "demos")
    assert pairs == [] and len(errors) == 3 and all("refusing to overwrite the input" in e.message for e in errors)


def test_resample_tree_leaves_no_empty_folders(tmp_path):
    d = tmp_path / "in" / "deep"
    d.mkdir(parents=True)
    (d / "bad.glb").write_bytes(b"glTF\x02\x00\x00\x00\x10")
    missing = tmp_path / "nothing_here"
    results = resample_tree([tmp_path / "in", missing], tmp_path / "out")
    assert [r.status for r in results] == ["error", "error"]
    assert "no such file" in results[1].message or "no such file" in results[0].message
    assert not (tmp_path / "out").exists()


def test_dask_workers_with_another_tweenkit_are_refused(cluster, monkeypatch):
    import tweenkit

    real = tweenkit.__version__
    monkeypatch.setattr(tweenkit, "__version__", "0.0.0-other")
    with pytest.raises(batch.ClusterError, match=f"runs tweenkit {real}, this is 0.0.0-other"):
        batch.run(picky, [1, 2], scheduler=cluster)
