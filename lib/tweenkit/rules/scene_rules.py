"""Scene rules (glTF or USD): what the validator leaves open, read from a loaded scene
(:class:`SceneContext`): hemisphere flips, zero-length paths, redundant keys, key density,
gaps, channel ranges, USD Euler jumps and time-code rate."""
from __future__ import annotations

from functools import partial

import numpy as np

from tweenkit.model.arrays import median
from tweenkit.rules.data import (
    TrackColumns,
)
from tweenkit.rules.framework import (
    CUBIC_SAMPLES,
    GAP_FACTOR,
    TIME_TOLERANCE,
    ZERO_PATH_TOLERANCE,
    Rule,
    at_text,
    fmt_g,
    span_text,
)

# ---------------------------------------------------------------------------------------------
# Scene rules


class SceneContext:
    """A loaded scene (glTF or USD) and the target fps of a check (None: not known).

    ``items`` lists ``(animation, channel)`` in rule order; :attr:`cols` holds the
    per-track arrays the rules share (:class:`~tweenkit.rules.data.TrackColumns`,
    indexed like ``items``), computed on first use.
    """

    def __init__(self, scene, fps: float | None = None):
        self.scene = scene
        self.fps = fps
        self.file = str(scene.path)
        self.items = [(anim, ch) for anim in scene.animations for ch in anim.channels]
        self._cols = None

    @property
    def cols(self):
        if self._cols is None:
            self._cols = TrackColumns([ch.track for _, ch in self.items])
        return self._cols

    def channels(self):
        return iter(self.items)

    def indexed(self, mask):
        """``(i, animation, channel)`` for the tracks where ``mask`` (per track) holds, in order."""
        for i in np.flatnonzero(mask).tolist():
            yield (i,) + self.items[i]

    def pointer(self, anim, ch, part: str = "output") -> str:
        """glTF: the sampler's ``input`` / ``output`` pointer; USD: the attribute path."""
        s = ch.track.meta.get("sampler") if isinstance(ch.track.meta, dict) else None
        if self.scene.format == "gltf" and s is not None:
            return f"/animations/{anim.index}/samplers/{s}/{part}"
        return ch.where

    def subject(self, anim, ch) -> str:
        i = ch.source.get("channel") if isinstance(ch.source, dict) else None
        tail = f" (channel {i})" if i is not None and self.scene.format == "gltf" else ""
        return f"{anim.label} / {self.scene.node_name(ch.node)} {ch.path}{tail}"

    def message(self, pointer: str, subject: str, text: str) -> str:
        return f"{self.file}: {pointer}: {subject}: {text}"

    def where(self, anim, ch, **kw) -> dict:
        return dict(animation=anim.label, node=self.scene.node_name(ch.node), channel=ch.where or None, **kw)


def _cubic_min_length(tr, chunk: int = 2048) -> np.ndarray:
    """Smallest length of the un-normalized Hermite curve per interval (sampled), ``(K-1,)``."""
    s = np.linspace(0, 1, CUBIC_SAMPLES + 1)[None, :, None]
    h00, h10, h01, h11 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
    out = []
    for a in range(0, tr.keys - 1, chunk):
        b = min(a + chunk, tr.keys - 1)
        td = np.diff(tr.times[a:b + 1])[:, None, None]
        p = (h00 * tr.values[a:b, None] + td * h10 * tr.out_tangents[a:b, None]
             + h01 * tr.values[a + 1:b + 1, None] + td * h11 * tr.in_tangents[a + 1:b + 1, None])
        out.append(np.min(np.linalg.norm(p, axis=2), axis=1))
    return np.concatenate(out) if out else np.zeros(0)


class OppositeHemispheres(Rule):
    code = "TWEENKIT_ROTATION_HEMISPHERE_FLIP"
    severity = "warning"
    description = "adjacent rotation keys in opposite hemispheres (dot < 0) spin nlerp players the long way"

    def check(self, ctx: SceneContext):
        cols = ctx.cols
        # The screen clears most tracks; the rest are checked here, in their stored dtype.
        for _, anim, ch in ctx.indexed(~cols.screened | cols.hemisphere_suspect):
            tr = ch.track
            if ch.path != "rotation" or tr.keys < 2 or tr.interpolation == "STEP":
                continue
            d = np.einsum("ij,ij->i", tr.values[1:], tr.values[:-1])
            bad = np.flatnonzero(d < 0)
            if len(bad):
                k = int(bad[0]) + 1
                p = ctx.pointer(anim, ch)
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"keys {k - 1}→{k}{span_text(tr.times, k - 1, k)} "
                                               f"are in opposite hemispheres (dot {d[k - 1]:.3g}); {len(bad)} such "
                                               f"pair(s) of {tr.keys - 1}"),
                                   pointer=p, **ctx.where(anim, ch, time=float(tr.times[k]), key=k))


class ThroughZero(Rule):
    code = "TWEENKIT_ROTATION_THROUGH_ZERO"
    severity = "warning"
    description = (f"a rotation's interpolation passes within {ZERO_PATH_TOLERANCE} of a zero-length quaternion "
                   "(antipodal LINEAR keys under nlerp; CUBICSPLINE tangents)")

    def check(self, ctx: SceneContext):
        cols = ctx.cols
        for _, anim, ch in ctx.indexed(~cols.screened | cols.through_zero_suspect):
            tr = ch.track
            if ch.path != "rotation" or tr.keys < 2 or tr.interpolation == "STEP":
                continue
            if tr.interpolation == "LINEAR":
                # Componentwise lerp between unit keys: smallest length sqrt((1 + dot) / 2) at the midpoint.
                d = np.einsum("ij,ij->i", tr.values[1:], tr.values[:-1])
                low = np.sqrt(np.clip((1 + d) / 2, 0, None))
                how = "antipodal keys: a componentwise lerp (nlerp) passes through zero at the midpoint"
            else:
                low = _cubic_min_length(tr)
                how = "the Hermite curve comes close to zero, where its normalized rotation is undefined"
            bad = np.flatnonzero(low < ZERO_PATH_TOLERANCE)
            if len(bad):
                k = int(bad[0])
                p = ctx.pointer(anim, ch)
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"between keys {k}→{k + 1}"
                                               f"{span_text(tr.times, k, k + 1)} the length falls to {low[k]:.3g}: {how}"
                                               + (f"; {len(bad)} such interval(s)" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.where(anim, ch, time=float(tr.times[k]), key=k))


def _per_animation(rule: Rule, ctx: SceneContext, hits: dict, what: str, saved: str | None = None):
    """One finding per animation for per-channel hits ``{id(anim): (anim, [(channel, keys saved, key, text)])}``:
    the message counts them and names the first (or the one that saves most). ``text`` may be
    a callable of no arguments: only the named hit's text is then formatted."""
    for anim, items in hits.values():
        if not items:
            continue
        ch, n, k, text = max(items, key=lambda x: x[1]) if saved else items[0]
        if callable(text):
            text = text()
        p = ctx.pointer(anim, ch, "input" if saved is None else "output")
        total = sum(x[1] for x in items)
        head = f"{len(items)} channel(s) {what}" + (f"; {total} {saved}" if saved else "")
        names = ", ".join(f"{ctx.scene.node_name(c.node)} {c.path}" for c, *_ in items[:4])
        names += f" and {len(items) - 4} more" if len(items) > 4 else ""
        yield rule.finding(ctx.message(p, ctx.subject(anim, ch), f"{text}; {head} in {anim.label} ({names})"),
                           pointer=p, **ctx.where(anim, ch, time=float(ch.track.times[k]), key=k))


class DuplicateKeys(Rule):
    code = "TWEENKIT_DUPLICATE_KEYS"
    severity = "info"
    description = "consecutive keys that repeat their neighbours add nothing to the curve and could be saved"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        cols = ctx.cols
        # Only a track with some key equal to its predecessor can repeat a neighbour.
        for i, anim, ch in ctx.indexed((cols.keys >= 3) & ~cols.constant & cols.any_same):
            tr = ch.track
            if tr.interpolation == "CUBICSPLINE":
                continue
            same = cols.same(i)
            if tr.interpolation == "STEP":
                redundant = np.flatnonzero(same) + 1  # a STEP key equal to the previous changes nothing
            else:
                redundant = np.flatnonzero(same[:-1] & same[1:]) + 1  # equal to both neighbours
            if len(redundant):
                k = int(redundant[0])
                hits.setdefault(id(anim), (anim, []))[1].append(
                    (ch, len(redundant), k, f"{len(redundant)} of {tr.keys} keys repeat their neighbours "
                                            f"(first: key {k}{at_text(tr.times, k)})"))
        yield from _per_animation(self, ctx, hits, "with repeated keys", "keys could be saved")


class ConstantTrack(Rule):
    code = "TWEENKIT_CONSTANT_TRACK"
    severity = "info"
    description = "every key of a channel holds the same value: one key would do"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        # Robot has 1,597 constant tracks of 1,806; the message names one per animation, so only
        # its text is formatted (the floats of span_text are most of this rule's cost).
        for _, anim, ch in ctx.indexed(ctx.cols.constant):
            tr = ch.track
            hits.setdefault(id(anim), (anim, []))[1].append((ch, tr.keys - 1, 0, partial(_constant_text, tr)))
        yield from _per_animation(self, ctx, hits, "hold one value", "keys could be saved")


def _constant_text(tr) -> str:
    return f"all {tr.keys} keys hold the same value{span_text(tr.times, 0, tr.keys - 1)}"


class DenserThanFps(Rule):
    code = "TWEENKIT_KEYS_DENSER_THAN_FPS"
    severity = "warning"
    description = "source keys are denser than the target fps: resampling drops motion between frames (aliasing)"

    def check(self, ctx: SceneContext):
        if not ctx.fps:
            return
        cols = ctx.cols
        med = cols.median_dt
        with np.errstate(divide="ignore", invalid="ignore"):
            fast = (cols.keys >= 3) & ~cols.constant & (med > 0) & (1.0 / med > ctx.fps * (1 + 1e-3))
        by_anim: dict = {}
        for i, anim, ch in ctx.indexed(fast):
            by_anim.setdefault(id(anim), (anim, []))[1].append((float(med[i]), ch))
        for anim, dense in by_anim.values():
            if dense:
                med, ch = min(dense, key=lambda x: x[0])
                p = ctx.pointer(anim, ch, "input")
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"keys every {med * 1000:.3g} ms (~{1 / med:.4g} "
                                               f"fps) are denser than the {ctx.fps:g} fps target: {ch.track.keys} keys "
                                               f"over {fmt_g(ch.track.end - ch.track.start)} s become about "
                                               f"{int((ch.track.end - ch.track.start) * ctx.fps) + 1} frames"
                                               + (f"; {len(dense)} channel(s) of {anim.label} are denser"
                                                  if len(dense) > 1 else "")),
                                   pointer=p, **ctx.where(anim, ch, time=float(ch.track.times[0]), key=0))


class LongGap(Rule):
    code = "TWEENKIT_LONG_KEY_GAP"
    severity = "warning"
    description = f"a gap between keys longer than {GAP_FACTOR:g}× the channel's median key spacing"

    def check(self, ctx: SceneContext):
        cols = ctx.cols
        with np.errstate(invalid="ignore"):
            gap = (cols.keys >= 4) & ~cols.constant & (cols.median_dt > 0) & \
                (cols.max_dt > GAP_FACTOR * cols.median_dt)
        for _, anim, ch in ctx.indexed(gap):
            tr = ch.track
            dt = np.diff(tr.times)
            med = median(dt)
            if med <= 0:
                continue
            k = int(np.argmax(dt))
            if dt[k] > GAP_FACTOR * med:
                n = int(np.sum(dt > GAP_FACTOR * med))
                p = ctx.pointer(anim, ch, "input")
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"keys {k}→{k + 1}{span_text(tr.times, k, k + 1)} "
                                               f"are {fmt_g(dt[k])} s apart, {dt[k] / med:.3g}× the median spacing "
                                               f"{fmt_g(med)} s" + (f"; {n} such gaps" if n > 1 else "")),
                                   pointer=p, **ctx.where(anim, ch, time=float(tr.times[k]), key=k))


class ChannelStartsLate(Rule):
    code = "TWEENKIT_CHANNEL_STARTS_AFTER_ANIMATION"
    severity = "info"
    description = "a channel's first key comes after its animation starts (players hold the first value until then)"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        for anim in ctx.scene.animations:
            start = anim.start
            for ch in anim.channels:
                tr = ch.track
                if tr.keys >= 2 and tr.start > start + TIME_TOLERANCE:
                    hits.setdefault(id(anim), (anim, []))[1].append(
                        (ch, 1, 0, f"key 0 at {fmt_g(tr.start)} s comes {fmt_g(tr.start - start)} s after the "
                                   f"animation starts at {fmt_g(start)} s"))
        yield from _per_animation(self, ctx, hits, "start late")


class ChannelEndsEarly(Rule):
    code = "TWEENKIT_CHANNEL_ENDS_BEFORE_ANIMATION"
    severity = "info"
    description = "a channel's last key comes before its animation ends (players hold the last value after it)"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        for anim in ctx.scene.animations:
            end = anim.end
            for ch in anim.channels:
                tr = ch.track
                if tr.keys >= 2 and tr.end < end - TIME_TOLERANCE:
                    k = tr.keys - 1
                    hits.setdefault(id(anim), (anim, []))[1].append(
                        (ch, 1, k, f"key {k} at {fmt_g(tr.end)} s comes {fmt_g(end - tr.end)} s before the "
                                   f"animation ends at {fmt_g(end)} s"))
        yield from _per_animation(self, ctx, hits, "end early")


_EULER_OPS = {"rotateX", "rotateY", "rotateZ", "rotateXYZ", "rotateXZY", "rotateYXZ", "rotateYZX",
              "rotateZXY", "rotateZYX"}


class UsdEulerJump(Rule):
    code = "TWEENKIT_USD_EULER_JUMP"
    severity = "warning"
    description = ("an authored USD rotate* op jumps 180° or more between samples: USD interpolates the angle "
                   "itself, so the in-between spins the long way")

    def check(self, ctx: SceneContext):
        if ctx.scene.format != "usd":
            return
        for anim, ch in ctx.channels():
            for op in getattr(ch.track, "ops", None) or ():
                if getattr(op, "op_type", None) not in _EULER_OPS or not getattr(op, "animated", False):
                    continue
                v = np.asarray(op.values, dtype=np.float64).reshape(len(op.times), -1)
                if len(v) < 2:
                    continue
                jump = np.degrees(np.abs(np.diff(v, axis=0)))
                bad = np.flatnonzero(np.any(jump >= 180.0 - 1e-9, axis=1))
                if not len(bad):
                    continue
                k = int(bad[0]) + 1
                worst = float(jump[k - 1].max())
                prim = ch.source.get("prim") if isinstance(ch.source, dict) else None
                p = f"{prim}.{op.name}" if prim else ch.where
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"{op.op_type} samples {k - 1}→{k}"
                                               f"{span_text(op.times, k - 1, k)} jump {worst:.4g}°; "
                                               f"{len(bad)} such jump(s)"),
                                   pointer=p, **ctx.where(anim, ch, time=float(op.times[k]), key=k))


class UsdTcpsNotAuthored(Rule):
    code = "TWEENKIT_USD_TCPS_NOT_AUTHORED"
    severity = "warning"
    description = "an animated USD stage has no authored timeCodesPerSecond (tools disagree on the fallback)"

    def check(self, ctx: SceneContext):
        scene = ctx.scene
        if scene.format != "usd" or not any(ch.track.keys >= 2 for _, ch in ctx.channels()):
            return
        doc = scene.document
        source = getattr(doc, "tcps_source", None)
        if source is not None:
            authored = "timeCodesPerSecond" in str(source)
        else:
            layer = getattr(doc, "root_layer", None)
            try:
                authored = bool(layer.HasTimeCodesPerSecond()) if layer is not None else True
            except Exception:  # noqa: BLE001 - an unexpected layer object: nothing to say
                authored = True
        if not authored:
            tcps = getattr(doc, "tcps", None)
            got = f"{source}: {tcps:g} time codes per second" if isinstance(tcps, (int, float)) and source \
                else "the fallback"
            yield self.finding(ctx.message("/", "stage", f"animated, but timeCodesPerSecond is not authored; "
                                           f"tweenkit used {got}"), pointer="/")
