"""One track evaluated on a time grid: as the format defines its curve (``auto``), or with
an explicit method for the in-betweens of a LINEAR rotation track (``slerp``, ``lerp``
(nlerp), ``euler`` in a given order), and finished as every written rotation is (unit,
float32-representable, no neighbours in opposite hemispheres). Seconds; quaternions x, y, z, w.

:func:`resample_track` is what :mod:`tweenkit.operations.resample` does to each track, and
what :mod:`tweenkit.measurement.gimbal` compares a channel's true curve with.
"""
from __future__ import annotations

import numpy as np

from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track, bracket
from tweenkit.model.kernels import finish_rotations as finish_many


def euler_keys(track: Track, order: str) -> tuple[np.ndarray, np.ndarray]:
    """The keys the ``euler`` method interpolates: unflipped (:func:`Q.unflip`), and their
    continuous angles in ``order`` (radians ``(K, 3)``, :func:`E.decompose`)."""
    keys = Q.unflip(track.values)
    return keys, E.decompose(keys, order).angles


def _rotation_inbetweens(track: Track, t: np.ndarray, method: str, order: str, keys=None) -> np.ndarray:
    """LINEAR rotation track evaluated at ``t`` with an explicit method; ``keys``: the
    ``euler`` method's :func:`euler_keys`, when the caller has them."""
    if keys is None:
        euler = method == "euler" and track.keys > 1
        keys, ang = euler_keys(track, order) if euler else (Q.unflip(track.values), None)
    else:
        keys, ang = keys
    if track.keys == 1:
        return np.repeat(keys[:1], len(t), axis=0)
    k, s = bracket(track.times, t)
    if method == "slerp":
        out = Q.slerp(keys[k], keys[k + 1], s)
    elif method == "lerp":
        out = Q.nlerp(keys[k], keys[k + 1], s)
    else:
        a = ang[k] + s[:, None] * (ang[k + 1] - ang[k])
        out = E.to_quat(a, order)
    out[t <= track.times[0]] = keys[0]
    out[t >= track.times[-1]] = keys[-1]
    return out


def finish_rotations(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Unit, float32-representable rotations (float64 array) with no neighbours along
    ``axis`` (time) in opposite hemispheres; zero-length entries become the identity.
    One track's view of :func:`tweenkit.model.kernels.finish_rotations`."""

    return finish_many(np.asarray(q, dtype=np.float64), axis=axis).astype(np.float64)


def resample_track(track: Track, t: np.ndarray, method: str = "auto", order: str = "XYZ",
                   keys=None) -> tuple[Track, str]:
    """One track on the grid ``t``; returns the new track and how it was evaluated.
    ``keys``: :func:`euler_keys` of ``track`` in ``order``, when the caller has them
    (the ``euler`` method of a track evaluated in pieces decomposes its keys once)."""
    explicit = method != "auto" and track.rotation and track.interpolation == "LINEAR"
    if method == "euler" and hasattr(track, "evaluate_authored_euler"):
        # Authored Euler tracks (USD rotate ops) interpolate their own angles, in
        # their own order, without re-unwrapping.
        values = track.evaluate_authored_euler(t)
        how = "euler (authored order)"
    elif explicit:
        values = _rotation_inbetweens(track, t, method, order, keys)
        how = method
    else:
        values = track.evaluate(t)
        how = {"STEP": "step", "LINEAR": "slerp" if track.rotation else "lerp",
               "CUBICSPLINE": "cubicspline"}[track.interpolation]
        if hasattr(track, "evaluate_authored_euler"):
            how = "euler (as authored)"
    if track.rotation:
        values = finish_rotations(values)
    interp = "STEP" if track.interpolation == "STEP" else "LINEAR"
    meta = dict(track.meta, evaluated=how, source_interpolation=track.interpolation, keys_in=track.keys)
    return Track(t, values, interp, track.rotation, meta=meta), how
