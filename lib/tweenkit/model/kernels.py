"""Batched evaluation of many LINEAR tracks on one frame grid.

Resampling spends its time in two places: finding each frame's bracketing
keys, and interpolating. Doing that per channel in Python adds a fixed overhead per
channel, which dominates files with thousands of channels. Here
all channels of an animation that share a kind (LINEAR rotation, or LINEAR
vectors of one width) are evaluated together:

* **Brackets** for every (channel, frame) pair come from one pass over
  all key times at once (:class:`Brackets`: each key's place in the sorted
  frame grid, then a cumulative count per channel), bracketed once per
  distinct time array: channels that share a time accessor share the work,
  across rotations and vectors alike.
* **Slerp** works in place, in the keys' own precision (float32 as stored
  in files: half the memory traffic, and numpy's SIMD float32 ``sin``): one
  ``arccos`` and three ``sin`` per output key, the short arc taken per
  interval, and the plain lerp where ``sin θ`` is too small to divide by.
  At ``s = 0`` it returns the first key exactly (weights 1 and 0). In
  float32 the weights err by ~1e-7 relative, below the float32 rounding of
  the written keys; the tests bound the result against the float64 curve.

* **Shared time arrays** (:func:`evaluate_tracks`, the measurement's dense
  float64 evaluation): the tracks of one kind that share an accessor's times
  are worked as one ``(frames, components, tracks)`` block, and a slerp's arc
  (``arccos``, ``sin θ``) is worked once per interval, not per frame.

Results equal :func:`tweenkit.model.curves.evaluate` (to rounding) for LINEAR
tracks with at least two keys; callers route everything else there.
"""
from __future__ import annotations

import numpy as np

from tweenkit.model.curves import Track

#: Output samples per batch (a batch takes whole tracks, so at least one track). Small
#: enough that a batch's temporaries (two (N, 4) key gathers, weights, indices) stay in a
#: core's L2 cache and their pages are reused batch after batch instead of first-touched,
#: which is faster and lower at peak than large batches (measured: tests/bench/README.md).
BATCH_SAMPLES = 1 << 15


#: Rows per bracketing block: at most this many key times and (rows x frames) results,
#: so a block's key times, indices and gathers stay in a core's L2 cache (one row at least).
BRACKET_BLOCK = 1 << 16


def _row_blocks(lens: np.ndarray, frames: int):
    """``(lo, hi)`` ranges of consecutive rows holding about :data:`BRACKET_BLOCK` key
    times and :data:`BRACKET_BLOCK` results each (one row at least)."""
    n = len(lens)
    ends = np.cumsum(lens)
    per = max(1, BRACKET_BLOCK // max(1, frames))
    lo = 0
    while lo < n:
        hi = int(np.searchsorted(ends, ends[lo] - lens[lo] + BRACKET_BLOCK, side="right"))
        hi = min(max(hi, lo + 1), lo + per, n)
        yield lo, hi
        lo = hi


def _interval_starts(times_list, allt: np.ndarray, lens: np.ndarray, starts: np.ndarray, t: np.ndarray,
                     out: np.ndarray) -> None:
    """Into ``out`` ``(U, T)``: the index into ``allt`` (the rows concatenated; row ``u``
    at ``starts[u]``) of the key starting frame ``t_j``'s interval, ``clip(c - 1, 0, K_u - 2)``
    per row for ``c`` = the count of the row's keys ``<= t_j`` (``t`` sorted).

    Few long arrays (more keys than frames per row): one exact ``searchsorted`` of the
    frames into each row. Many short ones: each key's place in the grid, then one
    cumulative count over all rows (a row's keys beyond the last frame fall into the next
    row's first bin, which counts every earlier row's keys anyway: the running total is
    ``starts[u]`` plus row ``u``'s own count).
    """
    n, m = out.shape
    if len(allt) > n * m:
        for i, x in enumerate(times_list):
            out[i] = np.searchsorted(x, t, side="right")
        out += starts[:, None]
    else:
        pos = np.searchsorted(t, allt, side="left")          # key <= t_j  <=>  j >= pos
        pos += np.repeat(np.arange(n, dtype=np.int64) * m, lens)
        counts = np.bincount(pos, minlength=n * m + 1)[:n * m]
        np.cumsum(counts, out=out.reshape(-1))
    out -= 1
    np.maximum(out, starts[:, None], out=out)   # np.clip, in half the time of its broadcast loop
    np.minimum(out, (starts + lens - 2)[:, None], out=out)


class Brackets:
    """Bracketing interval and local parameter of every frame, for many key-time arrays.

    ``Brackets(times_list, t)`` holds, per unique time array ``u`` (keys
    ``x_u``, non-decreasing float64 seconds, as :class:`Track` holds them) and frame ``j``: the interval ``k`` with
    ``x_u[k] <= t_j < x_u[k+1]`` (clipped to ``[0, K_u - 2]``, as
    :func:`tweenkit.model.curves.bracket`) and ``s = (t_j - x_u[k]) / (x_u[k+1] - x_u[k])``
    clipped to ``[0, 1]`` (0 for zero-length intervals).

    The interval index is the count of keys ``<= t_j`` minus one
    (:func:`_interval_starts`), with exact comparisons: no shifted
    concatenation that could round two times together. Rows are worked a
    cache-sized block at a time (:func:`_row_blocks`): the binary searches,
    then the gathers of the interval ends, read key times that are still in
    cache. ``row[id(times)]`` maps a track's time array to its row; tracks
    that share an accessor share a row.
    """

    def __init__(self, times_list: list[np.ndarray], t: np.ndarray):
        self.times_list = times_list          # keeps the arrays (and their ids) alive
        t = np.asarray(t, dtype=np.float64)
        inverse = None
        if len(t) > 1 and np.any(t[1:] < t[:-1]):   # counting needs a sorted grid
            order = np.argsort(t, kind="stable")
            inverse = np.empty_like(order)
            inverse[order] = np.arange(len(t))
            t = t[order]
        self.row = {id(x): i for i, x in enumerate(times_list)}
        n = len(times_list)
        lens = np.fromiter((len(x) for x in times_list), dtype=np.int64, count=n)
        g = np.empty((n, len(t)), dtype=np.int64)
        s = np.empty((n, len(t)), dtype=np.float64)
        self.first, self.last = np.zeros(n), np.zeros(n)
        for lo, hi in _row_blocks(lens, len(t)):
            rows, gb, sb, lb = times_list[lo:hi], g[lo:hi], s[lo:hi], lens[lo:hi]
            allt = np.concatenate(rows)
            starts = np.zeros(hi - lo, dtype=np.int64)
            np.cumsum(lb[:-1], out=starts[1:])
            _interval_starts(rows, allt, lb, starts, t, gb)   # global index into allt
            t0 = np.take(allt, gb)
            gb += 1
            dt = np.take(allt, gb)
            gb -= 1
            dt -= t0
            np.subtract(t[None, :], t0, out=sb)
            empty = dt <= 0                                   # zero-length intervals: s = 0
            if empty.any():
                with np.errstate(divide="ignore", invalid="ignore"):
                    np.divide(sb, dt, out=sb, where=~empty)
                sb[empty] = 0.0
            else:
                np.divide(sb, dt, out=sb)
            np.clip(sb, 0.0, 1.0, out=sb)
            gb -= starts[:, None]
            self.first[lo:hi] = allt[starts]
            self.last[lo:hi] = allt[starts + lb - 1]
        if inverse is not None:
            g, s = g[:, inverse], s[:, inverse]
        self.local, self.s = g, s

    @classmethod
    def of(cls, tracks, t: np.ndarray) -> "Brackets":
        """Brackets for the distinct time arrays of ``tracks`` (by identity)."""
        uniq = {}
        for tr in tracks:
            uniq.setdefault(id(tr.times), tr.times)
        return cls(list(uniq.values()), t)

    def rows(self, tracks) -> np.ndarray:
        return np.fromiter((self.row[id(tr.times)] for tr in tracks), dtype=np.int64, count=len(tracks))


def _arcs(d: np.ndarray):
    """From dot products ``d`` (overwritten): ``(theta, sin_t, small, sign)`` of the short arcs,
    ``small`` where ``sin θ`` is too small to divide by, ``sign`` the side of ``b`` to blend to."""
    sign = np.copysign(1.0, d).astype(d.dtype, copy=False)   # the short arc: blend towards ±b
    np.abs(d, out=d)
    np.minimum(d, 1.0, out=d)
    theta = np.arccos(d, out=d)
    sin_t = np.sin(theta)
    tiny = np.finfo(d.dtype).eps ** 0.5 if d.dtype == np.float32 else 1e-6
    return theta, sin_t, sin_t < tiny, sign


def _weights(s: np.ndarray, theta: np.ndarray, sin_t: np.ndarray, small, sign: np.ndarray):
    """Slerp weights ``(wa, wb)`` for parameters ``s`` on arcs from :func:`_arcs` (``small``
    may be ``None``: none); overwrites ``s``, ``theta`` and ``sin_t``, which must be private."""
    wb = np.multiply(s, theta)
    np.sin(wb, out=wb)
    np.subtract(1.0, s, out=s)            # s := 1 - s
    wa = np.multiply(s, theta, out=theta)
    np.sin(wa, out=wa)
    if small is not None and np.any(small):
        sin_t[small] = 1.0
        wa[small] = s[small]
        wb[small] = 1.0 - s[small]
        wa[~small] /= sin_t[~small]
        wb[~small] /= sin_t[~small]
    else:
        wa /= sin_t
        wb /= sin_t
    wb *= sign
    return wa, wb


def slerp_inplace(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Slerp rows of ``a`` towards ``b`` (both ``(N, 4)`` unit, same float dtype) by ``s`` ``(N,)``.

    Overwrites ``a`` with the result and ``b`` with scratch; returns ``a``.
    Takes the short arc per row.
    """
    s = np.array(s, dtype=a.dtype)       # a private copy: it is overwritten below
    wa, wb = _weights(s, *_arcs(np.einsum("ij,ij->i", a, b)))
    a *= wa[:, None]
    b *= wb[:, None]
    a += b
    return a


def nlerp_inplace(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Normalized lerp on the short arc, in place in ``a`` (``b`` is scratch)."""
    s = s.astype(a.dtype, copy=False)
    neg = np.einsum("ij,ij->i", a, b) < 0
    b[neg] *= -1.0
    b -= a
    b *= s[:, None]
    a += b
    n = np.linalg.norm(a, axis=1)
    zero = n < 1e-12
    n[zero] = 1.0
    a /= n[:, None]
    a[zero] = (0.0, 0.0, 0.0, 1.0)
    return a


def _set_ends(res: np.ndarray, t: np.ndarray, first: np.ndarray, last: np.ndarray, values: np.ndarray,
              vstart: np.ndarray, lens: np.ndarray) -> None:
    """In place: row ``r`` of ``res`` ``(N, T, C)`` takes its first key at frames ``t <= first[r]``
    and its last key at frames ``t >= last[r]``.

    On a sorted grid those frames are a prefix and a suffix of each row (usually one frame
    each), so only they are touched; otherwise (N, T) masks do it.
    """
    n, m = res.shape[:2]
    if m > 1 and np.any(t[1:] < t[:-1]):
        before = t[None, :] <= first[:, None]
        after = t[None, :] >= last[:, None]
        res[before] = values[np.broadcast_to(vstart[:, None], before.shape)[before]]
        res[after] = values[np.broadcast_to((vstart + lens - 1)[:, None], after.shape)[after]]
        return
    for counts, key, from_end in ((np.searchsorted(t, first, side="right"), vstart, False),
                                  (m - np.searchsorted(t, last, side="left"), vstart + lens - 1, True)):
        total = int(counts.sum())
        if total == 0:
            continue
        if total == n and counts.max() == 1:   # the usual case: one end frame per row
            res[:, m - 1 if from_end else 0] = np.take(values, key, axis=0)
            continue
        r = np.repeat(np.arange(n), counts)
        # Position within each row's run: 0, 1, ... counted from its start.
        offset = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        col = (m - 1 - offset) if from_end else offset
        res[r, col] = np.take(values, np.repeat(key, counts), axis=0)


def evaluate_linear_many(tracks, t: np.ndarray, method: str = "slerp", finish=None,
                         dtype=None, brackets: Brackets | None = None) -> list[np.ndarray]:
    """Evaluate LINEAR tracks (≥ 2 keys each, same value width) at frame times ``t``.

    ``method``: "slerp" or "lerp" for rotations (x, y, z, w), ignored for
    vectors (always lerp). Returns one ``(T, C)`` array per track (views of
    one stacked result), with the end keys returned exactly at and beyond the
    ends. ``finish``, if given, maps each batch's ``(tracks, T, C)`` array to
    its final form. ``dtype`` forces the working precision (default: the
    keys' own). ``brackets``: precomputed :class:`Brackets` on ``t`` covering
    these tracks' time arrays (callers evaluating several kinds of tracks
    that share time accessors bracket once).
    """
    t = np.asarray(t, dtype=np.float64)
    if not tracks:
        return []
    if brackets is None:
        brackets = Brackets.of(tracks, t)
    out: list[np.ndarray] = []
    per = max(1, BATCH_SAMPLES // max(1, len(t)))
    for lo in range(0, len(tracks), per):
        chunk = tracks[lo:lo + per]
        rows = brackets.rows(chunk)
        lens = np.fromiter((len(tr.times) for tr in chunk), dtype=np.int64, count=len(chunk))
        vstart = np.zeros(len(chunk), dtype=np.int64)
        np.cumsum(lens[:-1], out=vstart[1:])
        values = np.concatenate([tr.values for tr in chunk])
        if dtype is not None:
            values = values.astype(dtype, copy=False)
        # np.take, not fancy indexing: far faster for row gathers of this size.
        idx = np.take(brackets.local, rows, axis=0)
        idx += vstart[:, None]
        idx = idx.ravel()
        ss = np.take(brackets.s, rows, axis=0).ravel().astype(values.dtype, copy=False)
        a = np.take(values, idx, axis=0)
        idx += 1
        b = np.take(values, idx, axis=0)
        if chunk[0].rotation:
            res = slerp_inplace(a, b, ss) if method == "slerp" else nlerp_inplace(a, b, ss)
        else:
            b -= a
            b *= ss[:, None]
            a += b
            res = a
        res = res.reshape(len(chunk), len(t), -1)
        # Exactly the end keys at and beyond the ends (s = 1 only approximates the last key).
        _set_ends(res, t, np.take(brackets.first, rows), np.take(brackets.last, rows), values, vstart, lens)
        if finish is not None:
            res = finish(res)
        out.extend(res)
    return out


def finish_rotations(q: np.ndarray, axis: int = 1) -> np.ndarray:
    """In place: unit length (zero-length entries become the identity), and no neighbours
    along ``axis`` (time) in opposite hemispheres, for a stack of rotation sequences
    ``(..., T, 4)``; returns float32."""
    q = q.astype(np.float32, copy=False)
    n = np.einsum("...j,...j->...", q, q)
    np.sqrt(n, out=n)
    zero = n < 1e-12
    if zero.any():
        n[zero] = 1.0
    q /= n[..., None]
    if zero.any():
        q[zero] = (0.0, 0.0, 0.0, 1.0)   # no direction to keep: the identity, as quat.normalize does
    q = np.moveaxis(q, axis, -2)
    d = np.einsum("...j,...j->...", q[..., 1:, :], q[..., :-1, :])
    # Where the float32 sum is near zero its sign may be rounding (a -1.8e-54 dot of
    # subnormal components sums to +0): redo those in float64, as the rules measure it.
    unsure = np.abs(d) < 1e-5
    if unsure.any():
        d[unsure] = np.einsum("ij,ij->i", q[..., 1:, :][unsure], q[..., :-1, :][unsure], dtype=np.float64)
    if (d < 0).any():
        np.copysign(1.0, d, out=d)
        np.cumprod(d, axis=-1, out=d)
        q[..., 1:, :] *= d[..., None]
    return np.moveaxis(q, -2, axis)


def batchable(track) -> bool:
    """LINEAR, at least two keys, and exactly a plain Track (subclasses evaluate themselves)."""
    return type(track) is Track and track.interpolation == "LINEAR" and len(track.times) >= 2


def _group_slerp_weights(keys: np.ndarray, loc: np.ndarray, s: np.ndarray):
    """Slerp weights ``(T, n)`` for ``n`` rotation tracks sharing one time array:
    ``keys`` ``(K, n * 4)``, the frames' intervals ``loc`` and parameters ``s`` ``(T,)``.

    The arc (dot, ``arccos``, ``sin θ``) belongs to an interval, not a frame: it is
    worked once per interval and track, then gathered per frame (dense frames share
    intervals), with the same operations on the same key pairs as :func:`slerp_inplace`.
    """
    n = keys.shape[1] // 4
    k0, k1 = int(loc.min()), int(loc.max())
    theta, sin_t, small, sign = _arcs(np.einsum("ij,ij->i", keys[k0:k1 + 1].reshape(-1, 4),
                                                keys[k0 + 1:k1 + 2].reshape(-1, 4)))
    at = loc - k0 if k0 else loc
    shape = (k1 + 1 - k0, n)
    per_frame = [np.take(x.reshape(shape), at, axis=0) for x in (theta, sin_t, sign)]
    sf = np.empty_like(per_frame[0])
    sf[...] = s[:, None]
    small = np.take(small.reshape(shape), at, axis=0) if small.any() else None
    return _weights(sf, per_frame[0], per_frame[1], small, per_frame[2])


def _evaluate_shared(tracks, loc: np.ndarray, s: np.ndarray, ends, dtype) -> np.ndarray:
    """LINEAR tracks of one kind sharing one time array, at the frames with intervals ``loc``
    and parameters ``s`` ``(T,)``: ``(n, T, C)``, a (non-contiguous) view.

    Works in a ``(T, C, n)`` layout: the gathers copy whole key rows of all tracks,
    and every per-frame weight multiplies a contiguous run of tracks. ``ends``: the
    frames (slices or masks) taking the first and the last key exactly.
    """
    n, width = len(tracks), tracks[0].values.shape[1]
    keys = (np.concatenate([tr.values for tr in tracks], axis=1) if n > 1 else tracks[0].values
            ).astype(dtype, copy=False)                               # (K, n * C)
    planes = keys.reshape(len(keys), n, width).transpose(0, 2, 1).copy()   # (K, C, n)
    a = np.take(planes, loc, axis=0)
    b = np.take(planes, loc + 1, axis=0)
    s = s.astype(dtype, copy=False)
    if tracks[0].rotation:
        wa, wb = _group_slerp_weights(keys, loc, s)
        a *= wa[:, None, :]
        b *= wb[:, None, :]
    else:
        b -= a
        b *= s[:, None, None]
    a += b
    a[ends[0]] = planes[0]
    a[ends[1]] = planes[-1]
    return a.transpose(2, 0, 1)


def evaluate_tracks(tracks: dict, t: np.ndarray, dtype=np.float64) -> dict:
    """``{key: Track}`` -> ``{key: values at t}``, per glTF Appendix C, in ``dtype`` (float64
    by default: measurements want the exact curve); the values may be non-contiguous views.

    LINEAR tracks (:func:`batchable`) are evaluated a group at a time: the tracks of one
    kind (rotation, or vectors of one width) that share a time array (an accessor), one
    bracketing for all groups. Rotations are slerped (the glTF curve). Equal, bit for bit,
    to :func:`evaluate_linear_many` with ``method="slerp"``; the rest go through
    :meth:`Track.evaluate`.
    """
    t = np.asarray(t, dtype=np.float64)
    out, groups = {}, {}
    for key, tr in tracks.items():
        if type(tr) is Track and tr.interpolation == "LINEAR" and len(tr.times) >= 2:   # batchable()
            groups.setdefault((id(tr.times), tr.rotation, tr.values.shape[1]), []).append(key)
        else:
            out[key] = tr.evaluate(t)
    if not groups:
        return out
    times = {}
    for (i, _, _), keys in groups.items():
        times.setdefault(i, tracks[keys[0]].times)
    brackets = Brackets(list(times.values()), t)
    if len(t) > 1 and np.any(t[1:] < t[:-1]):
        def ends(r):
            return t <= brackets.first[r], t >= brackets.last[r]
    else:   # a sorted grid: a prefix and a suffix
        before = np.searchsorted(t, brackets.first, side="right").tolist()
        after = np.searchsorted(t, brackets.last, side="left").tolist()

        def ends(r):
            return slice(0, before[r]), slice(after[r], None)
    per = max(1, BATCH_SAMPLES // max(1, len(t)))   # a group's temporaries stay small
    for (i, _, _), keys in groups.items():
        r = brackets.row[i]
        for lo in range(0, len(keys), per):
            part = keys[lo:lo + per]
            out.update(zip(part, _evaluate_shared([tracks[k] for k in part], brackets.local[r], brackets.s[r],
                                                  ends(r), dtype)))
    return out
