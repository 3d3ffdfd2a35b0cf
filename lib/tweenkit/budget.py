"""Work budgets: every command computes the size of its work before allocating it.

A *sample* is one value of one curve at one time (a morph-weights channel is
one curve per target), or one node's world transform at one time, or one
skinned vertex at one time. Before a command evaluates anything it computes
how many samples the work needs (from key counts and time ranges alone, no
allocation) and calls :func:`check`; over the limit it raises one
:class:`~tweenkit.errors.LimitError` (an InputError) naming the file, the place (animation
pointer or USD prim path), the count, the limit and what to change.

Two kinds of work, one limit:

* **Chunked** work (the error metrics of ``compare``, ``check`` and
  ``resample --report``, the skinned-vertex error among them) evaluates its samples a chunk at a time, so its
  memory is bounded by the chunk, not by the clip. The limit,
  :data:`MAX_SAMPLES`, bounds its total work (time).
* **Held** work keeps all its samples in memory at once (the resampled frames
  of ``resample``/``check``/``convert --fps``, the gimbal analysis and its
  plots, key reduction, the USD time samples of
  ``convert``). It may use ``1 /`` :data:`HELD_DIVISOR` of the limit: at the
  default that is 25 M samples: a 10-minute, 60-bone mocap take at 120 fps
  (8.6 M resampled curve-frames, 17 M reduce samples) fits, and memory stays
  under ~6 GB at what a sample costs at most (reduce ~250 B per curve-sample,
  gimbal ~500 B per dense sample, counted 7 times).

**In proportion to the input.** Chunked work (time, not memory) may also use what the
input holds: :data:`SAMPLES_PER_KEY` per key value of the animation measured (both
sides) and :data:`SAMPLES_PER_VERTEX` per skinned vertex (:func:`allowance`), when that
is more than the limit. A 60 s, 500-joint take (3.8 M key values with its resample, 170 M samples) runs at
the defaults; a two-key clip over 1e7 s (2.4 G samples for 4 key values) stays refused:
its work is out of proportion to what it holds. The allowance counts what the
measurement reads, not the file's bytes: a large texture buys no time. Held work is
not scaled, since its memory is what the limit protects.

The limit is :data:`MAX_SAMPLES` unless the environment variable
``TWEENKIT_MAX_SAMPLES`` says otherwise, and a library caller (or the CLI's
``--max-samples``) raises it for a block of work with :func:`limit`::

    with tweenkit.budget.limit(10**9):
        report = tweenkit.measure(a, b)

:func:`limit` is a context variable: it applies to this thread and task, and
:mod:`tweenkit.parallel.batch` passes it on to its worker processes.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass

import numpy as np

from tweenkit.errors import LimitError, UsageError

#: Default limit on the samples one piece of work may evaluate (see the module docstring).
MAX_SAMPLES = 100_000_000
#: Held (not chunked) work may use this fraction of the limit: ``limit // HELD_DIVISOR``.
HELD_DIVISOR = 4
#: Chunked work the default limit allows per key value the input's animation holds (one key
#: of one curve): dense sets run to ~2 samples per key per curve (keys and midpoints) plus
#: the grid, times the curves and nodes of a subtree; a take with its own key times per
#: channel measures ~45 samples per key value.
SAMPLES_PER_KEY = 100
#: Chunked work the default limit allows per skinned vertex: the vertex metric samples every
#: vertex at every key and midpoint time of both sides (a 34 k-vertex character with 4,539
#: key times against its 30 fps resample: 12,674 times), so this covers a 10-minute take at
#: 30 fps measured against its resample.
SAMPLES_PER_VERTEX = 50_000
#: Environment variable that replaces :data:`MAX_SAMPLES`.
ENV = "TWEENKIT_MAX_SAMPLES"
#: What a refusal says about raising the limit.
RAISE_HINT = f"or raise the limit with `max_samples` N (or {ENV}=N)"

_override: ContextVar[int | None] = ContextVar("tweenkit_max_samples", default=None)


def positive_count(value, name: str = "`max_samples`") -> int:
    """``value`` as a positive whole number (``1e9`` and ``1_000`` are accepted), or UsageError."""
    try:
        if isinstance(value, str):
            text = value.strip().replace("_", "")
            n = int(text) if text.lstrip("+").isdigit() else float(text)
        else:
            n = value
        if isinstance(n, bool):
            raise ValueError
        if isinstance(n, float):
            if not np.isfinite(n) or n != int(n):
                raise ValueError
            n = int(n)
        n = int(n) if isinstance(n, (int, np.integer)) else None
        if n is None:
            raise ValueError
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a positive whole number, got {value!r}") from None
    if n < 1:
        raise UsageError(f"{name} must be a positive whole number, got {value!r}")
    return n


def max_samples() -> int:
    """The limit in force: :func:`limit`'s, else ``TWEENKIT_MAX_SAMPLES``, else :data:`MAX_SAMPLES`."""
    n = _override.get()
    if n is not None:
        return n
    env = os.environ.get(ENV, "").strip()
    return positive_count(env, ENV) if env else MAX_SAMPLES


@contextmanager
def limit(n):
    """Use ``n`` (a positive whole number) as the limit inside the block; ``None`` changes nothing."""
    if n is None:
        yield max_samples()
        return
    token = _override.set(positive_count(n))
    try:
        yield _override.get()
    finally:
        _override.reset(token)


@dataclass(frozen=True)
class Holdings:
    """What an input holds that work may be in proportion to: ``keys`` key values (one key
    of one curve) and skinned ``vertices``."""

    keys: int = 0
    vertices: int = 0

    def samples(self) -> int:
        """The chunked work these holdings allow at the default limit."""
        return SAMPLES_PER_KEY * int(self.keys) + SAMPLES_PER_VERTEX * int(self.vertices)

    def __str__(self) -> str:
        parts = [f"{self.keys:,} key values x {SAMPLES_PER_KEY:,}"] if self.keys else []
        parts += [f"{self.vertices:,} skinned vertices x {SAMPLES_PER_VERTEX:,}"] if self.vertices else []
        return " + ".join(parts)


def animation_keys(*tracks: dict) -> int:
    """Key values of the tracks (dicts of ``{(node, path): Track}``): keys x curves each."""
    return sum(int(tr.keys) * curves(tr, key[1]) for d in tracks for key, tr in d.items())


def check(file, where: str | None, count, what: str, hint: str, *, held: bool = False,
          holds: Holdings | None = None) -> None:
    """Refuse work of ``count`` samples over the limit (``count == limit`` passes).

    ``what`` says what was counted ("1 curve x 300,000,001 frames"), ``hint``
    what to change first ("use a lower --fps"); ``held``: the work keeps all
    its samples in memory (limit ``// HELD_DIVISOR``); ``holds``: what the input
    holds, for chunked work (the limit is at least ``holds.samples()``, scaled like
    the limit: see the module docstring). Raises :class:`LimitError` ``(file, where,
    message)``; returns None otherwise.
    """
    total = max_samples()
    lim = max(1, total // HELD_DIVISOR) if held else total
    scaled = 0 if held or holds is None else holds.samples() * total // MAX_SAMPLES
    count = int(count)
    if count <= max(lim, scaled):
        return
    if held:
        kind = f"the limit for work held in memory, {lim:,} (`max_samples` {total:,} / {HELD_DIVISOR})"
    elif scaled > lim:
        kind = f"the limit for what the input holds, {scaled:,} ({holds}): out of proportion to it"
    else:
        kind = f"the limit of {lim:,}"
    raise LimitError(file, where, f"{what} = {count:,} samples, over {kind}; {hint}, {RAISE_HINT}")


# counting without allocating ------------------------------------------------------------------


def dense_count(key_times, start: float | None = None, end: float | None = None, rate: float = 240.0) -> int:
    """An upper bound of ``len(tweenkit.model.sampling.dense_times(key_times, start, end, rate))``:
    every key, every midpoint and every grid point, without building the set."""
    distinct = {id(k): k for k in key_times}.values()
    sizes = [int(np.size(k)) for k in distinct]
    sizes = [s for s in sizes if s]
    if not sizes:
        return 1 + _grid_points(0.0, 0.0, rate)
    lo = min(float(np.min(k)) for k in distinct if np.size(k)) if start is None else float(start)
    hi = max(float(np.max(k)) for k in distinct if np.size(k)) if end is None else float(end)
    return sum(2 * s - 1 for s in sizes) + _grid_points(lo, hi, rate)


def _grid_points(lo: float, hi: float, rate: float) -> int:
    span = (hi - lo) * rate
    if not np.isfinite(span):
        return 2 ** 62
    return max(int(np.ceil(span)), 1) + 1


def frame_count(start: float, end: float, fps: float) -> int:
    """An upper bound of the frames of ``tweenkit.operations.resample.frame_times(start, end, fps)``."""
    span = (float(end) - float(start)) * float(fps)
    if not np.isfinite(span):
        return 2 ** 62
    return max(int(np.floor(max(span, 0.0) + 1e-6)), 0) + 2


def curves(track, path: str) -> int:
    """Curves of a channel: one, or one per morph target for weights."""
    if path == "weights":
        v = getattr(track, "values", None)
        return int(v.shape[1]) if v is not None and v.ndim == 2 else 1
    return 1


def animation_where(anim) -> str:
    """Where an animation is, for messages: its USD prim, else ``/animations/N`` (glTF), else its channels' place."""
    prim = (anim.source or {}).get("prim")
    if prim:
        return str(prim)
    first = next((c.where for c in anim.channels if c.where), "")
    if first.startswith("/animations/") or not first:
        return f"/animations/{anim.index}"
    return first.rsplit(".", 1)[0]


def check_resample(scene, anim, fps: float) -> None:
    """The frames x curves a resample of ``anim`` at ``fps`` holds (held work)."""
    frames = frame_count(anim.start, anim.end, fps)
    n = sum(curves(c.track, c.path) for c in anim.channels)
    check(scene.path, animation_where(anim), frames * n,
          f"resampling at {fps:g} fps: {n:,} curve(s) x {frames:,} frames", "use a lower `fps`", held=True)


# hierarchies -----------------------------------------------------------------------------------

#: What one node counts for when a file is read: ~500 samples' worth of memory and time (a
#: node costs ~1.6 KB of Python objects and ~10 µs to read, whatever its transforms). At the
#: default limit a file may have 200,000 nodes.
NODE_SAMPLES = 500
#: Prim path elements a USD conversion may write per input byte, at the default limit (the
#: allowance scales with the limit). A prim's path, and its indentation in ``.usda``, grow
#: with its depth, so a chain of nodes costs depth² however small its file: a 5,000-deep chain
#: is 100 KB of glTF and would be 12.5 M path elements, 650 MB of ``.usda``.
PATH_ELEMENTS_PER_BYTE = 16


def check_nodes(file, count: int) -> None:
    """Refuse, before any node is built, a file of more nodes than the limit reads
    (:data:`NODE_SAMPLES` samples each)."""
    check(file, "/nodes", int(count) * NODE_SAMPLES,
          f"{int(count):,} nodes x {NODE_SAMPLES} samples each to read", "split the scene")


def check_paths(file, nodes: int, deepest: int, elements: int, size: int | None) -> None:
    """Refuse a conversion whose prim paths hold ``elements`` names in all (the sum of every
    converted node's depth, counting itself) when that is out of proportion to the input:
    over :data:`PATH_ELEMENTS_PER_BYTE` per byte of it (``size``; None: unknown, the held
    limit alone), scaled by the limit in force (``max_samples() / MAX_SAMPLES``)."""
    held = max(1, max_samples() // HELD_DIVISOR)
    if size is None:
        lim, why = held, f"the limit for work held in memory, {held:,}"
    else:
        lim = max(1, int(PATH_ELEMENTS_PER_BYTE * int(size) * max_samples() // MAX_SAMPLES))
        why = (f"{lim:,} for a file of {int(size):,} bytes ({PATH_ELEMENTS_PER_BYTE:g} per byte at the default "
               "limit): out of proportion to the file")
    if elements <= lim:
        return
    raise LimitError(file, "/nodes", f"a hierarchy of {nodes:,} nodes, {deepest:,} deep: its USD prim paths "
                                     f"hold {elements:,} names, over {why}; flatten the hierarchy, {RAISE_HINT}")
