"""Gimbal-lock findings for rotation channels, and the Euler order to re-key in.

A rotation curve stored as quaternions has no gimbal lock, but the moment it
is exported as Euler angles (Blender, Maya, USD ``rotateXYZ``) it does: for
order ``ABC`` (A applied first, fixed axes, matrix ``R_C · R_B · R_A``) the
decomposition is singular where the middle angle ``b`` reaches ±90°, and
only ``a ± c`` is determined there. Near that point the first and last
angles swing fast, a naive exporter's curve flips by 180°, and interpolating
the angles takes detours. This module measures all of that, as data.

For every rotation channel and every requested order, on the dense sample
set of :func:`tweenkit.model.sampling.dense_times` (every key, every interval
midpoint and a 240 Hz grid over the channel's own key range):

* **margin** ``90° - |b|`` of the principal solution (``b`` in
  ``[-90°, 90°]``), its minimum and the (first) time it happens;
* **intervals** ``[t0, t1]`` (seconds) where the margin is below the
  threshold. Where a run of samples starts or ends inside the range, the
  crossing time is interpolated linearly in the margin between the
  neighbouring samples; at the ends of the range the interval is closed by
  the end sample. Every sample strictly inside an interval is below the
  threshold, every sample outside is not;
* **Euler flips**: where the *principal* Euler angles (what a naive
  per-frame exporter writes, :func:`euler.from_quat`) jump by more than 90°
  in any of the three angles, comparing differences wrapped to
  ``(-180°, 180°]`` (so a 360° wrap is not a flip, a 180° branch jump is).
  A sample jumps when it differs by that much from its dense neighbour *or*
  from the sample one exporter frame earlier (``flip_window``, default
  1/30 s). The second test matters: a path that passes *near* lock (not
  through it) swings the first and last angles by ~180° within a few
  milliseconds, spread over several 240 Hz samples, none of them 90° apart,
  while a 30 fps export shows the whole swing between two frames. Each run
  of jumping samples is one flip, reported at the time of its largest
  single dense step;
* **euler vs slerp**: the largest angle (degrees) between the curve that
  ``tweenkit resample --method euler`` would make from the same keys (Euler
  angles unwrapped along the keys and interpolated linearly, in this
  order) and the true source curve, both evaluated on the dense times.
  ``--method euler`` only reshapes LINEAR rotation samplers; STEP and
  CUBICSPLINE samplers are evaluated as glTF defines them whatever the
  method, so for them the figure is ``0.0`` by construction (and
  :attr:`GimbalFinding.euler_method_applies` is ``False``);
* **recommended order**: among all six orders, the one with the largest
  minimum margin, and that margin. Ties (within :data:`TIE_DEG`) go to the
  analysed order (no re-key needed), then to the first of
  :data:`tweenkit.maths.euler.ORDERS`;
* **flagged**: the minimum margin is strictly below the threshold.

On LINEAR rotation tracks with unit keys (:func:`gimbal_arcs.closed_form_applies`) the
margins, their minimum and time, the intervals and the recommendation are those of the
continuous slerp curve, in closed form (:mod:`tweenkit.measurement.gimbal_arcs`): a minimum
is never above the dense samples' and at most ``Arcs.dense_miss`` below; an interval ends
exactly where the margin crosses the threshold. The flips and euler vs slerp are the dense
ones there too.

Which order is analysed: the ``orders`` given, or by default the channel's
*authored* order when it has one (a USD ``xformOp:rotateZXY`` is authored in
ZXY; see :func:`authored_order`), else ``"XYZ"``.

Not checked: that the keys are unit quaternions (the evaluated samples are
normalized before decomposition, a zero-length one becomes the identity).
The library never prints: findings come back as :class:`GimbalFinding`.
Units: thresholds and results are degrees (they are report values, named
``*_deg``), times are seconds; the raw samples keep radians.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import partial
from typing import ClassVar

import numpy as np

from tweenkit.budget import animation_where, check, dense_count
from tweenkit.errors import BadValue, InputError
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.measurement import gimbal_arcs as A
from tweenkit.measurement import gimbal_screen as S
from tweenkit.model.arrays import sorted_unique
from tweenkit.model.curves import Track
from tweenkit.model.sampling import DENSE_RATE, dense_times
from tweenkit.model.scene import Channel, Scene
from tweenkit.model.track_grid import euler_keys, resample_track
from tweenkit.parallel.threads import in_threads
from tweenkit.values import Options, boolean, non_negative, positive, shown

#: Two minimum margins closer than this (degrees) are a tie for the recommendation.
TIE_DEG = 1e-6

#: A jump above this (degrees, in any of the three angles) is a flip.
FLIP_DEG = 90.0

#: Seconds: a flip is a jump within one frame of an exporter sampling at 30 fps.
FLIP_WINDOW = 1.0 / 30.0


def check_orders(orders, name: str = "`orders`") -> tuple | None:
    """``None``, or a tuple of distinct upper-case orders; ``"all"`` is the six. BadValue otherwise."""
    if orders is None:
        return None
    if isinstance(orders, str):
        orders = E.ORDERS if orders.strip().lower() == "all" else (orders,)
    if not isinstance(orders, (list, tuple)):
        raise BadValue(name, f"must be one of {', '.join(E.ORDERS)} or all, got {shown(orders)}")
    out = []
    for o in orders:
        try:
            o = E.check_order(o)
        except (TypeError, ValueError, AttributeError):
            raise BadValue(name, f"must be one of {', '.join(E.ORDERS)} or all, got {shown(o)}") from None
        if o not in out:
            out.append(o)
    if not out:
        raise BadValue(name, "needs at least one Euler order")
    return tuple(out)


@dataclass(frozen=True)
class GimbalOptions(Options):
    """Every knob of :func:`find_gimbal`; :data:`DEFAULTS` holds the defaults.

    ============  ===========  ======================================================
    knob          default      meaning
    ============  ===========  ======================================================
    orders        None         Euler orders to analyse (``"XYZ"`` = X first, fixed
                               axes), ``"all"`` for the six, or ``None``: each
                               channel's authored order when it has one, else XYZ
    margin_deg    10.0         flag channels whose margin to lock falls strictly
                               below this many **degrees** (0 to 90)
    rate          240.0        samples per second of the dense grid (Hz)
    flip_window   1/30         **seconds**, the exporter frame over which a jump of
                               more than 90° counts as an Euler flip
    keep_samples  False        attach the dense times, unwrapped angles and margins
                               to each finding (for plots)
    ============  ===========  ======================================================
    """

    orders: tuple | str | None = None
    margin_deg: float = 10.0
    rate: float = DENSE_RATE
    flip_window: float = FLIP_WINDOW
    keep_samples: bool = False

    #: How each field is validated (:func:`tweenkit.values.validated`).
    CHECKS: ClassVar[dict] = {
        "orders": check_orders,
        "margin_deg": partial(non_negative, at_most=90, unit="degrees"),
        "rate": positive,
        "flip_window": positive,
        "keep_samples": boolean,
    }



DEFAULTS = GimbalOptions()


@dataclass
class GimbalSamples:
    """The dense curve behind a finding: times (s, ``(T,)``), unwrapped angles
    (radians, ``(T, 3)`` in the order's sequence, :func:`euler.decompose`) and
    margins (radians, ``(T,)``)."""

    times: np.ndarray
    angles: np.ndarray
    margin: np.ndarray


@dataclass
class OrderResult:
    """The findings of one track in one order (format-neutral; see :func:`analyze_track`)."""

    order: str
    min_margin_deg: float
    worst_time: float
    flagged: bool
    intervals: list
    euler_flips: list
    euler_vs_slerp_deg: float
    euler_method_applies: bool
    recommended_order: str
    recommended_margin_deg: float
    margins_deg: dict
    samples: GimbalSamples | None = field(default=None, repr=False, compare=False)


@dataclass(kw_only=True)
class GimbalFinding(OrderResult):
    """One rotation channel in one Euler order: where it is, and :class:`OrderResult`'s figures.

    ``authored_order`` is the order the source stores the channel in (USD
    ``rotate*`` ops), or ``None`` (glTF stores quaternions). ``margins_deg``
    holds the minimum margin of every one of the six orders.
    ``intervals`` are ``(t0, t1)`` pairs and ``euler_flips`` times, seconds.
    """

    file: str
    animation: str
    animation_index: int
    node: str
    node_index: int
    where: str
    interpolation: str
    authored_order: str | None
    margin_deg: float

    def to_dict(self) -> dict:
        """The stable JSON entry of this finding (the keys ``tweenkit gimbal --format json`` writes)."""
        return {
            "animation": self.animation, "animation_index": self.animation_index,
            "node": self.node, "node_index": self.node_index, "order": self.order,
            "min_margin_deg": self.min_margin_deg, "worst_time": self.worst_time,
            "flagged": self.flagged, "intervals": [list(iv) for iv in self.intervals],
            "euler_flips": list(self.euler_flips), "euler_vs_slerp_deg": self.euler_vs_slerp_deg,
            "recommended_order": self.recommended_order,
            "recommended_margin_deg": self.recommended_margin_deg,
        }


def lock_bands(middle_deg, margin_deg: float) -> tuple[list[tuple[float, float]], float, float]:
    """The gimbal-lock zones a plot of unwrapped Euler angles shades, in degrees.

    ``middle_deg`` is one or more arrays of the middle angle. Returns the bands
    ``(c - margin, c + margin)`` for every lock ``c = 90° + k·180°`` over the range the
    middle angle spans (at least ±90°), and that range ``(lo, hi)``.
    """
    arrays = [np.asarray(m, dtype=np.float64) for m in middle_deg]
    lo = min(min(float(a.min()) for a in arrays), -90.0)
    hi = max(max(float(a.max()) for a in arrays), 90.0)
    ks = range(int(np.floor((lo - 90) / 180)), int(np.ceil((hi - 90) / 180)) + 1)
    return [(90.0 + 180.0 * k - margin_deg, 90.0 + 180.0 * k + margin_deg) for k in ks], lo, hi


def authored_order(channel: Channel, file=None) -> str | None:
    """The Euler order a channel was authored in, or ``None``.

    Read from ``channel.authored_order`` when the Channel type has that
    field, else from ``channel.source["authored_order"]`` (where a USD
    reader records the order of a ``rotate*`` op). glTF channels have none.
    An order that is not one of the six is an :class:`InputError`.
    """
    o = getattr(channel, "authored_order", None) or (channel.source or {}).get("authored_order")
    if not o:
        return None
    try:
        return E.check_order(o)
    except ValueError:
        raise InputError(file, channel.where,
                         f"authored Euler order {o!r} is not one of {', '.join(E.ORDERS)}") from None


def _intervals(t: np.ndarray, m: np.ndarray, thr: float) -> list:
    """Runs of ``m < thr`` as ``(t0, t1)``, crossings interpolated linearly (see module docstring)."""
    below = m < thr
    if not np.any(below):
        return []
    edges = np.diff(np.concatenate([[0], below.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1

    def crossing(i, j):  # between samples i (one side) and j (the other), vectorized
        mi, mj = m[i], m[j]
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(mj != mi, (thr - mi) / (mj - mi), 0.5)
        return t[i] + np.clip(f, 0.0, 1.0) * (t[j] - t[i])

    t0 = np.where(starts > 0, crossing(np.maximum(starts - 1, 0), starts), t[starts])
    last = len(t) - 1
    t1 = np.where(ends < last, crossing(np.minimum(ends + 1, last), ends), t[ends])
    return [(float(a), float(b)) for a, b in zip(t0, t1)]


def _change(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest wrapped difference of the three angles of ``(N, 3)`` rows, radians in ``[0, π]``."""
    d = a - b
    return np.abs((d + np.pi) % (2 * np.pi) - np.pi).max(axis=-1)


#: :func:`_window_start` counts back at most this many samples, then binary-searches.
WINDOW_SHIFTS = 64


def _window_start(t: np.ndarray, window: float) -> np.ndarray:
    """For each sample ``i >= 1`` of the sorted times ``t``: the first sample at or after
    ``t_i - window`` (seconds), at most ``i - 1``: the one an exporter frame earlier.

    That is ``i`` minus the count of the samples just before ``i`` within the window, so it
    is counted by shifted comparisons (one pass per sample in the window, ~10 at 240 Hz),
    the same integers as ``searchsorted(t, t[1:] - window, side="left")`` without its binary
    searches; a window holding more than :data:`WINDOW_SHIFTS` samples is searched.
    """
    n = len(t) - 1
    x = t[1:] - window
    back = np.zeros(n, dtype=np.int8)                 # at most WINDOW_SHIFTS
    inside = np.empty(n, dtype=bool)
    for d in range(1, min(n, WINDOW_SHIFTS) + 1):
        into = inside[d - 1:]
        np.greater_equal(t[:n - d + 1], x[d - 1:], out=into)   # sample i - d is within the window of i
        if not into.any():
            break
        back[d - 1:] += into.view(np.int8)
    else:
        if n > WINDOW_SHIFTS:
            return np.minimum(np.searchsorted(t, x, side="left"), np.arange(n))
    start = np.arange(1, n + 1) - back
    np.minimum(start, np.arange(n), out=start)
    return start


def _flip_times(t: np.ndarray, step: np.ndarray, jump: np.ndarray) -> list:
    """One flip per run of jumping samples (``jump[i-1]``: sample ``i``), at the time of the
    largest single dense step (``step[i-1]``: sample ``i-1 -> i``) of the run."""
    if not np.any(jump):
        return []
    edges = np.diff(np.concatenate([[0], jump.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [float(t[1 + s + int(np.argmax(step[s:e]))]) for s, e in zip(starts, ends)]


def _flips(t: np.ndarray, principal: np.ndarray, window: float) -> list:
    """Times where the principal angles jump by more than :data:`FLIP_DEG` (see :func:`analyze_track`)."""
    if len(t) < 2:
        return []
    step = _change(principal[1:], principal[:-1])                      # step[i-1]: sample i-1 -> i
    j = _window_start(t, window)
    jump = np.maximum(_change(principal[1:], principal[j]), step) > np.radians(FLIP_DEG)
    return _flip_times(t, step, jump)


def _recommend(margins_deg: dict, current: str) -> tuple[str, float]:
    best = max(margins_deg.values())
    tied = [o for o in E.ORDERS if margins_deg[o] >= best - TIE_DEG]
    pick = current if current in tied else tied[0]
    return pick, margins_deg[pick]


def _euler_vs_slerp(track: Track, t: np.ndarray, q_true: np.ndarray, order: str, keys=None) -> tuple[float, bool]:
    """The largest angle (degrees) between the ``--method euler`` curve at ``t`` and ``q_true``,
    and whether the method applies (``keys``: :func:`euler_keys`, when the caller has them)."""
    if not (track.rotation and track.interpolation == "LINEAR"):
        return 0.0, False

    out, _ = resample_track(track, t, "euler", order, keys)
    return float(np.degrees(Q.angle(out.values, q_true).max())), True


def analyze_track(track: Track, options: GimbalOptions = DEFAULTS) -> list[OrderResult]:
    """Gimbal findings of one rotation track in each of ``options.orders`` (``None``: XYZ, a bare
    track has no authored order), the pure core of :func:`find_gimbal`.

    See the module docstring for each figure. The figures are worked exactly on the samples
    that can decide them (:mod:`tweenkit.measurement.gimbal_screen` finds those), the same
    values as working every sample (:func:`analyze_dense`, which ``keep_samples`` uses).
    """
    opts = options.validated()
    orders, thr, rate, flip_window, keep_samples = (opts.orders or ("XYZ",), opts.margin_deg, opts.rate,
                                                    opts.flip_window, opts.keep_samples)
    t = dense_times([track.times], rate=rate)
    if A.closed_form_applies(track):
        results = _analyze_arcs(S.Curve(track, t), A.Arcs(track), orders, thr, flip_window)
        if keep_samples:
            q = Q.normalize(track.evaluate(t), return_mask=True)[0]
            for r in results:
                dec = E.decompose(q, r.order)
                r.samples = GimbalSamples(t, dec.angles, dec.margin)
        return results
    if not keep_samples:
        curve = S.Curve(track, t)
        if curve.q is not None:
            return _analyze_screened(curve, orders, thr, flip_window)
    return analyze_dense(track, t, orders, thr, flip_window, keep_samples)


def analyze_dense(track: Track, t: np.ndarray, orders: tuple, thr: float, flip_window: float,
                  keep_samples: bool = False) -> list[OrderResult]:
    """:func:`analyze_track` on every dense sample ``t`` (validated ``orders``, threshold
    ``thr`` degrees, ``flip_window`` seconds): the reference the screened path equals."""
    q, _ = Q.normalize(track.evaluate(t), return_mask=True)
    # One matrix stack for every order. The recommendation needs only each order's middle
    # angle, and the flips only the analysed orders' principal angles.
    m = Q.to_matrix(q)
    margins_deg = {o: float(np.degrees(np.min(E.lock_distance(E.middle_angle(m, o))))) for o in E.ORDERS}
    principal = {o: E.from_matrix(m, o) for o in orders}
    results = []
    for order in orders:
        # The margin is the principal solution's (decompose's, the same bits); the continuous
        # angles are only kept for the plots.
        dec = E.decompose(q, order) if keep_samples else None
        margin = dec.margin if dec is not None else np.pi / 2 - np.abs(principal[order][:, 1])
        m_deg = np.degrees(margin)
        dev, applies = _euler_vs_slerp(track, t, q, order)
        results.append(_order_result(order, t, m_deg, thr, _flips(t, principal[order], flip_window),
                                     (dev, applies), margins_deg,
                                     GimbalSamples(t, dec.angles, dec.margin) if dec is not None else None))
    return results


def _order_result(order: str, t: np.ndarray, m_deg: np.ndarray, thr: float, flips: list, euler: tuple,
                  margins_deg: dict, samples=None) -> OrderResult:
    """The :class:`OrderResult` of margins ``m_deg`` (degrees per sample of ``t``; ``inf`` where
    a sample cannot matter), ``flips`` and ``euler`` = (euler vs slerp degrees, applies)."""
    k = int(np.argmin(m_deg))
    return _result(order, float(m_deg[k]), float(t[k]), thr, _intervals(t, m_deg, thr), flips, euler,
                   margins_deg, samples)


def _result(order: str, min_deg: float, worst_time: float, thr: float, intervals: list, flips: list,
            euler: tuple, margins_deg: dict, samples=None) -> OrderResult:
    """The :class:`OrderResult` of one order's figures (degrees, seconds) and the six orders'
    minimum margins ``margins_deg`` (the recommendation)."""
    rec, rec_margin = _recommend(margins_deg, order)
    return OrderResult(
        order=order, min_margin_deg=min_deg, worst_time=worst_time, flagged=bool(min_deg < thr),
        intervals=intervals, euler_flips=flips, euler_vs_slerp_deg=euler[0], euler_method_applies=euler[1],
        recommended_order=rec, recommended_margin_deg=rec_margin, margins_deg=dict(margins_deg),
        samples=samples)


class _Exact:
    """The exact curve, rotation matrices and principal angles of a :class:`gimbal_screen.Curve`
    at the samples the screens keep, worked once for all of them (``idx``: sorted indices)."""

    def __init__(self, curve: S.Curve, idx: np.ndarray):
        self.idx = idx
        self.q = curve.exact(idx) if len(idx) else np.zeros((0, 4))
        self.m = Q.to_matrix(self.q)
        self._principal = {}

    def at(self, samples: np.ndarray) -> np.ndarray:
        """Rows of ``idx`` holding ``samples``."""
        return np.searchsorted(self.idx, samples)

    def principal(self, order: str) -> np.ndarray:
        if order not in self._principal:
            self._principal[order] = E.from_matrix(self.m, order)
        return self._principal[order]


def _screened_flips(t: np.ndarray, ex: _Exact, order: str, hits: np.ndarray, partners: np.ndarray) -> list:
    """:func:`_flips` from the exact principal angles at the screened samples ``hits`` (``i >= 1``),
    ``i - 1`` and ``partners`` (each hit's sample one exporter frame earlier): every other
    sample's jump test is false."""
    step, jump = np.zeros(max(len(t) - 1, 0)), np.zeros(max(len(t) - 1, 0), dtype=bool)
    if len(hits):
        p = ex.principal(order)
        cur = p[ex.at(hits)]
        step[hits - 1] = _change(cur, p[ex.at(hits - 1)])
        jump[hits - 1] = np.maximum(_change(cur, p[ex.at(partners)]), step[hits - 1]) > np.radians(FLIP_DEG)
    return _flip_times(t, step, jump)


def _analyze_screened(curve: S.Curve, orders: tuple, thr: float, flip_window: float) -> list[OrderResult]:
    """:func:`analyze_dense`'s results, the exact maths run only on the samples the screens keep."""
    t = curve.t
    last = len(t) - 1
    partner = _window_start(t, flip_window)
    at_min, below = {}, {}
    for o in E.ORDERS:
        at_min[o], below[o] = S.margin_samples(curve.entries, o, thr if o in orders else None)
    wanted = {}
    for o in orders:
        b = below[o]   # with their neighbours: the crossings interpolate to them
        margin = np.concatenate([at_min[o], b, np.maximum(b - 1, 0), np.minimum(b + 1, last)])
        hits = S.flip_samples(curve.entries, o, partner) if last > 0 else np.zeros(0, dtype=np.int64)
        wanted[o] = (margin, hits)
    parts = [*at_min.values()] + [x for m, h in wanted.values() for x in (m, h, h - 1, partner[h - 1])]
    ex = _Exact(curve, sorted_unique(np.concatenate(parts)))
    margins_deg = {o: float(np.degrees(np.min(E.lock_distance(E.middle_angle(ex.m[ex.at(at_min[o])], o)))))
                   for o in E.ORDERS}
    results = []
    for order in orders:
        margin, hits = wanted[order]
        m_deg = np.full(len(t), np.inf)
        margin = sorted_unique(margin)
        m_deg[margin] = np.degrees(np.pi / 2 - np.abs(ex.principal(order)[ex.at(margin), 1]))
        dev = _euler_figure(curve, order) if curve.linear else _euler_vs_slerp(curve.track, t, curve.full, order)
        results.append(_order_result(order, t, m_deg, thr, _screened_flips(t, ex, order, hits, partner[hits - 1]),
                                     dev, margins_deg))
    return results


def _euler_figure(curve: S.Curve, order: str) -> tuple[float, bool]:
    """The euler-vs-slerp figure of a LINEAR screened curve, exact on the samples its screen keeps."""
    keys = euler_keys(curve.track, order)
    at = S.euler_samples(curve, order, keys)
    return _euler_vs_slerp(curve.track, curve.t[at], curve.exact(at), order, keys)


def _analyze_arcs(curve: S.Curve, arcs: A.Arcs, orders: tuple, thr: float, flip_window: float) -> list[OrderResult]:
    """:func:`analyze_track` of a chain of slerp arcs (:mod:`tweenkit.measurement.gimbal_arcs`):
    the margins, their minimum and the lock intervals of the continuous curve in closed form,
    the flips exact on the dense samples of the arcs where one is possible, the euler figure
    as the screened path works it."""
    t = curve.t
    per_order = arcs.margins()
    margins_deg = {o: float(np.degrees(m.min_margin)) for o, m in per_order.items()}
    hits = {o: arcs.flip_samples(t, per_order[o].cos_b, flip_window, np.radians(FLIP_DEG)) for o in orders}
    partners = {o: np.minimum(np.searchsorted(t, t[h] - flip_window, side="left"), h - 1) for o, h in hits.items()}
    parts = [x for o, h in hits.items() for x in (h, h - 1, partners[o])]
    ex = _Exact(curve, sorted_unique(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64))
    results = []
    for order in orders:
        m = per_order[order]
        flips = _screened_flips(t, ex, order, hits[order], partners[order])
        results.append(_result(order, margins_deg[order], m.worst_time, thr, arcs.below(order, np.radians(thr)),
                               flips, _euler_figure(curve, order), margins_deg))
    return results


def check_budget(file, where: str, track: Track, orders: int, rate: float = DENSE_RATE) -> None:
    """Refuse, before sampling, a track whose analysis would hold more than the budget's samples:
    its dense times x (the six decompositions for the recommendation + the ``orders`` analysed).
    Held work (:mod:`tweenkit.budget`): every sample is kept until the track is done."""

    n_t = dense_count([track.times], rate=rate)
    check(file, where, n_t * (len(E.ORDERS) + orders),
          f"gimbal analysis: up to {n_t:,} dense samples ({rate:g} Hz over {track.end - track.start:g} s) "
          f"x {len(E.ORDERS) + orders} Euler decompositions", "shorten the channel's time range", held=True)


def _check_scene_budget(scene: Scene, opts: GimbalOptions) -> None:
    """Every rotation channel's :func:`check_budget`, before any is analysed; with
    ``keep_samples`` also the samples the findings keep until the plots are drawn."""

    per_order = len(opts.orders) if opts.orders else 1
    kept, where = 0, None
    for anim in scene.animations:
        for ch in anim.channels:
            if ch.path == "rotation":
                check_budget(scene.path, ch.where, ch.track, per_order, opts.rate)
                kept += dense_count([ch.track.times], rate=opts.rate) * per_order
                where = where or animation_where(anim)
    if opts.keep_samples:
        check(scene.path, where, kept, "gimbal plots: the dense samples kept for every rotation channel",
              "plot fewer files or channels", held=True)


def find_gimbal(scene: Scene, options: GimbalOptions = DEFAULTS) -> list[GimbalFinding]:
    """Gimbal findings for every rotation channel of every animation of ``scene``.

    One :class:`GimbalFinding` per channel and order, in animation, channel,
    order sequence (see :class:`GimbalOptions` for the knobs). Raises BadValue
    for bad options.
    """
    opts = options.validated()
    _check_scene_budget(scene, opts)
    jobs = [(anim, ch, authored_order(ch, scene.path)) for anim in scene.animations for ch in anim.channels
            if ch.path == "rotation"]

    def one(job):
        anim, ch, authored = job
        return analyze_track(ch.track, replace(opts, orders=opts.orders or (authored or "XYZ",)))

    # Channels are independent: on threads when there are many keys (and their midpoints), in order.
    work = 2 * sum(ch.track.keys for _, ch, _ in jobs)
    findings = []
    for (anim, ch, authored), results in zip(jobs, in_threads(one, jobs, work=work)):
        for r in results:
            findings.append(GimbalFinding(
                **vars(r), file=str(scene.path), animation=anim.label, animation_index=anim.index,
                node=scene.node_name(ch.node), node_index=ch.node, where=ch.where,
                interpolation=ch.track.interpolation, authored_order=authored,
                margin_deg=opts.margin_deg))
    return findings

