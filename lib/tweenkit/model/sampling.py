"""Dense evaluation times shared by the error metrics and the gimbal analysis.

The dense set is the union of: every key time of every curve compared, the
midpoint of every interval between neighbouring keys, and a uniform grid of
:data:`DENSE_RATE` samples per second over the whole range (both ends
included). For piecewise slerp the error between two key-interpolated
curves peaks inside an interval, so keys and midpoints catch the corners and
the grid bounds what falls between (at 240 Hz a rotation of 360°/s moves
1.5° between samples).

Keys and midpoints are kept at their exact times. A grid point within
:data:`GRID_MERGE` of a grid step (4.2 µs at 240 Hz) of one of them is the
same sample and is not added again: 24, 30 and 60 fps keys and their
midpoints all fall on the 240 Hz grid, a float32 rounding away from it, and
counting them twice weighted the means and RMS towards the keys (and cost
a fifth of the corpus's samples).
"""
from __future__ import annotations

import numpy as np

from tweenkit.model.arrays import count_below, sorted_unique

#: Samples per second of the uniform part of the dense set.
DENSE_RATE = 240.0
#: Times closer than this fraction of a grid step are one sample: a dense grid point this
#: close to a key or midpoint is dropped, and a frame grid point this close to the end time
#: is replaced by it (:func:`tweenkit.operations.resample.frame_times`).
GRID_MERGE = 1e-3


def _anchors(key_times, start, end, rate: float) -> tuple[np.ndarray, float, float, int]:
    """The keys and their midpoints (sorted, unique), the range ``[lo, hi]`` and the number of
    grid steps over it: what :func:`dense_times` and :func:`dense_chunks` both start from."""
    # Curves of one animation usually share their time arrays (one accessor, one frame
    # grid): each distinct array once, since a repeat adds no sample.
    distinct = {id(k): k for k in key_times}.values()
    keys = [np.asarray(k, dtype=np.float64).reshape(-1) for k in distinct]
    keys = [k for k in keys if k.size]
    allk = np.concatenate(keys) if keys else np.zeros(1)
    lo = float(allk.min()) if start is None else float(start)
    hi = float(allk.max()) if end is None else float(end)
    parts = [allk]
    for k in keys:
        if k.size > 1:
            parts.append(0.5 * (k[1:] + k[:-1]))
    n = max(int(np.ceil((hi - lo) * rate)), 1)
    anchors = sorted_unique(np.concatenate(parts))
    return anchors, lo, hi, n


def dense_times(key_times, start: float | None = None, end: float | None = None,
                rate: float = DENSE_RATE) -> np.ndarray:
    """Sorted unique seconds covering ``[start, end]`` (default: the keys' range).

    ``key_times`` is an iterable of 1-D arrays (one per curve).
    """
    anchors, lo, hi, n = _anchors(key_times, start, end, rate)
    grid = np.linspace(lo, hi, n + 1)
    # A grid point within GRID_MERGE of a step from a key or midpoint is that sample again:
    # keys stored as float32 (1/30 s is 0.033333335) land a rounding away from the
    # float64 grid (8/240 s), and every 24, 30 or 60 fps key and midpoint falls on the 240 Hz grid.
    gap = _gaps(anchors, grid)
    # Two sorted runs (no kept grid point equals an anchor): a stable sort merges them.
    t = sorted_unique(np.concatenate([anchors, grid[gap > (GRID_MERGE / rate if rate > 0 else 0.0)]]), kind="stable")
    return t[(t >= lo) & (t <= hi)]


#: Grid points generated at once by :func:`dense_chunks`.
GRID_BLOCK = 1 << 16


def _grid_block(lo: float, hi: float, n: int, k0: int, k1: int) -> np.ndarray:
    """Points ``k0 .. k1 - 1`` of ``np.linspace(lo, hi, n + 1)`` (:func:`_grid_at`)."""
    return _grid_at(lo, hi, n, np.arange(k0, k1, dtype=np.int64))


def _grid_at(lo: float, hi: float, n: int, k: np.ndarray) -> np.ndarray:
    """Points ``k`` (indices, int64) of ``np.linspace(lo, hi, n + 1)``, computed as linspace
    does (``k * step + lo``, the last point exactly ``hi``), so the values are the same bits."""
    delta = np.subtract(np.asarray(hi, dtype=np.float64), np.asarray(lo, dtype=np.float64))
    y = k.astype(np.float64)
    step = delta / n
    if step == 0:
        y /= n
        y = y * delta
    else:
        y = y * step
    y += lo
    if n + 1 > 1:
        y[k == n] = hi
    return y


def _gaps(anchors: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Distance from each grid point to its nearest anchor (both sorted)."""
    right = count_below(anchors, grid) if np.all(np.isfinite(anchors)) else np.searchsorted(anchors, grid)
    return np.minimum(np.abs(grid - anchors[np.maximum(right - 1, 0)]),
                      np.abs(anchors[np.minimum(right, len(anchors) - 1)] - grid))


def dense_size(key_times, start: float | None = None, end: float | None = None,
               rate: float = DENSE_RATE) -> int:
    """``len(dense_times(key_times, start, end, rate))``, without building the grid.

    The union of the keys and midpoints is built (it is what the keys hold); of the grid,
    only the points next to an anchor are, since only they can merge with one. What a
    measurement really samples, counted before it allocates (:mod:`tweenkit.budget`).
    """
    anchors, lo, hi, n = _anchors(key_times, start, end, rate)
    merge = GRID_MERGE / rate if rate > 0 else 0.0
    inside = int(np.count_nonzero((anchors >= lo) & (anchors <= hi)))
    if not np.isfinite(hi - lo) or n + 1 <= max(GRID_BLOCK, 4 * len(anchors)):
        if not np.isfinite(hi - lo):
            return 2 ** 62
        grid = _grid_at(lo, hi, n, np.arange(n + 1, dtype=np.int64))
        return inside + int(np.count_nonzero(_gaps(anchors, grid) > merge))
    # A long range (steps wider than the merge distance): the grid points that can merge
    # with an anchor are the ones on either side of it.
    step = (hi - lo) / n
    near = np.floor((anchors - lo) / step).astype(np.int64)
    k = sorted_unique(np.clip(np.concatenate([near - 1, near, near + 1, near + 2]), 0, n))
    merged = int(np.count_nonzero(_gaps(anchors, _grid_at(lo, hi, n, k)) <= merge))
    return inside + (n + 1) - merged


def dense_chunks(key_times, size: int, start: float | None = None, end: float | None = None,
                 rate: float = DENSE_RATE):
    """:func:`dense_times` in pieces of ``size`` samples (the last may be shorter), in order.

    The concatenation of the pieces is exactly ``dense_times(key_times, start, end, rate)``,
    but only the keys, their midpoints and one block of grid points are held at once:
    memory is bounded by the keys and ``size``, not by the time range.
    """
    anchors, lo, hi, n = _anchors(key_times, start, end, rate)
    merge = GRID_MERGE / rate if rate > 0 else 0.0
    size = max(int(size), 1)
    pending: list[np.ndarray] = []
    held = 0
    taken = 0          # anchors already placed
    last = None        # the largest sample placed so far
    block = max(GRID_BLOCK, size)
    for k0 in range(0, n + 1, block):
        k1 = min(k0 + block, n + 1)
        grid = _grid_block(lo, hi, n, k0, k1)
        gap = _gaps(anchors, grid)
        upto = len(anchors) if k1 == n + 1 else int(np.searchsorted(anchors, grid[-1], side="right"))
        t = sorted_unique(np.concatenate([anchors[taken:upto], grid[gap > merge]]))
        taken = max(taken, upto)
        t = t[(t >= lo) & (t <= hi)]
        if last is not None:
            t = t[t > last]
        if not len(t):
            continue
        last = t[-1]
        pending.append(t)
        held += len(t)
        while held >= size:
            joined = np.concatenate(pending) if len(pending) > 1 else pending[0]
            yield joined[:size]
            rest = joined[size:]
            pending, held = ([rest] if len(rest) else []), len(rest)
    if held:
        yield np.concatenate(pending) if len(pending) > 1 else pending[0]
