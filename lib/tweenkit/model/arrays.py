"""Small array helpers the hot paths share.

They exist for start-up time, not speed: in numpy 2.4 a plain ``np.unique``
asks ``np.ma.is_masked`` first, and ``np.median`` checks for NaN through
``numpy.ma`` too, so the first call of either in a process imports
``numpy.ma``. A one-file ``tweenkit resample`` or ``check`` pays that
for nothing; these give the same values for the integer indices and finite
times they are used on.
"""
from __future__ import annotations

import numpy as np


def sorted_unique(values, kind=None) -> np.ndarray:
    """Sorted distinct values of an array, flattened (as ``np.unique``; NaNs are not merged).
    ``kind="stable"`` for a few sorted runs concatenated: timsort merges them in linear time."""
    out = np.sort(np.asarray(values).reshape(-1), kind=kind)
    if len(out) > 1:
        keep = np.empty(len(out), dtype=bool)
        keep[0] = True
        np.not_equal(out[1:], out[:-1], out=keep[1:])
        out = out[keep]
    return out


def median(values) -> float:
    """Median of a non-empty 1-D array of finite numbers, as ``np.median`` computes it
    (the mean of the two middle values when the count is even)."""
    a = np.asarray(values, dtype=np.float64).reshape(-1)
    k = len(a) // 2
    if len(a) % 2:
        return float(np.partition(a, k)[k])
    part = np.partition(a, (k - 1, k))
    return float(np.mean(part[k - 1:k + 1]))


def ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(s, s + c) for s, c in zip(starts, counts)])`` without the loop
    (int64; ``counts`` non-negative)."""
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    return np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts - starts, counts)


def count_below(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``np.searchsorted(a, q)`` (side left: the count of ``a < q_i``) for sorted ``a`` *and*
    sorted ``q``, by each ``a_j``'s place in ``q`` and a cumulative count: the same integers
    in ``len(a)`` binary searches instead of ``len(q)``."""
    pos = np.searchsorted(q, a, side="right")          # a_j < q_i  <=>  i >= pos_j
    return np.cumsum(np.bincount(pos, minlength=len(q) + 1)[:len(q)])
