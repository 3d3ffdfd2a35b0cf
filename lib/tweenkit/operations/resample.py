"""Resampling onto a frame grid: the pure core, independent of file formats.

Grid: ``t_k = t_start + k / fps`` over each animation's whole time range
``[t_start, t_end]`` (seconds), and the last frame is exactly ``t_end`` even
when it falls between grid points (an end within 0.1% of a frame of a grid
point replaces that point: :func:`frame_times`). Times are rounded to
float32 *before* curves are evaluated, so every written key is the curve's
value at the time a player will read back.

Methods (see :data:`METHODS`) shape the in-betweens of LINEAR rotation
tracks. STEP and CUBICSPLINE tracks are always evaluated as glTF defines
them, whatever the method, and the result says so in its notes.
Translation, scale and weights are evaluated by their own interpolation.
STEP stays STEP; everything else is written LINEAR.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import partial
from typing import ClassVar

import numpy as np

from tweenkit.budget import (
    animation_where,
    check_resample,  # the frames it will hold, before any is made
)
from tweenkit.errors import InputError, UsageError
from tweenkit.maths import euler as E
from tweenkit.model.curves import Track
from tweenkit.model.kernels import Brackets, batchable, evaluate_linear_many
from tweenkit.model.kernels import finish_rotations as finish_rotations_many
from tweenkit.model.sampling import GRID_MERGE
from tweenkit.model.scene import Animation, Scene
from tweenkit.model.track_grid import resample_track
from tweenkit.notes import NoteTally
from tweenkit.operations.summary import KeyCounts
from tweenkit.values import Options, names_or_indices, one_of, positive

METHODS = {
    "auto": "follow each track's own interpolation (glTF: slerp, STEP or CUBICSPLINE)",
    "slerp": "spherical interpolation between the bracketing source keys",
    "lerp": "normalized linear interpolation (nlerp) between the bracketing source keys",
    "euler": "linear interpolation of unwrapped Euler angles in `euler_order`",
}


@dataclass(frozen=True)
class ResampleOptions(Options):
    """Every knob of :func:`resample`; :data:`DEFAULTS` holds the defaults.

    ============  =======  ==========================================================
    knob          default  meaning
    ============  =======  ==========================================================
    fps           30.0     output frames per second (> 0)
    method        "auto"   how LINEAR rotations are re-interpolated, one of :data:`METHODS`
    euler_order   "XYZ"    order for ``method="euler"`` (XYZ = X first, fixed axes)
    animations    None     names or indices of the animations to resample; ``None``: all
                           (the others are written back unchanged)
    ============  =======  ==========================================================
    """

    fps: float = 30.0
    method: str = "auto"
    euler_order: str = "XYZ"
    animations: tuple | None = None

    #: How each field is validated (:func:`tweenkit.values.validated`).
    CHECKS: ClassVar[dict] = {
        "fps": positive,
        "method": partial(one_of, choices=tuple(METHODS)),
        "euler_order": partial(one_of, choices=E.ORDERS, fold=str.upper),
        "animations": names_or_indices,
    }



DEFAULTS = ResampleOptions()


def _float32_count(lo: float, hi: float) -> int:
    """How many float32 values lie in ``[float32(lo), float32(hi)]``."""
    def ordinal(x):
        i = int(np.float32(x).view(np.int32))
        return i if i >= 0 else -(i & 0x7FFFFFFF)
    return ordinal(hi) - ordinal(lo) + 1


def frame_times(t_start: float, t_end: float, fps: float) -> np.ndarray:
    """Grid times (float64 values of float32 numbers), strictly increasing.

    ``t_start + k / fps`` for every ``k`` more than
    :data:`~tweenkit.model.sampling.GRID_MERGE` of a frame (0.1%, the dense
    measurement's tolerance) below ``t_end``, then ``t_end`` itself, compared
    as the float32 numbers written. So an end a rounding off frame ``k``
    (float32 end times such as 3.3333335 for 100 / 30) replaces that frame:
    ``k + 1`` frames, the last one ``t_end``. No two frames are that close,
    except the two ends of a range shorter than the tolerance (one frame when
    float32 cannot tell them apart). Raises :class:`UsageError` when float32
    cannot tell neighbouring frames apart (absurd fps for the time range).
    ``fps`` is checked as :class:`ResampleOptions` checks it (BadValue).
    """
    return _grid(t_start, t_end, ResampleOptions.CHECKS["fps"](fps, "`fps`"))


def _grid(t_start: float, t_end: float, fps: float) -> np.ndarray:
    """:func:`frame_times` for an ``fps`` already validated (:func:`resample` validates its
    options once, not once per animation)."""
    span = float(t_end) - float(t_start)
    if span <= 0:
        return np.array([np.float32(t_start)], dtype=np.float64)
    # Refuse before allocating the grid when float32 certainly cannot hold it: a
    # window at the coarse (largest-magnitude) end holding more than twice as many
    # grid points as float32 values must have neighbours that round together.
    if abs(t_end) >= abs(t_start):
        lo, hi = max(t_start, t_end - abs(t_end) / 2), t_end
    else:
        lo, hi = t_start, min(t_end, t_start + abs(t_start) / 2)
    if (hi - lo) * fps > 2 * (_float32_count(lo, hi) + 2):
        raise UsageError(f"{fps:g} fps is too fine for float32 key times up to {t_end:g} s")
    n = int(np.floor(span * fps + GRID_MERGE))
    t = (t_start + np.arange(n + 1, dtype=np.float64) / fps).astype(np.float32)
    end = np.float32(t_end)
    # Grid points within GRID_MERGE of a frame of the end are the end (float32 end times
    # routinely land a rounding away from frame k), compared as the float32 numbers written.
    keep = np.float64(end) - t.astype(np.float64) > GRID_MERGE / fps
    keep[0] = True  # the first frame is t_start even when the range is under the tolerance
    t = np.append(t[keep], end)
    if len(t) > 1 and t[-1] <= t[-2]:
        t = np.delete(t, -2)
    if np.any(np.diff(t) <= 0):
        raise UsageError(f"{fps:g} fps is too fine for float32 key times up to {t_end:g} s")
    return t.astype(np.float64)


def _resample_channels(channels, t: np.ndarray, method: str, order: str) -> list[tuple[Track, str]]:
    """All channels of one animation on grid ``t``: LINEAR ones batched by kind
    (:mod:`tweenkit.model.kernels`), the rest one by one through :func:`resample_track`."""
    results: list = [None] * len(channels)
    groups: dict[tuple, tuple[list[int], list[Track]]] = {}
    batch_rotations = method in ("auto", "slerp", "lerp")
    for i, ch in enumerate(channels):
        tr = ch.track
        if batchable(tr) and (batch_rotations or not tr.rotation):
            idx, tracks = groups.setdefault((tr.rotation, tr.values.shape[1]), ([], []))
            idx.append(i)
            tracks.append(tr)
        else:
            results[i] = resample_track(tr, t, method, order)
    # One bracketing for every batched channel: a node's rotation and translation usually
    # share their time accessor.
    brackets = Brackets.of([tr for _, tracks in groups.values() for tr in tracks], t) if groups else None
    for (rotation, _), (idx, tracks) in groups.items():
        how = ("lerp" if method == "lerp" else "slerp") if rotation else "lerp"
        finish = finish_rotations_many if rotation else None
        values = evaluate_linear_many(tracks, t, "lerp" if method == "lerp" else "slerp", finish,
                                      brackets=brackets)
        trusted = Track.trusted
        for i, tr, v in zip(idx, tracks, values):   # as resample_track's meta; every one is LINEAR
            meta = {**tr.meta, "evaluated": how, "source_interpolation": "LINEAR", "keys_in": len(tr.times)}
            results[i] = (trusted(t, v, "LINEAR", tr.rotation, meta), how)
    return results


@dataclass
class ChannelResample:
    """What happened to one channel: its node (index and name), path and JSON pointer or prim
    path, the interpolation before and after, how the in-betweens were evaluated (``slerp``,
    ``lerp``, ``euler``, ``step``, ``cubicspline``...) and the key counts."""

    node: int
    node_name: str
    path: str
    where: str
    interpolation_in: str
    interpolation_out: str
    evaluated: str
    keys_in: int
    keys_out: int


@dataclass
class AnimationResample:
    """One resampled animation: its label and index, the grid's first and last time (seconds)
    and frame count, and its channels."""

    animation: str
    index: int
    start: float
    end: float
    frames: int
    channels: list[ChannelResample] = field(default_factory=list)


@dataclass
class ResampleSummary(KeyCounts):
    """What a resample did, as data (as :class:`~tweenkit.operations.reduce.ReduceSummary`):
    the fps and method, each resampled animation and its channels, and the notes."""

    fps: float
    method: str
    animations: list[AnimationResample] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def channels(self) -> list[ChannelResample]:
        """Every resampled channel, animation by animation."""
        return [c for a in self.animations for c in a.channels]

    def to_dict(self) -> dict:
        return {"fps": self.fps, "method": self.method, "animations": [asdict(a) for a in self.animations],
                "notes": list(self.notes)}


def resample(scene: Scene, options: ResampleOptions = DEFAULTS,
             summary: bool = True) -> tuple[Scene, ResampleSummary | None]:
    """Resample every selected animation of ``scene``; returns the new scene and a summary.

    Unselected animations are kept as they are (same tracks). Pass-through
    channels (targets tweenkit does not resample) stay untouched and are
    listed in the notes. ``summary=False`` returns None for the summary and
    skips building it (``check`` measures the new scene and needs no summary:
    a dict per channel).
    """
    opts = options.validated()
    scene.check_animation_names(opts.animations)

    for anim in scene.animations:
        if anim.selected(opts.animations):
            check_resample(scene, anim, opts.fps)
    if not summary:
        return scene.replace_animations([_resample_animation(anim, opts, scene.path)[0] if anim.selected(opts.animations)
                                         else anim for anim in scene.animations]), None
    summary = ResampleSummary(opts.fps, opts.method)
    tally = NoteTally()
    out = []
    for anim in scene.animations:
        if not anim.selected(opts.animations):
            out.append(anim)
            tally.add("not selected; written unchanged", f"animation {anim.label!r}", "animation")
            continue
        new, t, results = _resample_animation(anim, opts, scene.path)
        info = AnimationResample(anim.label, anim.index, float(t[0]), float(t[-1]), len(t))
        for ch, (track, how) in zip(anim.channels, results):
            info.channels.append(ChannelResample(ch.node, scene.node_name(ch.node), ch.path, ch.where,
                                                 ch.track.interpolation, track.interpolation, how,
                                                 ch.track.keys, track.keys))
            if opts.method != "auto" and ch.path == "rotation" and ch.track.interpolation != "LINEAR":
                tally.add(f"{ch.track.interpolation} rotation sampler evaluated as the spec defines it, not "
                          f"with `method` {opts.method}", f"{ch.where} ({scene.node_name(ch.node)})")
        for p in anim.passthrough:
            tally.add(f"carried through unchanged: {p.reason}", f"{p.where} ({p.target})")
        summary.animations.append(info)
        out.append(new)
    summary.notes.extend(tally.lines())
    return scene.replace_animations(out), summary


def _resample_animation(anim: Animation, opts: ResampleOptions, file=None) -> tuple[Animation, np.ndarray, list]:
    """The resampled animation, its grid and ``(track, how)`` per channel. A grid float32
    cannot hold is an :class:`InputError` naming ``file`` and the animation."""
    try:
        t = _grid(anim.start, anim.end, opts.fps)
    except UsageError as exc:
        raise InputError(file, animation_where(anim), f"{exc}; use a lower `fps`") from None
    results = _resample_channels(anim.channels, t, opts.method, opts.euler_order)
    channels = [ch.with_track(track) for ch, (track, _) in zip(anim.channels, results)]
    return anim.with_channels(channels), t, results
