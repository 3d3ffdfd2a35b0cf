"""Animation tracks and their evaluation exactly as glTF 2.0 Appendix C defines it.

A :class:`Track` is keyframe times (seconds, float64, non-decreasing) with
values ``(K, C)``: ``C = 4`` for rotations (x, y, z, w), 3 for translation and
scale, the morph-target count for weights. CUBICSPLINE tracks also carry
in- and out-tangents of the same shape (already de-interleaved from glTF's
in-tangent / value / out-tangent layout).

Evaluation at time ``t``:

* before the first key and after the last, the curve clamps to the end value;
* STEP holds key ``k`` on ``[t_k, t_{k+1})``;
* LINEAR lerps, and slerps rotations along the short arc; at a key time
  the key value itself is returned (exactly, not approximately);
* CUBICSPLINE is the Hermite form with the interval length ``t_d`` scaling
  the tangents, ``p(s) = (2s³-3s²+1) v_k + t_d (s³-2s²+s) b_k +
  (-2s³+3s²) v_{k+1} + t_d (s³-s²) a_{k+1}``, normalized for rotations;
* a single-key track is constant.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tweenkit.maths import quat as Q

INTERPOLATIONS = ("STEP", "LINEAR", "CUBICSPLINE")

#: Value width per animated property; ``None``: the morph-target count.
PATH_WIDTH = {"rotation": 4, "translation": 3, "scale": 3, "weights": None}
#: The :attr:`Track.meta` key of a track's compressed storage
#: (:class:`tweenkit.io.compression.meshopt_track.Stored`): named here so the glTF writer can
#: tell a stored track without importing the encoder on every write.
STORED = "meshopt"


@dataclass
class Track:
    """Keyframes of one animated property. Units: seconds; radians never appear here."""

    times: np.ndarray
    values: np.ndarray
    interpolation: str = "LINEAR"
    rotation: bool = False
    in_tangents: np.ndarray | None = None
    out_tangents: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        times = np.asarray(self.times, dtype=np.float64)
        # Keep the very array when it is already 1-D: tracks that share a time accessor
        # share the object, and the kernels and the writer key their sharing on it.
        self.times = times if times.ndim == 1 else times.reshape(-1)
        # float32 values (as stored in files and written back) stay float32; maths on
        # them widens to float64 where it matters.
        values = np.asarray(self.values)
        self.values = values if values.dtype == np.float32 else values.astype(np.float64, copy=False)
        if self.values.ndim == 1:
            self.values = self.values[:, None]
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"Expected interpolation among {INTERPOLATIONS}, got {self.interpolation!r}.")
        if len(self.times) == 0:
            raise ValueError("Expected at least one key, got none.")
        if self.values.shape[0] != len(self.times):
            raise ValueError(f"Expected {len(self.times)} values, got {self.values.shape[0]}.")
        if self.interpolation == "CUBICSPLINE":
            if self.in_tangents is None or self.out_tangents is None:
                raise ValueError("CUBICSPLINE tracks need in- and out-tangents.")
            self.in_tangents = np.asarray(self.in_tangents, dtype=np.float64).reshape(self.values.shape)
            self.out_tangents = np.asarray(self.out_tangents, dtype=np.float64).reshape(self.values.shape)

    @classmethod
    def trusted(cls, times: np.ndarray, values: np.ndarray, interpolation: str, rotation: bool,
                meta: dict) -> "Track":
        """A non-CUBICSPLINE track from arrays already in final form (``times`` 1-D float64,
        ``values`` ``(K, C)`` float32 or float64, matching lengths), without the checks and
        conversions of the constructor: the kernels make thousands of these per file."""
        track = object.__new__(cls)   # a fresh __dict__ in field order: half the time of update(**kw)
        track.__dict__ = {"times": times, "values": values, "interpolation": interpolation, "rotation": rotation,
                          "in_tangents": None, "out_tangents": None, "meta": meta}
        return track

    @property
    def keys(self) -> int:
        return len(self.times)

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def evaluate(self, t) -> np.ndarray:
        """Values ``(T, C)`` at times ``t`` (seconds), per Appendix C."""
        return evaluate(self, t)


def bracket(times: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index ``k`` of the interval ``[t_k, t_{k+1}]`` holding each ``t`` and the local
    parameter ``s = (t - t_k) / (t_{k+1} - t_k)`` clipped to ``[0, 1]``.

    Needs at least two keys. A time equal to key ``k`` maps to interval ``k``
    with ``s = 0`` (so the key value is returned exactly), except the last key,
    which maps to the last interval with ``s = 1``. Zero-length intervals
    (repeated times) get ``s = 0``.
    """
    k = np.searchsorted(times, t, side="right") - 1
    np.clip(k, 0, len(times) - 2, out=k)
    t0 = times[k]
    dt = times[k + 1] - t0
    pos = dt > 0
    s = np.where(pos, (t - t0) / np.where(pos, dt, 1.0), 0.0)
    np.clip(s, 0.0, 1.0, out=s)
    return k, s


def _hermite(track: Track, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    td = (track.times[k + 1] - track.times[k])[:, None]
    s = s[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * track.values[k]
            + td * (s3 - 2 * s2 + s) * track.out_tangents[k]
            + (-2 * s3 + 3 * s2) * track.values[k + 1]
            + td * (s3 - s2) * track.in_tangents[k + 1])


def evaluate(track: Track, t) -> np.ndarray:
    """Evaluate ``track`` at times ``t`` (seconds). See the module docstring."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    v = track.values
    if track.keys == 1:
        out = np.repeat(v[:1], len(t), axis=0)
        return Q.normalize(out, return_mask=True)[0] if track.rotation else out
    k, s = bracket(track.times, t)
    if track.interpolation == "STEP":
        # Compare times, not s: (t - t_k) / t_d can round up to 1.0 just below t_{k+1}.
        out = v[np.where(t >= track.times[k + 1], k + 1, k)]
    elif track.interpolation == "LINEAR":
        if track.rotation:
            out = Q.slerp(v[k], v[k + 1], s)
        else:
            a, b = v[k], v[k + 1]
            out = a + s[:, None] * (b - a)
    else:
        out = _hermite(track, k, s)
        if track.rotation:
            out = Q.normalize(out, return_mask=True)[0]
    # Clamp outside the range, and return the end keys themselves at the ends.
    out[t <= track.times[0]] = _end_value(track, 0)
    out[t >= track.times[-1]] = _end_value(track, -1)
    return out


def _end_value(track: Track, i: int) -> np.ndarray:
    v = track.values[i]
    if track.rotation and track.interpolation == "CUBICSPLINE":
        return Q.normalize(v, return_mask=True)[0]
    return v
