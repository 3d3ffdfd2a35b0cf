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

from .arrays import sorted_unique

#: Samples per second of the uniform part of the dense set.
DENSE_RATE = 240.0
#: Times closer than this fraction of a grid step are one sample: a dense grid point this
#: close to a key or midpoint is dropped, and a frame grid point this close to the end time
#: is replaced by it (:func:`tweenkit.resampling.frame_times`).
GRID_MERGE = 1e-3


def dense_times(key_times, start: float | None = None, end: float | None = None,
                rate: float = DENSE_RATE) -> np.ndarray:
    """Sorted unique seconds covering ``[start, end]`` (default: the keys' range).

    ``key_times`` is an iterable of 1-D arrays (one per curve).
    """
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
    grid = np.linspace(lo, hi, n + 1)
    # A grid point within GRID_MERGE of a step from a key or midpoint is that sample again:
    # keys stored as float32 (1/30 s is 0.033333335) land a rounding away from the
    # float64 grid (8/240 s), and every 24, 30 or 60 fps key and midpoint falls on the 240 Hz grid.
    right = np.searchsorted(anchors, grid)
    gap = np.minimum(np.abs(grid - anchors[np.maximum(right - 1, 0)]),
                     np.abs(anchors[np.minimum(right, len(anchors) - 1)] - grid))
    t = sorted_unique(np.concatenate([anchors, grid[gap > (GRID_MERGE / rate if rate > 0 else 0.0)]]))
    return t[(t >= lo) & (t <= hi)]
