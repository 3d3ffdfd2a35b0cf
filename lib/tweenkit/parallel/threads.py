"""Independent parts of one file's work on threads: root subtrees measured apart
(:func:`in_threads`), the chunks of one dense sample set (:func:`ordered_map`).

numpy releases the GIL inside its array loops, so two parts of a measurement
run on two cores at once as long as each pass is large (the measurement's
passes cover thousands of samples). Only parts that share nothing are given
to threads; their results come back in the parts' order, and the caller
combines them in that order, so the output is the same with one thread or
many. Work already on one of these threads runs its own parts in line (no
threads of threads).

How many threads: :data:`THREADS`, by default the CPUs this process may run
on (``os.sched_getaffinity``), at most :data:`MAX_THREADS`. A worker process
of a batch (:mod:`tweenkit.parallel.batch`, ``--jobs N``) uses one: the batch
already keeps the cores busy. ``TWEENKIT_THREADS=1`` turns it off.
"""
from __future__ import annotations

import contextvars
import os
import threading
from collections import deque

#: Upper bound on the threads of :func:`in_threads` (more parts than cores only add memory).
MAX_THREADS = 4


def _default_threads() -> int:
    given = os.environ.get("TWEENKIT_THREADS", "").strip()
    if given.isdigit() and int(given) > 0:
        return int(given)
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:   # macOS, Windows
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, MAX_THREADS))


#: Threads :func:`in_threads` uses; set to 1 in batch worker processes.
THREADS = _default_threads()


_here = threading.local()


def _marked(func):
    def run(x):
        _here.inside = True
        return func(x)
    return run


def _submit(pool, run, x):
    """``run(x)`` on the pool in a copy of this thread's context: the sample limit
    (``tweenkit.budget.limit``, ``--max-samples``) and the open output transaction are
    context variables, which a pool's threads would otherwise not see."""
    return pool.submit(contextvars.copy_context().run, run, x)


def _threads_for(n: int) -> int:
    return 1 if getattr(_here, "inside", False) else min(THREADS, n)


#: Work (samples) below which :func:`in_threads` stays in this thread: a pool costs time to
#: start, and small passes hold the GIL more than they release it.
MIN_WORK = 1 << 17


def in_threads(func, parts, work: int | None = None) -> list:
    """``[func(p) for p in parts]``, the parts on up to :data:`THREADS` threads when there
    are several (and ``work``, the samples they cover, when given, is at least
    :data:`MIN_WORK`); in order. An exception a part raises is raised here (the first in order)."""
    parts = list(parts)
    n = _threads_for(len(parts)) if work is None or work >= MIN_WORK else 1
    if n <= 1:
        return [func(p) for p in parts]
    from concurrent.futures import ThreadPoolExecutor

    run = _marked(func)
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="tweenkit") as pool:
        futures = [_submit(pool, run, p) for p in parts]
        return [f.result() for f in futures]


def ordered_map(func, items):
    """``func(x) for x in items``, lazily and in order: the first in this thread, the rest
    on up to :data:`THREADS` threads with at most one more in flight than threads, so
    memory stays a few items' worth however long ``items`` runs."""
    items = iter(items)
    first = next(items, _END)
    if first is _END:
        return
    yield func(first)
    n = _threads_for(THREADS)
    if n <= 1:
        for x in items:
            yield func(x)
        return
    from concurrent.futures import ThreadPoolExecutor

    run = _marked(func)
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="tweenkit") as pool:
        pending = deque()
        for x in items:
            pending.append(_submit(pool, run, x))
            if len(pending) > n:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


_END = object()
