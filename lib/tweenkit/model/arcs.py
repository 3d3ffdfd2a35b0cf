"""Rotation curves as arcs between breakpoints, and their certified largest angle.

The exact-bound path of the angle metric (:func:`tweenkit.measurement.metrics.measure`) and
of the key reduction's verification (:mod:`tweenkit.operations.reduce_channel`): for pairs
of rotation curves that are arcs piece by piece (LINEAR or STEP :class:`Track`, one key, or
a rest value; see :mod:`tweenkit.maths.arc_bounds`), the largest angle over ``[lo, hi]``
to within :data:`tweenkit.maths.arc_bounds.TOLERANCE`, where a 240 Hz grid could miss up
to ``(ω_a + ω_b) / 480`` (half a grid step at the two curves' summed angular speed).
Anything else (CUBICSPLINE, curve types of other formats, keys that are not unit) is not
an arc: :func:`is_arc` says so and the callers keep their dense samples for it.
Times in seconds, angles in degrees at the interface (radians inside).
"""
from __future__ import annotations

import numpy as np

from tweenkit.maths import quat as Q
from tweenkit.maths.arc_bounds import TOLERANCE, max_angle
from tweenkit.model.arrays import sorted_unique
from tweenkit.model.curves import Track

#: Keys further than this from unit length are not taken as arcs (a slerp of non-unit
#: keys does not turn at constant speed).
UNIT_SLACK = 1e-6


def is_arc(curve) -> bool:
    """Whether ``curve`` (a :class:`Track`, or an array: a rest value) is an arc piece by piece."""
    if isinstance(curve, np.ndarray):
        return curve.shape == (4,) and abs(float(curve @ curve) - 1.0) <= UNIT_SLACK
    if type(curve) is not Track or not curve.rotation or curve.values.shape[1] != 4:
        return False
    if curve.keys > 1 and curve.interpolation not in ("LINEAR", "STEP"):
        return False
    if curve.keys > 1 and np.any(np.diff(curve.times) < 0):
        return False
    v = np.asarray(curve.values, dtype=np.float64)
    return bool(np.all(np.abs(np.einsum("ij,ij->i", v, v) - 1.0) <= UNIT_SLACK))


def is_linear(curve) -> bool:
    """Whether ``curve`` (a :class:`Track` of translation or scale, or an array: a rest value)
    is piecewise linear: LINEAR or STEP keys (or one key), times in order."""
    if isinstance(curve, np.ndarray):
        return curve.ndim == 1 and bool(np.all(np.isfinite(curve)))
    if type(curve) is not Track or curve.rotation:
        return False
    if curve.keys > 1 and curve.interpolation not in ("LINEAR", "STEP"):
        return False
    return curve.keys <= 1 or not np.any(np.diff(curve.times) < 0)


def _pieces(curve, u0: np.ndarray, u1: np.ndarray):
    """``(p, q, s0, s1)`` of ``curve`` on the intervals ``[u0, u1]`` (each inside one of its
    segments, or outside its range, where it holds its end key): glTF Appendix C. The curve
    there is ``slerp(p, q, s)`` for a rotation, ``p + s (q - p)`` for a vector, ``s`` going
    from ``s0`` to ``s1``."""
    n = len(u0)
    if isinstance(curve, np.ndarray) or curve.keys == 1:
        v = np.asarray(curve if isinstance(curve, np.ndarray) else curve.values[0], dtype=np.float64)
        p = np.broadcast_to(v, (n, len(v)))
        return p, p, np.zeros(n), np.zeros(n)
    times = curve.times
    values = np.asarray(curve.values, dtype=np.float64)
    mid = 0.5 * (u0 + u1)
    k = np.clip(np.searchsorted(times, mid, side="right") - 1, 0, len(times) - 2)
    if curve.interpolation == "STEP":
        hold = np.where(mid >= times[k + 1], k + 1, k)
        hold[mid <= times[0]] = 0                   # clamped to the end keys, as evaluate does
        hold[mid >= times[-1]] = len(times) - 1
        p = values[hold]
        return p, p, np.zeros(n), np.zeros(n)
    t0, dt = times[k], times[k + 1] - times[k]
    inside = (mid > times[0]) & (mid < times[-1]) & (dt > 0)
    safe = np.where(inside, dt, 1.0)
    s0 = np.where(inside, (u0 - t0) / safe, 0.0)
    s1 = np.where(inside, (u1 - t0) / safe, 0.0)
    before, after = mid <= times[0], mid >= times[-1]
    p, q = values[k].copy(), values[k + 1].copy()
    p[before] = q[before] = values[0]
    p[after] = q[after] = values[-1]
    return p, q, np.clip(s0, 0.0, 1.0), np.clip(s1, 0.0, 1.0)


def _times(curve) -> np.ndarray:
    return np.zeros(0) if isinstance(curve, np.ndarray) else np.asarray(curve.times, dtype=np.float64)


def _intervals(pairs: list, lo: float, hi: float, ends: bool):
    """The breakpoints of every pair ``(ref, cand)`` over ``[lo, hi]``, as intervals: both
    curves' key times in the range and the two ends. With ``ends``, also the two end times
    alone (zero-length intervals): what a curve returns there (its first key at a repeated
    first time, a STEP key or the last of a repeated last time) is no interval's one-sided
    limit. Returns ``(u0, u1, groups, a, b)`` (``a``, ``b``: :func:`_pieces` of each side),
    or None when no pair has two distinct breakpoints."""
    u0s, u1s, parts_a, parts_b, groups = [], [], [], [], []
    for g, (ref, cand) in enumerate(pairs):
        u = sorted_unique(np.concatenate([_times(ref), _times(cand), [lo, hi]]))
        u = u[(u >= lo) & (u <= hi)]
        if len(u) < 2:
            continue
        u0, u1 = u[:-1], u[1:]
        if ends:
            u0, u1 = np.concatenate([u0, u[[0, -1]]]), np.concatenate([u1, u[[0, -1]]])
        u0s.append(u0)
        u1s.append(u1)
        parts_a.append(_pieces(ref, u0, u1))
        parts_b.append(_pieces(cand, u0, u1))
        groups.append(np.full(len(u0), g, dtype=np.int64))
    if not groups:
        return None
    a = tuple(np.concatenate([pa[i] for pa in parts_a]) for i in range(4))
    b = tuple(np.concatenate([pb[i] for pb in parts_b]) for i in range(4))
    return np.concatenate(u0s), np.concatenate(u1s), np.concatenate(groups), a, b


def largest_angles(pairs: list, lo: float, hi: float, tol: float = TOLERANCE) -> list:
    """Per pair ``(ref, cand)`` of arc curves (:func:`is_arc`), the largest angle between them
    over ``[lo, hi]`` seconds: ``(degrees, seconds)``, or None for a pair with no interval
    there (a single time: the dense samples have it exactly).

    The breakpoints of a pair are both curves' key times in ``[lo, hi]`` and the two ends
    (:func:`_intervals`); every pair's intervals go through one branch and bound
    (:func:`max_angle`)."""
    found = _intervals(pairs, lo, hi, ends=True)
    if found is None:
        return [None] * len(pairs)
    u0, u1, groups, a, b = found
    angle, where, tau, _ = max_angle(a, b, groups, len(pairs), tol)
    out = []
    for g in range(len(pairs)):
        if where[g] < 0:
            out.append(None)
            continue
        i = where[g]
        out.append((float(np.degrees(angle[g])), float(u0[i] + tau[g] * (u1[i] - u0[i]))))
    return out


#: Gauss-Legendre nodes per interval of :func:`angle_averages` (exact for polynomials of
#: degree 5; the angle between two slerps is smooth on an interval but where it touches 0).
GAUSS_NODES = 3
#: Intervals worked at once by :func:`angle_averages` (its temporaries: ~100 B per node).
AVERAGE_BLOCK = 1 << 17


def angle_averages(pairs: list, lo: float, hi: float, nodes: int = GAUSS_NODES) -> list:
    """Per pair ``(ref, cand)`` of arc curves, the time average of the angle between them over
    ``[lo, hi]`` and the root of the time average of its square: ``(mean, rms)`` degrees, or
    None for a pair with no interval there.

    Each interval between breakpoints (:func:`_intervals`) is integrated by a ``nodes``-point
    Gauss-Legendre rule. Within an interval the angle is analytic except near where it
    touches 0 or π (the norm of a smooth rotation vector), where a fixed rule loses accuracy:
    the mean is within 1e-3 relative of the converged integral (tests/model/test_arcs.py;
    tests/bench/arc_vs_dense.py states it on the corpus against a 24-node rule and against the
    dense sample means, which are not time averages: they weight keys and midpoints), the
    RMS far closer (its integrand, the square, stays smooth at 0). A zero-length interval
    (a jump) has no duration and adds nothing."""
    found = _intervals(pairs, lo, hi, ends=False)
    if found is None:
        return [None] * len(pairs)
    u0, u1, groups, a, b = found
    x, w = np.polynomial.legendre.leggauss(nodes)
    tau, w = 0.5 * (x + 1.0), 0.5 * w            # on [0, 1], weights summing to 1
    total, squares = np.zeros(len(pairs)), np.zeros(len(pairs))
    for s in range(0, len(u0), AVERAGE_BLOCK):
        cut = slice(s, s + AVERAGE_BLOCK)
        pa, qa, sa0, sa1 = (v[cut] for v in a)
        pb, qb, sb0, sb1 = (v[cut] for v in b)
        # (intervals, nodes): each side's slerp at the nodes, its key pair broadcast along them.
        ra = Q.slerp(pa[:, None], qa[:, None], sa0[:, None] + tau * (sa1 - sa0)[:, None])
        rb = Q.slerp(pb[:, None], qb[:, None], sb0[:, None] + tau * (sb1 - sb0)[:, None])
        th = Q.angle(ra, rb)
        dt = u1[cut] - u0[cut]
        g = groups[cut]
        total += np.bincount(g, weights=dt * (th @ w), minlength=len(pairs))
        squares += np.bincount(g, weights=dt * ((th * th) @ w), minlength=len(pairs))
    span = hi - lo
    has = np.bincount(groups, minlength=len(pairs)) > 0
    mean = np.degrees(total / span)
    rms = np.degrees(np.sqrt(squares / span))
    return [(float(mean[g]), float(rms[g])) if has[g] else None for g in range(len(pairs))]


def largest_differences(pairs: list, lo: float, hi: float) -> list:
    """Per pair ``(ref, cand)`` of piecewise-linear vector curves (:func:`is_linear`), the
    largest ``max_i |ref_i - cand_i|`` over ``[lo, hi]`` and its first time: ``(value,
    seconds)``, or None for a pair with no interval there.

    The difference of two piecewise-linear curves is linear between the union breakpoints,
    and so is each component; the absolute value of a linear function peaks at an end. So
    the supremum is exact: the largest over every interval's two ends (each its own
    segment's one-sided limit) and the values at ``lo`` and ``hi``. Components are compared
    up to the narrower side's width, as the dense metric does."""
    found = _intervals(pairs, lo, hi, ends=True)
    if found is None:
        return [None] * len(pairs)
    u0, u1, groups, a, b = found
    width = min(a[0].shape[1], b[0].shape[1])
    ends = []
    for s in ("s0", "s1"):
        k = 2 if s == "s0" else 3
        va = a[0][:, :width] + a[k][:, None] * (a[1][:, :width] - a[0][:, :width])
        vb = b[0][:, :width] + b[k][:, None] * (b[1][:, :width] - b[0][:, :width])
        ends.append(np.abs(va - vb).max(axis=1))
    # Interleaved in time (interval ends u0, u1 in order; the end-alone values at their times),
    # so the first largest is the earliest, as over the dense samples.
    err = np.stack(ends, axis=1).ravel()
    t = np.stack([u0, u1], axis=1).ravel()
    g = np.repeat(groups, 2)
    order = np.lexsort((t, g))
    err, t, g = err[order], t[order], g[order]
    top = np.full(len(pairs), -np.inf)
    np.maximum.at(top, g, err)
    hit = np.flatnonzero(err == top[g])
    gg, first = np.unique(g[hit], return_index=True)
    out: list = [None] * len(pairs)
    for grp, i in zip(gg.tolist(), hit[first].tolist()):
        out[grp] = (float(err[i]), float(t[i]))
    return out
