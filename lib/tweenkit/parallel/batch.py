"""Per-file work for a batch: in this process, in local worker processes, or on a Dask cluster.

:func:`run` maps one *per-file function* over items (usually paths, sorted)
and returns the results in the input order, whatever order they finished
in. Three backends give the same results:

* ``jobs=1`` (default): in this process, one item after the other;
* ``jobs=N``: up to N local worker processes (``concurrent.futures``, started
  with ``spawn``, so the same code runs on Linux, macOS and Windows), as many
  as the work pays for (:func:`workers_for`: a batch of small files runs in
  this process, since starting a worker costs more than it saves);
* ``scheduler="tcp://HOST:PORT"``: the tasks of an existing Dask cluster
  (``distributed``, the optional extra ``tweenkit[dask]``, imported only
  then). The workers need the same tweenkit installed, and must see the
  input files at the same paths (shared storage): items are sent, not file
  contents.

The function must be *picklable*: a module-level function, or a
``functools.partial`` of one with picklable arguments. It should return a
plain data object that does not depend on where it ran (no timings, no
process ids): that is what makes ``--jobs 1``, ``--jobs N`` and a cluster
agree. Wall-clock time and the backend go in :class:`BatchStats`, apart.

A per-file function is expected to turn a bad input into an error *result*
(as :func:`tweenkit.pipelines.check.check_file` does). Anything it raises anyway is,
with ``on_error``, turned into that item's result by ``on_error(item,
exc)``, so one bad file never stops the batch; without ``on_error`` it is
raised here, as in a plain loop. Local workers (:mod:`tweenkit.parallel.workers`)
take one item at a time: a worker whose item raised is retired and replaced
before the next item, a worker that dies (a crash in native code, the OOM
killer) costs only its item, retried alone in a fresh process and an error
(:class:`WorkerCrashedError`) only if it dies again; workers never write to
the terminal and exit with their parent. On a cluster, Dask itself moves the tasks
of a lost worker elsewhere and gives up on a task that has killed several
(``distributed.scheduler.allowed-failures``); that item's result is then
``on_error(item, KilledWorker)``.

Submission order: items that are paths are started largest file first
(a ``.gltf`` counts its ``.bin``), which keeps the slowest file from
starting last. The results keep the input order.

``progress(done, total, item)`` is called in this process: once with
``done=0`` (``item`` ``None``) before any work, then after each finished
item (in completion order). The library never prints; the CLI draws a bar.

The resample pipeline's tree mode (``tweenkit resample DIR -o OUTDIR``) lives
in :mod:`tweenkit.pipelines.resample`; it runs here like every other command.
"""
from __future__ import annotations

import os
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import tweenkit
from tweenkit.budget import max_samples
from tweenkit.errors import TweenkitError, UsageError
from tweenkit.parallel.cluster import DASK_INSTALL, ClusterError, connect
from tweenkit.parallel.workers import ItemError  # noqa: F401  (re-exported: part of this module's API)
from tweenkit.parallel.workers import Crashed, Pool, Raised, call

#: Seconds to import ``distributed``, reach a Dask scheduler and see its first worker, in all:
#: with the start and the end of the command, a scheduler that never answers costs under 10 s.
SCHEDULER_TIMEOUT = 6.0

#: The values of :attr:`BatchStats.backend`.
BACKENDS = ("serial", "processes", "dask")


class WorkerCrashedError(TweenkitError):
    """The worker process running an item died (it was retried alone, and died again)."""


@dataclass
class BatchStats:
    """How a batch ran; kept out of the per-file results. ``elapsed`` is wall-clock seconds."""

    backend: str = "serial"
    workers: int = 1
    items: int = 0
    elapsed: float = 0.0
    crashes: int = 0

    @property
    def where(self) -> str:
        return {"serial": "in this process", "processes": f"on {self.workers} worker processes",
                "dask": f"on a Dask cluster ({self.workers} worker(s))"}[self.backend]

    def describe(self, items: int | None = None, noun: str = "item") -> str:
        n = self.items if items is None else items
        return f"{n} {noun}(s) in {self.elapsed:.1f} s {self.where}"


def resolve_jobs(jobs) -> int:
    """``None`` -> 1, ``0`` -> every CPU, ``N >= 1`` -> N; anything else is a UsageError."""
    if jobs is None:
        return 1
    try:
        n = int(jobs)
    except (TypeError, ValueError):
        raise UsageError(f"`jobs` must be a whole number, got {jobs!r}") from None
    if n != jobs and not isinstance(jobs, str):
        raise UsageError(f"`jobs` must be a whole number, got {jobs!r}")
    if n < 0:
        raise UsageError(f"`jobs` must be 0 (every CPU) or more, got {jobs!r}")
    return n or (os.cpu_count() or 1)


def run(func: Callable, items: Iterable, jobs: int = 1, scheduler: str | None = None,
        progress: Callable | None = None, *, on_error: Callable | None = None,
        stats: BatchStats | None = None) -> list:
    """``[func(item) for item in items]``, on the backend asked for (see the module docstring).

    ``jobs`` and ``scheduler`` are exclusive (a scheduler decides its own
    parallelism). ``stats``, when given, is filled in.
    """
    with Runner(jobs, scheduler) as runner:
        out = runner.map(func, items, progress=progress, on_error=on_error)
    if stats is not None:
        for k, v in vars(runner.stats).items():
            setattr(stats, k, v)
    return out


class Runner:
    """A backend kept open across several maps (a check and then its HTML plots share the workers).

    ``with Runner(jobs=4) as r: a = r.map(f, xs); b = r.map(g, ys)``.
    ``stats`` accumulates over the maps.
    """

    def __init__(self, jobs: int = 1, scheduler: str | None = None, *, timeout: float = SCHEDULER_TIMEOUT):
        if scheduler is not None and jobs not in (None, 1):
            raise UsageError("`jobs` and `scheduler` exclude each other: the cluster has its own workers")
        self.jobs = resolve_jobs(jobs)
        self.scheduler = check_scheduler(scheduler) if scheduler is not None else None
        self.timeout = float(timeout)
        self.backend = "dask" if self.scheduler else ("processes" if self.jobs > 1 else "serial")
        # What actually ran: a process backend that only ever saw one item stays "serial".
        self.stats = BatchStats(backend="dask" if self.scheduler else "serial", workers=1)
        self._pool = None
        self._client = None

    def __enter__(self) -> "Runner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        if self._client is not None:
            try:
                self._client.close()
            finally:
                self._client = None

    def map(self, func: Callable, items: Iterable, *, progress: Callable | None = None,
            on_error: Callable | None = None) -> list:
        return list(self.imap(func, items, progress=progress, on_error=on_error))

    def imap(self, func: Callable, items: Iterable, *, progress: Callable | None = None,
             on_error: Callable | None = None) -> Iterator:
        """Results in input order, each as soon as it and all before it are done."""
        items = list(items)
        t0 = time.perf_counter()
        _report(progress, 0, len(items), None)
        try:
            if self.backend == "dask":
                gen = self._dask(func, items, progress, on_error)
            elif self.backend == "processes" and workers_for(items, self.jobs) > 1:
                gen = self._processes(func, items, progress, on_error)
            else:
                gen = self._serial(func, items, progress, on_error)
            yield from gen
        finally:
            self.stats.items += len(items)
            self.stats.elapsed += time.perf_counter() - t0

    # serial ---------------------------------------------------------------------------------

    def _serial(self, func, items, progress, on_error):
        for n, item in enumerate(items, 1):
            if on_error is None:
                out = func(item)
            else:
                try:
                    out = func(item)
                except Exception as exc:  # noqa: BLE001  (on_error decides)
                    out = on_error(item, exc)
            _report(progress, n, len(items), item)
            yield out

    # local processes ------------------------------------------------------------------------

    def _processes(self, func, items, progress, on_error):
        if self._pool is None:
            self._pool = Pool(workers_for(items, self.jobs))
            self.stats.backend = "processes"
            self.stats.workers = max(self.stats.workers, self._pool.size)
        crashes = self._pool.crashes

        def outcomes():
            for i, out in self._pool.run(func, items, _by_cost(items), _budget_limit()):
                if isinstance(out, Crashed):
                    out = _handle(items[i], WorkerCrashedError(
                        f"{items[i]}: the worker process died while working on it "
                        "(a crash in native code, or out of memory)"), on_error)
                elif isinstance(out, Raised):
                    out = _handle(items[i], out.exc, on_error)
                yield i, out

        try:
            yield from _in_order(outcomes(), items, progress)
        finally:
            self.stats.crashes += self._pool.crashes - crashes

    # Dask -----------------------------------------------------------------------------------

    def _connect(self):
        if self._client is None:
            self._client = connect(self.scheduler, self.timeout)
            self.stats.workers = len(self._client.nthreads())
        return self._client

    def _probe(self, client, func):

        modules = sorted({_module_of(func), __name__, call.__module__})
        try:
            answers = client.run(_worker_probe, modules)
        except Exception as exc:  # noqa: BLE001  (an unpicklable probe means tweenkit is missing there)
            raise ClusterError(f"the Dask workers at {self.scheduler} cannot run tweenkit: "
                               f"{type(exc).__name__}: {exc}. Install the same tweenkit "
                               f"({tweenkit.__version__}) on every worker: {DASK_INSTALL}") from None
        for worker, (version, missing) in sorted(answers.items()):
            if missing:
                raise ClusterError(f"Dask worker {worker} cannot import {', '.join(missing)}: install the "
                                   f"same tweenkit ({tweenkit.__version__}) on every worker: {DASK_INSTALL}")
            if version != tweenkit.__version__:
                raise ClusterError(f"Dask worker {worker} runs tweenkit {version}, this is {tweenkit.__version__}: "
                                   "install the same version everywhere, so that the results agree")

    def _dask(self, func, items, progress, on_error):
        if not items:
            return
        client = self._connect()
        from distributed import as_completed

        self._probe(client, func)
        limit = _budget_limit()
        token = uuid.uuid4().hex[:12]
        order = _by_cost(items)
        futures = {}
        for rank, i in enumerate(order):
            f = client.submit(call, func, items[i], limit, key=f"tweenkit-{token}-{i}", pure=False,
                              priority=len(order) - rank)
            futures[f] = i

        def outcomes():
            for f in as_completed(list(futures), loop=client.loop):
                i = futures[f]
                try:
                    out = f.result()
                except Exception as exc:  # noqa: BLE001  (a task error, a killed worker, a lost cluster)
                    out = _handle(items[i], exc, on_error)
                else:
                    if isinstance(out, Raised):
                        out = _handle(items[i], out.exc, on_error)
                f.release()
                yield i, out

        try:
            yield from _in_order(outcomes(), items, progress)
        finally:
            client.cancel([f for f in futures if not f.done()])


def _in_order(outcomes, items, progress):
    """``(index, result)`` pairs in completion order -> the results in input order, each as soon as
    it and all before it are in; ``progress`` told of each as it arrives."""
    results: dict[int, Any] = {}
    next_out = 0
    for done, (i, out) in enumerate(outcomes, 1):
        results[i] = out
        _report(progress, done, len(items), items[i])
        while next_out in results:
            yield results.pop(next_out)
            next_out += 1


def check_scheduler(address: str) -> str:
    """A Dask scheduler address (``tcp://HOST:PORT``, ``tls://…``), or UsageError."""
    a = str(address).strip()
    if "://" not in a:
        raise UsageError(f"`scheduler` must be an address like tcp://HOST:PORT, got {address!r}")
    scheme, rest = a.split("://", 1)
    if not scheme or not rest:
        raise UsageError(f"`scheduler` must be an address like tcp://HOST:PORT, got {address!r}")
    return a


# helpers -----------------------------------------------------------------------------------


def _budget_limit() -> int:
    """The sample limit in force here (``--max-samples``, ``TWEENKIT_MAX_SAMPLES`` or the default), for the workers."""

    return max_samples()


def _worker_probe(modules):
    import importlib

    missing = []
    for m in modules:
        try:
            importlib.import_module(m)
        except Exception:  # noqa: BLE001
            missing.append(m)
    try:
        from tweenkit import __version__
    except Exception:  # noqa: BLE001
        __version__ = None
    return __version__, missing


def _report(progress, done, total, item):
    if progress is not None:
        progress(done, total, item)


def _handle(item, exc, on_error):
    if on_error is None:
        raise exc
    return on_error(item, exc)


def _module_of(func) -> str:
    inner = getattr(func, "func", func)  # functools.partial
    return getattr(inner, "__module__", None) or __name__


def file_cost(item) -> int:
    """Bytes to read for an item that is a path (or a tuple starting with one); 0 otherwise."""
    if isinstance(item, tuple) and item:
        item = item[0]
    if not isinstance(item, (str, os.PathLike)):
        return 0
    try:
        p = Path(item)
        size = p.stat().st_size
        if p.suffix.lower() == ".gltf":
            bin_ = p.with_suffix(".bin")
            if bin_.is_file():
                size += bin_.stat().st_size
        return size
    except (OSError, ValueError):
        return 0


#: Input bytes that earn a local worker process its start: spawning one and importing numpy and
#: tweenkit costs about what this process needs to work through this much glTF (measured:
#: tests/bench/README.md), so smaller batches stay in one process.
WORKER_BYTES = 8 << 20


def workers_for(items, jobs: int) -> int:
    """Local worker processes for ``items``: at most ``jobs`` and one per item, and, when the items
    are paths, one per :data:`WORKER_BYTES` of input (at least one: then the batch runs in this
    process, which is never slower than starting a worker). Items of unknown cost (not paths)
    get ``jobs``."""
    n = min(int(jobs), len(items))
    total = sum(file_cost(x) for x in items)
    if total and n > 1:
        n = min(n, max(1, total // WORKER_BYTES))
    return max(n, 1)


def _by_cost(items) -> list[int]:
    costs = [file_cost(x) for x in items]
    return sorted(range(len(items)), key=lambda i: (-costs[i], i))


def crash_message(item, exc) -> str:
    """The one-line result message of an item whose per-file function raised ``exc`` instead of
    returning an error result, for every command's ``on_error``: ``"<item>: out of memory ..."``
    for a MemoryError (a file too big for the memory there, or for ``TWEENKIT_WORKER_MEMORY``),
    the message of a :class:`WorkerCrashedError`, else ``"<item>: internal error: <type>: <message>"``
    (a bug)."""
    if isinstance(exc, MemoryError) or (isinstance(exc, ItemError) and str(exc).startswith("MemoryError")):
        detail = " ".join(str(exc).split()).removeprefix("MemoryError:").strip()
        return f"{item}: out of memory while working on it" + (f" ({detail})" if detail else "")
    if isinstance(exc, WorkerCrashedError):
        return " ".join(str(exc).split())
    return f"{item}: internal error: {type(exc).__name__}: {' '.join(str(exc).split())}"


def absolute_inputs(inputs) -> list[str]:
    """Inputs with relative paths (and patterns) made absolute against this process's folder.

    For a cluster: its workers do not share this process's working folder.
    """
    return [str(x) if os.path.isabs(str(x)) else os.path.join(os.getcwd(), str(x)) for x in inputs]
