"""Screens for the gimbal analysis: cheap float32 passes over a channel's dense samples that
find the few samples whose exact figures can decide a result.

Every figure of :mod:`tweenkit.measurement.gimbal` is an extremum, a threshold test or a
jump test over the dense samples: the minimum margin (and its first time), the samples
below the threshold (and their neighbours, for the crossings), the samples whose principal
Euler angles jump by more than 90°, the largest euler-vs-slerp angle. Each is decided by
a handful of samples. The exact figures are costly per sample (float64 ``arctan2``,
``hypot``, ``sin``, ``cos``, without SIMD), so the analysis first works an
approximation of the curve in float32 (SIMD ``sin``/``cos``, no ``arctan2``), keeps every
sample the exact maths *could* pick, and then runs the exact functions on those samples
only. The exact functions are elementwise per sample, so their values on a subset are the
same bits as on the whole set, and the reported figures are exactly those of the full
computation (:func:`tweenkit.measurement.gimbal.analyze_track` checks this in its tests).

Each screen compares a quantity that is monotone in the exact one (so no angle has to be
taken): a matrix entry ``|m_ki| = |sin b|`` for the middle angle ``b`` of order ``ABC``, a
2-D dot product for a jump of the first or last angle, the vector part ``|v| = sin(θ/2)``
of the relative rotation for an angle ``θ``. A sample is kept when its approximate
quantity is within :data:`SLACK` of deciding: that is >= 10x the float32 error of those
quantities (keys, weights and products rounded to float32, 2^-24 each: ~1e-6 in all), so
the screens drop only samples the exact maths cannot pick. Not screened (the caller
computes them exactly): tracks with non-finite values or keys far from unit length.

Units: radians and seconds; quaternions x, y, z, w; planes are ``(4, T)`` float32 rows.
"""
from __future__ import annotations

import numpy as np

from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track

#: Absolute slack of every screen (unit-free: matrix entries, dot products and sines of
#: half-angles, all at most 1): >= 10x their float32 error.
SLACK = 1e-5

#: A middle angle past 45° (``|sin b| > 0.7``) on one side of zero: the only way two
#: principal middle angles (in ``[-90°, 90°]``) can lie more than 90° apart.
TALL = 0.7

#: Below this arc (radians) a slerp's weights are taken at this arc: ``sin(sω)/sin ω``
#: differs from ``s`` by at most ``ω²/6`` (2e-7), far below :data:`SLACK`.
MIN_ARC = 1e-3

_F32 = np.float32


def _keys_screenable(values: np.ndarray) -> bool:
    """Finite keys of length within 1% of 1 (a slerp between them stays near unit length)."""
    if not np.all(np.isfinite(values)):
        return False
    n = np.einsum("ij,ij->i", values, values, dtype=np.float64)
    return bool(np.all(np.abs(n - 1.0) < 0.02))


class Curve:
    """A rotation channel's dense curve: ``q``, float32 planes ``(4, T)`` of the unit rotations
    at ``t`` (within ~1e-6), and :meth:`exact`, the float64 curve at chosen samples, the same
    bits as ``Q.normalize(track.evaluate(t), return_mask=True)[0]`` there.

    LINEAR tracks (a plain :class:`Track`, two keys or more) are approximated by a float32
    slerp on the intervals :func:`bracket` finds (``k``, ``s`` kept for the euler screen) and
    evaluated exactly only where asked; other tracks are evaluated exactly once, whole.
    ``q`` is ``None`` when the curve cannot be screened (see the module docstring).
    """

    def __init__(self, track: Track, t: np.ndarray):
        self.track, self.t = track, t
        self.k = self.s = self.full = None
        self.linear = (type(track) is Track and track.interpolation == "LINEAR" and track.keys >= 2
                       and _keys_screenable(track.values))
        if self.linear:
            self.k, self.s = _bracket_sorted(track.times, t)
            self.q = _slerp_planes(track, self.k, self.s, t)
        else:
            self.full = Q.normalize(track.evaluate(t), return_mask=True)[0]
            self.q = self.full.T.astype(_F32) if np.all(np.isfinite(self.full)) else None

        self.entries = {} if self.q is None else Entries(self.q)

    def exact(self, idx: np.ndarray) -> np.ndarray:
        """``(len(idx), 4)`` float64: the normalized curve at samples ``idx`` (sorted indices)."""
        if self.full is not None:
            return self.full[idx]
        return Q.normalize(self.track.evaluate(self.t[idx]), return_mask=True)[0]


def _bracket_sorted(times: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tweenkit.model.curves.bracket` for sorted ``t``: the count of keys ``<= t_j`` from
    each key's place in ``t`` and a cumulative count (``len(times)`` binary searches instead
    of ``len(t)``); ``s`` in float32, a screen's precision."""
    pos = np.searchsorted(t, times, side="left")     # key <= t_j  <=>  j >= pos
    k = np.cumsum(np.bincount(pos, minlength=len(t) + 1)[:len(t)]) - 1
    np.clip(k, 0, len(times) - 2, out=k)
    t0 = times[k]
    dt = times[k + 1] - t0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(dt > 0, (t - t0) / dt, 0.0).astype(_F32)
    np.clip(s, 0.0, 1.0, out=s)
    return k, s


def _ends(t: np.ndarray, times: np.ndarray) -> tuple[slice, slice]:
    """The samples that take the first key (``t <= times[0]``) and the last (``t >= times[-1]``),
    a prefix and a suffix of the sorted ``t``."""
    return (slice(0, int(np.searchsorted(t, times[0], side="right"))),
            slice(int(np.searchsorted(t, times[-1], side="left")), None))


def _normalize_planes(q: np.ndarray) -> np.ndarray:
    """In place: rows ``(4, T)`` scaled to unit length."""
    n = np.einsum("ij,ij->j", q, q)
    np.sqrt(n, out=n)
    np.divide(1.0, n, out=n)
    q *= n
    return q


def _slerp_planes(track: Track, k: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Float32 planes ``(4, T)`` of ``normalize(slerp(v_k, v_k+1, s))`` as :func:`Q.slerp`
    takes it (short arc by the sign of the dot product, arc ``ω = 2 atan2(|a - b|, |a + b|)``),
    with the key values at and beyond the ends. The arcs are worked once per interval
    (float64), the weights ``sin((1-s)ω)/sin ω``, ``±sin(sω)/sin ω`` per sample (float32)."""
    v = np.asarray(track.values, dtype=np.float64)
    a, b = v[:-1], v[1:]
    sign = np.where(np.einsum("ij,ij->i", a, b) < 0, -1.0, 1.0)
    bs = b * sign[:, None]
    omega = 2.0 * np.arctan2(np.linalg.norm(a - bs, axis=1), np.linalg.norm(a + bs, axis=1))
    np.maximum(omega, MIN_ARC, out=omega)
    inv = 1.0 / np.sin(omega)
    # Per interval: the arc and both keys pre-scaled by 1/sin ω (the second also by the sign).
    per = np.concatenate([omega[None], (a * inv[:, None]).T, (bs * inv[:, None]).T]).astype(_F32)
    g = np.take(per, k, axis=1)                       # (9, T)
    s32 = s.astype(_F32, copy=False)
    wb = np.multiply(s32, g[0])
    np.sin(wb, out=wb)
    wa = np.subtract(1.0, s32, dtype=_F32)
    wa *= g[0]
    np.sin(wa, out=wa)
    q = g[1:5]
    q *= wa
    g[5:9] *= wb
    q += g[5:9]
    first, last = _ends(t, track.times)
    q[:, first] = v[0].astype(_F32)[:, None]
    q[:, last] = v[-1].astype(_F32)[:, None]
    return _normalize_planes(np.ascontiguousarray(q))


class Entries:
    """Rotation-matrix entries ``m[r, c]`` of unit quaternion planes ``q`` (x, y, z, w rows),
    each worked once (the six orders' screens share them): ``entries[r, c]``."""

    def __init__(self, q: np.ndarray):
        self.q, self._m, self._p = q, {}, {}

    def _product(self, a: int, b: int) -> np.ndarray:
        key = (min(a, b), max(a, b))
        if key not in self._p:
            self._p[key] = self.q[a] * self.q[b]
        return self._p[key]

    def __getitem__(self, rc: tuple) -> np.ndarray:
        if rc not in self._m:
            r, c = rc
            p = self._product
            if r == c:
                a, b = (n for n in range(3) if n != r)
                m = 1.0 - 2.0 * (p(a, a) + p(b, b))
            elif (r - c) % 3 == 1:    # m10 = 2(xy + wz), m02 = 2(xz + wy), m21 = 2(yz + wx)
                m = 2.0 * (p(r, c) + p(3, 3 - r - c))
            else:
                m = 2.0 * (p(r, c) - p(3, 3 - r - c))
            self._m[rc] = m
        return self._m[rc]


def _near_max(x: np.ndarray) -> np.ndarray:
    """Indices where ``x`` is within :data:`SLACK` of its maximum."""
    return np.flatnonzero(x >= x.max() - SLACK)


def lock_entry(m: Entries, order: str) -> np.ndarray:
    """``|m_ki| = |sin b|`` (order ``ijk``, middle angle ``b``): a monotone stand-in for ``|b|``."""
    i, _, k, _ = E.order_axes(order)
    return np.abs(m[k, i])


def margin_samples(m: Entries, order: str, margin_deg: float | None = None):
    """Samples that may hold the minimum margin ``90° - |b|`` in ``order`` and, with
    ``margin_deg``, those that may lie below it: ``(at_min, below)`` index arrays
    (``below`` is ``None`` without a threshold)."""
    y = lock_entry(m, order)
    below = None
    if margin_deg is not None:
        below = np.flatnonzero(y > np.cos(np.radians(margin_deg)) - SLACK)
    return _near_max(y), below


def flip_samples(m: Entries, order: str, partner: np.ndarray) -> np.ndarray:
    """Samples ``i >= 1`` whose principal angles in ``order`` may jump by more than 90° from
    sample ``i - 1`` or from ``partner[i - 1]`` (one exporter frame earlier).

    The first angle is ``atan2(±m_kj, m_kk)``, the last ``atan2(±m_ji, m_ii)``: two of them
    lie more than 90° apart exactly when the dot product of their ``(cos, sin)`` vectors is
    negative. The middle ones only when one passes 45° with the other on the other side of
    0 (:data:`TALL`). Samples within :data:`SLACK` of lock (where the first angle is read
    from another matrix) are always kept, with their neighbours.
    """
    i, j, k, _ = E.order_axes(order)
    ca, sa, cc, sc, y = (m[rc] for rc in ((k, k), (k, j), (i, i), (j, i), (k, i)))
    ay = np.abs(y)
    tall, near = ay > TALL, ay > 1.0 - SLACK

    def may_jump(cur, prev):   # cur, prev: index arrays or slices into the planes
        return ((ca[cur] * ca[prev] + sa[cur] * sa[prev] < SLACK)
                | (cc[cur] * cc[prev] + sc[cur] * sc[prev] < SLACK)
                | ((y[cur] * y[prev] < SLACK) & (tall[cur] | tall[prev]))
                | near[cur] | near[prev])

    cur, prev = slice(1, None), slice(None, -1)
    hit = may_jump(cur, prev)
    hit |= may_jump(cur, partner)
    return np.flatnonzero(hit) + 1


def _axis_planes(axis: int, half: np.ndarray) -> list:
    """An axis rotation by ``2 * half`` as four planes, ``None`` for the zero components."""
    out = [None, None, None, np.cos(half)]
    out[axis] = np.sin(half)
    return out


#: :func:`Q.mul`'s terms: per output component, (sign, a component, b component).
_MUL_TERMS = (((1, 3, 0), (1, 0, 3), (1, 1, 2), (-1, 2, 1)),
              ((1, 3, 1), (-1, 0, 2), (1, 1, 3), (1, 2, 0)),
              ((1, 3, 2), (1, 0, 1), (-1, 1, 0), (1, 2, 3)),
              ((1, 3, 3), (-1, 0, 0), (-1, 1, 1), (-1, 2, 2)))


def _mul_planes(a: list, b: list) -> list:
    """Hamilton product ``a * b`` of quaternion planes; ``None`` planes are zeros (skipped)."""
    out = []
    for terms in _MUL_TERMS:
        acc = None
        for sign, p, r in terms:
            if a[p] is None or b[r] is None:
                continue
            term = a[p] * b[r]
            if acc is None:
                acc = term if sign > 0 else np.negative(term, out=term)
            elif sign > 0:
                acc += term
            else:
                acc -= term
        out.append(acc)
    return out


def euler_samples(curve: Curve, order: str, keys: tuple) -> np.ndarray:
    """Samples that may hold the largest angle between the ``--method euler`` curve of a LINEAR
    track (key angles unwrapped by :func:`E.decompose`, interpolated linearly per interval) and
    its slerp curve, by the sine of half that angle in float32. ``keys``: the unflipped keys
    and their angles (:func:`tweenkit.model.track_grid.euler_keys`).

    The key angles are reduced by multiples of 4π per key first (the same half-angle sines and
    cosines) so their float32 rounding stays ~1e-6; the slack grows with the longest
    interval's angle change, the part that stays unreduced.
    """
    track, k, s = curve.track, curve.k, curve.s
    keys, ang = keys
    step = np.diff(ang, axis=0)
    base = ang[:-1] - 4 * np.pi * np.round(ang[:-1] / (4 * np.pi))
    g = np.take(np.concatenate([base.T, step.T]).astype(_F32), k, axis=1)   # (6, T)
    half = g[3:]
    half *= s
    half += g[:3]
    half *= 0.5
    axes = [E.AXIS_INDEX[c] for c in order]
    qe = _axis_planes(axes[0], half[0])
    for n in (1, 2):
        qe = _mul_planes(_axis_planes(axes[n], half[n]), qe)
    first, last = _ends(curve.t, track.times)
    for c in range(4):
        qe[c][first] = keys[0, c]
        qe[c][last] = keys[-1, c]
    v = Q.relative_vector_norm(qe, curve.q)
    slack = SLACK * (1.0 + float(np.abs(step).max(initial=0.0)))
    return np.flatnonzero(v >= v.max() - slack)
