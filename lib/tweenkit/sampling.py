"""Dense evaluation times shared by the error metrics and the gimbal analysis.

The dense set is the union of: every key time of every curve compared, the
midpoint of every interval between neighbouring keys, and a uniform grid of
:data:`DENSE_RATE` samples per second over the whole range (both ends
included). For piecewise slerp the error between two key-interpolated
curves peaks inside an interval, so keys and midpoints catch the corners and
the grid bounds what falls between (at 240 Hz a rotation of 360°/s moves
1.5° between samples).
"""
from __future__ import annotations

import numpy as np

from .arrays import sorted_unique

#: Samples per second of the uniform part of the dense set.
DENSE_RATE = 240.0


def dense_times(key_times, start: float | None = None, end: float | None = None,
                rate: float = DENSE_RATE) -> np.ndarray:
    """Sorted unique seconds covering ``[start, end]`` (default: the keys' range).

    ``key_times`` is an iterable of 1-D arrays (one per curve).
    """
    keys = [np.asarray(k, dtype=np.float64).reshape(-1) for k in key_times]
    keys = [k for k in keys if k.size]
    allk = np.concatenate(keys) if keys else np.zeros(1)
    lo = float(allk.min()) if start is None else float(start)
    hi = float(allk.max()) if end is None else float(end)
    parts = [allk]
    for k in keys:
        if k.size > 1:
            parts.append(0.5 * (k[1:] + k[:-1]))
    n = max(int(np.ceil((hi - lo) * rate)), 1)
    parts.append(np.linspace(lo, hi, n + 1))
    t = sorted_unique(np.concatenate(parts))
    return t[(t >= lo) & (t <= hi)]
