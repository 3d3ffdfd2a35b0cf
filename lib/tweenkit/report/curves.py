"""What one plot of a rotation channel draws (:class:`Curves`): the data a figure is given.

Reports define the shape of the data they draw and compute none of it: the curves are
computed by :mod:`tweenkit.measurement.plot_curves` and drawn by :mod:`tweenkit.report.figure`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Curves:
    """The dense curves behind one plot. Degrees and seconds.

    ``source`` and ``candidate`` are Euler angles ``(T, 3)`` in ``order``'s
    sequence, unwrapped, the candidate on the same branch as the source;
    ``error`` is the rotation angle between them ``(T,)``; ``margin`` the
    source's distance from lock ``(T,)``; ``lock_margin`` the distance from lock that is
    shaded. ``source_keys`` and ``candidate_keys`` index ``times`` at the key times.
    ``bands`` are the lock zones of the middle angle a plot shades, ``(low, high)`` each,
    over ``band_range``, the range the middle angles span (at least ±90°).
    """

    order: str
    times: np.ndarray
    source: np.ndarray
    margin: np.ndarray
    source_keys: np.ndarray
    lock_margin: float
    bands: list
    band_range: tuple
    candidate: np.ndarray | None = None
    error: np.ndarray | None = None
    candidate_keys: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    source_label: str = "source"
    candidate_label: str = "resampled"
    error_label: str = "angle error"
