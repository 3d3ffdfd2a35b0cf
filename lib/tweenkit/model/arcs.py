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


def _pieces(curve, u0: np.ndarray, u1: np.ndarray):
    """``(p, q, s0, s1)`` of ``curve`` on the intervals ``[u0, u1]`` (each inside one of its
    segments, or outside its range, where it holds its end key): glTF Appendix C."""
    n = len(u0)
    if isinstance(curve, np.ndarray) or curve.keys == 1:
        v = np.asarray(curve if isinstance(curve, np.ndarray) else curve.values[0], dtype=np.float64)
        p = np.broadcast_to(v, (n, 4))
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


def largest_angles(pairs: list, lo: float, hi: float, tol: float = TOLERANCE) -> list:
    """Per pair ``(ref, cand)`` of arc curves (:func:`is_arc`), the largest angle between them
    over ``[lo, hi]`` seconds: ``(degrees, seconds)``, or None for a pair with no interval
    there (a single time: the dense samples have it exactly).

    The breakpoints of a pair are both curves' key times in ``[lo, hi]`` and the two ends
    (an interval's ends are its own segment's limits; the values at ``lo`` and ``hi`` are pieces
    of their own);
    every pair's intervals go through one branch and bound (:func:`max_angle`)."""
    u0s, u1s, parts_a, parts_b, groups = [], [], [], [], []
    for g, (ref, cand) in enumerate(pairs):
        u = sorted_unique(np.concatenate([_times(ref), _times(cand), [lo, hi]]))
        u = u[(u >= lo) & (u <= hi)]
        if len(u) < 2:
            continue
        # The intervals, and the two end times alone: what a curve returns there (its first
        # key at a repeated first time, a STEP key or the last of a repeated last time) is
        # no interval's one-sided limit.
        u0, u1 = np.concatenate([u[:-1], u[[0, -1]]]), np.concatenate([u[1:], u[[0, -1]]])
        u0s.append(u0)
        u1s.append(u1)
        parts_a.append(_pieces(ref, u0, u1))
        parts_b.append(_pieces(cand, u0, u1))
        groups.append(np.full(len(u0), g, dtype=np.int64))
    if not groups:
        return [None] * len(pairs)
    a = tuple(np.concatenate([pa[i] for pa in parts_a]) for i in range(4))
    b = tuple(np.concatenate([pb[i] for pb in parts_b]) for i in range(4))
    u0, u1 = np.concatenate(u0s), np.concatenate(u1s)
    angle, where, tau, _ = max_angle(a, b, np.concatenate(groups), len(pairs), tol)
    out = []
    for g in range(len(pairs)):
        if where[g] < 0:
            out.append(None)
            continue
        i = where[g]
        out.append((float(np.degrees(angle[g])), float(u0[i] + tau[g] * (u1[i] - u0[i]))))
    return out
