"""The animation passes of :func:`tweenkit.io.convert.gltf_from_usd.gltf_from_usd`: Xform and
SkelAnimation samples -> glTF animations.

Times are seconds (``code / tcps``), rotations xyzw unit quaternions, unflipped into their
predecessor's hemisphere. The clips of one glTF animation (its SkelAnimations, its Xform
samples, its blend shape weights) become one again, keyed by the glTF index ``tweenkit
convert`` kept in customData and written in glTF order; a clip not from glTF sorts after them.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io.usd import blendshapes as B
from tweenkit.io.convert.gltf_buffer import f32
from tweenkit.io.convert.usd_from_gltf import ANIMATED_KEY, ANIMATION_INDEX_KEY, NAME_KEY, XFORM_ANIMATION_NAME_KEY
from tweenkit.io.usd.stage import XFORM_ANIMATION, quats_from_vt
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track

if TYPE_CHECKING:
    from tweenkit.io.convert.gltf_from_usd import _Out, _Skeletons, _Stage

#: glTF's channel order within one node of an animation.
PATH_ORDER = ("translation", "rotation", "scale", "weights")


def xform_clips(scene) -> list[tuple]:
    """Per Xform animation of ``scene`` (one, or one per clip variant): ``(customData getter of
    the clip's root, or None; {node: {path: Track}})``. Refuses (UsageError naming the op) a
    pass-through op and a track glTF would interpolate differently."""
    xanims = [a for a in scene.animations if a.name == XFORM_ANIMATION and (a.channels or a.passthrough)]
    xclips = []
    for anim in xanims:
        if anim.passthrough:
            p = anim.passthrough[0]
            raise UsageError(f"{scene.path}: {p.where}: {p.target!r} ({p.reason}) cannot be converted")
        per_node: dict[int, dict] = {}
        for ch in anim.channels:
            exact = type(ch.track) is Track and ch.track.interpolation in ("LINEAR", "STEP")
            if not exact and ch.path == "rotation":
                plain = _as_slerp(ch.track)
                exact, ch = plain is not None, ch if plain is None else ch.with_track(plain)
            if not exact:
                raise UsageError(f"{scene.path}: {ch.where}: this {ch.path} is not a sampled orient / translate / "
                                 "scale op (rotate or transform ops interpolate differently from glTF); give "
                                 "`fps` to sample it")
            per_node.setdefault(ch.node, {})[ch.path] = ch.track
        custom = anim.source.get("custom")  # a clip variant's root customData (io/usd/clips.py)
        xclips.append((custom.get if custom is not None else None, per_node))
    return xclips


def moved_nodes(xclips: list[tuple]) -> dict[int, dict]:
    """Every node any Xform animation moves: {node: {path: Track}}."""
    tracks: dict[int, dict] = {}
    for _, per_node in xclips:
        for node, per in per_node.items():
            tracks.setdefault(node, {}).update(per)
    return tracks


def resampled_skel_tracks(scene, resampled: bool) -> dict[tuple, Track]:
    """``--fps``: the resampled track of each joint channel, by (SkelAnimation prim, joint, path)."""
    return {(c.source["prim"], c.source["joint"], c.path): c.track for a in scene.animations
            for c in a.channels if resampled and c.source.get("kind") == "skel"}


def collect_clips(src: _Stage, skel: _Skeletons, out: _Out, xclips: list[tuple], resampled_skel: dict) -> dict:
    """The clips, {sort key: [name, {(output node, path): Track}]}: a SkelAnimation not from
    glTF is one of its own, Xform samples not from glTF join the first clip."""
    clips: dict[tuple, list] = {}
    _skel_clips(src, skel, out, clips, resampled_skel)
    _xform_clips_into(src, out, clips, xclips)
    _weight_clips(src, out, clips)
    return clips


def _skel_clips(src: _Stage, skel: _Skeletons, out: _Out, clips: dict, resampled_skel: dict) -> None:
    doc = src.scene.document
    for sp, result in _skel_animations(src.pxr, src.stage, skel.skels, skel.cache, doc.tcps, src.scene.path,
                                       src.notes, resampled_skel).items():
        for n, (key, name, chans) in enumerate(result):
            clip = clips.setdefault(key if key is not None else (1, sp, n), [name, {}])
            clip[1].update({(out.joint_gl[sp][j], path): tr for (j, path), tr in chans.items()})


def _xform_clips_into(src: _Stage, out: _Out, clips: dict, xclips: list[tuple]) -> None:
    dp = src.dp
    for get, per_node in xclips:
        if not per_node:
            continue
        x = {}
        for i, per in per_node.items():
            if i not in out.gl_index:
                raise UsageError(f"{src.scene.path}: {src.prims[i].GetPath()}: animated wrapper prim")
            for path, tr in per.items():
                x[(out.gl_index[i], path)] = tr
        get = get or (dp.GetCustomDataByKey if dp else (lambda key: None))
        key = clip_key(get, ANIMATION_INDEX_KEY)
        if key is None and clips:
            clips[min(clips)][1].update(x)
        else:
            name = clip_name(get, XFORM_ANIMATION_NAME_KEY)
            if key is None and name is None:
                name = "animation"
            clips.setdefault(key if key is not None else (1, "", 0), [name, {}])[1].update(x)


def _weight_clips(src: _Stage, out: _Out, clips: dict) -> None:
    """Blend shape weights: each morph mesh's SkelAnimations, as ``weights`` of its node."""
    for g, tokens, anim_prims in out.weight_sources:
        for ap in anim_prims:
            tr = B.weight_track(src.pxr, ap, tokens, src.scene.document.seconds, src.scene.path)
            if tr is not None:
                key = clip_key(ap.GetCustomDataByKey, ANIMATION_INDEX_KEY)
                clip = clips.setdefault(key if key is not None else (1, str(ap.GetPath()), 0),
                                        [clip_name(ap.GetCustomDataByKey, NAME_KEY) if key is not None
                                         else ap.GetName(), {}])
                clip[1][(g, "weights")] = tr


def animations_json(src: _Stage, out: _Out, clips: dict) -> list[dict]:
    """The glTF animations of ``clips`` in sort-key order, channels by node then
    :data:`PATH_ORDER`; float32 seconds, one time accessor per distinct time array."""
    animations = []
    time_acc: dict[bytes, int] = {}
    for _, (name, chans) in sorted(clips.items()):
        samplers, channels = [], []
        for (g, path), tr in sorted(chans.items(), key=lambda kv: (kv[0][0], PATH_ORDER.index(kv[0][1]))):
            samplers.append(_sampler(src, out, g, path, tr, time_acc))
            channels.append({"sampler": len(samplers) - 1, "target": {"node": g, "path": path}})
        animations.append({"samplers": samplers, "channels": channels})
        if name is not None:
            animations[-1]["name"] = name
    return animations


def _sampler(src: _Stage, out: _Out, g: int, path: str, tr, time_acc: dict[bytes, int]) -> dict:
    """One sampler: its time accessor (shared by equal float32 times) and its value accessor."""
    b = out.b
    times = f32(tr.times)
    if len(times) > 1 and np.any(np.diff(times) <= 0):
        raise UsageError(f"{src.scene.path}: time samples of {out.nodes[g]['name']!r} {path} collide in "
                         "float32 seconds")
    key = times.tobytes()
    if key not in time_acc:
        time_acc[key] = b.add(times, "SCALAR", 5126, None, minmax=True)
    vals = np.asarray(tr.values, dtype=np.float64)
    if path == "rotation":
        vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
    kind = {"rotation": "VEC4", "weights": "SCALAR"}.get(path, "VEC3")
    out_acc = b.add(f32(vals).reshape(len(times), -1) if path != "weights" else f32(vals).reshape(-1),
                    kind, 5126, None)
    return {"input": time_acc[key], "output": out_acc, "interpolation": tr.interpolation}


def _as_slerp(track):
    """A rotation op stack's track as a LINEAR :class:`Track` when glTF evaluates it exactly,
    else None: at most one op moves and it is an ``orient`` (slerped, as glTF LINEAR), the
    other ops hold one value, time samples or not (Blender's UsdSkel export writes static
    ``rotateXYZ`` ops as samples of one value). A constant rotation on either side of a
    slerp keeps it a slerp, so the composed keys are the curve."""
    ops = getattr(track, "ops", None)
    if not ops:
        return None
    moving = [op for op in ops if op.animated and not np.all(op.values == op.values[:1])]
    if len(moving) > 1 or (moving and moving[0].op_type != "orient"):
        return None
    return Track(track.times, track.values, "LINEAR", True, meta=dict(track.meta))


def _skel_animations(pxr, stage, skels, cache, tcps, file, notes, resampled=None):
    """glTF-side animations of each skeleton: {skeleton path: [(sort key, name, {(joint, path): Track})]}."""
    out = {}
    anim_prims = [p for p in stage.Traverse() if p.IsA(pxr.UsdSkel.Animation)]
    for sp, info in skels.items():
        chosen = _skeleton_animations(pxr, sp, info, cache, anim_prims)
        if not chosen:
            continue
        slot = {j: i for i, j in enumerate(info["joints"])}
        result = []
        for prim in chosen:
            chans = _joint_tracks(pxr, prim, slot, tcps, file, resampled or {})
            if chans:
                result.append((clip_key(prim.GetCustomDataByKey, ANIMATION_INDEX_KEY),
                               clip_name(prim.GetCustomDataByKey, NAME_KEY), chans))
        out[sp] = result
    return out


def _skeleton_animations(pxr, sp: str, info: dict, cache, anim_prims: list) -> list:
    """The SkelAnimations of skeleton ``sp``: the one bound to it, then those ``tweenkit
    convert`` marked as its other clips."""
    chosen = []
    q = cache.GetSkelQuery(pxr.UsdSkel.Skeleton(info["prim"]))
    aq = q.GetAnimQuery() if q else None
    if aq:
        chosen.append(aq.GetPrim())
    for p in anim_prims:
        if p.GetCustomDataByKey("tweenkit:skeleton") == sp and p not in chosen:
            chosen.append(p)
    return chosen


def _joint_tracks(pxr, prim, slot: dict[str, int], tcps: float, file, resampled: dict) -> dict:
    """{(joint slot, path): LINEAR Track} of one SkelAnimation: each attribute's samples (or
    its one default value, at time 0), for the skeleton's joints (only the channels the glTF
    had, when it came from one); ``--fps``: the resampled track instead."""
    sa = pxr.UsdSkel.Animation(prim)
    tokens = [str(j) for j in (sa.GetJointsAttr().Get() or [])]
    chans = {}
    keyed = prim.GetCustomDataByKey(ANIMATED_KEY)  # from glTF: exactly its channels
    keyed = None if keyed is None else {path: {int(k) for k in v} for path, v in keyed.items()}
    for attr, path in ((sa.GetRotationsAttr(), "rotation"), (sa.GetTranslationsAttr(), "translation"),
                       (sa.GetScalesAttr(), "scale")):
        if keyed is not None and path not in keyed:
            continue
        samples = _attr_samples(attr, path, tokens, file)
        if samples is None:
            continue
        codes, data = samples
        times = np.array([0.0 if c is None else c for c in codes]) / tcps
        for k, tok in enumerate(tokens):
            if tok not in slot or (keyed is not None and k not in keyed[path]):
                continue
            vals = data[:, k]
            if path == "rotation":
                vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
            tr = resampled.get((str(prim.GetPath()), tok, path))
            if tr is not None:  # --fps: the resampled track of this joint
                vals = np.asarray(tr.values, dtype=np.float64)
                vals = Q.unflip(Q.normalize(vals, return_mask=True)[0]) if path == "rotation" else vals
                chans[(slot[tok], path)] = Track(tr.times, vals, "LINEAR", path == "rotation")
                continue
            chans[(slot[tok], path)] = Track(times, vals, "LINEAR", path == "rotation")
    return chans


def _attr_samples(attr, path: str, tokens: list[str], file):
    """``(time codes, values (K, J, C))`` of a SkelAnimation attribute (codes ``[None]``: its
    default value only; quaternions xyzw), None when it has no value; UsageError when a
    sample's length is not the joint count."""
    codes = attr.GetTimeSamples()
    if not codes:
        value = attr.Get()
        if value is None:
            return None
        codes, values = [None], [value]
    else:
        values = [attr.Get(c) for c in codes]
    arrays = []
    for c, v in zip(codes, values):
        if v is None or len(v) != len(tokens):
            raise UsageError(f"{file}: {attr.GetPath()}: sample at {c} holds "
                             f"{0 if v is None else len(v)} values for {len(tokens)} joints")
        arrays.append(quats_from_vt(v) if path == "rotation" else np.array(v, dtype=np.float64))
    return codes, np.stack(arrays)


def clip_key(get, key: str):
    """The glTF index a converted prim keeps under customData ``key`` (``get``: the prim's
    ``GetCustomDataByKey``), as a sort key (None: not from glTF)."""
    value = get(key)
    return None if value is None else (0, int(value))


def clip_name(get, key: str) -> str | None:
    """The name a converted prim keeps under customData ``key`` (None: none)."""
    value = get(key)
    return None if value is None else str(value)
