"""Compact output with a guaranteed bound: the core of ``tweenkit reduce --compact``.

The smallest file this module knows how to make whose error, measured the way ``tweenkit
compare`` measures it (:func:`tweenkit.measurement.metrics.measure`), stays within the
user's bounds (degrees for rotations, scene units for translations and the world-space
shell distance, a ratio for scales, weight units):

1. **Keys.** :func:`tweenkit.operations.reduce.reduce_scene` at :func:`key_share` of every
   bound (:data:`KEY_SHARE`, 0.8, for rotation bounds of 0.14° and up, down to 0.5 below). The rest of each bound is left to quantization. (Keys of a smooth curve grow
   like ``bound^-1/2`` while each halving of a quantization step costs a bit per value,
   so most of the budget goes to the keys: 0.8 minimizes ``keys x bits`` for 12-bit
   values. On the corpus bakes the share hardly matters, 0.5 to 0.9 within 2 % in bytes,
   because there the third layout below wins.)
2. **Bits per channel.** Each LINEAR or STEP channel is stored through an
   EXT_meshopt_compression filter at the fewest bits whose error *at its keys*, added to
   the error the key removal left (the two add at most: each metric is a distance), fits
   the channel's bound: rotations through the QUATERNION filter (4..16 bits per stored
   component), translations and scales through EXPONENTIAL (mantissa bits; of the
   exponent modes ``shared_component`` and ``shared_vector``, the one that encodes
   smaller), weights through EXPONENTIAL per value. The search runs every bit depth over
   all keys of a path at once (numpy, one pass per depth). A channel without a bound
   (``max_translation`` off, weights without ``max_weight``) is stored losslessly (float32,
   no filter), and so is a CUBICSPLINE channel (written as float32).
3. **Layout,** per animation, whichever of :data:`LAYOUTS` encodes to fewer bytes: the
   reduced keys on their own times; the reduced keys on the union of their times (one
   shared time track; values at the new times are the reduced curves' own, so the curve
   does not change); or, for the channels the reduction thinned, every source key again,
   on one time track, with the whole bound left to quantization (meshopt's codec stores
   the small deltas of a uniform bake in far fewer bits than a few irregular keys).
   Times are stored losslessly (filter NONE). The writer packs all tracks of one filter
   and element size into one compressed bufferView (:func:`meshopt_track.pack`).
4. **Verification.** The stored values are decoded from the very bytes the file will hold
   (:func:`tweenkit.io.compression.meshopt.decode` on each stream, checked equal to what the
   filter said it stores), and the whole scene is measured against the source with
   ``compare``'s metrics. A channel over its bound gets more bits (rotations one, the others
   two); a node over ``max_distance`` gets more bits on every stored channel of its chain to
   the root; after :data:`MAX_ROUNDS` rounds what still fails is stored losslessly, which
   leaves only the key removal's error (at most :data:`KEY_SHARE` of the bound). So the
   bound holds on the bytes written, by check. A QUATERNION-filtered rotation must meet
   its bound with :data:`DECODER_SLACK_DEG` (0.007°) to spare: another conforming decoder
   may round each component one unit differently from tweenkit's.

Checks per path: rotation ``max_angle_deg`` (degrees); translation ``compare``'s
``max_value_error`` (largest component difference, scene units); scale the same difference
against ``max_scale`` times the smallest ``max(|s|, 1e-6)`` of the source channel's keys (a
sufficient test of the relative bound); weights ``max_weight_error``; ``max_distance`` each
node's world-space shell error. The skinned-vertex metric is not a bound here.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io.compression import meshopt_filter_encode as F
from tweenkit.io.compression import meshopt_track as MT
from tweenkit.model.curves import Track
from tweenkit.model.scene import Animation, Scene
from tweenkit.operations.reduce import BOUNDS, reduce_scene
from tweenkit.operations.reduce_channel import SCALE_FLOOR

#: The share of each bound the key removal may spend; quantization gets the rest.
KEY_SHARE = 0.8
#: The fewest of it: below ~0.1° a rotation bound leaves quantization too little at 0.8.
MIN_KEY_SHARE = 0.5
#: The rotation error quantization needs room for, in degrees: four times the decoder slack
#: (about what 14-bit QUATERNION keys cost, with a decoder's rounding).
QUANT_ROOM_DEG = 0.028
#: Key-error target of the bit search, as a share of the quantization budget: the curve
#: between quantized keys strays a little further than the keys do.
KEY_MARGIN = 0.9
#: Verification rounds (a measure each) before what still fails is stored losslessly.
MAX_ROUNDS = 5
#: Bit depths tried per filter.
ROTATION_BITS = tuple(range(4, 17))
MANTISSA_BITS = tuple(range(2, 25))
#: Exponent modes tried for translations and scales.
EXP_MODES = ("shared_component", "shared_vector")
#: The QUATERNION filter's decoding is float maths, and the spec lets a decoder's result
#: differ by one unit in 32767 per component (meshoptimizer's SIMD path does, on ~0.1 % of
#: values, against tweenkit's): a rotation so stored must meet its bound with this much to
#: spare, 2 asin(2 / 32767) (all four components a unit off), so the bound holds in any
#: conforming decoder, not only in tweenkit's.
DECODER_SLACK_DEG = float(np.degrees(2 * np.arcsin(2 / 32767)))
#: A shared time track is weighed only while it at most doubles the values stored: one
#: time per key saved cannot pay for more (and the guard bounds the memory it takes).
UNION_GROWTH = 2.0
LOSSLESS = None
BOUNDED = ("rotation", "translation", "scale", "weights")


def keyed(opts):
    """``opts`` (:class:`~tweenkit.operations.reduce.ReduceOptions`) with every bound at
    :func:`key_share` of itself: the key removal's part, the rest left to quantization."""
    share = key_share(opts.max_angle_deg)
    return replace(opts, **{k: (None if getattr(opts, k) is None else getattr(opts, k) * share)
                            for k in BOUNDS})


def key_share(max_angle_deg: float | None) -> float:
    """The share of each bound the key removal gets: :data:`KEY_SHARE`, less where the
    rotation bound is tight, so quantization keeps :data:`QUANT_ROOM_DEG` (never below
    :data:`MIN_KEY_SHARE`). On the corpus's Girl at 0.0356° that is 0.5 and 20 % fewer bytes
    than 0.8; on bounds of 0.14° and up it is 0.8."""
    if max_angle_deg is None or max_angle_deg <= 0:
        return KEY_SHARE
    return float(np.clip(1.0 - QUANT_ROOM_DEG / max_angle_deg, MIN_KEY_SHARE, KEY_SHARE))


@dataclass
class ChannelStorage:
    """How one channel is stored: ``filter`` (``QUATERNION``, ``EXPONENTIAL`` or ``NONE``),
    ``bits`` per stored value (None when lossless), ``mode`` (EXPONENTIAL's exponent mode),
    and ``error``: its measured error after storage in its path's unit (see the module
    docstring)."""

    filter: str
    bits: int | None
    mode: str | None
    error: float | None = None


# --------------------------------------------------------------------------- bits

def _key_errors(path: str, keys: np.ndarray, decoded: np.ndarray) -> np.ndarray:
    """Per-key error of ``decoded`` against ``keys`` in the path's unit."""
    decoded = decoded.astype(np.float64)   # float32 norms would cost ~0.03° near identity
    if path == "rotation":
        a = keys / np.linalg.norm(keys, axis=1, keepdims=True)
        b = decoded / np.linalg.norm(decoded, axis=1, keepdims=True)
        dot = np.clip(np.abs(np.einsum("ij,ij->i", a, b)), 0.0, 1.0)
        return np.degrees(2.0 * np.arccos(dot))
    diff = np.abs(decoded - keys)
    if path == "translation":
        return np.linalg.norm(diff, axis=1)
    if path == "scale":
        return (diff / np.maximum(np.abs(keys), SCALE_FLOOR)).max(axis=1)
    return diff.max(axis=1)


def _filter(path: str, values: np.ndarray, bits: int, mode: str, segments=None) -> F.Filtered:
    """The filter of ``path`` over ``values`` (several tracks back to back from ``segments``)."""
    if path == "rotation":
        return F.quaternion(values, bits)
    return F.exponential(values, bits, "separate" if path == "weights" else mode, segments)


def _fewest_bits(path: str, tracks: list[np.ndarray], budgets: np.ndarray, mode: str) -> np.ndarray:
    """Per track (``(keys, width)`` values of one path), the fewest bits whose key error is
    within its budget; -1 where no depth is (lossless storage). All tracks are searched at
    once: each round runs one filter pass per distinct depth under test, over the keys of the
    tracks testing it. The first pass, at the deepest depth, finds the tracks no depth serves
    and calibrates the rest: a quantization error halves per bit, so ``d + log2(e_d /
    budget)`` is each track's first probe, and then the bracket it leaves is bisected (the
    error falls as the bits grow). Most tracks settle in the probe and its neighbour: three
    passes over all keys instead of a dozen."""
    depths = ROTATION_BITS if path == "rotation" else MANTISSA_BITS
    out = np.full(len(tracks), -1, np.int64)
    if not tracks:
        return out
    if path == "weights":   # separate exponents carry over zeros within a track: one at a time
        for i, v in enumerate(tracks):
            out[i] = _fewest_one(path, v, budgets[i], depths, mode)
        return out
    def errors_at(members: np.ndarray, depth: int) -> np.ndarray:
        v = np.concatenate([tracks[i] for i in members]).astype(np.float64)
        starts = np.cumsum([0] + [len(tracks[i]) for i in members[:-1]])
        return np.maximum.reduceat(_key_errors(path, v, _filter(path, v, depth, mode, starts).decoded), starts)

    every = np.arange(len(tracks))
    top = len(depths) - 1
    e_top = errors_at(every, depths[-1])
    ok_top = e_top <= budgets
    lo = np.zeros(len(tracks), np.int64)
    hi = np.full(len(tracks), top, np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        guess = top + np.ceil(np.log2(np.where(e_top > 0, e_top, 1e-300) / np.maximum(budgets, 1e-300)))
    probe = np.clip(np.nan_to_num(guess, nan=0, neginf=0, posinf=top), 0, top).astype(np.int64)
    passed_probe = np.zeros(len(tracks), bool)
    for round_ in range(64):
        live = np.flatnonzero(ok_top & (lo < hi))
        if not len(live):
            break
        # the calibrated probe, then the depth next to it on the side still open, then bisection
        if round_ == 0:
            mid = np.clip(probe[live], lo[live], hi[live])
        elif round_ == 1:
            mid = np.where(passed_probe[live], hi[live] - 1, lo[live])
        else:
            mid = (lo[live] + hi[live]) // 2
        for m in np.unique(mid):
            members = live[mid == m]
            passed = errors_at(members, depths[m]) <= budgets[members]
            hi[members[passed]] = m
            lo[members[~passed]] = m + 1
            if round_ == 0:
                passed_probe[members] = passed
    out[ok_top] = np.asarray(depths)[lo[ok_top]]
    return out


def _fewest_one(path: str, v: np.ndarray, budget: float, depths, mode: str) -> int:
    v = v.astype(np.float64)
    lo, hi = 0, len(depths) - 1
    if _key_errors(path, v, _filter(path, v, depths[hi], mode).decoded).max() > budget:
        return -1
    while lo < hi:   # the error falls as the bits grow: bisect the depths
        mid = (lo + hi) // 2
        if _key_errors(path, v, _filter(path, v, depths[mid], mode).decoded).max() <= budget:
            hi = mid
        else:
            lo = mid + 1
    return depths[lo]


# --------------------------------------------------------------------------- storage

def _encode(path: str, values: np.ndarray, bits: int | None, mode: str | None) -> MT.CompressedView:
    """The compressed view of one track (its stream is encoded only when asked for)."""
    return MT.encode_track(path, values, bits, mode or "shared_vector")


def _store(track: Track, path: str, bits, mode) -> tuple[Track, ChannelStorage]:
    view = _encode(path, _rows(path, track.values), bits, mode)
    storage = ChannelStorage(view.filtered.filter, bits, mode if view.filtered.filter == "EXPONENTIAL"
                             and path != "weights" else None)
    return MT.store(track, view), storage


def _storable(ch) -> bool:
    """Whether a channel can be stored through a filter: LINEAR or STEP, finite values of its
    path's width (weights: any number of targets), not a KHR_animation_pointer target."""
    t = ch.track
    return (ch.path in BOUNDED and ch.pointer is None and t.interpolation in ("LINEAR", "STEP")
            and (ch.path == "weights" or t.values.shape[1] == MT.PATHS[ch.path][0])
            and bool(np.isfinite(t.values).all()))


def _rows(path: str, values) -> np.ndarray:
    """A track's values as the filter takes them: ``(keys, width)``, weights one per row."""
    return np.asarray(values, np.float64).reshape(-1, MT.PATHS[path][0])


# --------------------------------------------------------------------------- the scene

@dataclass
class _Plan:
    """Per channel key ``(animation index, channel position)``: bits (None: lossless) and mode."""
    bits: dict
    modes: dict


#: The layouts :func:`_smallest_layout` weighs per animation.
LAYOUTS = ("reduced keys, own times", "reduced keys, one time track", "every source key, one time track")


def _source_keys(source: Scene, reduced: Scene, summary) -> Scene:
    """``reduced`` with each *reduced* channel back on its source keys (constant and dropped
    channels stay as the reduction left them): on a dense bake, uniform keys delta-encode far
    better than the few irregular keys a reduction keeps."""
    src = {(a.index, c.node, c.path): c.track for a in source.animations for c in a.channels}
    action = {(c.animation_index, c.node_index, c.path): c.action for c in summary.channels}
    anims = []
    for a in reduced.animations:
        chans = [c.with_track(src[(a.index, c.node, c.path)]) if action.get((a.index, c.node, c.path)) == "reduced"
                 and (a.index, c.node, c.path) in src else c for c in a.channels]
        anims.append(a.with_channels(chans))
    return reduced.replace_animations(anims)


def _packed_size(outputs) -> int:
    """Bytes of the compressed streams the writer writes for ``outputs``, pairs of a track's
    output view and its times: the views and each distinct time array (lossless, as the
    writer encodes them), packed as it packs them."""
    views, seen = [], set()
    for view, times in outputs:
        views.append(view)
        key = np.asarray(times, "<f4").tobytes()
        if key not in seen:
            seen.add(key)
            views.append(MT.encode_times(times))
    return MT.packed_size(views)


def _written_size(stored: Scene) -> int:
    """:func:`_packed_size` of the stored tracks of ``stored``."""
    return _packed_size((s.output, c.track.times) for a in stored.animations for c in a.channels
                        if (s := MT.stored(c.track)) is not None)


def _encoded_size(anim: Animation, plan: "_Plan") -> int:
    """:func:`_packed_size` of ``anim``'s channels stored as ``plan`` says."""
    return _packed_size((_encode(c.path, _rows(c.path, c.track.values), plan.bits[(anim.index, i)],
                                 plan.modes.get((anim.index, i))), c.track.times)
                        for i, c in enumerate(anim.channels) if (anim.index, i) in plan.bits)


def _smallest_layout(source: Scene, reduced: Scene, summary, key_errors: dict, opts):
    """Per animation, the :data:`LAYOUTS` entry whose first encoding is smallest: the scene
    so laid out, its bit plan, and how many animations took each layout. A layout no
    animation can take (no shared track worth building) is not planned."""
    dense = _source_keys(source, reduced, summary)
    dense_errors = {(c.animation_index, c.node_index, c.path): 0.0 if c.action == "reduced" else c.max_error
                    for c in summary.channels}
    shared, dense_shared = _shared(reduced), _shared(dense)
    variants = [(0, reduced, key_errors)]
    if shared is not None:
        variants.append((1, shared, key_errors))
    if dense_shared is not None:
        variants.append((2, dense_shared, dense_errors))
    plans = [_initial_plan(v, errs, opts) for _, v, errs in variants]
    anims, plan, taken = [], _Plan({}, {}), [0] * len(LAYOUTS)
    for n, a in enumerate(reduced.animations):
        sizes = [_encoded_size(v.animations[n], p) for (_, v, _), p in zip(variants, plans)]
        pick = int(np.argmin(sizes))
        taken[variants[pick][0]] += 1
        anims.append(variants[pick][1].animations[n])
        p = plans[pick]
        plan.bits.update({k: v for k, v in p.bits.items() if k[0] == a.index})
        plan.modes.update({k: v for k, v in p.modes.items() if k[0] == a.index})
    names = ", ".join(f"{t} {name}" for t, name in zip(taken, LAYOUTS) if t)
    return reduced.replace_animations(anims), plan, names


def _shared(scene: Scene) -> Scene | None:
    """``scene`` with each animation on one time track where that is worth building; None
    when no animation is."""
    anims = [_union_times(a) for a in scene.animations]
    if all(a is None for a in anims):
        return None
    return scene.replace_animations([u or a for u, a in zip(anims, scene.animations)])


def _union_times(anim: Animation) -> Animation | None:
    """``anim`` with every storable channel on the union of their key times, or None when
    that changes nothing (they already share one time array)."""
    chans = [c for c in anim.channels if _storable(c)]
    if len(chans) < 2:
        return None
    t = np.unique(np.concatenate([c.track.times for c in chans]).astype(np.float32)).astype(np.float64)
    keys = sum(c.track.keys for c in chans)
    if all(c.track.keys == len(t) for c in chans) or len(t) * len(chans) > UNION_GROWTH * keys:
        # the same layout, or one whose extra values outweigh any time track saved (channels
        # keyed on times of their own, as mocap takes are): not worth building
        return None
    out = []
    for c in anim.channels:
        if _storable(c):
            v = c.track.evaluate(t).astype(np.float32)
            c = c.with_track(Track.trusted(t, v, c.track.interpolation, c.track.rotation, c.track.meta))
        out.append(c)
    return anim.with_channels(out)


def _initial_plan(reduced: Scene, key_errors: dict, options) -> _Plan:
    """The fewest bits per storable channel from its remaining budget at the keys."""
    plan = _Plan({}, {})
    for path in BOUNDED:
        bound = options.bound(path)
        items = [((a.index, i), c) for a in reduced.animations for i, c in enumerate(a.channels)
                 if c.path == path and _storable(c)]
        if not items:
            continue
        if bound is None and not (options.max_distance is not None and path != "weights"):
            for k, _ in items:
                plan.bits[k] = LOSSLESS
            continue
        if bound is None:   # only the world-space bound: start at a depth the verification refines
            for k, _ in items:
                plan.bits[k], plan.modes[k] = (12 if path == "rotation" else 14), EXP_MODES[0]
            continue
        spare = DECODER_SLACK_DEG if path == "rotation" else 0.0
        budgets = np.array([(bound - spare - key_errors.get((k[0], c.node, path), 0.0)) * KEY_MARGIN
                            for k, c in items])
        values = [_rows(path, c.track.values) for _, c in items]
        best = None   # one exponent mode per path: the one whose tracks pack smaller
        for mode in (EXP_MODES if path in ("translation", "scale") else (EXP_MODES[1],)):
            bits = [None if b < 0 else int(b) for b in _fewest_bits(path, values, budgets, mode)]
            size = MT.packed_size([_encode(path, v, b, mode) for v, b in zip(values, bits)])
            if best is None or size < best[0]:
                best = (size, bits, mode)
        for (k, _), b in zip(items, best[1]):
            plan.bits[k], plan.modes[k] = b, best[2]
    return plan


def _stored_scene(reduced: Scene, plan: _Plan) -> tuple[Scene, dict]:
    anims, storage = [], {}
    for a in reduced.animations:
        chans = []
        for i, c in enumerate(a.channels):
            k = (a.index, i)
            if k in plan.bits:
                track, storage[k] = _store(c.track, c.path, plan.bits[k], plan.modes.get(k))
                c = c.with_track(track)
            chans.append(c)
        anims.append(a.with_channels(chans))
    return reduced.replace_animations(anims), storage


def _bump(plan: _Plan, k, path: str) -> None:
    b = plan.bits.get(k)
    if b is None:
        return
    top = ROTATION_BITS[-1] if path == "rotation" else MANTISSA_BITS[-1]
    step = 1 if path == "rotation" else 2
    plan.bits[k] = b + step if b + step <= top else LOSSLESS


def _scale_floor(source: Scene) -> dict:
    """(animation index, node) -> the smallest ``max(|s|, floor)`` of the source's scale keys."""
    out = {}
    for a in source.animations:
        for c in a.channels:
            if c.path == "scale":
                out[(a.index, c.node)] = float(np.maximum(np.abs(np.asarray(c.track.values)), SCALE_FLOOR).min())
    return out


def _overs(report, options, floors: dict, slack: set) -> tuple[set, set]:
    """Channels ``(animation index, node, path)`` over their bound, and nodes
    ``(animation index, node)`` over ``max_distance``; the rotations in ``slack`` (stored
    through the QUATERNION filter) must also leave :data:`DECODER_SLACK_DEG`."""
    over, far = set(), set()
    for c in report.channels:
        key = (c.animation_index, c.node_index, c.path)
        bound = options.bound(c.path)
        if bound is not None:
            if c.path == "rotation":
                e = c.max_angle_deg
                if e is not None and key in slack:
                    e += DECODER_SLACK_DEG
            elif c.path == "weights":
                e = c.max_weight_error
            else:
                e = c.max_value_error
                if c.path == "scale":
                    bound = bound * floors.get((c.animation_index, c.node_index), 1.0)
            if e is not None and e > bound:
                over.add(key)
        if options.max_distance is not None and c.max_distance is not None and c.max_distance > options.max_distance:
            far.add((c.animation_index, c.node_index))
    return over, far


def _chain(scene: Scene, node: int) -> set[int]:
    out, seen = set(), 0
    while node is not None and 0 <= node < len(scene.nodes) and seen <= len(scene.nodes):
        out.add(node)
        node, seen = scene.nodes[node].parent, seen + 1
    return out


def compact_scene(scene: Scene, options):
    """Reduce and store ``scene`` compactly within ``options``' bounds
    (:class:`~tweenkit.operations.reduce.ReduceOptions`); returns the new scene, whose
    compressible tracks carry their :class:`~tweenkit.io.compression.meshopt_track.Stored`,
    and the :class:`~tweenkit.operations.reduce.ReduceSummary`, whose channels carry their
    storage and stored error (``storage``), and whose ``notes`` say what the verification did."""
    opts = options.validated()
    if scene.format != "gltf":
        raise UsageError(f"{scene.path}: compact output writes glTF animation; this is a {scene.format} scene")
    reduced, summary = reduce_scene(scene, keyed(opts))
    summary.options = opts
    key_errors = {(c.animation_index, c.node_index, c.path): c.max_error for c in summary.channels}
    candidate, plan, names = _smallest_layout(scene, reduced, summary, key_errors, opts)
    stored, storage, rounds = verified(scene, candidate, plan, summary, opts)
    summary.notes.append(
        f"compact: {len(storage)} channel(s) stored through EXT_meshopt_compression "
        f"({summary.stored_bytes:,} bytes of animation data, times included); layouts: {names}; verified on the decoded "
        f"bytes in {rounds} measure(s)")
    return stored, summary


def verified(scene: Scene, candidate: Scene, plan: "_Plan", summary, opts):
    """Store ``candidate`` as ``plan`` says, measure it against ``scene`` with ``compare``'s
    metrics and add bits where a bound is missed (step 4 of the module docstring) until it
    holds; the channels of ``summary`` get their storage and error. Returns the stored scene,
    the storage per channel key and how many measures it took."""
    from tweenkit.measurement.metrics import measure

    floors = _scale_floor(scene)
    by_key = {(a.index, c.node, c.path): (a.index, i) for a in candidate.animations
              for i, c in enumerate(a.channels)}
    paths = {(a.index, i): c.path for a in candidate.animations for i, c in enumerate(a.channels)}
    rounds = 0
    while True:
        stored, storage = _stored_scene(candidate, plan)
        report = measure(scene, stored, shell_distance=opts.shell_distance, skinned=False,
                         world=opts.max_distance is not None)
        rounds += 1
        quaternion = {(a.index, c.node, c.path) for a in stored.animations for c in a.channels
                      if (s := MT.stored(c.track)) is not None and s.output.filtered.filter == "QUATERNION"}
        over, far = _overs(report, opts, floors, quaternion)
        bump = {by_key[k] for k in over if k in by_key and plan.bits.get(by_key[k]) is not None}
        for ai, node in far:
            chain = _chain(scene, node)
            bump |= {(a.index, i) for a in candidate.animations if a.index == ai
                     for i, c in enumerate(a.channels) if c.node in chain and plan.bits.get((a.index, i)) is not None}
        if not bump:
            break
        for k in bump:
            if rounds > MAX_ROUNDS:
                plan.bits[k] = LOSSLESS
            else:
                _bump(plan, k, paths[k])
    errors = {(c.animation_index, c.node_index, c.path): c for c in report.channels}
    for c in summary.channels:
        k = by_key.get((c.animation_index, c.node_index, c.path))
        s = storage.get(k)
        e = errors.get((c.animation_index, c.node_index, c.path))
        if s is not None and e is not None:
            s.error = (e.max_angle_deg if c.path == "rotation" else
                       e.max_weight_error if c.path == "weights" else e.max_value_error)
        c.storage = s
        bound = opts.bound(c.path)
        if bound is not None:   # the user's bound (the keys were reduced at a share of it)
            c.bound = bound
            final = s.error if s is not None and s.error is not None else c.max_error
            c.within_bound = c.within_bound or (final is not None and final <= bound)
        if e is not None and opts.max_distance is not None:
            c.max_distance = e.max_distance
    if opts.max_distance is not None:
        for a in candidate.animations:
            summary.distances[a.label] = max((c.max_distance for c in report.channels
                                              if c.animation_index == a.index), default=0.0)
    summary.stored_bytes = _written_size(stored)
    return stored, storage, rounds


def plan_from(scene: Scene, precision) -> "_Plan":
    """A plan storing every storable channel of ``scene`` as ``precision(animation, channel)``
    says: ``(bits, mode)`` (bits None: lossless), or None to leave the channel as float32."""
    plan = _Plan({}, {})
    for a in scene.animations:
        for i, c in enumerate(a.channels):
            got = precision(a, c) if _storable(c) else None
            if got is not None:
                plan.bits[(a.index, i)], plan.modes[(a.index, i)] = got
    return plan


def store(scene: Scene, plan: "_Plan") -> Scene:
    """``scene`` stored as ``plan`` says, without measuring (the caller measures)."""
    return _stored_scene(scene, plan)[0]
