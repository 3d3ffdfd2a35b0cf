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

The form has eigenvalues ±1 on two planes ``P+``, ``P-`` of R⁴ (:func:`_plane_index`), so
``sin²(margin/2) = min(|P+ q|², |P- q|²)``, and each squared projection is a quadratic form
too, ``A + B cos 2φ + C sin 2φ`` along the arc, a sum of squares that stays precise near
lock (where ``1 - |sin b|`` is below float64's resolution). Its only minimum on the arc's
``[0, π/2]`` is at ``φ* = (½ atan2(C, B) + π/2) mod π``, inside the arc when the slope goes
from negative to positive along it, so the minimum margin of the
continuous curve is at a key or at some arc's ``φ*`` on either plane: found exactly, the
margin at that point computed by the same functions as a sample's
(:func:`tweenkit.maths.euler.middle_angle` of the rotation matrix). The margin is below
``thr`` exactly where a projection is below ``σ = sin²(thr/2)``; ``A + B cos 2φ + C sin 2φ = σ``
has at most two roots on the arc per plane, and the lock intervals' ends are those roots.

Euler flips are defined on the dense samples (:mod:`tweenkit.measurement.gimbal`) and stay
so; the closed form only says where one is possible: every Euler angle moves no faster than
``|ω| / cos b``, so an arc whose speed over one exporter frame, divided by its smallest
``cos b``, stays below 90° holds no flip (:meth:`Arcs.flip_samples`).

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


def _plane_index() -> tuple[np.ndarray, np.ndarray]:
    """Which rows of :func:`_projections` span each side and order's eigenplane: ``(2, 6)``
    index arrays for the first basis vector and for the second.

    ``F(q) = m_ki = 2(q_r q_c + sign · q_w q_s)`` has eigenvalues ±1, each on a plane of R⁴:
    ``P+`` spanned by ``(e_r + e_c)/√2, (e_w + sign e_s)/√2`` and ``P-`` by the differences.
    So ``F(q) = |P+ q|² - |P- q|² = 1 - 2|P- q|² = 2|P+ q|² - 1`` and ``|P∓ q|² = (1 ∓ F)/2``:
    the squared projection on one plane is ``sin²(margin/2)`` near one lock (``F = ±1``), on
    the other near the other. A squared projection is a sum of squares, precise where
    ``1 - |sin b|`` is below float64's resolution (near lock), and along an arc it is
    ``A + B cos 2φ + C sin 2φ`` too: both sides are worked, each precise near its own lock.
    """
    first, second = np.zeros((2, len(E.ORDERS)), dtype=np.intp), np.zeros((2, len(E.ORDERS)), dtype=np.intp)
    for n, o in enumerate(E.ORDERS):
        _, _, s, sign = _lock_entry_form(o)       # the pair (r, c) is the two axes other than s
        for side, pm in enumerate((-1.0, 1.0)):
            first[side, n] = s + (3 if pm < 0 else 0)                 # q_r ± q_c
            second[side, n] = s + (3 if pm * sign < 0 else 0)         # q_w ± q_s
    return first, second


_FIRST, _SECOND = _plane_index()


def _projections(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``√2×`` the projections of planes ``q`` ``(4, M)`` on the basis vectors of
    :func:`_plane_index`: ``(q_r + q_c, q_r - q_c)`` per pair ``(r, c)`` (indexed by the axis
    ``s`` left out, sums first) and ``(q_w + q_s, q_w - q_s)``, each ``(6, M)``."""
    x, y, z, w = q
    pairs = np.stack([y + z, x + z, x + y, y - z, x - z, x - y])
    ws = np.stack([w + x, w + y, w + z, w - x, w - y, w - z])
    return pairs, ws


def _squared(p: tuple, u: tuple | None = None) -> np.ndarray:
    """``(2, 6, M)``: per side and order, the dot product of the plane projections ``p`` and
    ``u`` (of :func:`_projections`; ``u = p``: the squared projection)."""
    u = p if u is None else u
    return 0.5 * (p[0][_FIRST] * u[0][_FIRST] + p[1][_SECOND] * u[1][_SECOND])


#: Candidates for a minimum are those whose ``sin²(margin/2)`` is within this of the
#: smallest (the forms' rounding is ~1e-16); their margins are then computed exactly.
NEAR_MIN = 1e-12


class _Form:
    """``|P q(φ)|² = A + B cos 2φ + C sin 2φ`` per side, order and arc of ``rows`` (indices into
    the arcs; :func:`_plane_index`), ``(2, 6, len(rows))``; whether each side's minimum lies
    strictly inside the arc (``inside``) and its value ``at``; the smallest
    ``sin²(margin/2)`` per arc (``low``, ``(6, len(rows))``). Elementwise per arc, so a subset
    gives the same bits as the whole."""

    def __init__(self, arcs: "Arcs", rows: np.ndarray):
        pa, pc = _projections(arcs.a[:, rows]), _projections(arcs.c[:, rows])
        flat = arcs.flat[rows]
        aa, bb, ab = _squared(pa), _squared(pc), _squared(pa, pc)
        self.A = np.where(flat, aa, 0.5 * (aa + bb))
        self.B = np.where(flat, 0.0, 0.5 * (aa - bb))
        self.C = np.where(flat, 0.0, ab)
        self.R = np.sqrt(self.B * self.B + self.C * self.C)
        # The minimum A - R lies strictly inside the arc exactly when the slope
        # 2(C cos 2φ - B sin 2φ) goes from negative at φ = 0 to positive at Ω (2Ω <= π: one
        # period of the slope holds at most that one upward zero). Where, only where needed.
        self.inside = (self.C < 0) & (self.C * arcs.cos2[rows] - self.B * arcs.sin2[rows] > 0) & ~flat
        self.at = self.A - self.R
        k = arcs.first_key[rows]
        ends = np.minimum(arcs.key_low[:, k], arcs.key_low[:, k + 1])
        self.low = np.minimum(ends, np.where(self.inside, self.at, 1.0).min(axis=0))


@dataclass
class OrderMargin:
    """The closed-form margin of one order: the minimum (radians) and the first time it is
    reached (s), and per arc the smallest ``cos b`` (``(M,)``, for the flip bound)."""

    min_margin: float
    worst_time: float
    cos_b: np.ndarray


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
        self.cos2, self.sin2 = np.cos(2 * self.omega), np.sin(2 * self.omega)
        # sin²(margin/2) at the keys (the projections themselves), and per arc a lower bound:
        # |P q| is 1-Lipschitz along the arc and every point is within Ω/2 of an end, so the
        # exact form is worked only on the arcs this bound cannot rule out.
        ks = _squared(_projections(self.key_planes))                       # (2, 6, K)
        self.key_low = ks.min(axis=0)
        ends = np.sqrt(np.minimum(ks[:, :, arc], ks[:, :, arc + 1]))
        self.bound = (np.maximum(ends - 0.5 * self.omega, 0.0) ** 2).min(axis=0)   # (6, M)

    def __len__(self) -> int:
        return len(self.t0)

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

    def margins(self) -> dict:
        """:class:`OrderMargin` per order of :data:`tweenkit.maths.euler.ORDERS`: the minimum margin
        over the whole curve, at a key or at an arc's critical point. The points whose
        ``sin²(margin/2)`` is within :data:`NEAR_MIN` of their order's smallest get their
        margin computed as a sample's is (:func:`tweenkit.maths.euler.middle_angle`), all
        orders' points in one matrix stack. Arcs whose lower bound lies above every order's
        smallest key value are not worked."""
        kl = self.key_low
        rows = np.flatnonzero((self.bound <= kl.min(axis=1)[:, None] + NEAR_MIN).any(axis=0))
        f = _Form(self, rows)
        low = np.minimum(kl.min(axis=1), f.low.min(axis=1, initial=1.0))[:, None]         # (6, 1)
        k_order, keys = np.nonzero(kl <= low + NEAR_MIN)
        side, i_order, r = np.nonzero(f.inside & (f.at <= low + NEAR_MIN))
        arcs = rows[r]
        # The minimum A - R is at 2φ = atan2(C, B) + π, taken mod π (the arc is within [0, π/2]).
        ph = np.mod(0.5 * np.arctan2(f.C[side, i_order, r], f.B[side, i_order, r]) + np.pi / 2, np.pi)
        q = self.a[:, arcs] * np.cos(ph) + self.c[:, arcs] * np.sin(ph)
        m = Q.to_matrix(np.concatenate([self.keys[keys], Q.normalize(q.T)]))
        of = np.concatenate([k_order, i_order])
        times = np.concatenate([self.key_times[keys], self._time(ph, arcs)])
        # cos b = 2 sqrt(s (1 - s)), increasing in s = sin²(margin/2) <= 1/2: the flip bound's
        # factor, from the exact low where worked, else the lower bound.
        s = self.bound.copy()
        s[:, rows] = f.low
        np.clip(s, 0.0, 0.5, out=s)
        cos_b = 2.0 * np.sqrt(s * (1.0 - s))
        out = {}
        for n, order in enumerate(E.ORDERS):
            mine = of == n
            values = E.lock_distance(E.middle_angle(m[mine], order))
            least = values.min()
            out[order] = OrderMargin(float(least), float(times[mine][values == least].min()), cos_b[n])
        return out

    def below(self, order: str, thr: float) -> list:
        """The intervals ``(t0, t1)`` (seconds) where the margin is below ``thr`` (radians):
        ``sin²(margin/2) < sin²(thr/2)``, between the roots of ``|P± q|² = σ = sin²(thr/2)``
        on each arc, joined across arcs that touch. Only arcs that get below are solved."""
        n = E.ORDERS.index(order)
        sigma = np.sin(thr / 2) ** 2
        rows = np.flatnonzero(self.bound[n] < sigma)
        f = _Form(self, rows)
        sel = np.flatnonzero(f.low[n] < sigma)
        rows, arc_low = rows[sel], f.low[n, sel]
        if not len(rows):
            return []
        A, B, C, R = f.A[:, n, sel], f.B[:, n, sel], f.C[:, n, sel], f.R[:, n, sel]
        om, flat = self.omega[rows], self.flat[rows]
        psi = np.arctan2(C, B)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (sigma - A) / R
        d = np.arccos(np.clip(x, -1.0, 1.0))
        cuts = [np.zeros_like(om), om]
        for side in (0, 1):        # each side's own roots of |P q|² = σ
            for r in ((psi[side] + d[side]) / 2, (psi[side] - d[side]) / 2):
                r = np.mod(r, np.pi)
                ok = (np.abs(x[side]) <= 1.0) & (R[side] > 0) & (r < om)
                cuts.append(np.where(ok, r, 0.0))
        cuts = np.sort(np.stack(cuts, axis=1), axis=1)              # (M, 6) arc angles
        lo, hi = cuts[:, :-1], cuts[:, 1:]
        mid = 0.5 * (lo + hi)
        c2, s2 = np.cos(2 * mid), np.sin(2 * mid)
        val = np.minimum(*(A[n, :, None] + B[n, :, None] * c2 + C[n, :, None] * s2 for n in (0, 1)))
        piece = (val < sigma) & (hi > lo)
        # A flat arc is one piece, the whole interval, below or not.
        piece[flat] = False
        piece[flat, 0] = arc_low[flat] < sigma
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

    def flip_samples(self, t: np.ndarray, cos_b: np.ndarray, window: float, flip_rad: float) -> np.ndarray:
        """Dense samples ``i >= 1`` (of sorted ``t``) whose principal angles may jump by more than
        ``flip_rad`` from sample ``i - 1`` or from the sample one ``window`` (s) earlier.

        Along an arc every Euler angle's rate is at most ``|ω| / cos b`` (the Euler-rate matrix
        has rows of norm ``<= 1 / cos b``; ``cos_b``: its smallest per arc); a sample compares
        with samples at most ``L = max(window, largest step of t)`` earlier, so it can jump
        only if an arc within ``L`` before it has ``speed / cos b · L`` near ``flip_rad``,
        or comes within :data:`FLIP_NEAR_LOCK` (``cos b``) of lock, or the curve jumps (a
        repeated key time) within ``L`` before it. Those samples, and only those, are kept.
        """
        if len(t) < 2:
            return np.zeros(0, dtype=np.int64)
        span = max(float(window), float(np.max(np.diff(t))))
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
