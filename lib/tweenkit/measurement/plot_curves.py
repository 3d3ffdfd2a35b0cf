"""The dense curves a plot shows: what the ``--html`` pages and ``gimbal --plot`` draw, computed.

A :class:`~tweenkit.report.curves.Curves` holds one rotation channel as Euler angles over time, the
angle between it and a candidate curve, and its margin to gimbal lock, each
sampled densely (:func:`tweenkit.model.sampling.dense_times`: every key, the
midpoints, a 240 Hz grid, plus the reported worst time, so the plotted maximum
is the reported one). :func:`rotation_curves` pairs a reference and a
candidate scene as :func:`tweenkit.measurement.metrics.measure` pairs them
(``check``, ``compare``); :func:`gimbal_curves` samples one channel as
:func:`tweenkit.measurement.gimbal.analyze` does, against what
``resample --method euler`` makes of it. :mod:`tweenkit.report.figure` draws
the result; it computes nothing.

Conventions: degrees and seconds in a :class:`Curves` (radians inside the
computation); quaternions x, y, z, w; Euler order ``XYZ`` means X first
about fixed axes (``R = Rz·Ry·Rx``). A channel is shown in its authored order
(USD ``rotate*`` ops) when it has one, else in ``XYZ`` (``gimbal``: the order
analysed). For order ``ABC`` the lock is at ``B = ±90°``.
"""
from __future__ import annotations

import numpy as np

from tweenkit.budget import animation_where, check, dense_count
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.measurement.gimbal import DEFAULTS as GIMBAL_DEFAULTS
from tweenkit.measurement.gimbal import authored_order, check_budget, lock_bands
from tweenkit.measurement.matching import (
    match_animations,
    node_map,
    tracks_in_reference_space,
)
from tweenkit.measurement.metrics import values_at
from tweenkit.model.pose import channel_map
from tweenkit.model.sampling import dense_times
from tweenkit.model.track_grid import resample_track
from tweenkit.report.curves import Curves

#: Degrees: the middle angle this close to ±90° is shaded as the lock zone (gimbal's own margin).
LOCK_MARGIN_DEG = GIMBAL_DEFAULTS.margin_deg


def _key_indices(t: np.ndarray, keys) -> np.ndarray:
    keys = np.asarray(keys, dtype=np.float64).reshape(-1)
    if not keys.size or not t.size:
        return np.zeros(0, dtype=np.int64)
    idx = np.clip(np.searchsorted(t, keys), 0, len(t) - 1)
    return np.unique(idx[np.isclose(t[idx], keys, rtol=0, atol=1e-9)])


def _align(src: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """The candidate's Euler angles (radians) put next to the source's, sample by sample: of the
    candidate's two solutions, ``(a, b, c)`` and ``(a + π, π - b, c + π)``, each angle shifted by whole
    turns towards the source, the nearer. Where both are the same rotation away from lock, the two
    curves then coincide; near lock the split between first and last angle is arbitrary and they may not."""
    twin = cand + np.array([np.pi, 0.0, np.pi])
    twin[:, 1] = np.pi - cand[:, 1]
    seqs = [seq + 2 * np.pi * np.round((src - seq) / (2 * np.pi)) for seq in (cand, twin)]
    d = [np.abs(seq - src).sum(axis=1) for seq in seqs]
    return np.where((d[1] < d[0])[:, None], seqs[1], seqs[0])


def euler_curves(times, source_q, candidate_q=None, *, order: str = "XYZ", source_keys=(), candidate_keys=(),
                 lock_margin: float = LOCK_MARGIN_DEG, **labels) -> Curves:
    """:class:`Curves` from quaternion samples ``(T, 4)`` (x, y, z, w) at ``times`` (seconds)."""

    t = np.asarray(times, dtype=np.float64)
    q = Q.normalize(np.asarray(source_q, dtype=np.float64), return_mask=True)[0]
    src = E.decompose(q, order)
    cand = err = None
    if candidate_q is not None:
        c = Q.normalize(np.asarray(candidate_q, dtype=np.float64), return_mask=True)[0]
        cand = np.degrees(_align(src.angles, E.decompose(c, order).angles))
        err = np.degrees(Q.angle(q, c))
    source = np.degrees(src.angles)
    bands, lo, hi = lock_bands([source[:, 1]] + ([cand[:, 1]] if cand is not None else []), lock_margin)
    return Curves(order=E.check_order(order), times=t, source=source,
                  margin=np.degrees(src.margin), source_keys=_key_indices(t, source_keys),
                  lock_margin=float(lock_margin), bands=bands, band_range=(lo, hi),
                  candidate=cand, error=err, candidate_keys=_key_indices(t, candidate_keys), **labels)


def _channel_order(scene, animation_index: int, node_index: int) -> str:

    for anim in scene.animations:
        if anim.index == animation_index:
            for ch in anim.channels:
                if ch.node == node_index and ch.path == "rotation":
                    try:
                        return authored_order(ch, scene.path) or "XYZ"
                    except Exception:  # noqa: BLE001  (an odd authored order: show XYZ)
                        return "XYZ"
    return "XYZ"


def rotation_curves(reference, candidate, animation_index: int, node_index: int, *, order: str | None = None,
                    lock_margin: float = LOCK_MARGIN_DEG, extra_times=()) -> Curves:
    """The reference and candidate rotation of one node in one animation, as :func:`tweenkit.measurement.metrics.measure`
    pairs them (animations by name, then index; nodes by index and name; a missing track is the rest pose).

    Sampled on the channel's own dense set over the whole animation's range, plus ``extra_times``
    (the report's worst time, so the plotted maximum is the reported one).
    """

    pair = next(((a, b) for a, b in match_animations(reference, candidate) if a.index == animation_index), None)
    if pair is None:
        raise LookupError(f"animation {animation_index} not in {reference.path}")
    a, b = pair
    ref_tracks = channel_map(a)
    cand_tracks = tracks_in_reference_space(b, node_map(reference, candidate))
    key = (node_index, "rotation")
    everything = [tr.times for tr in ref_tracks.values()] + [tr.times for tr in cand_tracks.values()]
    alltimes = np.concatenate([np.asarray(x, dtype=np.float64).reshape(-1) for x in everything]) \
        if everything else np.zeros(1)
    lo, hi = float(alltimes.min()), float(alltimes.max())
    own = [tr.times for tr in (ref_tracks.get(key), cand_tracks.get(key)) if tr is not None]
    extra = [np.asarray([x for x in extra_times if x is not None and lo <= x <= hi], dtype=np.float64)]

    n_t = dense_count(own + extra, start=lo, end=hi)
    check(reference.path, animation_where(a), 4 * n_t, f"plot of node {node_index}: up to {n_t:,} dense samples "
          "x (2 curves + 2 Euler decompositions)", "plot fewer channels (`plot_top`)", held=True)
    t = dense_times(own + extra, start=lo, end=hi)
    rv = values_at(reference, ref_tracks, key, t)
    cv = values_at(reference, cand_tracks, key, t)
    return euler_curves(t, rv, cv, order=order or _channel_order(reference, animation_index, node_index),
                        source_keys=ref_tracks[key].times if key in ref_tracks else (),
                        candidate_keys=cand_tracks[key].times if key in cand_tracks else (),
                        lock_margin=lock_margin)


def gimbal_curves(scene, animation_index: int, where: str, order: str, *,
                  lock_margin: float = LOCK_MARGIN_DEG) -> Curves:
    """One rotation channel (found by its ``where``) in ``order``, as :func:`tweenkit.measurement.gimbal.analyze` samples it.

    The candidate is what ``resample --method euler`` makes of the same keys
    (LINEAR samplers only; else there is none), and the error is how far it
    strays from the true curve.
    """

    anim = next((a for a in scene.animations if a.index == animation_index), None)
    ch = None if anim is None else next((c for c in anim.channels if c.where == where and c.path == "rotation"), None)
    if ch is None:
        raise LookupError(f"rotation channel {where or '?'} of animation {animation_index} not in {scene.path}")
    track = ch.track

    check_budget(scene.path, ch.where, track, 2)
    t = dense_times([track.times])
    q = Q.normalize(track.evaluate(t), return_mask=True)[0]
    cand = None
    if track.interpolation == "LINEAR":
        cand = resample_track(track, t, "euler", order)[0].values
    return euler_curves(t, q, cand, order=order, source_keys=track.times, lock_margin=lock_margin,
                        source_label="source (glTF slerp)", candidate_label="--method euler",
                        error_label="euler vs slerp")
