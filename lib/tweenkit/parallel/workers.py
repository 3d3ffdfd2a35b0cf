"""Local worker processes for a batch: one item at a time each, retired after a failure, gone with their parent.

:class:`Pool` is what :mod:`tweenkit.parallel.batch` runs ``--jobs N`` on. It
differs from ``concurrent.futures.ProcessPoolExecutor`` in the three ways a
batch of hostile files needs:

* **One item at a time, retired after a failure.** A worker is handed its
  next item only after it answered the last, so the parent always knows
  which item a worker is on. A worker whose per-file function *raised*
  (``MemoryError``, ``RecursionError``, a C++ exception from pxr surfacing as
  a strange ``TypeError``: anything the function did not turn into a result)
  may be left in a bad state (a half-built USD registry, a heap near its
  limit), so it answers and exits; the next item goes to a fresh worker. A
  worker that *dies* (a fatal signal, the OOM killer) costs only its item:
  the item is retried once, alone, in a fresh worker, and is an error
  (:class:`Crashed`) only if it dies again.
* **The parent alone writes the terminal.** Each worker points its file
  descriptor 2 (where pxr's C++ diagnostics, Python warnings and tracebacks
  go) at a private temporary file. What an item wrote there is dropped when
  the item succeeded and attached as a note (``add_note``, shown by
  ``--debug``) to the exception when it raised. With ``TWEENKIT_DEBUG`` set,
  workers keep the terminal's stderr.
* **Workers exit with their parent.** On Linux each worker asks the kernel
  for SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``; only when
  started from the main thread, since the signal follows the *thread* that
  started it); everywhere a watchdog thread checks ``os.getppid()`` every
  :data:`WATCH_INTERVAL` s, and an idle worker sees its pipe close. So no
  worker outlives a SIGKILLed parent by more than about a second, and
  multiprocessing's resource tracker, which exits when the last process
  holding its pipe is gone, follows.

``TWEENKIT_WORKER_MEMORY`` (bytes, or with a ``K``/``M``/``G`` suffix, binary)
limits each worker's address space (``RLIMIT_AS``, Linux and macOS): a file
that needs more fails with "out of memory" instead of taking the machine
down, and its worker is replaced. The tests use it to make one file run out
of memory for real.
"""
from __future__ import annotations

import os
import re
import sys
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Iterator

from tweenkit import budget
from tweenkit.errors import TweenkitError, UsageError
from tweenkit.parallel import threads

#: Environment variable: each local worker's address-space limit (see the module docstring).
MEMORY_ENV = "TWEENKIT_WORKER_MEMORY"
#: Seconds between a worker's checks that its parent is still there.
WATCH_INTERVAL = 0.5
#: The most of one item's captured stderr kept for its exception's note (the end of it).
STDERR_TAIL = 16 << 10
#: Seconds a worker gets to exit by itself before it is killed.
EXIT_GRACE = 2.0

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
_SIZE = re.compile(r"(\d+(?:\.\d+)?)\s*([KMGT]?)(?:i?B)?", re.IGNORECASE)


class ItemError(TweenkitError):
    """What a per-file function raised in a worker, when the exception itself does not survive pickling."""


@dataclass
class Raised:
    """An exception a per-file function raised in a worker, carried back as data."""

    exc: BaseException


@dataclass
class Crashed:
    """The item's worker died twice on it: in the pool, then alone in a fresh process."""


def worker_memory(value: str | None = None) -> int | None:
    """Bytes of :data:`MEMORY_ENV` (``value`` when given): ``None`` when unset, UsageError when malformed."""
    text = (os.environ.get(MEMORY_ENV, "") if value is None else str(value)).strip()
    if not text:
        return None
    m = _SIZE.fullmatch(text)
    n = float(m[1]) * _UNITS[m[2].upper()] if m else 0
    if n < 64 << 20:
        raise UsageError(f"{MEMORY_ENV} must be a size of at least 64M (bytes, or with K, M or G), got {text!r}")
    return int(n)


def call(func: Callable, item, limit: int | None = None):
    """``func(item)`` in a worker (local or Dask); an exception comes back as :class:`Raised` (picklable).
    ``limit``: the caller's :func:`tweenkit.budget.max_samples`, in force here too."""
    threads.THREADS = 1   # a worker process: the batch already uses the cores
    try:
        with budget.limit(limit):
            return func(item)
    except Exception as exc:  # noqa: BLE001  (the parent decides, with on_error)
        return Raised(_portable(exc))


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else an :class:`ItemError` saying what it was; with its traceback as a note."""
    import pickle

    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:  # noqa: BLE001  (e.g. custom __init__ signatures, pxr objects in the arguments)
        exc = ItemError(f"{type(exc).__name__}: {exc}")
    exc.add_note(f"in the worker:\n{text}")
    return exc


# the parent's side ---------------------------------------------------------------------------


class _Worker:
    """One worker process and the parent's end of its pipe."""

    def __init__(self, ctx, memory: int | None):
        parent_end, child_end = ctx.Pipe(duplex=True)
        main = threading.current_thread() is threading.main_thread()
        self.process = ctx.Process(target=_serve, args=(child_end, os.getpid(), memory, main), daemon=True,
                                   name="tweenkit-worker")
        self.process.start()
        child_end.close()   # so that the worker's death closes the pipe for us
        self.conn = parent_end

    def stop(self, *, kill: bool = False) -> None:
        try:
            if not kill:
                self.conn.send(None)
        except (OSError, ValueError):
            kill = True
        self.process.join(0 if kill else EXIT_GRACE)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(EXIT_GRACE)
        self.conn.close()
        self.process.close()


class Pool:
    """Up to ``size`` worker processes (``spawn``), started as the work needs them.

    ``memory``: each worker's address-space limit in bytes (default :func:`worker_memory`).
    ``crashes`` counts the workers that died under an item; ``started`` the workers started.
    """

    def __init__(self, size: int, memory: int | None = None):
        import multiprocessing

        self.size = max(1, int(size))
        self.memory = worker_memory() if memory is None else memory
        self._ctx = multiprocessing.get_context("spawn")
        self._idle: list[_Worker] = []
        self.crashes = 0
        self.started = 0

    def _worker(self) -> _Worker:
        if self._idle:
            return self._idle.pop()
        self.started += 1
        return _Worker(self._ctx, self.memory)

    def run(self, func: Callable, items: list, order: list[int], limit: int | None) -> Iterator[tuple[int, Any]]:
        """``(index, outcome)`` for each index of ``order``, in completion order; ``outcome`` is
        ``func(items[index])``, a :class:`Raised` or a :class:`Crashed`."""
        from multiprocessing.connection import wait

        todo = deque(order)
        alone: deque[int] = deque()   # died once in the pool: retried one at a time in a fresh worker
        died_once: set[int] = set()
        busy: dict[_Worker, int] = {}
        try:
            while todo or alone or busy:
                while todo and len(busy) < self.size:
                    self._give(self._worker(), busy, func, items, todo.popleft(), limit)
                if alone and not busy:
                    self.started += 1
                    self._give(_Worker(self._ctx, self.memory), busy, func, items, alone.popleft(), limit)
                by_handle = {}
                for w in busy:
                    by_handle[w.conn] = by_handle[w.process.sentinel] = w
                for w in {by_handle[h] for h in wait(list(by_handle))}:
                    i = busy.pop(w)
                    answer = self._answer(w)
                    if answer is None:   # the worker died under item i
                        self.crashes += 1
                        w.stop(kill=True)
                        if i in died_once:
                            yield i, Crashed()
                        else:
                            died_once.add(i)
                            alone.append(i)
                        continue
                    outcome, retire = answer
                    if retire:
                        w.stop()   # it is already exiting: a failure may have left it in a bad state
                    else:
                        self._idle.append(w)
                    yield i, outcome
        finally:
            for w in busy:   # abandoned mid-run (an error, a closed generator): their answers are stale
                w.stop(kill=True)

    def _give(self, w: _Worker, busy: dict, func, items, i: int, limit) -> None:
        busy[w] = i
        try:
            w.conn.send((func, items[i], limit))
        except (OSError, ValueError):
            pass   # it died before taking the item: wait() sees its sentinel
        except Exception as exc:  # noqa: BLE001  (the item or the function does not pickle)
            raise UsageError(f"a batch item cannot be sent to a worker process: {type(exc).__name__}: {exc}") from None

    @staticmethod
    def _answer(w: _Worker):
        """``(outcome, retire)`` from ``w``, or ``None`` when it died without answering."""
        try:
            if not w.conn.poll():
                return None
            return w.conn.recv()
        except (EOFError, OSError):
            return None
        except Exception as exc:  # noqa: BLE001  (the result did not unpickle here)
            return Raised(ItemError(f"the worker's result could not be read: {type(exc).__name__}: {exc}")), False

    def close(self) -> None:
        while self._idle:
            self._idle.pop().stop()


# the worker's side ---------------------------------------------------------------------------


def _serve(conn, parent: int, memory: int | None, pdeathsig: bool) -> None:
    """A worker's life: follow the parent, limit memory, capture fd 2, then answer items until told to stop."""
    _follow(parent, pdeathsig)
    _limit_memory(memory)
    sink = _capture_stderr()
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return   # the parent is gone
        if task is None:
            return
        func, item, limit = task
        outcome = call(func, item, limit)
        retire = isinstance(outcome, Raised)
        written = _take_stderr(sink)
        if retire and written.strip():
            outcome.exc.add_note(f"the worker's stderr:\n{written}")
        try:
            conn.send((outcome, retire))
        except (OSError, EOFError):
            return
        except Exception as exc:  # noqa: BLE001  (the result does not pickle)
            retire = True
            conn.send((Raised(ItemError(f"the result could not be sent back: {type(exc).__name__}: {exc}")),
                       retire))
        if retire:
            return


def _follow(parent: int, pdeathsig: bool) -> None:
    """Exit when the parent does: the kernel's parent-death signal (Linux) and a watchdog thread."""
    if pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)   # 1: PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:   # it died before the signal was asked for
        os._exit(1)

    def watch():
        while True:
            time.sleep(WATCH_INTERVAL)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="tweenkit-parent-watch").start()


def _limit_memory(memory: int | None) -> None:
    if memory is None:
        return
    try:
        import resource
    except ImportError:   # Windows: no RLIMIT_AS
        return
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    soft = memory if hard == resource.RLIM_INFINITY else min(memory, hard)
    resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _capture_stderr():
    """Point fd 2 at an anonymous temporary file (kept open: returned); ``None`` under TWEENKIT_DEBUG."""
    import tempfile

    if os.environ.get("TWEENKIT_DEBUG", "") not in ("", "0"):
        return None
    sink = tempfile.TemporaryFile()
    sys.stderr.flush()
    os.dup2(sink.fileno(), 2)
    return sink


def _take_stderr(sink) -> str:
    """What was written to fd 2 since the last call (its last :data:`STDERR_TAIL` bytes); then empty it."""
    if sink is None:
        return ""
    try:
        sys.stderr.flush()
        size = os.fstat(2).st_size
        if not size:
            return ""
        os.lseek(2, max(0, size - STDERR_TAIL), os.SEEK_SET)
        data = os.read(2, STDERR_TAIL)
        os.ftruncate(2, 0)
        os.lseek(2, 0, os.SEEK_SET)
    except (OSError, ValueError):
        return ""
    return data.decode("utf-8", "replace")
