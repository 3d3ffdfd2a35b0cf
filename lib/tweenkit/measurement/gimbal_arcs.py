"""The middle Euler angle along slerp arcs in closed form: exact minimum margins, lock
intervals and the arcs where an Euler flip is possible, with no sampling.

On the short arc between unit keys ``a`` and ``b`` (``a·b >= 0``), the slerp curve is the
great circle ``q(φ) = a cos φ + c sin φ``, ``φ`` in ``[0, Ω]``, with ``c`` the unit vector of
``b - (a·b) a`` (``c ⟂ a`` in 4-D) and ``Ω = 2 atan2(|a - b|, |a + b|)`` (``Ω <= π/2``);
``φ = s Ω`` at the interval's local parameter ``s`` (:func:`tweenkit.maths.quat.slerp`). For
order ``ijk`` the sine of the middle angle ``b`` is ``±m_ki``, a quadratic form ``q^T M q`` of
the quaternion, so along the arc (``α = aMa``, ``β = aMc``, ``γ = cMc``)::

    m_ki(φ) = α cos²φ + 2β sin φ cos φ + γ sin²φ = A + B cos 2φ + C sin 2φ,
    A = (α + γ) / 2,   B = (α - γ) / 2,   C = β.

Its only critical point on ``[0, π/2)`` is ``φ* = ½ atan2(C, B) mod π/2`` (the other is
``π/2`` further), so ``|sin b|`` is largest at an end of the arc or at ``φ*`` when ``φ* < Ω``:
the minimum margin ``90° - |b|`` of the continuous curve is found exactly, the margin at
that point computed by the same functions as a sample's (:func:`tweenkit.maths.euler.
middle_angle` of the rotation matrix). The margin is below ``thr`` exactly where
``|m_ki| > cos thr``; ``B cos 2φ + C sin 2φ = ±cos thr - A`` has at most two roots per sign
on the arc, so the lock intervals' ends are those roots.

The slerp parameterization is exact for unit keys; the keys are normalized first, and a
track is taken here only when every key is within :data:`UNIT_TOL` of unit length (the
traced set is the same great-circle arc for any positive weights, so values are exact; a
time is off by at most ~``UNIT_TOL`` of its interval). Zero-length intervals (repeated key
times) are jumps, not arcs: the arcs on either side carry both values.

Units: radians and seconds inside; the callers convert margins to degrees.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track

#: Keys within this of unit length (``| |v| - 1 |``) are worked in closed form.
UNIT_TOL = 1e-5

#: Below this arc (radians) an interval is a constant: no interior point, ``c`` is unused.
TINY_ARC = 1e-12

#: An arc whose ``cos b`` gets below this may flip whatever its speed: within
#: :data:`tweenkit.maths.euler.SINGULAR_MARGIN` of lock the first angle is read another way.
FLIP_NEAR_LOCK = 1e-6

#: The flip bound is compared with ``FLIP_DEG`` shrunk by this factor (float rounding of the
#: bound and of the exact angles it stands for).
FLIP_SAFETY = 1e-3


def closed_form_applies(track: Track) -> bool:
    """A plain LINEAR rotation :class:`Track` of two keys or more, finite, every key within
    :data:`UNIT_TOL` of unit length: its curve is a chain of slerp arcs."""
    if not (type(track) is Track and track.rotation and track.interpolation == "LINEAR" and track.keys >= 2):
        return False
    v = np.asarray(track.values, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        return False
    n = np.sqrt(np.einsum("ij,ij->i", v, v))
    return bool(np.all(np.abs(n - 1.0) <= UNIT_TOL))


def _lock_entry_form(order: str) -> tuple[int, int, int, float]:
    """``(r, c, s, sign)`` of the lock entry ``m_ki = 2(q_r q_c + sign · q_w q_s)`` of ``order``
    (:class:`tweenkit.measurement.gimbal_screen.Entries`' formulas)."""
    i, _, k, _ = E.order_axes(order)
    return k, i, 3 - k - i, 1.0 if (k - i) % 3 == 1 else -1.0


#: Per order of :data:`tweenkit.maths.euler.ORDERS`: its lock entry's symmetric pair (an
#: index into ``(yz, xz, xy)``, the one not involving axis ``s``) and the sign of its w term.
_PAIR = np.array([_lock_entry_form(o)[2] for o in E.ORDERS])
_SIGN = np.array([_lock_entry_form(o)[3] for o in E.ORDERS])[:, None]


def _bilinear(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The six orders' lock entries as symmetric bilinear forms of planes ``(4, M)``:
    rows ``(6, M)`` in :data:`tweenkit.maths.euler.ORDERS`' sequence, ``F(q, q) = m_ki(q)``.
    The six are the off-diagonal entries: three symmetric parts ``u_r v_c + u_c v_r`` and
    three w terms ``u_w v_s + u_s v_w``, added or subtracted."""
    sym = np.stack([u[1] * v[2] + u[2] * v[1], u[0] * v[2] + u[2] * v[0], u[0] * v[1] + u[1] * v[0]])
    w = u[3] * v[:3] + u[:3] * v[3]
    return sym[_PAIR] + _SIGN * w[_PAIR]


#: Candidates for a minimum are those whose ``|m_ki|`` is within this of the largest (the
#: form's rounding is ~1e-15); their margins are then computed exactly.
NEAR_MAX = 1e-9


@dataclass
class OrderMargin:
    """The closed-form margin of one order: the minimum (radians) and the first time it is
    reached (s), and per arc the largest ``|sin b|`` (``(M,)``, for the flip bound)."""

    min_margin: float
    worst_time: float
    arc_sin: np.ndarray


class _Form:
    """``m_ki(φ) = A + B cos 2φ + C sin 2φ`` per arc, rows ``(6, M)`` for the six orders, with
    the arc's critical point ``phi`` (``inside``: strictly within the arc), the largest
    ``|m_ki|`` per arc (``top``) and ``|m_ki|`` at each key (``keys``, ``(6, K)``)."""

    def __init__(self, arcs: "Arcs"):
        self.keys = np.abs(_bilinear(arcs.key_planes, arcs.key_planes))
        alpha = _bilinear(arcs.a, arcs.a)
        beta = _bilinear(arcs.a, arcs.c)
        gamma = _bilinear(arcs.c, arcs.c)
        flat = arcs.flat
        self.A = np.where(flat, alpha, 0.5 * (alpha + gamma))
        self.B = np.where(flat, 0.0, 0.5 * (alpha - gamma))
        self.C = np.where(flat, 0.0, beta)
        self.R = np.hypot(self.B, self.C)
        half = 0.5 * np.arctan2(self.C, self.B)       # in (-π/2, π/2]: the maximum, A + R
        # On [0, π/2) the critical point is that one (A + R) or the minimum π/2 later (A - R).
        self.phi = np.where(half >= 0, half, half + np.pi / 2)
        self.inside = (self.phi > 0) & (self.phi < arcs.omega) & ~flat
        at = np.abs(self.A + np.where(half >= 0, self.R, -self.R))
        ends = np.maximum(self.keys[:, arcs.first_key], self.keys[:, arcs.first_key + 1])
        self.top = np.where(self.inside, np.maximum(ends, at), ends)


class Arcs:
    """The slerp arcs of a track :func:`closed_form_applies` to (intervals of positive length).

    Per arc ``j``: start ``t0[j]``, end ``t1[j]`` (seconds, the key times themselves), start
    key ``a`` and unit ``c ⟂ a`` (float64 planes ``(4, M)``), arc ``omega[j]`` (radians,
    ``<= π/2``) and rotation speed ``speed[j] = 2Ω/(t1 - t0)`` (rad/s, the angular velocity's
    magnitude, constant along a slerp).
    """

    def __init__(self, track: Track):
        v = Q.normalize(np.asarray(track.values, dtype=np.float64))
        times = np.asarray(track.times, dtype=np.float64)
        self.keys, self.key_times = v, times
        self.key_planes = np.ascontiguousarray(v.T)
        dt = np.diff(times)
        self.jumps = np.flatnonzero(dt <= 0)           # repeated key times: the curve jumps there
        arc = np.flatnonzero(dt > 0)
        self.first_key = arc                           # arc j runs from key arc[j] to arc[j] + 1
        a, b = self.key_planes[:, arc], self.key_planes[:, arc + 1]
        d = np.einsum("ij,ij->j", a, b)
        b = b * np.where(d < 0, -1.0, 1.0)             # the short arc, as Q.slerp takes it
        d = np.abs(d)
        self.omega = 2.0 * np.arctan2(np.sqrt(np.einsum("ij,ij->j", a - b, a - b)),
                                      np.sqrt(np.einsum("ij,ij->j", a + b, a + b)))
        c = b - d * a
        n = np.sqrt(np.einsum("ij,ij->j", c, c))
        self.flat = self.omega < TINY_ARC
        c *= np.where(self.flat, 0.0, 1.0 / np.where(self.flat, 1.0, n))
        self.a, self.c = a, c
        self.t0, self.t1 = times[arc], times[arc + 1]
        self.speed = 2.0 * self.omega / (self.t1 - self.t0)
        self._form = None

    def __len__(self) -> int:
        return len(self.t0)

    def form(self, order: str) -> tuple:
        """``(A, B, C, R, phi, inside, top, keys)`` of ``order`` (see :class:`_Form`), all six
        orders worked at once on first use."""
        if self._form is None:
            self._form = _Form(self)
        f, n = self._form, E.ORDERS.index(order)
        return f.A[n], f.B[n], f.C[n], f.R[n], f.phi[n], f.inside[n], f.top[n], f.keys[n]

    def _time(self, phi: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Seconds at arc angles ``phi`` of arcs ``rows`` (``φ >= Ω`` is the end key's time exactly)."""
        om, t0, t1 = self.omega[rows], self.t0[rows], self.t1[rows]
        u = phi / np.where(om > 0, om, 1.0)
        return np.where(u >= 1.0, t1, t0 + np.clip(u, 0.0, 1.0) * (t1 - t0))

    def dense_miss(self, t: np.ndarray) -> float:
        """The most (radians) a margin sampled at the sorted times ``t`` (covering the keys'
        range) can lie above the curve's: every point is within half the largest step of a
        sample, and the middle angle moves no faster than the rotation (``|db/dt| <= |ω|``)."""
        if len(t) < 2 or not len(self):
            return 0.0
        return float(self.speed.max() * np.max(np.diff(t)) / 2)

    # --- the figures -------------------------------------------------------------------

    def margin(self, order: str) -> OrderMargin:
        """The minimum margin over the whole curve: at a key or at an arc's critical point.
        The points whose ``|m_ki|`` is within :data:`NEAR_MAX` of the largest get their margin
        computed as a sample's is (:func:`tweenkit.maths.euler.middle_angle` of the matrix)."""
        _, _, _, _, phi, inside, arc_top, key_top = self.form(order)
        top = max(float(key_top.max()), float(arc_top.max(initial=0.0)))
        keys = np.flatnonzero(key_top >= top - NEAR_MAX)
        rows = np.flatnonzero(inside & (arc_top >= top - NEAR_MAX))
        ph = phi[rows]
        q = self.a[:, rows] * np.cos(ph) + self.c[:, rows] * np.sin(ph)
        pts = np.concatenate([self.keys[keys], Q.normalize(q.T)])
        values = E.lock_distance(E.middle_angle(Q.to_matrix(pts), order))
        times = np.concatenate([self.key_times[keys], self._time(ph, rows)])
        low = values.min()
        return OrderMargin(float(low), float(times[values == low].min()), arc_top)

    def below(self, order: str, thr: float) -> list:
        """The intervals ``(t0, t1)`` (seconds) where the margin is below ``thr`` (radians):
        ``|m_ki| > cos thr`` between the roots of ``m_ki = ±cos thr`` on each arc, joined
        across arcs that touch. Only arcs whose largest ``|m_ki|`` passes ``cos thr`` are solved."""
        A, B, C, R, _, _, top, _ = self.form(order)
        k = np.cos(thr)
        rows = np.flatnonzero(top > k)
        if not len(rows):
            return []
        A, B, C, R = A[rows], B[rows], C[rows], R[rows]
        om, flat = self.omega[rows], self.flat[rows]
        psi = np.arctan2(C, B)
        cuts = [np.zeros_like(om), om]
        for level in (k, -k):
            with np.errstate(divide="ignore", invalid="ignore"):
                x = (level - A) / R
            d = np.arccos(np.clip(x, -1.0, 1.0))
            for r in ((psi + d) / 2, (psi - d) / 2):
                r = np.mod(r, np.pi)
                ok = (np.abs(x) <= 1.0) & (R > 0) & (r < om)
                cuts.append(np.where(ok, r, 0.0))
        cuts = np.sort(np.stack(cuts, axis=1), axis=1)              # (M, 6) arc angles
        lo, hi = cuts[:, :-1], cuts[:, 1:]
        mid = 0.5 * (lo + hi)
        val = A[:, None] + B[:, None] * np.cos(2 * mid) + C[:, None] * np.sin(2 * mid)
        piece = (np.abs(val) > k) & (hi > lo)
        # A flat arc is one piece, the whole interval, below or not.
        piece[flat] = False
        piece[flat, 0] = np.abs(A[flat]) > k
        r_, cols = np.nonzero(piece)
        if not len(r_):
            return []
        sel, flat = rows[r_], flat[r_]
        t_lo = np.where(flat, self.t0[sel], self._time(lo[r_, cols], sel))
        t_hi = np.where(flat, self.t1[sel], self._time(hi[r_, cols], sel))
        # Pieces are in time order (row-major, sorted within an arc); a piece starting at or
        # before the previous one's end continues its interval.
        reach = np.maximum.accumulate(t_hi)
        new = np.ones(len(t_lo), dtype=bool)
        new[1:] = t_lo[1:] > reach[:-1]
        starts = np.flatnonzero(new)
        ends = np.r_[starts[1:], len(t_lo)] - 1
        return [(float(a), float(b)) for a, b in zip(t_lo[starts], reach[ends])]

    def flip_samples(self, t: np.ndarray, arc_sin: np.ndarray, window: float, flip_rad: float) -> np.ndarray:
        """Dense samples ``i >= 1`` (of sorted ``t``) whose principal angles may jump by more than
        ``flip_rad`` from sample ``i - 1`` or from the sample one ``window`` (s) earlier.

        Along an arc every Euler angle's rate is at most ``|ω| / cos b`` (the Euler-rate matrix
        has rows of norm ``<= 1 / cos b``), ``cos b >= sqrt(1 - arc_sin²)`` on the arc; a sample compares
        with samples at most ``L = max(window, largest step of t)`` earlier, so it can jump
        only if an arc within ``L`` before it has ``speed / cos b · L`` near ``flip_rad``,
        or comes within :data:`FLIP_NEAR_LOCK` (``cos b``) of lock, or the curve jumps (a
        repeated key time) within ``L`` before it. Those samples, and only those, are kept.
        """
        if len(t) < 2:
            return np.zeros(0, dtype=np.int64)
        span = max(float(window), float(np.max(np.diff(t))))
        cos_b = np.sqrt(np.maximum(1.0 - arc_sin * arc_sin, 0.0))
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            bound = self.speed * span / cos_b
        risky = (cos_b < FLIP_NEAR_LOCK) | ~(bound < flip_rad * (1.0 - FLIP_SAFETY))
        lo = np.concatenate([self.t0[risky], self.key_times[self.jumps]])
        hi = np.concatenate([self.t1[risky], self.key_times[self.jumps]]) + span
        if not len(lo):
            return np.zeros(0, dtype=np.int64)
        # Samples with t_i in [lo, hi] of any risky arc: a running count of open ranges.
        count = np.zeros(len(t) + 1, dtype=np.int64)
        np.add.at(count, np.searchsorted(t, lo, side="left"), 1)
        np.add.at(count, np.searchsorted(t, hi, side="right"), -1)
        keep = np.cumsum(count[:-1]) > 0
        keep[0] = False
        return np.flatnonzero(keep)
