"""Batched evaluation of many LINEAR tracks on one frame grid.

Resampling spends its time in two places: finding each frame's bracketing
keys, and interpolating. Doing that per channel in Python costs ~100 µs of
overhead per channel, which dominates files with thousands of channels. Here
all channels of an animation that share a kind (LINEAR rotation, or LINEAR
vectors of one width) are evaluated together:

* **Brackets** for every (channel, frame) pair come from ONE ``searchsorted``
  over the concatenated key times, each channel shifted by ``c · span`` so
  the concatenation stays sorted. Channels that share a time accessor share
  the work. Local parameters ``s`` are computed from the unshifted times, so
  the shift costs no precision.
* **Slerp** works in place, in the keys' own precision (float32 as stored
  in files: half the memory traffic, and numpy's SIMD float32 ``sin``): one
  ``arccos`` and three ``sin`` per output key, the short arc taken per
  interval, and the plain lerp where ``sin θ`` is too small to divide by.
  At ``s = 0`` it returns the first key exactly (weights 1 and 0). In
  float32 the weights err by ~1e-7 relative, below the float32 rounding of
  the written keys; the tests bound the result against the float64 curve.

Results equal :func:`tweenkit.curves.evaluate` (to rounding) for LINEAR
tracks with at least two keys; callers route everything else there.
"""
from __future__ import annotations

import numpy as np

#: Output samples per batch; bounds the temporaries (~100 MB at float64 x 4 x a few).
BATCH_SAMPLES = 1 << 20


def _bracket_many(times_list: list[np.ndarray], t: np.ndarray):
    """Per unique time array: global interval index ``(U, T)`` into the concatenation,
    local ``s`` ``(U, T)``, and the concatenated times."""
    lens = np.fromiter((len(x) for x in times_list), dtype=np.int64, count=len(times_list))
    starts = np.zeros(len(lens), dtype=np.int64)
    np.cumsum(lens[:-1], out=starts[1:])
    allt = np.concatenate(times_list)
    lo = min(float(allt.min()), float(t.min()))
    span = max(float(allt.max()), float(t.max())) - lo + 1.0
    shift = np.repeat(np.arange(len(lens), dtype=np.float64) * span, lens)
    keyed = (allt - lo) + shift
    query = (t[None, :] - lo) + (np.arange(len(lens), dtype=np.float64) * span)[:, None]
    g = np.searchsorted(keyed, query.ravel(), side="right").reshape(query.shape) - 1
    np.clip(g, starts[:, None], (starts + lens - 2)[:, None], out=g)
    t0 = allt[g]
    dt = allt[g + 1] - t0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(dt > 0, (t[None, :] - t0) / dt, 0.0)
    np.clip(s, 0.0, 1.0, out=s)
    return g - starts[:, None], s


def slerp_inplace(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Slerp rows of ``a`` towards ``b`` (both ``(N, 4)`` unit, same float dtype) by ``s`` ``(N,)``.

    Overwrites ``a`` with the result and ``b`` with scratch; returns ``a``.
    Takes the short arc per row.
    """
    s = np.array(s, dtype=a.dtype)       # a private copy: it is overwritten below
    d = np.einsum("ij,ij->i", a, b)
    sign = np.copysign(1.0, d).astype(a.dtype, copy=False)   # the short arc: blend towards ±b
    np.abs(d, out=d)
    np.minimum(d, 1.0, out=d)
    theta = np.arccos(d, out=d)
    sin_t = np.sin(theta)
    tiny = np.finfo(a.dtype).eps ** 0.5 if a.dtype == np.float32 else 1e-6
    small = sin_t < tiny
    wb = np.multiply(s, theta)
    np.sin(wb, out=wb)
    np.subtract(1.0, s, out=s)            # s := 1 - s
    wa = np.multiply(s, theta, out=theta)
    np.sin(wa, out=wa)
    if np.any(small):
        sin_t[small] = 1.0
        wa[small] = s[small]
        wb[small] = 1.0 - s[small]
        wa[~small] /= sin_t[~small]
        wb[~small] /= sin_t[~small]
    else:
        wa /= sin_t
        wb /= sin_t
    wb *= sign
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


def evaluate_linear_many(tracks, t: np.ndarray, method: str = "slerp", finish=None,
                         dtype=None) -> list[np.ndarray]:
    """Evaluate LINEAR tracks (≥ 2 keys each, same value width) at frame times ``t``.

    ``method``: "slerp" or "lerp" for rotations (x, y, z, w), ignored for
    vectors (always lerp). Returns one ``(T, C)`` float64 array per track,
    with the end keys returned exactly at and beyond the ends. ``finish``, if
    given, maps each batch's ``(tracks, T, C)`` array to its final form.
    ``dtype`` forces the working precision (default: the keys' own).
    """
    t = np.asarray(t, dtype=np.float64)
    out: list[np.ndarray | None] = [None] * len(tracks)
    if not tracks:
        return []
    per = max(1, BATCH_SAMPLES // max(1, len(t)))
    for lo in range(0, len(tracks), per):
        chunk = tracks[lo:lo + per]
        # Share brackets between tracks that use the same time array.
        uniq: dict[int, int] = {}
        times_list = []
        which = np.empty(len(chunk), dtype=np.int64)
        for i, tr in enumerate(chunk):
            key = id(tr.times)
            if key not in uniq:
                uniq[key] = len(times_list)
                times_list.append(tr.times)
            which[i] = uniq[key]
        local, s = _bracket_many(times_list, t)
        lens = np.fromiter((tr.keys for tr in chunk), dtype=np.int64, count=len(chunk))
        vstart = np.zeros(len(chunk), dtype=np.int64)
        np.cumsum(lens[:-1], out=vstart[1:])
        values = np.concatenate([tr.values for tr in chunk])
        if dtype is not None:
            values = values.astype(dtype, copy=False)
        idx = (local[which] + vstart[:, None]).ravel()
        ss = s[which].ravel().astype(values.dtype)
        a = values[idx]
        b = values[idx + 1]
        if chunk[0].rotation:
            res = slerp_inplace(a, b, ss) if method == "slerp" else nlerp_inplace(a, b, ss)
        else:
            b -= a
            b *= ss[:, None]
            a += b
            res = a
        res = res.reshape(len(chunk), len(t), -1)
        first = np.array([tr.times[0] for tr in chunk])
        last = np.array([tr.times[-1] for tr in chunk])
        before = t[None, :] <= first[:, None]
        after = t[None, :] >= last[:, None]
        if before.any():
            res[before] = values[np.broadcast_to(vstart[:, None], before.shape)[before]]
        if after.any():
            res[after] = values[np.broadcast_to((vstart + lens - 1)[:, None], after.shape)[after]]
        if finish is not None:
            res = finish(res)
        for i in range(len(chunk)):
            out[lo + i] = res[i]
    return out


def finish_rotations(q: np.ndarray, axis: int = 1) -> np.ndarray:
    """In place: unit length (zero-length entries become the identity), and no neighbours
    along ``axis`` (time) in opposite hemispheres, for a stack of rotation sequences
    ``(..., T, 4)``; returns float32."""
    q = q.astype(np.float32, copy=False)
    n = np.sqrt(np.einsum("...j,...j->...", q, q))
    zero = n < 1e-12
    n[zero] = 1.0
    q /= n[..., None]
    q[zero] = (0.0, 0.0, 0.0, 1.0)   # no direction to keep: the identity, as quat.normalize does
    q = np.moveaxis(q, axis, -2)
    # The neighbour dot in float64: a float32 sum can round a tiny negative dot to +0.
    d = np.einsum("...j,...j->...", q[..., 1:, :], q[..., :-1, :], dtype=np.float64)
    np.copysign(1.0, d, out=d)
    np.cumprod(d, axis=-1, out=d)
    q[..., 1:, :] *= d[..., None].astype(np.float32)
    return np.moveaxis(q, -2, axis)


def batchable(track) -> bool:
    """LINEAR, at least two keys, and exactly a plain Track (subclasses evaluate themselves)."""
    from .curves import Track

    return type(track) is Track and track.interpolation == "LINEAR" and track.keys >= 2


def evaluate_tracks(tracks: dict, t: np.ndarray, dtype=np.float64) -> dict:
    """``{key: Track}`` -> ``{key: values at t}``, per glTF Appendix C; LINEAR tracks batched
    by kind, in ``dtype`` (float64 by default: measurements want the exact curve)."""
    out, groups = {}, {}
    for key, tr in tracks.items():
        if batchable(tr):
            groups.setdefault((tr.rotation, tr.values.shape[1]), []).append(key)
        else:
            out[key] = tr.evaluate(t)
    for keys in groups.values():
        for key, v in zip(keys, evaluate_linear_many([tracks[k] for k in keys], t, dtype=dtype)):
            out[key] = v
    return out
