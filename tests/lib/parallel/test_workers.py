"""tweenkit.parallel.workers: one item at a time, a worker retired after its item raised, nothing on the
terminal from a worker, the memory limit."""
from __future__ import annotations

import os
import sys

import pytest

from tweenkit.errors import UsageError
from tweenkit.parallel import batch, workers


def pid_unless_zero(x):
    """Item 0 fails as a pxr C++ exception does, then the worker would be in an unknown state."""
    if x == 0:
        os.write(2, b"Warning: in SdfPath at line 1 of sdf/path.cpp -- raw C++ diagnostic\n")
        raise TypeError(f"No to_python (by-value) converter found for C++ type: pid {os.getpid()}")
    if x == 1:
        print("a Python warning on sys.stderr", file=sys.stderr)
    return os.getpid()


def allocate(x):
    if x == "huge":
        return len(bytearray(2 << 30))   # 2 GiB, over a 512 MiB address-space limit
    return os.getpid()


def _run(func, items, size=1, memory=None):
    pool = workers.Pool(size, memory)
    try:
        return dict(pool.run(func, items, list(range(len(items))), None)), pool
    finally:
        pool.close()


def test_a_worker_whose_item_raised_is_replaced_before_the_next_item(capfd):
    out, pool = _run(pid_unless_zero, [0, 1, 2])
    failed = out[0].exc
    assert isinstance(failed, TypeError) and "converter" in str(failed)
    first = int(str(failed).rsplit(" ", 1)[1])
    assert out[1] == out[2] != first        # a fresh worker for item 1, kept for item 2
    assert pool.started == 2 and pool.crashes == 0
    # The worker's fd 2 never reached ours: the C++ line is a note of the exception that followed it.
    err = capfd.readouterr().err
    assert "raw C++ diagnostic" not in err and "Python warning" not in err, err
    assert any("raw C++ diagnostic" in n for n in failed.__notes__)


def test_out_of_memory_in_a_worker_is_one_line_and_the_next_file_runs():
    out, pool = _run(allocate, ["huge", "small", "small2"], memory=512 << 20)
    assert isinstance(out[0].exc, MemoryError)
    assert isinstance(out[1], int) and out[1] == out[2]
    assert pool.started == 2
    assert batch.crash_message("big.glb", out[0].exc) == "big.glb: out of memory while working on it"


def test_an_exception_that_does_not_pickle_is_an_item_error_naming_it():
    class Odd(Exception):
        def __init__(self, a, b):
            super().__init__(a)

    out = workers._portable(Odd(1, 2))
    assert isinstance(out, workers.ItemError) and str(out) == "Odd: 1"
    assert batch.crash_message("f.usd", workers.ItemError("MemoryError: ")) == "f.usd: out of memory while working on it"


@pytest.mark.parametrize("text, expected", [("", None), ("1G", 1 << 30), ("1500M", 1500 << 20),
                                            ("2 GiB", 2 << 30), (str(1 << 30), 1 << 30)])
def test_the_worker_memory_limit_reads_sizes(text, expected):
    assert workers.worker_memory(text) == expected


@pytest.mark.parametrize("text", ["lots", "1X", "-1G", "10M"])
def test_a_bad_worker_memory_limit_is_a_usage_error(text):
    with pytest.raises(UsageError, match="TWEENKIT_WORKER_MEMORY"):
        workers.worker_memory(text)
