"""Many channels' greedy key searches at once (:mod:`tweenkit.operations.reduce`): each round
answers one pending segment test of every channel in one vectorized pass.

A channel's search (:func:`tweenkit.operations.reduce_channel.greedy_steps`) asks thousands
of small questions, "does the chord from candidate ``i`` to ``j`` stay within the bound on
the dense samples inside it?", one after the other; asked one by one, each costs some thirty
numpy calls on a few dozen samples, and the calls, not the arithmetic, were most of a large
reduction's time. The searches of different channels are independent, so here every channel
asks its next question, the answers of a round come from one pass over all their samples,
and each search moves on with its own answer. The questions, their samples and their
formulas are :meth:`ChannelSearch._ok`'s, so each search takes the same path and keeps the
same keys (up to the last bit of a sum, which can only matter at an exact tie with the bound;
the verification that follows is unchanged).

Batched here: LINEAR rotation channels and LINEAR translation and scale channels whose
reference is a LINEAR :class:`~tweenkit.model.curves.Track` (or the rest pose). Anything
else (STEP, CUBICSPLINE, weights, USD curve types) is searched one test at a time, as before.
Angles in degrees (the bounds' unit); times in seconds.
"""
from __future__ import annotations

import numpy as np

from tweenkit.maths import quat as Q
from tweenkit.model.arrays import ranges
from tweenkit.model.curves import Track
from tweenkit.operations.reduce_channel import (
    MIDPOINT_BELOW,
    MIN_CHORD_COS,
    SCALE_FLOOR,
    ChannelSearch,
    drive,
)


#: Answers in :meth:`_Group.short_answers` tables.
FAIL, PASS, UNKNOWN = 0, 1, 2
#: Longest segment (in candidate keys) :meth:`_Group.short_answers` answers ahead.
SHORT_LEVELS = 24
#: Lengths :meth:`_Group.short_answers` answers for every start; longer ones only where half passed.
SHORT_ALL = 2
#: Samples :meth:`_Group.short_answers` may test, as a multiple of the lanes' search samples.
SHORT_BUDGET = 8
#: Samples per :meth:`_Group.answer` call while building the tables (bounds their temporaries).
SHORT_CHUNK = 1 << 15


def _batchable(w: ChannelSearch) -> bool:
    if w.step or w.refinable or w.src.interpolation != "LINEAR" or w.path not in ("rotation", "translation", "scale"):
        return False
    ref = w.ref
    if ref is None:
        return w.rest is not None
    return type(ref) is Track and ref.interpolation == "LINEAR" and ref.keys >= 2


class _Lane:
    """One channel's search in the lockstep: its generator and its pending test."""

    def __init__(self, w: ChannelSearch, steps):
        self.w, self.steps = w, steps
        self.test = None


class _Group:
    """The lanes of one path (rotation, translation or scale), their samples and candidates
    concatenated once, so a round gathers every lane's test by index arithmetic."""

    def __init__(self, lanes: list[_Lane]):
        self.lanes = lanes
        ws = [lane.w for lane in lanes]
        self.path = ws[0].path
        st_len = np.array([len(w.st) for w in ws])
        ct_len = np.array([len(w.ct) for w in ws])
        st_off = np.concatenate([[0], np.cumsum(st_len)[:-1]]).astype(np.int64)
        self.ct_off = np.concatenate([[0], np.cumsum(ct_len)[:-1]]).astype(np.int64)
        self.st = np.concatenate([w.st for w in ws])
        self.sr = np.concatenate([w.sr for w in ws])
        self.ct = np.concatenate([w.ct for w in ws])
        self.cv = np.concatenate([w.cv for w in ws])
        self.pos = np.concatenate([w.pos + o for w, o in zip(ws, st_off)])   # into self.st
        self._midpoint_tables(ws, st_off)
        bound = np.array([w._target() for w in ws])
        # As _ok computes the rotation threshold, so the comparison is the same.
        self.limit = np.tan(np.radians(bound) / 2.0) ** 2 if self.path == "rotation" else bound

    def answer(self, ids: np.ndarray, ii: np.ndarray, jj: np.ndarray) -> np.ndarray:
        """Whether each lane ``ids[n]``'s test ``(ii[n], jj[n])`` passes: :meth:`ChannelSearch._ok`
        for all of them in one pass."""
        gi, gj = self.ct_off[ids] + ii, self.ct_off[ids] + jj
        t0, t1 = self.ct[gi], self.ct[gj]
        lo, hi = self.pos[gi] + 1, self.pos[gj]
        cnt = hi - lo
        n = len(ids)
        seg = np.repeat(np.arange(n), cnt)
        idx = ranges(lo, cnt)
        t, ref = self.st[idx], self.sr[idx]
        need = np.flatnonzero(cnt < MIDPOINT_BELOW)
        if len(need):
            # Few samples inside: the segment's midpoint is tested too, as _ok does.
            m = 0.5 * (t0[need] + t1[need])
            ref_m = self._references(ids[need], m, lo[need], cnt[need])
            t = np.concatenate([t, m])
            ref = np.concatenate([ref, ref_m])
            seg = np.concatenate([seg, need])
        s = (t - t0[seg]) / (t1 - t0)[seg]
        a, b = self.cv[gi], self.cv[gj]
        if self.path == "rotation":
            bad = self._rotation_bad(a, b, s, ref, seg, self.limit[ids])
        else:
            chord = a[seg] + s[:, None] * (b - a)[seg]
            diff = ref - chord
            if self.path == "translation":
                err = np.sqrt(np.sum(diff * diff, axis=-1))
            else:
                err = (np.abs(diff) / np.maximum(np.abs(ref), SCALE_FLOOR)).max(axis=-1)
            bad = ~(err <= self.limit[ids][seg])   # negated, as _ok tests it: NaN fails
        ok = np.bincount(seg[bad], minlength=n) == 0
        if self.path == "rotation":  # no near-180° chord, as _ok refuses it (MIN_CHORD_COS)
            ok &= np.abs(np.einsum("ij,ij->i", a, b)) >= MIN_CHORD_COS
        return ok

    def short_answers(self) -> list[list]:
        """Per lane, the answers to its short segment tests, worked before the search in a
        few large passes: ``table[d][i]`` is :data:`PASS`, :data:`FAIL` or :data:`UNKNOWN`
        for the test ``(i, i + d)``.

        A greedy search that keeps most keys asks about segments of two to four keys,
        thousands of times per channel; answered round by round that is thousands of
        small passes. Here each length ``d = 1, 2, ...`` is one batch over every lane and
        every start (by :meth:`answer`, so each answer is the one the round would give);
        beyond :data:`SHORT_ALL` only for the starts where a test of at least half that
        length passed (the search doubles a passing length, or first tries the length of
        the segment before; a test it asks that the table lacks goes to a round). The
        lengths stop at :data:`SHORT_LEVELS`, or when the samples tested would pass
        :data:`SHORT_BUDGET` times the lanes' search samples."""
        n_ct = np.diff(np.append(self.ct_off, len(self.ct)))
        tables: list[list] = [[[UNKNOWN] * int(c)] for c in n_ct]   # d = 0: never asked
        best = np.zeros(len(self.ct), dtype=np.int64)   # per candidate: its longest passing test so far
        budget = SHORT_BUDGET * len(self.st)
        spent = 0
        for d in range(1, SHORT_LEVELS + 1):
            starts_per_lane = np.maximum(n_ct - d, 0)
            ids = np.repeat(np.arange(len(n_ct)), starts_per_lane)
            if not len(ids):
                break
            gi = ranges(self.ct_off, starts_per_lane)   # the starts' candidates, into self.ct
            if d > SHORT_ALL:   # the search doubles a passing length (or repeats the last segment's)
                keep = 2 * best[gi] >= d
                ids, gi = ids[keep], gi[keep]
            if not len(ids):
                break
            ii = gi - self.ct_off[ids]
            cost = int((self.pos[gi + d] - self.pos[gi]).sum())
            if spent + cost > budget:
                break
            spent += cost
            ok = np.empty(len(ids), dtype=bool)
            step = max(1, len(ids) * SHORT_CHUNK // max(cost, 1))
            for lo in range(0, len(ids), step):
                ok[lo:lo + step] = self.answer(ids[lo:lo + step], ii[lo:lo + step], ii[lo:lo + step] + d)
            best[gi[ok]] = d
            bounds = np.searchsorted(ids, np.arange(len(n_ct) + 1)).tolist()
            said = np.where(ok, PASS, FAIL).astype(np.int8)
            for k, table in enumerate(tables):
                row = np.full(int(n_ct[k]), UNKNOWN, dtype=np.int8)
                sel = slice(bounds[k], bounds[k + 1])
                row[ii[sel]] = said[sel]
                table.append(row.tolist())   # Python ints: the search reads them one at a time
        return tables

    def _midpoint_tables(self, ws: list[ChannelSearch], st_off: np.ndarray) -> None:
        """What :meth:`_references` needs: the lanes' references concatenated (times
        ``rt``, values ``rv``, per lane ``rt_off``, ``rt_len``, 0 for a lane on its rest
        value ``rest[lane]``) and, per search sample, its reference interval ``kref``
        (``clip(#keys <= t - 1, 0, K - 2)``, as :func:`tweenkit.model.curves.bracket`)."""
        width = self.sr.shape[1]
        refs = [w.ref for w in ws]
        self.rt_len = np.array([0 if r is None else r.keys for r in refs], dtype=np.int64)
        self.rt_off = np.concatenate([[0], np.cumsum(self.rt_len)[:-1]]).astype(np.int64)
        live = [r for r in refs if r is not None]
        self.rt = np.concatenate([r.times for r in live]) if live else np.zeros(0)
        self.rv = np.concatenate([r.values for r in live]) if live else np.zeros((0, width))
        self.rest = np.array([w.rest if w.ref is None else np.zeros(width) for w in ws], dtype=np.float64)
        self.kref = np.zeros(len(self.st), dtype=np.int64)
        for w, r, o in zip(ws, refs, st_off.tolist()):
            if r is not None:
                k = np.searchsorted(r.times, w.st, side="right") - 1
                self.kref[o:o + len(w.st)] = np.clip(k, 0, r.keys - 2)

    def _references(self, ids: np.ndarray, m: np.ndarray, lo: np.ndarray, cnt: np.ndarray) -> np.ndarray:
        """The references of lanes ``ids`` at midpoints ``m``, as ``Track.evaluate`` gives them
        (the same operations on the same keys), for all at once.

        ``m`` lies after search sample ``lo - 1`` (a segment's start) and before sample
        ``lo + cnt`` (its end), ``cnt < MIDPOINT_BELOW``; every reference key of the search
        range is a search sample, so ``m``'s interval is that of the last sample ``<= m``."""
        offset = np.arange(MIDPOINT_BELOW - 1)
        inside = np.minimum(lo[:, None] + offset, len(self.st) - 1)
        below = (self.st[inside] <= m[:, None]) & (offset < cnt[:, None])
        k = self.kref[lo - 1 + below.sum(axis=1)]
        off, n = self.rt_off[ids], self.rt_len[ids]
        out = self.rest[ids].copy()
        live = n > 0
        if not live.any():
            return out
        g = off + k
        first, last = self.rt[off[live]], self.rt[(off + n - 1)[live]]
        ml, gl = m[live], g[live]
        t0 = self.rt[gl]
        dt = self.rt[gl + 1] - t0
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(dt > 0, (ml - t0) / dt, 0.0)
        s = np.minimum(np.maximum(s, 0.0), 1.0)
        a, b = self.rv[gl], self.rv[gl + 1]
        val = Q.slerp(a, b, s) if self.path == "rotation" else a + s[:, None] * (b - a)
        head, tail = ml <= first, ml >= last
        val[head] = self.rv[off[live][head]]
        val[tail] = self.rv[(off + n - 1)[live][tail]]
        out[live] = val
        return out

    @staticmethod
    def _rotation_bad(a, b, s, ref, seg, tan2) -> np.ndarray:
        """Samples where ``angle(ref, slerp(a, b, s)) > θ``, with ``tan2 = tan²(θ/2)`` per
        segment (:func:`tweenkit.operations.reduce_channel._slerp_within`'s test: the
        relative rotation ``conj(ref) · chord = (v, w)`` is within θ iff ``|v|² <= tan² w²``)."""
        flip = np.einsum("ij,ij->i", a, b) < 0
        b = np.where(flip[:, None], -b, b)
        d, p = a - b, a + b
        omega = 2.0 * np.arctan2(np.sqrt(np.einsum("ij,ij->i", d, d)), np.sqrt(np.einsum("ij,ij->i", p, p)))
        small = omega < 1e-9
        so = np.where(small, 1.0, np.sin(omega))
        om = omega[seg]
        ca = np.where(small[seg], 1.0 - s, np.sin((1.0 - s) * om) / so[seg])
        cb = np.where(small[seg], s, np.sin(s * om) / so[seg])
        cx, cy, cz, cw = (ca[:, None] * a[seg] + cb[:, None] * b[seg]).T
        rx, ry, rz, rw = ref.T
        # conj(r) · c: vector rw c_v - cw r_v - r_v × c_v, scalar rw cw + r_v · c_v.
        w = rw * cw + rx * cx + ry * cy + rz * cz
        vx = rw * cx - cw * rx - (ry * cz - rz * cy)
        vy = rw * cy - cw * ry - (rz * cx - rx * cz)
        vz = rw * cz - cw * rz - (rx * cy - ry * cx)
        return ~(vx * vx + vy * vy + vz * vz <= tan2[seg] * (w * w))   # negated: NaN fails


def solve_all(works: list[ChannelSearch], keep_constant: bool) -> None:
    """:meth:`ChannelSearch.solve` for every channel of ``works``, the batchable searches in
    lockstep (see the module docstring); the same keys as solving them one by one."""
    lanes: dict[str, list[_Lane]] = {}
    for w in works:
        steps = w.start_solve(keep_constant)
        if steps is None:
            continue
        if not _batchable(w):
            w.end_solve(drive(steps, w.test))
            continue
        lane = _Lane(w, steps)
        try:
            lane.test = next(steps)
        except StopIteration as stop:
            w.end_solve(stop.value)
            continue
        lanes.setdefault(w.path, []).append(lane)
    for lanes_of_path in lanes.values():
        group = _Group(lanes_of_path)
        known = group.short_answers()
        ids = list(range(len(lanes_of_path)))
        while ids:
            asking = []
            for k in ids:   # each lane runs on through the tests the table answers
                lane, table = lanes_of_path[k], known[k]
                while True:
                    i, j = lane.test
                    said = table[j - i][i] if j - i < len(table) else UNKNOWN
                    if said == UNKNOWN:
                        asking.append(k)
                        break
                    try:
                        lane.test = lane.steps.send(said == PASS)
                    except StopIteration as stop:
                        lane.w.end_solve(stop.value)
                        break
            if not asking:
                break
            tests = [lanes_of_path[k].test for k in asking]
            answers = group.answer(np.array(asking), np.array([i for i, _ in tests]),
                                   np.array([j for _, j in tests])).tolist()
            ids = []
            for k, ok in zip(asking, answers):
                lane = lanes_of_path[k]
                try:
                    lane.test = lane.steps.send(ok)
                    ids.append(k)
                except StopIteration as stop:
                    lane.w.end_solve(stop.value)
