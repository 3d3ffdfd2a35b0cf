"""Keyframe reduction with a guaranteed error bound: the pure core of ``tweenkit reduce``.

Each channel keeps a *subset* of its key times (the values at those times are
the channel's own keys) such that the **dense error** between the reference
curve and the reduced curve stays within a bound:

* the reference curve is the source track as glTF 2.0 Appendix C defines it
  (:meth:`tweenkit.model.curves.Track.evaluate`);
* the reduced curve is LINEAR (slerp on the short arc for rotations) or, for
  STEP sources, STEP;
* "dense" is exactly the sample set of the error report
  (:func:`tweenkit.measurement.metrics.measure`): every key of every channel of the
  animation, on either side, the midpoints between neighbouring keys of each
  channel, and a 240 Hz grid over the animation's range
  (:func:`tweenkit.model.sampling.dense_times`).

So ``measure(source, reduced)`` reports at most the bound for every channel:
``max_angle_deg`` degrees for rotations, ``max_translation`` scene units of
Euclidean distance for translations (so the report's componentwise
``max_value_error`` is within it too), ``max_scale`` relative error
``|s' - s| / max(|s|, SCALE_FLOOR)`` per component for scales, and, with
``max_distance``, the world-space shell distance of every animated node.

The algorithm, per channel:

1. **Continuity.** Rotation keys are made continuous (:func:`tweenkit.maths.quat.unflip`):
   ``q`` and ``-q`` are the same rotation, and every test below is sign-blind,
   so a source with sign flips reduces exactly like the same source without.
2. **Candidates.** The channel's own key times, rounded to float32 (what a
   glTF file stores), with its key values rounded as the writer stores them.
   A CUBICSPLINE source is a curve between its keys: its candidates are its
   key times and, inside any key interval where a straight chord already
   misses the bound, the dense sample times there; their values are the
   spline's. Should even neighbouring candidates miss the bound, the
   verification below splits them at float32 midpoints.
3. **Constant tracks.** If the first key's value is within the bound of the
   reference on every dense sample, the track collapses to that one key, and
   is dropped altogether when the node's rest value is within the bound
   (unless ``keep_constant``). A collapsed track keeps two keys (start and
   end, same value) when it is what spans the animation's time range, so the
   animation's duration never changes; an animation never loses its last
   channel.
4. **Greedy reach.** From the last kept key ``i``, the furthest candidate
   ``j`` is found by exponential then binary search, accepting the segment
   ``[t_i, t_j]`` only if the chord (slerp, lerp, or the held value for STEP)
   is within the bound (less :data:`GREEDY_MARGIN`) on *all* dense samples
   strictly inside it, and at its midpoint when few samples lie inside, in
   one vectorized test per probe (for slerp: ``conj(r) · slerp`` is bilinear,
   so two ``(n, 4) @ (4, 4)`` products give every relative rotation). STEP
   sources thus keep exactly the keys where the value changes (by more than
   the bound), and their last key.
5. **Verification.** The whole animation is re-sampled with the final key
   sets (the midpoints of the *reduced* intervals of every channel join the
   set, exactly as ``measure`` will do), each channel is evaluated through
   ``Track.evaluate`` both as held in memory and as it will read back from
   float32, and any segment that exceeds its bound gets a key in its middle
   (a new float32 time only for CUBICSPLINE sources). This repeats until
   nothing changes, so the bound holds by construction *and* by check.
   Reducing a scene against itself, a channel that still fails (possible
   only for bounds below float32 resolution, ~1e-5°: the stored keys
   themselves differ by that much) is written unchanged, which is exact.

The key count never grows: LINEAR and STEP keep a subset, and a CUBICSPLINE
channel whose LINEAR form would need more keys than it has is kept as it is
(exact). Weights channels are reduced only when ``max_weight`` is given.

**World-space bound** (``max_distance``, ACL's shell distance, scene units).
Virtual vertices at the shell distance ``d`` on an animated node's three
local axes move through every ancestor's transform, so the bound is split
over the animated channels ``C(m)`` on the chain from node ``m`` to the root,
``D / |C(m)|`` each, and turned into per-channel bounds to first order: a
rotation error ``θ`` at ancestor ``a`` moves a vertex by at most
``2 sin(θ/2) · |p - o_a|`` (the chord about the pivot ``o_a``), a
translation error ``δ`` by ``δ`` times the parent's world scale, a relative
scale error ``r`` by ``r · |p - o_a|``. The arms ``|p - o_a|`` are the
largest over the reference animation (at 121 times). Each channel's bound is
the smallest over the nodes below it (and at most its explicit bound). After
reduction the shell error of every animated node is measured on the exact
dense set; where it exceeds ``D`` the bounds on that chain are tightened in
proportion and the animation is reduced again (at worst keeping every key).
Since the first-order split is conservative, valid budgets are then grown by
the measured slack of the nodes below each channel, and an overshoot is
bisected back, for at most :data:`MAX_ROUNDS` rounds; the valid round with the
fewest keys wins. Each round costs a reduction and a world-space measure.

Reducing against another scene (``reduce_scene(..., reference=source)``)
lets a freshly resampled scene be thinned while the bound stays relative to
the *original* source: candidates come from the resampled tracks, errors are
measured against the source's curves. When the candidates cannot meet the
bound even with every key kept (a coarse frame grid against a fast source),
the channel keeps every key where needed, its ``within_bound`` is false and
the summary says so; nothing is raised.

Not checked: rotations are compared as rotations only (no Euler or
component tolerance); morph weights have no world-space contribution.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numpy as np

from tweenkit.budget import animation_where, check, curves, dense_count
from tweenkit.errors import UsageError
from tweenkit.measurement.matching import counterpart
from tweenkit.measurement.metrics import (
    default_shell_distances,
    geometry_notes,
    node_distances,
    root_of,
    splits_by_subtree,
)
from tweenkit.model.pose import channel_map, world_matrices
from tweenkit.model.sampling import dense_times
from tweenkit.model.scene import Animation, Scene
from tweenkit.notes import NoteTally
from tweenkit.operations.reduce_channel import GREEDY_MARGIN, ChannelSearch
from tweenkit.operations.reduce_lockstep import solve_all
from tweenkit.operations.summary import KeyCounts
from tweenkit.parallel.threads import in_threads
from tweenkit.values import Options, angle_deg, boolean, names_or_indices, non_negative, positive, validated

#: Paths that have a per-channel bound, their option and unit.
PATH_BOUND = {"rotation": ("max_angle_deg", "deg"), "translation": ("max_translation", "units"),
              "scale": ("max_scale", "ratio"), "weights": ("max_weight", "value")}
#: Verification passes per animation before giving up on further insertions.
MAX_PASSES = 50
#: Rounds (reduce + measure) of the world-space (``max_distance``) bound per animation,
#: and the most one loosening round may scale a budget.
MAX_ROUNDS = 8
LOOSEN_CAP = 4.0
#: Reference times used to estimate lever arms for ``max_distance``.
ARM_SAMPLES = 121


#: The bounds of :class:`ReduceOptions`, one per path, of which at least one must be given.
BOUNDS = ("max_angle_deg", "max_distance", "max_translation", "max_scale", "max_weight")


@dataclass(frozen=True)
class ReduceOptions(Options):
    """Every knob of :func:`reduce_scene`; :data:`DEFAULTS` holds the defaults.

    ===============  =======  ======================================================
    knob             default  meaning
    ===============  =======  ======================================================
    max_angle_deg    0.05     rotation bound, **degrees** (0 to 180; 180 never
                              fails); ``None``: no angle bound
    max_distance     None     world-space shell-distance bound, **scene units**
                              (see the module docstring); ``None``: off
    max_translation  1e-4     translation bound, Euclidean distance in **scene
                              units**; ``None``: translations are only bounded
                              through ``max_distance``, or kept unchanged without it
    max_scale        1e-4     scale bound, relative error ``|s' - s| / max(|s|, 1e-6)``
                              per component, a **ratio** (1e-4 = 0.01 %)
    max_weight       None     morph-weight bound, absolute; ``None``: weights are
                              written unchanged
    shell_distance   None     virtual-vertex distance for ``max_distance``, scene
                              units; ``None``: each node's own size, as
                              :func:`tweenkit.measurement.metrics.measure`
    keep_constant    False    keep constant tracks (as one key) even when they
                              equal the node's rest value
    animations       None     names or indices of the animations to reduce; ``None``: all
    compact          False    also store the animation compactly within the same bounds
                              (:mod:`tweenkit.operations.compact`; glTF output only)
    ===============  =======  ======================================================

    A path whose bound is ``None`` (and, but for weights, no ``max_distance``)
    is written unchanged.
    """

    max_angle_deg: float | None = 0.05
    max_distance: float | None = None
    max_translation: float | None = 1e-4
    max_scale: float | None = 1e-4
    max_weight: float | None = None
    shell_distance: float | None = None
    keep_constant: bool = False
    animations: tuple | None = None
    compact: bool = False

    #: How each field is validated (:func:`tweenkit.values.validated`).
    CHECKS: ClassVar[dict] = {
        "max_angle_deg": angle_deg,
        "max_distance": non_negative, "max_translation": non_negative, "max_scale": non_negative,
        "max_weight": non_negative, "shell_distance": positive, "keep_constant": boolean,
        "animations": names_or_indices, "compact": boolean,
    }

    def validated(self) -> "ReduceOptions":
        """The options as used, or a BadValue naming the first bad field; a UsageError when
        every bound is off."""
        if all(getattr(self, k) is None for k in BOUNDS):
            raise UsageError(f"give at least one bound ({', '.join(f'`{k}`' for k in BOUNDS[:-1])} "
                             f"or `{BOUNDS[-1]}`)")
        return validated(self)

    @classmethod
    def bounded(cls, max_angle_deg=None, max_distance=None, max_translation=None, max_scale=None,
                shell_distance=None, keep_constant=False, max_weight=None, animations=None,
                compact=False) -> "ReduceOptions":
        """Validated options from the bounds a user gave (None: not given). With
        ``max_distance``, the per-path bounds not given are off (the world-space bound replaces
        them); without it, they take :data:`DEFAULTS`'. ``max_weight`` is off unless given:
        weights channels are then kept."""
        world = max_distance is not None

        def pick(given, default):
            return given if given is not None else (None if world else default)

        base = cls()
        return cls(max_angle_deg=pick(max_angle_deg, base.max_angle_deg), max_distance=max_distance,
                   max_translation=pick(max_translation, base.max_translation),
                   max_scale=pick(max_scale, base.max_scale), max_weight=max_weight,
                   shell_distance=shell_distance, keep_constant=keep_constant,
                   animations=animations, compact=compact).validated()

    def bound(self, path: str) -> float | None:
        """The bound of a channel of ``path`` in its unit (:data:`PATH_BOUND`):
        degrees for rotations, scene units, ratio, weight value."""
        name = PATH_BOUND.get(path, (None,))[0]
        return getattr(self, name) if name else None


DEFAULTS = ReduceOptions()


@dataclass
class ChannelReduction:
    """What happened to one channel. ``bound`` and ``max_error`` are in ``unit``:
    degrees (rotation), scene units (translation), ratio (scale), value (weights).

    action: ``reduced`` (a subset of keys), ``constant`` (one key, or two spanning
    the animation), ``dropped`` (equal to the rest pose), ``kept`` (written
    unchanged: no bound for it, or a CUBICSPLINE whose LINEAR form needs more keys).
    ``max_distance`` is the node's world-space shell error when ``max_distance``
    was asked for, else None. ``within_bound`` is False only when even every
    candidate key could not meet the bound.
    """

    animation: str
    animation_index: int
    node: str
    node_index: int
    path: str
    where: str
    interpolation_in: str
    interpolation_out: str | None
    action: str
    keys_in: int
    keys_out: int
    bound: float | None
    unit: str
    max_error: float
    error_time: float | None
    within_bound: bool
    max_distance: float | None = None
    #: With ``compact``: how the channel is stored and its error after storage
    #: (:class:`tweenkit.operations.compact.ChannelStorage`); None otherwise.
    storage: object = None


@dataclass
class ReduceSummary(KeyCounts):
    options: ReduceOptions
    channels: list[ChannelReduction] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: Largest world-space shell error per animation (only with ``max_distance``).
    distances: dict = field(default_factory=dict)
    #: With ``compact``: the compressed bytes of the stored sampler outputs.
    stored_bytes: int | None = None

    @property
    def bound_met(self) -> bool:
        return all(c.within_bound for c in self.channels)

    def max_error(self, path: str) -> float | None:
        """The largest error of the channels of ``path``, in its unit; None when there is none."""
        return max((c.max_error if c.storage is None or c.storage.error is None else c.storage.error
                    for c in self.channels if c.path == path), default=None)

    def to_dict(self) -> dict:
        o = self.options
        dist = [c.max_distance for c in self.channels if c.max_distance is not None]
        return {
            "options": {"max_angle_deg": o.max_angle_deg, "max_distance": o.max_distance,
                        "max_translation": o.max_translation, "max_scale": o.max_scale,
                        "max_weight": o.max_weight, "shell_distance": o.shell_distance,
                        "keep_constant": o.keep_constant, "compact": o.compact},
            "channels": [asdict(c) for c in self.channels],
            "summary": {"channels": len(self.channels), "keys_in": self.keys_in, "keys_out": self.keys_out,
                        "ratio": (self.keys_out / self.keys_in) if self.keys_in else 1.0,
                        "max_angle_deg": self.max_error("rotation"),
                        "max_translation": self.max_error("translation"),
                        "max_scale": self.max_error("scale"),
                        "max_weight": self.max_error("weights"),
                        "max_distance": max(dist) if dist else None,
                        "bound_met": self.bound_met, "stored_bytes": self.stored_bytes},
            "notes": list(self.notes),
        }


# --------------------------------------------------------------------------- one animation

def _rest(scene: Scene, node: int, path: str):
    if not 0 <= node < len(scene.nodes):
        return None
    n = scene.nodes[node]
    return {"rotation": n.rotation, "translation": n.translation, "scale": n.scale}.get(path)


def _check_budget(scene: Scene, anim: Animation, keys: list) -> None:
    """Refuse, before sampling, a reduction that would hold more than the budget's samples: every
    channel keeps its reference values on the animation's dense set until the animation is done,
    and the verification samples the set again (held work, :mod:`tweenkit.budget`)."""

    n_t = dense_count(keys)
    width = sum(curves(c.track, c.path) for c in anim.channels)
    check(scene.path, animation_where(anim), n_t * (width + 1),
          f"key reduction: ({width:,} curve(s) + the verification) x up to {n_t:,} dense samples "
          f"(240 Hz over {anim.end - anim.start:g} s, keys and midpoints)",
          "shorten the animation's time range", held=True)


class _AnimationJob:
    def __init__(self, scene: Scene, reference: Scene, anim: Animation, ref_anim: Animation | None,
                 opts: ReduceOptions, same: bool):
        self.scene, self.reference, self.anim, self.opts = scene, reference, anim, opts
        self.ref_anim = ref_anim
        self.ref_tracks = channel_map(ref_anim)
        keys = [t.times for t in self.ref_tracks.values()] + [c.track.times for c in anim.channels]
        _check_budget(scene, anim, keys)
        self.s0 = dense_times(keys)
        self.same = same

    def ref_track(self, ch):
        if self.same:
            return ch.track
        return self.ref_tracks.get((ch.node, ch.path))

    def bounds(self, scale: dict | None = None, dist: dict | None = None) -> list:
        out = []
        for k, ch in enumerate(self.anim.channels):
            b = self.opts.bound(ch.path)
            if dist is not None and (ch.node, ch.path) in dist:
                d = dist[(ch.node, ch.path)] * (scale or {}).get((ch.node, ch.path), 1.0)
                b = d if b is None else min(b, d)
            out.append(b)
        return out

    def run(self, bounds: list, cache: dict) -> list[ChannelSearch]:
        works = []
        for k, ch in enumerate(self.anim.channels):
            w = cache.get(k)
            if w is None:
                w = ChannelSearch(ch, self.ref_track(ch), _rest(self.reference, ch.node, ch.path), self.s0, bounds[k])
                cache[k] = w
            elif w.bound != bounds[k]:
                if w.bound is None or bounds[k] is None:
                    w = ChannelSearch(ch, self.ref_track(ch), _rest(self.reference, ch.node, ch.path), self.s0,
                                 bounds[k])
                    cache[k] = w
                else:
                    w.bound = bounds[k]
            works.append(w)
        solve_all(works, self.opts.keep_constant)
        for w in works:
            w.finish()
        self._keep_range(works)
        self._verify(works)
        return works

    def _keep_range(self, works: list[ChannelSearch]):
        """Collapsed or dropped tracks must not shorten the animation or empty it."""
        lo, hi = self.anim.start, self.anim.end
        lo32, hi32 = float(np.float32(lo)), float(np.float32(hi))

        def covered():
            spans = [w.span for w in works if w.span is not None]
            if not spans:
                return None, None
            return min(s[0] for s in spans), max(s[1] for s in spans)

        for end in ("lo", "hi"):
            a, b = covered()
            ok = a is not None and (a <= lo32 if end == "lo" else b >= hi32)
            if ok:
                continue
            for w in works:
                if w.action not in ("constant", "dropped") or w.bound is None:
                    continue
                if (end == "lo" and w.ct[0] <= lo32) or (end == "hi" and w.ct[-1] >= hi32):
                    w.stretch()
                    break
        a, _ = covered()
        if a is None and works:  # only when every channel was dropped and none spans the range
            for w in works:
                if w.action == "dropped":
                    w.stretch()
                    break

    def _measure_set(self, works: list[ChannelSearch]) -> np.ndarray:
        """The dense times ``measure(reference, result)`` will sample for this animation."""
        cand = channel_map(Animation(self.anim.name, self.anim.index,
                                     [c.with_track(w.track) for c, w in zip(self.anim.channels, works)
                                      if w.track is not None]))
        return dense_times([t.times for t in self.ref_tracks.values()] + [t.times for t in cand.values()])

    def _verify(self, works: list[ChannelSearch]):
        """Verify every channel on the final dense set, inserting keys until nothing fails."""
        for _ in range(MAX_PASSES):
            full = self._measure_set(works)
            # Each channel's check and fix touches only its own state: channels on threads.
            if not any(in_threads(lambda w: w.verify(full), works, work=len(full) * len(works))):
                break
        else:  # out of passes: record honestly what still fails
            full = self._measure_set(works)
            for w in works:
                w.verify(full, fix=False)
        # Insertions may have made a CUBICSPLINE's LINEAR form longer than the spline: keep
        # the spline. Its keys and midpoints are the reference's own, already in the set.
        for w in works:
            if w.finish():
                w.verify(full)
        # Reducing a scene against itself, the source track is always within any bound
        # (bounds below float32 resolution, ~1e-5°, otherwise fail at kept keys).
        if self.same:
            for w in works:
                if not w.within and w.action != "kept" and w.bound is not None:
                    w.action, w.track, w.reason = "kept", w.src, "resolution"
                    w.verify(full)

    # -- world-space bound
    def candidate_tracks(self, works) -> dict:
        return {(c.node, c.path): w.track for c, w in zip(self.anim.channels, works) if w.track is not None}

    def node_distances(self, works, shells: dict) -> dict[int, tuple[float, float]]:
        """Largest shell error per animated node on the exact dense set of ``measure``."""

        cand = self.candidate_tracks(works)
        keys = [t.times for t in self.ref_tracks.values()] + [t.times for t in cand.values()]
        t = np.union1d(dense_times(keys), self.s0)
        nodes = sorted({n for n, _ in self.ref_tracks} | {n for n, _ in cand})
        return node_distances(self.reference, self.ref_tracks, cand, nodes, t, shells)

    def chains(self) -> dict[int, list[tuple[int, str]]]:
        """For each animated node, the animated (node, path) transform channels on its chain to the root."""
        animated = {(c.node, c.path) for c in self.anim.channels if c.path in ("rotation", "translation", "scale")}
        nodes = {c.node for c in self.anim.channels} | {n for n, _ in self.ref_tracks}
        out = {}
        for m in nodes:
            chain, i, seen = [], m, set()
            while i is not None and i not in seen and 0 <= i < len(self.reference.nodes):
                seen.add(i)
                chain += [(i, p) for p in ("rotation", "translation", "scale") if (i, p) in animated]
                i = self.reference.nodes[i].parent
            out[m] = chain
        return out

    def distance_bounds(self, shells: dict, D: float) -> dict:
        """First-order per-channel bounds from the shell-distance budget (module docstring)."""
        chains = self.chains()
        if not chains:
            return {}
        start, end = self.anim.start, self.anim.end
        t = np.linspace(start, end, ARM_SAMPLES) if end > start else np.array([start])
        need = sorted(set(chains) | {n for ch in chains.values() for n, _ in ch})
        W = world_matrices(self.reference, self.ref_tracks, t, need)
        out: dict = {}
        for m, chain in chains.items():
            if not chain or m not in W:
                continue
            share = D / len(chain)
            pts = W[m][:, :3, :3] * shells[m] + W[m][:, :3, 3:4]  # columns: the three shell vertices
            for a, path in chain:
                arm = float(np.linalg.norm(pts - W[a][:, :3, 3:4], axis=1).max())
                if path == "rotation":
                    b = 180.0 if arm <= 0 else float(np.degrees(2 * np.arcsin(min(1.0, share / (2 * arm)))))
                elif path == "scale":
                    b = np.inf if arm <= 0 else share / arm
                else:
                    p = self.reference.nodes[a].parent
                    sigma = 1.0
                    if p is not None and p in W:  # the parent's largest world stretch
                        sigma = float(np.linalg.norm(W[p][:, :3, :3], 2, axis=(1, 2)).max())
                    b = share / max(sigma, 1e-12)
                out[(a, path)] = min(out.get((a, path), np.inf), b)
        return out


def _shells(reference: Scene, opts: ReduceOptions) -> dict:

    if opts.shell_distance is not None:
        return {i: float(opts.shell_distance) for i in range(len(reference.nodes))}
    return default_shell_distances(reference)


def _reduce_with_distance(job: _AnimationJob, shells: dict, D: float) -> tuple[list[ChannelSearch], dict]:
    """Reduce under the world-space bound, keeping the valid result with the fewest keys.

    Rounds: the first-order budgets are reduced and every node's shell error
    measured. Over ``D``: the budgets on that node's chain shrink in proportion
    (at worst to zero, i.e. every key). Within ``D``: each budget grows by the
    slack of the nodes below it; a growth that overshoots is bisected
    (geometrically) against the last valid budgets.
    """
    base = job.distance_bounds(shells, D)
    chains = job.chains()
    below: dict = {}
    for m, chain in chains.items():
        for k in chain:
            below.setdefault(k, []).append(m)
    scale = {k: 1.0 for k in base}
    cache: dict = {}
    target = D * (1.0 - GREEDY_MARGIN)
    best = None   # (keys, scale) of the best valid round
    failed = None  # scale of the last overshooting loosening
    for rnd in range(MAX_ROUNDS):
        works = job.run(job.bounds(scale, base), cache)
        dist = job.node_distances(works, shells)
        bad = {m: e for m, (e, _) in dist.items() if e > target}
        if bad and best is None:  # not valid yet: tighten
            for m, e in bad.items():
                factor = 0.0 if rnd >= MAX_ROUNDS - 2 else 0.8 * target / e
                for k in chains.get(m, []):
                    if k in scale:
                        scale[k] = min(scale[k], scale[k] * factor)
            continue
        if not bad:
            keys = sum(w.track.keys for w in works if w.track is not None)
            if best is None or keys <= best[0]:
                best = (keys, dict(scale))
            if failed is None:  # grow by the slack below each channel
                grow = {}
                for k in scale:
                    slack = min((target / max(dist[m][0], 1e-300) for m in below.get(k, []) if m in dist),
                                default=1.0)
                    grow[k] = min(LOOSEN_CAP, max(1.0, 0.9 * slack))
                if max(grow.values(), default=1.0) <= 1.05:
                    break
                scale = {k: scale[k] * grow[k] for k in scale}
                continue
        else:
            failed = dict(scale)
        lo = best[1]
        if max((failed[k] / lo[k] for k in lo if lo[k] > 0), default=1.0) <= 1.1:
            break
        scale = {k: float(np.sqrt(lo[k] * failed[k])) for k in lo}
    if best is not None and best[1] != scale:
        works = job.run(job.bounds(best[1], base), cache)
        dist = job.node_distances(works, shells)
    over = [m for m, (e, _) in dist.items() if e > D]
    if over and job.same:  # below float32 resolution: the source chain itself is exact
        revert = {k for m in over for k in chains.get(m, [])}
        for ch, w in zip(job.anim.channels, works):
            if (ch.node, ch.path) in revert and w.action != "kept":
                w.action, w.track, w.reason = "kept", w.src, "resolution"
                w.verify(np.zeros(0))
        dist = job.node_distances(works, shells)
    for w in works:
        e = dist.get(w.ch.node, (0.0, None))[0]
        if e > D and w.ch.path in ("rotation", "translation", "scale"):
            w.within = False
    return works, dist


def _parts(reference: Scene, anim: Animation, ref_anim: Animation, same: bool):
    """``(channel indices, animation part, reference part)`` to reduce independently.

    The whole animation, unless ``measure`` samples it per root subtree
    (:func:`tweenkit.measurement.metrics.splits_by_subtree`, decided by the reference
    alone); then one part per subtree, so each part's dense set and its
    verification are exactly the ones ``measure`` will use.
    """

    if not splits_by_subtree(reference, channel_map(ref_anim)):
        return [(list(range(len(anim.channels))), anim, ref_anim)]
    groups: dict[int, list[int]] = {}
    for i, ch in enumerate(anim.channels):
        groups.setdefault(root_of(reference, ch.node), []).append(i)
    parts = []
    for root, idx in groups.items():
        part = Animation(anim.name, anim.index, [anim.channels[i] for i in idx], [], dict(anim.source))
        ref_part = part if same else Animation(
            ref_anim.name, ref_anim.index, [c for c in ref_anim.channels if root_of(reference, c.node) == root],
            [], dict(ref_anim.source))
        parts.append((idx, part, ref_part))
    return parts


# --------------------------------------------------------------------------- public API

def reduce_scene(scene: Scene, options: ReduceOptions = DEFAULTS, *,
                 reference: Scene | None = None) -> tuple[Scene, ReduceSummary]:
    """Reduce the keys of ``scene``'s animations within ``options``' bounds of ``reference``.

    ``reference`` (default: ``scene`` itself) holds the curves the bound is
    measured against; its animations are matched to ``scene``'s by name, then
    index, and its nodes must be ``scene``'s (a resampled scene and its
    source qualify). The candidate keys are ``scene``'s. Returns the new
    scene and a :class:`ReduceSummary`; nothing is printed or raised for an
    unmet bound (see ``ChannelReduction.within_bound``).
    """
    opts = options.validated()
    same = reference is None or reference is scene
    reference = scene if reference is None else reference
    scene.check_animation_names(opts.animations)
    summary = ReduceSummary(opts)
    shells = _shells(reference, opts) if opts.max_distance is not None else None
    summary.notes.extend(geometry_notes(reference))
    tally = NoteTally()
    out = []
    for anim in scene.animations:
        if not anim.selected(opts.animations) or not anim.channels:
            out.append(anim)
            if anim.channels:
                tally.add("not selected; written unchanged", f"animation {anim.label!r}", "animation")
            continue
        ref_anim = anim if same else counterpart(reference.animations, anim)
        if ref_anim is None:
            raise UsageError(f"{reference.path}: no animation matches {anim.label!r} of {scene.path}")
        works, dist = [None] * len(anim.channels), {}

        def reduce_part(p):   # root subtrees share nothing: they run on threads
            job = _AnimationJob(scene, reference, p[1], p[2], opts, same)
            if opts.max_distance is not None:
                got, d = _reduce_with_distance(job, shells, opts.max_distance)
            else:
                got, d = job.run(job.bounds(), {}), {}
            for w in got:
                w.release()   # now: the samples of every part would otherwise live until the last ends
            return got, d

        parts = _parts(reference, anim, ref_anim, same)
        for (idx, _, _), (got, d) in zip(parts, in_threads(reduce_part, parts)):
            dist.update(d)
            for i, w in zip(idx, got):
                works[i] = w
        if opts.max_distance is not None:
            summary.distances[anim.label] = max((e for e, _ in dist.values()), default=0.0)
        channels = []
        for ch, w in zip(anim.channels, works):
            if w.track is not None:
                channels.append(ch.with_track(w.track))
            unit = PATH_BOUND.get(ch.path, (None, "value"))[1]
            summary.channels.append(ChannelReduction(
                animation=anim.label, animation_index=anim.index, node=scene.node_name(ch.node),
                node_index=ch.node, path=ch.path, where=ch.where,
                interpolation_in=ch.track.interpolation,
                interpolation_out=None if w.track is None else w.track.interpolation,
                action=w.action, keys_in=ch.track.keys, keys_out=0 if w.track is None else w.track.keys,
                bound=w.bound if w.bound is None or np.isfinite(w.bound) else None, unit=unit,
                max_error=w.max_error, error_time=w.error_time, within_bound=w.within,
                max_distance=dist[ch.node][0] if ch.node in dist else None))
            label = f"{ch.where} ({scene.node_name(ch.node)} {ch.path})"
            if w.reason == "spline":
                tally.add("CUBICSPLINE kept unchanged; LINEAR keys within the bound would outnumber its keys",
                          label)
            elif w.reason == "resolution":
                tally.add("kept unchanged; the bound is below what float32 keys can reproduce", label)
        out.append(anim.with_channels(channels))
    summary.notes.extend(tally.lines())
    return scene.replace_animations(out), summary

