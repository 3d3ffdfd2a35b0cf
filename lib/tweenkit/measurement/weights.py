"""Morph-target weight error of ``weights`` channels, on the dense samples of :func:`tweenkit.measurement.metrics.measure`.

Weights are plain numbers (usually 0 to 1), so the error is absolute, in
weight units: at each dense sample, the largest ``|w_ref[i] - w_cand[i]|``
over the channel's morph targets ``i`` (the worst target at that time). A
channel's figures are the max, mean and RMS of that per-sample error over the
samples (the 240 Hz grid dominates, so mean and RMS approximate time
averages, as for angles), with the morph target index and the time (seconds)
of the worst sample (the first where it occurs).

Both curves are evaluated as glTF 2.0 Appendix C defines them
(:meth:`tweenkit.model.curves.Track.evaluate`). A side without the channel
counts as all-zero weights (the scene model keeps no rest weights); when the
two sides have different target counts, the first ``min`` targets are
compared. Kept apart from the angle and distance loops of
:mod:`tweenkit.measurement.metrics` on purpose: it evaluates only the weights
channels, a second time, which costs little (one curve per target).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Samples evaluated at once.
CHUNK = 4096


@dataclass(frozen=True)
class WeightError:
    """One weights channel's error, weight units (absolute); ``target`` is the morph target index
    and ``time`` the time in seconds of the worst sample (None without samples)."""

    max: float
    mean: float
    rms: float
    target: int | None
    time: float | None


def _values(tracks: dict, key, other: dict, t: np.ndarray) -> np.ndarray:
    track = tracks.get(key)
    if track is not None:
        return np.asarray(track.evaluate(t), dtype=np.float64).reshape(len(t), -1)
    peer = other.get(key)
    width = peer.values.shape[1] if peer is not None and peer.values.ndim == 2 else 1
    return np.zeros((len(t), width))


def weight_errors(ref_tracks: dict, cand_tracks: dict, channels, t) -> dict:
    """``{(node, "weights"): WeightError}`` for the weights channels among ``channels``
    (keys ``(node, path)``; tracks keyed alike, in the reference's node space), over the
    samples ``t``: an array of seconds, or a function ``t(size)`` yielding them in pieces
    (:func:`tweenkit.model.sampling.dense_chunks`)."""
    keys = [k for k in channels if k[1] == "weights"]
    if not keys:
        return {}
    best = {k: -1.0 for k in keys}
    where: dict = {k: (None, None) for k in keys}
    total = {k: 0.0 for k in keys}
    squares = {k: 0.0 for k in keys}
    count = 0
    pieces = (t[lo:lo + CHUNK] for lo in range(0, len(t), CHUNK)) if isinstance(t, np.ndarray) else t(CHUNK)
    for tc in pieces:
        if not len(tc):
            continue
        count += len(tc)
        for k in keys:
            rv = _values(ref_tracks, k, cand_tracks, tc)
            cv = _values(cand_tracks, k, ref_tracks, tc)
            width = min(rv.shape[1], cv.shape[1])
            if width == 0:
                continue
            diff = np.abs(rv[:, :width] - cv[:, :width])
            per_sample = diff.max(axis=1)
            i = int(np.argmax(per_sample))
            if per_sample[i] > best[k]:
                best[k] = float(per_sample[i])
                where[k] = (int(np.argmax(diff[i])), float(tc[i]))
            total[k] += float(per_sample.sum())
            squares[k] += float(per_sample @ per_sample)
    n = max(count, 1)
    return {k: WeightError(max(best[k], 0.0), total[k] / n, float(np.sqrt(squares[k] / n)), *where[k])
            for k in keys}
