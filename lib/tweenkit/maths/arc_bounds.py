"""Certified largest angle between two rotation curves that are arcs piece by piece.

Between neighbouring breakpoints (the union of both curves' key times), a LINEAR rotation
curve is one slerp: a rotation turning at constant angular speed along one axis. A STEP
curve, a one-key curve and a rest pose are arcs of speed zero. On such an interval the
angle ``θ(t) = angle(a(t), b(t))`` (the rotation angle of ``a⁻¹ b``, radians, in
``[0, π]``) is in general neither monotone nor convex, but it is Lipschitz: the rotation
angle is a metric on SO(3) (bi-invariant), so by the triangle inequality

    |θ(t) - θ(s)| <= angle(a(t), a(s)) + angle(b(t), b(s)) <= (ω_a + ω_b) |t - s|.

With ``L = ω_a + ω_b`` and the angles ``θ0``, ``θ1`` known at the ends of a piece of
length ``h``, both cones ``θ0 + L x`` and ``θ1 + L (h - x)`` bound θ on it, and their
crossing bounds the whole piece:

    max θ <= (θ0 + θ1 + L h) / 2      (and <= π).

That bound never closes where the two curves turn alike (a curve against its own
resample: θ stays near 0 while both move fast), so a second one is taken with it. The
relative rotation ``r = a⁻¹ b`` has the body angular velocity ``ω_b - R(r)ᵀ ω_a`` (body
rates of the two slerps, constant vectors), and ``|I - R(r)| <= θ``, so
``|dθ/dt| <= D + m θ`` with ``D = |ω_b - ω_a|`` and ``m = min(|ω_a|, |ω_b|)``. With ``M``
the maximum on the piece, θ is ``(D + m M)``-Lipschitz there, and the crossing of the
cones gives ``M <= (θ0 + θ1 + D h) / (2 - m h)`` when ``m h < 2``.

:func:`max_angle` runs a branch and bound on that: it evaluates every interval's ends,
keeps per group (a channel) the largest angle seen, and halves only the pieces whose bound
is above that by more than ``tol``; all pieces of all groups are one array, the loop is
over refinement rounds only (each halves the pieces' length, so ``L h / 2`` falls below
``tol`` after ``log2(π / tol)`` rounds at most). What comes back is an angle that the
curves reach (at the time returned), within ``tol`` of their supremum:
``sup θ - tol <= result <= sup θ``.

Work is in the parameter of each piece (``τ`` in ``[0, 1]``), so an arc's speed is its
turn over the piece. A curve is given per interval by the key pair of its segment and the
segment parameters ``s0, s1`` at the interval's ends; the curve there is
``slerp(p, q, s0 + τ (s1 - s0))``, the glTF formula (:func:`tweenkit.maths.quat.slerp`,
short arc). An interval's end values are the one-sided limits of its own segment, so a
jump at a repeated key time (a zero-length interval, or a STEP key) is bounded on both
sides: the angle reported there may be a limit that the curve approaches but, by glTF's
bracketing, does not return at that very time.

Not arcs, and not handled here: CUBICSPLINE curves and non-slerp in-betweens (lerp, nlerp,
Euler); callers keep their dense samples for those. Keys must be unit quaternions (the
readers normalize them): the speed bound is that of a unit slerp.
"""
from __future__ import annotations

import numpy as np

from tweenkit.maths import quat as Q

#: Default tolerance (radians) of :func:`max_angle`: 1e-4 degrees.
TOLERANCE = np.radians(1e-4)
#: Refinement rounds at most; each halves a piece, 60 take any piece below 1e-18 of its length.
MAX_ROUNDS = 60
#: Pieces one refinement round may hold at most (with 8 per interval; see :func:`max_angle`).
PIECE_BUDGET = 1 << 20
#: Relative and absolute slack on the speed bound, for the rounding of the angles themselves.
SPEED_SLACK = 1e-12


def arc_speed(p: np.ndarray, q: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """The turn (radians) of ``slerp(p, q, s)`` while ``s`` goes from ``s0`` to ``s1``:
    the segment's whole turn ``angle(p, q)`` (short arc) times ``|s1 - s0|``."""
    return Q.angle(p, q) * np.abs(np.asarray(s1, dtype=np.float64) - s0)


def body_rate(p: np.ndarray, q: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """The constant body angular velocity ``(N, 3)`` (radians per unit of ``τ``) of
    ``slerp(p, q, s0 + τ (s1 - s0))``: ``(s1 - s0) · rotvec(p⁻¹ q)`` on the short arc."""
    r = Q.mul(Q.conj(p), q)
    r = np.where(r[:, 3:4] < 0, -r, r)
    return Q.as_rotvec(r) * (np.asarray(s1, dtype=np.float64) - s0)[:, None]


def _at(p, q, s0, s1, tau):
    return Q.slerp(p, q, s0 + tau * (s1 - s0))


def _bound(th0, th1, width, speed, diff, slow):
    """The larger angle a piece can reach (module docstring): the better of the two bounds."""
    lip = 0.5 * (th0 + th1 + speed * width)
    mw = slow * width
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(mw < 2.0, (th0 + th1 + diff * width) / (2.0 - mw), np.inf)
    return np.minimum(np.minimum(lip, rel), np.pi)


def max_angle(a, b, groups: np.ndarray, n_groups: int, tol: float = TOLERANCE, budget: int | None = None):
    """Per group, the largest angle between two arc curves over its intervals.

    ``a`` and ``b`` are tuples ``(p, q, s0, s1)`` over N intervals: key pairs ``(N, 4)``
    and segment parameters ``(N,)`` at the interval ends (see the module docstring);
    ``groups`` ``(N,)`` says which of ``n_groups`` groups each interval belongs to.

    Returns ``(angle, interval, tau, gap)``, each ``(n_groups,)``: the angle (radians; -inf
    for a group without intervals), the interval where it is reached, the parameter in it,
    and how far the supremum can be above the angle (``<= tol``, unless refining would have
    held more than ``budget`` pieces, default :data:`PIECE_BUDGET` or 8 per interval).
    """
    groups = np.asarray(groups, dtype=np.int64)
    n = len(groups)
    best = np.full(n_groups, -np.inf)
    where = np.full(n_groups, -1, dtype=np.int64)
    tau_best = np.zeros(n_groups)
    gap = np.full(n_groups, float(tol))
    if n == 0:
        return best, where, tau_best, gap
    budget = max(PIECE_BUDGET, 8 * n) if budget is None else budget
    speed = arc_speed(*a) + arc_speed(*b)
    speed = speed * (1.0 + SPEED_SLACK) + SPEED_SLACK
    # The relative-rate bound's rates, worked only for the intervals the first bound leaves open.
    diff, slow = np.zeros(n), np.full(n, np.inf)
    rated = False
    idx = np.arange(n, dtype=np.int64)
    zeros, ones = np.zeros(n), np.ones(n)
    th0 = Q.angle(_at(*a, zeros), _at(*b, zeros))
    th1 = Q.angle(_at(*a, ones), _at(*b, ones))

    def take(theta, ivl, tau):
        """Raise ``best`` per group with the new samples (of equal maxima, the first piece)."""
        g = groups[ivl]
        top_g = np.full(n_groups, -np.inf)
        np.maximum.at(top_g, g, theta)
        hit = np.flatnonzero(theta == top_g[g])      # a few per group: the sort is on them only
        gg, first = np.unique(g[hit], return_index=True)
        top = hit[first]
        better = theta[top] > best[gg]
        gg, top = gg[better], top[better]
        best[gg] = theta[top]
        where[gg] = ivl[top]
        tau_best[gg] = tau[top]

    take(th0, idx, zeros)
    take(th1, idx, ones)
    lo, width = zeros, ones
    for _ in range(MAX_ROUNDS):
        bound = _bound(th0, th1, width, speed[idx], diff[idx], slow[idx])
        live = bound > best[groups[idx]] + tol
        if live.any() and not rated:
            rated = True
            open_ = idx[live]
            wa = body_rate(*(x[open_] for x in a))
            wb = body_rate(*(x[open_] for x in b))
            diff[open_] = np.linalg.norm(wb - wa, axis=1) * (1.0 + SPEED_SLACK) + SPEED_SLACK
            slow[open_] = np.minimum(np.linalg.norm(wa, axis=1), np.linalg.norm(wb, axis=1)) * (1.0 + SPEED_SLACK) + SPEED_SLACK
            bound = _bound(th0, th1, width, speed[idx], diff[idx], slow[idx])
            live = bound > best[groups[idx]] + tol
        if not live.any():
            break
        if 2 * np.count_nonzero(live) > budget:
            # A plateau (θ constant while both turn) halves into ever more pieces: stop, and
            # say how far the supremum may still be above what was reached.
            np.maximum.at(gap, groups[idx[live]], bound[live] - best[groups[idx[live]]])
            break
        idx, lo, width, th0, th1 = idx[live], lo[live], width[live], th0[live], th1[live]
        half = 0.5 * width
        mid = lo + half
        a_i = tuple(x[idx] for x in a)
        b_i = tuple(x[idx] for x in b)
        th_m = Q.angle(_at(*a_i, mid), _at(*b_i, mid))
        take(th_m, idx, mid)
        # Both halves of every live piece: [lo, mid] then [mid, lo + width].
        idx = np.concatenate([idx, idx])
        lo = np.concatenate([lo, mid])
        width = np.concatenate([half, half])
        th0, th1 = np.concatenate([th0, th_m]), np.concatenate([th_m, th1])
    return best, where, tau_best, gap
