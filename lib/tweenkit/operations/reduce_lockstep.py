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

from bisect import bisect_right

import numpy as np

from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.operations.reduce_channel import (
    MIDPOINT_BELOW,
    MIN_CHORD_COS,
    SCALE_FLOOR,
    ChannelSearch,
    drive,
)


def _batchable(w: ChannelSearch) -> bool:
    if w.step or w.refinable or w.src.interpolation != "LINEAR" or w.path not in ("rotation", "translation", "scale"):
        return False
    ref = w.ref
    if ref is None:
        return w.rest is not None
    return type(ref) is Track and ref.interpolation == "LINEAR" and ref.keys >= 2


class _Lane:
    """One channel's search in the lockstep: its generator, its pending test and what a
    midpoint test needs of its reference."""

    def __init__(self, w: ChannelSearch, steps):
        self.w, self.steps = w, steps
        self.ref_times = w.ref.times.tolist() if w.ref is not None else None
        self.test = None

    def midpoint_value(self, m: float) -> np.ndarray | tuple:
        """The reference at ``m`` as ``Track.evaluate`` gives it: a value, or ``(a, b, s)``
        for a slerp (or lerp) between keys that the caller does for all lanes at once."""
        rt = self.ref_times
        if rt is None:
            return self.w.rest
        v = self.w.ref.values
        if m <= rt[0]:
            return v[0]
        if m >= rt[-1]:
            return v[-1]
        # tweenkit.model.curves.bracket, on Python floats (the same IEEE operations).
        k = min(max(bisect_right(rt, m) - 1, 0), len(rt) - 2)
        dt = rt[k + 1] - rt[k]
        s = (m - rt[k]) / dt if dt > 0 else 0.0
        return v[k], v[k + 1], min(max(s, 0.0), 1.0)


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
        starts = np.cumsum(cnt) - cnt
        idx = np.arange(int(cnt.sum())) - np.repeat(starts - lo, cnt)
        t, ref = self.st[idx], self.sr[idx]
        need = np.flatnonzero(cnt < MIDPOINT_BELOW)
        if len(need):
            # Few samples inside: the segment's midpoint is tested too, as _ok does.
            m = 0.5 * (t0[need] + t1[need])
            ref_m = self._references([self.lanes[k] for k in ids[need].tolist()], m.tolist())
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

    def _references(self, lanes: list[_Lane], mids: list[float]) -> np.ndarray:
        out = np.empty((len(lanes), self.sr.shape[1]))
        rows, a, b, s = [], [], [], []
        for k, (lane, m) in enumerate(zip(lanes, mids)):
            v = lane.midpoint_value(m)
            if isinstance(v, tuple):
                rows.append(k)
                a.append(v[0])
                b.append(v[1])
                s.append(v[2])
            else:
                out[k] = v
        if rows:
            a, b, s = np.array(a), np.array(b), np.array(s)
            out[rows] = Q.slerp(a, b, s) if self.path == "rotation" else a + s[:, None] * (b - a)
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
        ids = list(range(len(lanes_of_path)))
        while ids:
            tests = [lanes_of_path[k].test for k in ids]
            answers = group.answer(np.array(ids), np.array([i for i, _ in tests]),
                                   np.array([j for _, j in tests])).tolist()
            going = []
            for k, ok in zip(ids, answers):
                lane = lanes_of_path[k]
                try:
                    lane.test = lane.steps.send(ok)
                    going.append(k)
                except StopIteration as stop:
                    lane.w.end_solve(stop.value)
            ids = going
