"""One channel of a key reduction (:mod:`tweenkit.operations.reduce`): the error of each path
against its reference curve, the chord a pair of kept keys draws between them, and the greedy
search (:class:`ChannelSearch`) for the fewest keys whose curve stays within the bound, both as
held in memory and as it reads back from a file (float32). Angles in degrees here: the unit
the bounds and errors are reported in.
"""
from __future__ import annotations

import numpy as np

from tweenkit.maths import quat as Q
from tweenkit.model.arcs import is_arc, largest_angles
from tweenkit.model.curves import Track
from tweenkit.model.kernels import evaluate_tracks
from tweenkit.model.sampling import dense_times

#: Denominator floor (scene units) of the relative scale error, so zero scale stays finite.
SCALE_FLOOR = 1e-6
#: The greedy search aims this much (relative) below the bound, so the verification
#: rarely has to add a key for a sample that falls between the search's samples.
GREEDY_MARGIN = 1e-3
#: Segments with fewer dense samples inside also check their midpoint during the search.
MIDPOINT_BELOW = 32
#: Midpoints of segments spanning up to this many candidate intervals have their reference
#: evaluated for every segment at once, on first use (a greedy search tests each candidate
#: with its next few: one evaluation per test cost ~1 ms on a USD op stack, 17 minutes for
#: a million keys); longer segments evaluate their midpoint alone.
MIDPOINT_SPANS = 4


# --------------------------------------------------------------------------- maths per path

#: A kept rotation segment turns by less than ~179.9° (|q_a · q_b| = cos of half the turn): at
#: 180° the short arc flips with the sign of a rounded dot product, so the written file could
#: turn the other way round (a 0°, 180°, 360° spin read back as a back-and-forth).
MIN_CHORD_COS = 1e-3


def _storable(values: np.ndarray, rotation: bool) -> np.ndarray:
    """Values as a glTF file holds them after a write and a read: float32, and
    unit rotations (the reader normalizes)."""
    v = np.asarray(values, dtype=np.float32).astype(np.float64)
    return Q.normalize(v, return_mask=True)[0] if rotation else v


def _errors(path: str, ref: np.ndarray, val: np.ndarray) -> np.ndarray:
    """Per-sample error in the path's unit (see :class:`ChannelReduction`)."""
    if path == "rotation":
        return np.degrees(Q.angle(ref, val))
    d = ref - val
    if path == "translation":
        return np.sqrt(np.sum(d * d, axis=-1))
    if path == "scale":
        return (np.abs(d) / np.maximum(np.abs(ref), SCALE_FLOOR)).max(axis=-1)
    return np.abs(d).max(axis=-1)


def _chord(path: str, step: bool, a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The reduced curve between candidate values ``a`` and ``b`` at local parameters ``s``
    (same formulas as :func:`tweenkit.model.curves.evaluate`)."""
    if step:
        return np.broadcast_to(a, (len(s), a.shape[-1]))
    if path == "rotation":
        return Q.slerp(a, b, s)
    return a + s[:, None] * (b - a)


#: Conjugated basis quaternions: ``mul(_CONJ_BASIS, a)`` is the matrix of ``r -> conj(r) a``.
_CONJ_BASIS = np.diag([-1.0, -1.0, -1.0, 1.0])


def _conj_matrices(q: np.ndarray) -> np.ndarray:
    """``(N, 4, 4)`` matrices ``M_k`` with ``r @ M_k = conj(r) · q_k`` for row quaternions ``r``."""
    return Q.mul(_CONJ_BASIS[None, :, :], q[:, None, :])


def _slerp_within(a: np.ndarray, b: np.ndarray, ma: np.ndarray, mb: np.ndarray, s: np.ndarray,
                  ref: np.ndarray, tan2: float) -> bool:
    """``angle(ref, slerp(a, b, s)) <= θ`` at every sample, with ``tan2 = tan²(θ/2)``.

    ``conj(r) · slerp(a, b, s)`` is bilinear: ``c_a(s) conj(r) a + c_b(s) conj(r) b``,
    and ``r -> conj(r) a`` is the matrix ``ma`` (:func:`_conj_matrices`), so two
    small matrix products give the relative rotation ``(v, w)`` at every
    sample. Its angle ``2 atan2(|v|, |w|)`` (as :func:`tweenkit.maths.quat.angle`) is
    within θ iff ``|v|² <= tan²(θ/2) w²`` for θ < 180°. The chord is the short
    arc, as :func:`tweenkit.maths.quat.slerp` takes it.
    """
    if a @ b < 0:
        b, mb = -b, -mb
    d, p = a - b, a + b
    omega = 2.0 * np.arctan2(np.sqrt(d @ d), np.sqrt(p @ p))
    if omega < 1e-9:
        ca, cb = 1.0 - s, s
    else:
        so = np.sin(omega)
        ca, cb = np.sin((1.0 - s) * omega) / so, np.sin(s * omega) / so
    x = ca[:, None] * (ref @ ma) + cb[:, None] * (ref @ mb)
    w = x[:, 3]
    return bool(np.all(np.einsum("ij,ij->i", x[:, :3], x[:, :3]) <= tan2 * (w * w)))


def greedy_steps(n: int):
    """The greedy search over candidates ``0 .. n - 1`` as a generator: it yields the segment
    tests ``(i, j)`` it needs and is sent each answer (True: the chord from ``i`` to ``j``
    passes); it returns the kept indices ``0 = k_0 < k_1 < ... = n - 1`` (neighbours ``i,
    i + 1`` are taken when nothing longer passes).

    From each kept index the furthest passing index is found by exponential
    search (seeded with the previous segment's length) then bisection. Only
    the chosen segments need to pass; the test need not be monotone. A generator, so
    :mod:`tweenkit.operations.reduce_lockstep` can run many channels' searches at once and
    answer their tests in one vectorized pass; :func:`_greedy` answers them one by one.
    """
    kept = [0]
    i, guess = 0, 1
    last = n - 1
    while i < last:
        lo, hi = i + 1, None  # lo: accepted (or the neighbour), hi: first known failure
        step = max(guess, 2)
        while lo < last:
            j = min(i + step, last)
            if (yield i, j):
                lo = j
                step *= 2
            else:
                hi = j
                break
        if hi is not None:
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if (yield i, mid):
                    lo = mid
                else:
                    hi = mid
        kept.append(lo)
        guess = lo - i
        i = lo
    return kept


def drive(steps, ok) -> list[int]:
    """Run a :func:`greedy_steps` generator to its end, answering each test with ``ok(i, j)``."""
    try:
        i, j = next(steps)
        while True:
            i, j = steps.send(ok(i, j))
    except StopIteration as stop:
        return stop.value


def _member(sorted_values: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Which of ``x`` occur in the sorted array ``sorted_values``."""
    k = np.minimum(np.searchsorted(sorted_values, x), max(len(sorted_values) - 1, 0))
    return sorted_values[k] == x if len(sorted_values) else np.zeros(len(x), dtype=bool)


def _greedy(n: int, ok) -> list[int]:
    """The kept indices of :func:`greedy_steps` with the test ``ok(i, j)``."""
    return drive(greedy_steps(n), ok)


def measured(track: Track, t: np.ndarray) -> np.ndarray:
    """``track`` at ``t`` as :func:`tweenkit.measurement.metrics.measure` evaluates it: the
    batched kernel for LINEAR tracks (a slerp's arc worked once per interval, faster than
    :meth:`Track.evaluate` on a dense set; equal to rounding), ``evaluate`` for the rest."""
    return evaluate_tracks({0: track}, t)[0]


# --------------------------------------------------------------------------- one channel

class ChannelSearch:
    """The reduction state of one channel of one animation."""

    def __init__(self, ch, ref: Track | None, rest, s0: np.ndarray, bound: float | None):
        self.ch = ch
        self.src = ch.track
        self.path = ch.path
        self.rotation = ch.path == "rotation"
        self.ref = ref
        self.rest = None if rest is None else np.asarray(rest, dtype=np.float64)
        self.step = self.src.interpolation == "STEP"
        self.refinable = self.src.interpolation == "CUBICSPLINE"
        self.part = s0   # the part's dense set (shared by its channels, not copied)
        self.s0 = self._search_samples(s0)
        self.bound = bound
        self.action = "kept"
        self.reason = None  # why a bounded channel was kept unchanged: "spline" or "resolution"
        self.track: Track | None = self.src
        self.within = True
        self.max_error, self.error_time = 0.0, None
        self._cache: dict = {}
        self._cm = None
        self._mids: dict = {}  # span -> (candidate times, reference at their midpoints)
        self._ver = None
        self._ver_extra = None
        self.pos = None   # where each candidate time falls in ``st`` (during a search)
        if bound is not None:
            self._candidates()
        else:
            self._set_samples()

    def _search_samples(self, s0: np.ndarray) -> np.ndarray:
        """The dense set the search runs on: this channel's own keys (and its reference's),
        their midpoints and the 240 Hz grid of ``s0`` (the part's dense set, seconds).

        The other channels' keys in ``s0`` say nothing about this curve (a part of a large
        animation holds tens of thousands of them, five times this channel's samples); the
        verification samples the whole measure set, so the bound holds as ``measure`` checks it."""
        if len(s0) < 2:
            return s0
        keys = [self.src.times]
        if self.ref is not None and self.ref is not self.src:
            keys.append(self.ref.times)
        return dense_times(keys, start=float(s0[0]), end=float(s0[-1]))

    # -- reference values
    def ref_at(self, t: np.ndarray, evaluate=None) -> np.ndarray:
        """The reference at ``t`` (seconds); ``evaluate(track, t)`` as in :meth:`errors_on`."""
        if self.ref is not None:
            return self.ref.evaluate(t) if evaluate is None else evaluate(self.ref, t)
        if self.rest is not None:
            return np.broadcast_to(self.rest, (len(t), len(self.rest)))
        return np.zeros((len(t), self.src.values.shape[1]))

    def _set_samples(self, extra: np.ndarray | None = None):
        st = self.s0 if extra is None else np.union1d(self.s0, extra)
        self.st, self.sr = st, self.ref_at(st)

    def _candidates(self):
        t32 = np.asarray(self.src.times, dtype=np.float32).astype(np.float64)
        t32, first = np.unique(t32, return_index=True)
        if self.refinable:
            vals = self.src.evaluate(t32)
        else:
            vals = self.src.values[first]
        if self.rotation:
            vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
        self.ct, self.cv = t32, _storable(vals, self.rotation)
        self._cm = None
        self._set_samples(self.ct)
        if self.refinable and len(self.ct) > 1:
            self._refine_cubic()

    def _refine_cubic(self):
        """Add the dense samples inside every key interval whose chord misses the bound."""
        pos = np.searchsorted(self.st, self.ct)
        add = []
        for k in range(len(self.ct) - 1):
            if not self._ok(k, k + 1, pos, self._target()):
                inner = self.st[pos[k] + 1:pos[k + 1]]
                add.append(np.asarray(inner, dtype=np.float32).astype(np.float64))
        if not add:
            return
        t = np.unique(np.concatenate([self.ct] + add))
        v = self.src.evaluate(t)
        if self.rotation:
            v = Q.unflip(Q.normalize(v, return_mask=True)[0])
        self.ct, self.cv = t, _storable(v, self.rotation)
        self._cm = None
        self._set_samples(self.ct)

    def _midpoint_ref(self, i: int, j: int, m: float) -> np.ndarray:
        """The reference ``(1, C)`` at ``m``, the midpoint of candidates ``i`` and ``j`` (see
        :data:`MIDPOINT_SPANS`; the cache is keyed by the candidates array it was made for)."""
        k = j - i
        if k > MIDPOINT_SPANS:
            return self.ref_at(np.array([m]))
        cached = self._mids.get(k)
        if cached is None or cached[0] is not self.ct:
            cached = self._mids[k] = (self.ct, self.ref_at(0.5 * (self.ct[:-k] + self.ct[k:])))
        return cached[1][i:i + 1]

    def _target(self) -> float:
        return self.bound * (1.0 - GREEDY_MARGIN)

    # -- the segment test
    def _ok(self, i: int, j: int, pos: np.ndarray, bound: float) -> bool:
        """Is the chord from candidate ``i`` to ``j`` within ``bound`` on the dense samples
        strictly inside it (and at its midpoint when fewer than :data:`MIDPOINT_BELOW`
        samples lie inside; the verification checks every midpoint anyway)?"""
        t0, t1 = self.ct[i], self.ct[j]
        a, b = pos[i] + 1, pos[j]
        ts, ref = self.st[a:b], self.sr[a:b]
        if b - a < MIDPOINT_BELOW:
            m = 0.5 * (t0 + t1)
            ts = np.append(ts, m)
            ref = np.concatenate([ref, self._midpoint_ref(i, j, m)])
        s = (ts - t0) / (t1 - t0)
        if self.rotation and not self.step:
            if abs(self.cv[i] @ self.cv[j]) < MIN_CHORD_COS:
                return False  # a near-180° chord: its direction hangs on rounding (float32, USD's Gf)
            if self._cm is None or len(self._cm) != len(self.cv):
                self._cm = _conj_matrices(self.cv)
            tan2 = np.tan(np.radians(bound) / 2.0) ** 2
            return _slerp_within(self.cv[i], self.cv[j], self._cm[i], self._cm[j], s, ref, tan2)
        chord = _chord(self.path, self.step, self.cv[i], self.cv[j], s)
        return bool(_errors(self.path, ref, chord).max() <= bound)

    # -- solving
    def solve(self, keep_constant: bool):
        """Choose the keys for the current bound (no verification yet)."""
        steps = self.start_solve(keep_constant)
        if steps is not None:
            self.end_solve(drive(steps, self.test))

    def start_solve(self, keep_constant: bool):
        """:meth:`solve` up to the greedy search: None when the outcome is settled (no bound,
        a bound solved before, a constant channel), else the search's :func:`greedy_steps`
        generator, whose tests :meth:`test` answers; its result goes to :meth:`end_solve`."""
        if self.bound is None:
            self.action, self.track = "kept", self.src
            return None
        self.reason = None
        key = float(self.bound)
        if key in self._cache:
            self.action, self.kept = self._cache[key]
            self._build()
            return None
        target = self._target()
        if _errors(self.path, self.sr, self.cv[0]).max() <= target:
            droppable = (not keep_constant and self.rest is not None
                         and _errors(self.path, self.sr, self.rest).max() <= target)
            self.action = "dropped" if droppable else "constant"
            self.kept = np.array([0])
            self._cache[key] = (self.action, self.kept)
            self._build()
            return None
        self.pos = np.searchsorted(self.st, self.ct)
        return greedy_steps(len(self.ct))

    def test(self, i: int, j: int) -> bool:
        """The greedy's segment test at the current bound (after :meth:`start_solve`)."""
        return self._ok(i, j, self.pos, self._target())

    def end_solve(self, kept: list[int]):
        """Keep the candidates ``kept`` that the greedy search chose."""
        self.action, self.kept = "reduced", np.asarray(kept)
        self._cache[float(self.bound)] = (self.action, self.kept)
        self._build()

    def _build(self):
        if self.action == "dropped":
            self.track = None
            return
        if self.action == "constant" and len(self.kept) == 1:
            times, values = self.ct[:1], self.cv[:1]
        elif self.action == "constant":  # stretched over its own range
            times = self.ct[[0, -1]]
            values = self.cv[[0, 0]]
        else:
            times, values = self.ct[self.kept], self.cv[self.kept]
            if self.rotation:
                values = Q.unflip(values)
        interp = "STEP" if self.step else "LINEAR"
        meta = dict(self.src.meta, reduced=self.action, keys_in=self.src.keys,
                    source_interpolation=self.src.interpolation)
        self.track = Track(times, values, interp, self.rotation, meta=meta)

    def release(self) -> None:
        """Drop the sample and candidate arrays once the result is final; a part of a large
        animation is done before the next one starts, and only the outcome is reported."""
        self.st = self.sr = self.ct = self.cv = self.s0 = self.pos = self.part = None
        self._cm = self._ver = self._ver_extra = None
        self._cache = {}

    def finish(self) -> bool:
        """A CUBICSPLINE whose LINEAR form needs more keys than it has stays as it is
        (exact). Returns True when that happened."""
        if (self.refinable and self.track is not None and self.action == "reduced"
                and self.track.keys > self.src.keys):
            self.action, self.track, self.reason = "kept", self.src, "spline"
            return True
        return False

    def stretch(self):
        """Make a collapsed or dropped track span its own time range (two equal keys)."""
        if len(self.ct) > 1 and self.ct[-1] > self.ct[0]:
            self.action, self.kept = "constant", np.array([0, len(self.ct) - 1])
        else:
            self.action, self.kept = "constant", np.array([0])
        self._build()

    @property
    def span(self):
        if self.track is None:
            return None
        return float(self.track.times[0]), float(self.track.times[-1])

    # -- verification
    def errors_on(self, t: np.ndarray, ref: np.ndarray, evaluate=None) -> np.ndarray:
        """The error at times ``t`` as evaluated in memory and as read back from a file.

        A rotation written as float32 reads back normalized, which can differ from
        the value held in memory in the last bits; the segments next to such keys
        are evaluated both ways and the larger error counts. ``evaluate(track, t)``
        evaluates the kept curve (default ``track.evaluate(t)``)."""
        if self.track is None:
            return _errors(self.path, ref, self.ref_rest(len(t)))
        e = _errors(self.path, ref, self.track.evaluate(t) if evaluate is None else evaluate(self.track, t))
        if self.rotation and self.track is not self.src and len(t):
            kt, kv = self.track.times, self.track.values
            back = _storable(kv, True)
            diff = np.any(back != kv, axis=1)
            if np.any(diff):
                if len(kt) == 1:
                    mask = np.ones(len(t), dtype=bool)
                else:
                    g = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2)
                    mask = diff[g] | diff[g + 1]
                tb = Track(kt, back, self.track.interpolation, True)
                e[mask] = np.maximum(e[mask], _errors(self.path, ref[mask], tb.evaluate(t[mask])))
        return e

    def ref_rest(self, n: int) -> np.ndarray:
        return np.broadcast_to(self.rest, (n, len(self.rest)))

    def verify(self, extra: np.ndarray, fix: bool = True) -> bool:
        """Check on this channel's samples plus ``extra`` times; fix what fails
        (unless ``fix`` is False: then only ``within`` records it).

        Returns True when keys changed."""
        state = (self.track, self.st, self.action)
        old = self._ver[0] if self._ver is not None else None
        if old is not None and old[0] is state[0] and old[1] is state[1] and old[2] == state[2]:
            e_st = self._ver[1]
        else:
            e_st = self.errors_on(self.st, self.sr)
            self._ver = (state, e_st)
        extra = np.setdiff1d(extra, self.st, assume_unique=True)
        # The measure set is mostly other channels' samples, the same from pass to pass: its
        # errors are kept while this channel's keys stay the same.
        seen = self._ver_extra
        if seen is not None and seen[0] is state[0] and seen[2] == state[2] and np.array_equal(seen[1], extra):
            e_x = seen[3]
        else:
            e_x = (self.errors_on(extra, self.ref_at(extra, measured), measured) if len(extra)
                   else np.zeros(0))
            self._ver_extra = (state[0], extra, state[2], e_x)
        t = np.concatenate([self.st, extra])
        e = np.concatenate([e_st, e_x])
        i = int(np.argmax(e))
        ties = np.flatnonzero(e == e[i])
        if len(ties) > 1:
            # Equal errors: the earliest on the part's dense set or a candidate time, else the
            # earliest of the rest (the time reported since the search ran on the part's set).
            tt = t[ties]
            first = _member(self.part, tt)
            if getattr(self, "ct", None) is not None:   # unbounded channels have no candidates
                first |= _member(self.ct, tt)
            pick = ties[first] if first.any() else ties
            i = int(pick[np.argmin(t[pick])])
        self.max_error, self.error_time = float(e[i]), float(t[i])
        # The source against itself (kept unchanged) is 0 on the samples; the certified angle
        # would only add the rounding of its float32 write (~1e-15°), not an error.
        same = self.track is self.src and self.ref is self.src
        exact = self._exact_error(float(t.min()), float(t.max())) if len(t) and not same else None
        if exact is not None and exact[0] > self.max_error:
            # Between the samples, where measure's certified bound looks (model.arcs).
            self.max_error, self.error_time = exact
            e, t = np.append(e, exact[0]), np.append(t, exact[1])
        if self.bound is None or self.action == "kept":
            # The source against itself is exact; what is measured is rounding (~1e-14°).
            exact = self.track is self.src and self.ref is self.src
            self.within = self.bound is None or exact or self.max_error <= self.bound
            return False
        bad = e > self.bound
        if not np.any(bad):
            self.within = True
            return False
        if not fix:
            self.within = False
            return False
        if self.action in ("dropped", "constant"):
            # Fall back to the full greedy reduction (its result is verified next pass).
            target = self._target()
            pos = np.searchsorted(self.st, self.ct)
            self.action = "reduced"
            self.kept = np.asarray(_greedy(len(self.ct), lambda a, b: self._ok(a, b, pos, target)))
            self._build()
            return True
        return self._insert(np.sort(t[bad]))

    def _exact_error(self, lo: float, hi: float):
        """``(degrees, seconds)``: the certified largest angle of a rotation channel whose kept
        curve and reference are arcs (:func:`tweenkit.model.arcs.largest_angles`, as
        :func:`tweenkit.measurement.metrics.measure` reports it), in memory and as read back
        from a file; None for other channels."""
        if not self.rotation or self.track is None:
            return None
        ref = self.ref if self.ref is not None else self.rest
        if ref is None or not is_arc(ref) or not is_arc(self.track):
            return None
        curves = [self.track]
        back = _storable(self.track.values, True)
        if np.any(back != self.track.values):
            curves.append(Track(self.track.times, back, self.track.interpolation, True))
        found = [g for g in largest_angles([(ref, c) for c in curves], lo, hi) if g is not None]
        return max(found, key=lambda g: g[0]) if found else None

    def _insert(self, times: np.ndarray) -> bool:
        kt = self.ct[self.kept]
        seg = np.clip(np.searchsorted(kt, times, side="right") - 1, 0, max(len(kt) - 2, 0))
        changed = False
        new_idx, new_times = [], []
        for g in np.unique(seg):
            if len(self.kept) < 2:
                break
            a, b = int(self.kept[g]), int(self.kept[g + 1])
            if b - a >= 2:
                new_idx.append((a + b) // 2)
            elif self.refinable:
                tm = float(np.float32(0.5 * (self.ct[a] + self.ct[b])))
                if self.ct[a] < tm < self.ct[b]:
                    new_times.append(tm)
                else:
                    self.within = False
            else:
                self.within = False
        if new_idx:
            self.kept = np.unique(np.concatenate([self.kept, new_idx]))
            changed = True
        if new_times:
            kept_t = self.ct[self.kept]
            t = np.unique(np.concatenate([self.ct, new_times]))
            v = self.src.evaluate(t)
            if self.rotation:
                v = Q.unflip(Q.normalize(v, return_mask=True)[0])
            self.ct, self.cv = t, _storable(v, self.rotation)
            self._cm = None
            self.kept = np.searchsorted(self.ct, np.union1d(kept_t, new_times))
            self._set_samples(self.ct)
            self._cache.clear()
            changed = True
        if changed:
            self._build()
        return changed
