"""Per-file columnar data the rules share (:mod:`tweenkit.rules`).

The rules read the same arrays over and over: every channel's
"key equals the previous key" mask, whether the track is constant, its median
key spacing, the dot products of adjacent rotation keys. Computed per rule
and per channel, that is thousands of tiny numpy calls per file; here each
is computed once per file, over all tracks at once (tracks concatenated, one
vectorized pass, per-track results cut out by segment offsets).

Two kinds of result:

* **Exact** columns (``same``, ``constant``, the spacing statistics) are the
  very arithmetic the per-track definitions do, elementwise on the same
  dtypes, so a rule can use them in place of its own computation.
* **Screens** (``hemisphere_suspect``, ``through_zero_suspect``) are
  conservative: a track they clear cannot give a finding, a track they flag
  is re-checked by the rule's own per-track code (which computes in the
  track's stored dtype and writes the message). A screen costs one pass over
  all keys; the re-check costs only the few flagged tracks.
"""
from __future__ import annotations

import numpy as np

#: Two keys are duplicates when every component differs by at most this
#: (rotations compared up to sign). Same value as ``rules.DUPLICATE_TOLERANCE``.
DUPLICATE_TOLERANCE = 1e-6
#: Linear rotation intervals whose keys' dot product falls below this pass
#: within ``rules.ZERO_PATH_TOLERANCE`` (1e-2) of zero: ``sqrt((1 + d) / 2) < 1e-2``.
THROUGH_ZERO_DOT = -0.9998
#: Screen margin, relative to ``|a|² + |b|²`` of the two keys: far above the
#: rounding error of a float32 four-term dot product (~1e-7 relative).
SCREEN_MARGIN = 1e-5
#: Keys larger than this (or non-finite) skip the screens: their float32 products may overflow.
SCREEN_MAX_ABS = 1e9


def same_as_previous_reference(track) -> np.ndarray:
    """``(K-1,)`` bool: key k equals key k-1 within :data:`DUPLICATE_TOLERANCE`
    (rotations up to sign, after hemisphere continuity; CUBICSPLINE: both
    tangents of both keys are zero too). The per-track definition; the
    columns compute the same thing for all non-cubic tracks at once."""
    from . import quat as Q

    v = Q.unflip(track.values) if track.rotation and len(track.values) >= 2 else track.values
    same = np.all(np.abs(np.diff(v, axis=0)) <= DUPLICATE_TOLERANCE, axis=1)
    if track.interpolation == "CUBICSPLINE":
        for tan in (track.in_tangents, track.out_tangents):
            same &= np.all(np.abs(tan[1:]) <= DUPLICATE_TOLERANCE, axis=1) & \
                np.all(np.abs(tan[:-1]) <= DUPLICATE_TOLERANCE, axis=1)
    return same


def _segment_starts(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


class TrackColumns:
    """Shared per-track data of a scene's tracks (in rule iteration order).

    ``keys`` (int per track), ``constant`` (bool: ≥ 2 keys, all equal),
    ``any_same`` (bool: some key equals its predecessor), ``median_dt``
    (seconds: median key spacing, NaN below 2 keys), ``max_dt`` (seconds:
    largest spacing), the rotation screens (``screened``,
    ``hemisphere_suspect``, ``through_zero_suspect``: a screened track that
    is not a suspect has no such finding) and :meth:`same` (the per-track
    mask, a view into one concatenated array).
    """

    def __init__(self, tracks: list):
        self.tracks = tracks
        n = len(tracks)
        self.keys = np.array([t.keys for t in tracks], dtype=np.int64)
        self._same: list = [None] * n
        self.constant = np.zeros(n, dtype=bool)
        self.any_same = np.zeros(n, dtype=bool)
        self.hemisphere_suspect = np.zeros(n, dtype=bool)
        self.through_zero_suspect = np.zeros(n, dtype=bool)
        #: The rotation screens were computed for the track (non-cubic, ≥ 2 keys, width 4).
        self.screened = np.zeros(n, dtype=bool)
        groups: dict = {}
        for i, t in enumerate(tracks):
            if t.keys < 2:
                self._same[i] = np.zeros(0, dtype=bool)
            elif t.interpolation == "CUBICSPLINE":
                self._cubic(i, t)
            else:
                # One group per stored dtype and width: the comparisons run in the stored dtype.
                groups.setdefault((t.values.dtype.str, t.values.shape[1], bool(t.rotation)), []).append(i)
        for (_, _, rotation), idx in groups.items():
            self._group(np.array(idx, dtype=np.int64), rotation)
        self._spacing(tracks)

    # key equality

    def same(self, i: int) -> np.ndarray:
        """``(K-1,)`` bool of track ``i``: key k equals key k-1 (read-only use)."""
        return self._same[i]

    def _cubic(self, i: int, t) -> None:
        """CUBICSPLINE tracks (rare): the per-track definition; not screened."""
        same = same_as_previous_reference(t)
        self._same[i] = same
        self.constant[i] = bool(np.all(same))
        self.any_same[i] = bool(np.any(same))

    def _group(self, idx: np.ndarray, rotation: bool) -> None:
        """Same-as-previous masks of tracks ``idx`` (≥ 2 keys, one dtype and width), in one pass."""
        keys = self.keys[idx]
        starts = _segment_starts(keys)
        offsets = _segment_starts(keys - 1)  # of each track's pairs, once the joins are dropped
        v = np.concatenate([self.tracks[i].values for i in idx])
        # Steps from one track's last key to the next track's first key belong to no track.
        inner = np.ones(len(v) - 1, dtype=bool)
        inner[starts[1:] - 1] = False
        if rotation:
            q = np.asarray(v, dtype=np.float64)
            dots = np.sum(q[1:] * q[:-1], axis=-1)  # exactly quat.unflip's dot products
            v = self._unflip(q, dots, keys, starts, inner)
            if q.shape[1] == 4:
                self._screens(idx, q, dots, inner, offsets)
        same = np.all(np.abs(np.diff(v, axis=0)) <= DUPLICATE_TOLERANCE, axis=1)[inner]
        for j, i in enumerate(idx.tolist()):
            self._same[i] = same[offsets[j]:offsets[j] + keys[j] - 1]
        self.constant[idx] = np.add.reduceat(~same, offsets) == 0
        self.any_same[idx] = np.add.reduceat(same, offsets) > 0

    @staticmethod
    def _unflip(q, dots, keys, starts, inner) -> np.ndarray:
        """Hemisphere continuity per track (:func:`tweenkit.quat.unflip` on each, float64):
        key k's sign is the parity of the negative dot products since the track's first key."""
        parity = np.concatenate([[0], np.cumsum((dots < 0) & inner)])
        flips = (parity - np.repeat(parity[starts], keys)) % 2
        return q * np.where(flips == 1, -1.0, 1.0)[:, None]

    def _screens(self, idx, q, dots, inner, offsets) -> None:
        """Flag rotation tracks where some adjacent raw keys may have dot < 0, or a LINEAR
        interval may pass through zero (dot < :data:`THROUGH_ZERO_DOT`), in the stored dtype.
        ``dots`` are float64; the margin covers float32 rounding, and keys that are huge or
        not finite flag their track outright (their float32 products may overflow)."""
        n2 = np.einsum("ij,ij->i", q, q)
        slack = SCREEN_MARGIN * (n2[1:] + n2[:-1])
        tame = np.all(np.abs(q) <= SCREEN_MAX_ABS, axis=1)  # False for NaN and inf too
        wild = ~(tame[1:] & tame[:-1])
        hemi = ((dots < slack) | wild)[inner]
        zero = ((dots < THROUGH_ZERO_DOT + slack) | wild)[inner]
        self.screened[idx] = True
        self.hemisphere_suspect[idx] = np.add.reduceat(hemi, offsets) > 0
        self.through_zero_suspect[idx] = np.add.reduceat(zero, offsets) > 0

    # key spacing

    def _spacing(self, tracks) -> None:
        """Median and largest key spacing, once per distinct times array (tracks that share a
        time accessor share the array object)."""
        index, unique = [], {}
        for t in tracks:
            j = unique.setdefault(id(t.times), (len(unique), t.times))[0]
            index.append(j)
        self.times_index = np.array(index, dtype=np.int64)
        self.unique_times = [arr for _, arr in sorted(unique.values(), key=lambda x: x[0])]
        med, top = [], []
        for times in self.unique_times:
            dt = np.diff(times)
            med.append(float(np.median(dt)) if len(dt) else np.nan)
            top.append(float(np.max(dt)) if len(dt) else np.nan)
        self.median_dt = np.array(med, dtype=np.float64)[self.times_index] if tracks else np.zeros(0)
        self.max_dt = np.array(top, dtype=np.float64)[self.times_index] if tracks else np.zeros(0)
