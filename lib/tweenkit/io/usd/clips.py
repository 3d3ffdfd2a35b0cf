"""Several glTF animations in one USD stage: a variant set ``animation`` on the root prim.

A USD stage has one timeline, and a glTF file may hold several clips. ``convert`` writes a
file with two or more animations as a variant set ``animation`` on ``/Root`` (the
defaultPrim) with one variant per glTF animation, in glTF order, the first selected:

* each variant holds its clip's ``xformOp`` time samples (and, for the ops another clip
  animates, this clip's rest value as the default: an opinion outside the variant would be
  stronger than every variant's samples), and each Skeleton's ``skel:animationSource``
  (that clip's SkelAnimation, or no target when the clip does not move the skeleton);
* every SkelAnimation prim is defined outside the variants, so all clips are always on the
  stage (and can be bound or retargeted directly);
* the root prim's ``customData["tweenkit:clips"]`` maps each variant to its glTF animation
  index, and inside each variant ``customData`` carries the clip's glTF name and index
  (``tweenkit:animation``, ``tweenkit:gltfAnimation``), as a one-clip stage does outside.

Why a variant set: usdview (the Metadata tab) and Omniverse (the Property panel's Variants)
list a variant set and switch it in one click, and the switch recomposes the whole clip,
Xforms and skeletons together, on the stage's one timeline; a stage opened by any other
tool plays the selected clip. Several SkelAnimations with one bound would leave the other
clips of plain Xforms nowhere to go, and value clips retime one animation rather than
choose between several. start/endTimeCode (stage-wide metadata) span every clip.

The way back (:func:`read_clips`) selects each variant in the session layer, reads the
Xform channels as the stage then composes, and restores the selection.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import replace

from tweenkit.errors import InputError
from tweenkit.io.usd.stage import XFORM_ANIMATION

#: The variant set holding one variant per glTF animation.
VARIANT_SET = "animation"
#: Root customData: {variant name: glTF animation index}.
CLIPS_KEY = "tweenkit:clips"


def author_variants(root_prim, clips: list[tuple[str, int]], author) -> None:
    """The variant set ``animation`` on ``root_prim``: one variant per ``(name, glTF index)`` of
    ``clips`` (names are valid identifiers, unique), each filled by ``author(k)`` for clip
    ``k`` while the edit target is inside that variant. The first clip is selected."""
    vset = root_prim.GetVariantSets().AddVariantSet(VARIANT_SET)
    for k, (name, _) in enumerate(clips):
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            author(k)
    vset.SetVariantSelection(clips[0][0])
    root_prim.SetCustomDataByKey(CLIPS_KEY, {name: int(index) for name, index in clips})


def clip_variants(stage) -> list[str]:
    """The variants of a stage :func:`author_variants` wrote, in glTF order ([] for others)."""
    root = stage.GetDefaultPrim()
    if not root:
        return []
    clips = root.GetCustomDataByKey(CLIPS_KEY)
    vset = root.GetVariantSets().GetVariantSet(VARIANT_SET) if root.GetVariantSets().HasVariantSet(VARIANT_SET) \
        else None
    if not clips or vset is None:
        return []
    have = set(vset.GetVariantNames())
    return [name for name, _ in sorted(clips.items(), key=lambda kv: int(kv[1])) if name in have]


@contextmanager
def selected(pxr, stage, variant: str):
    """``stage`` composed with ``variant`` of the root's ``animation`` set selected (in the
    session layer; the selection is cleared again afterwards)."""
    root = stage.GetDefaultPrim()
    session = stage.GetSessionLayer()
    with pxr.Usd.EditContext(stage, session):
        root.GetVariantSets().GetVariantSet(VARIANT_SET).SetVariantSelection(variant)
    try:
        yield
    finally:
        with pxr.Usd.EditContext(stage, session):
            root.GetVariantSets().GetVariantSet(VARIANT_SET).ClearVariantSelection()


#: Reading the clips recomposes the stage once per variant and reads every prim it composes:
#: variants × prims prim readings (~1–5 ms each). A file tweenkit convert wrote holds an
#: opinion in each variant for each prim a clip animates, so honest files stay far below one
#: reading per :data:`READING_BYTES` bytes of their layers; :data:`MIN_READINGS` are always allowed.
READING_BYTES = 16
MIN_READINGS = 10_000
#: customData nested deeper than this (dictionaries in dictionaries) is refused.
MAX_CUSTOM_DEPTH = 100


def read_clips(pxr, scene, xform_animation):
    """``scene`` (a USD scene) with its Xform animation replaced by one per clip variant, each
    named ``xformOps`` with ``source["variant"]`` set and ``source["custom"]`` the root prim's
    customData in that variant (keys as ``GetCustomDataByKey`` takes them: ``"tweenkit:clips"``);
    unchanged for a stage without clips.

    ``xform_animation(scene)`` reads the Xform channels of the stage as it composes now
    (:func:`tweenkit.io.usd.read.xform_animation`). Raises :class:`InputError` naming the root
    prim when variants × prims is out of proportion to the file (:data:`READING_BYTES`) or its
    customData nests deeper than :data:`MAX_CUSTOM_DEPTH`."""
    stage = scene.document.stage
    variants = clip_variants(stage)
    if not variants:
        return scene
    _check_proportion(scene.path, stage, len(variants))
    others = [a for a in scene.animations if a.name != XFORM_ANIMATION]
    clips = []
    for v in variants:
        with selected(pxr, stage, v):
            anim = xform_animation(scene)
            root = stage.GetDefaultPrim()
            custom = dict(_flat(root.GetCustomData(), scene.path, str(root.GetPath())))
        if anim.channels or anim.passthrough:
            source = dict(anim.source, variant=v, custom=custom)
            name = custom.get("tweenkit:animation")  # the clip's glTF name, for matching
            if name is not None:
                source["source_name"] = str(name)
            clips.append(replace(anim, index=len(clips), source=source))
    return scene.replace_animations(clips + others)


def _layer_bytes(stage) -> int:
    """The size in bytes of the files behind the stage's layers (a package counts once)."""
    files = {layer.realPath.split("[")[0] for layer in stage.GetUsedLayers()
             if not layer.anonymous and layer.realPath}
    total = 0
    for f in files:
        try:
            total += os.stat(f).st_size
        except OSError:
            pass  # gone since it was read: it adds nothing
    return total


def _check_proportion(path, stage, n_variants: int) -> None:
    """Refuse before the first recomposition when the clip readings outgrow the file."""
    prims = sum(1 for _ in stage.Traverse())
    readings = n_variants * prims
    size = _layer_bytes(stage)
    allowed = max(MIN_READINGS, size // READING_BYTES)
    if readings > allowed:
        raise InputError(path, str(stage.GetDefaultPrim().GetPath()),
                         f"{n_variants} clip variants × {prims} prims would recompose the stage {n_variants} "
                         f"times ({readings} prim readings), out of proportion to its {size} bytes of layers "
                         f"(at most {allowed}: one per {READING_BYTES} bytes, or {MIN_READINGS})")


def _flat(d: dict, file=None, prim: str = ""):
    """A nested customData dictionary as ``(key path, value)`` pairs, keys joined by ``:``, depth
    first in key order. Iterative (a stack of iterators), so no nesting depth exhausts Python's
    stack; a dictionary nested deeper than :data:`MAX_CUSTOM_DEPTH` raises :class:`InputError`
    naming ``file`` and ``prim``."""
    stack = [("", iter(d.items()))]
    while stack:
        prefix, items = stack[-1]
        for k, v in items:
            if isinstance(v, dict):
                if len(stack) >= MAX_CUSTOM_DEPTH:
                    key = f"{prefix}{k}"
                    raise InputError(file, prim, f"customData nests dictionaries more than {MAX_CUSTOM_DEPTH} "
                                                 f"deep (at {key[:80] + '...' if len(key) > 80 else key!r})")
                stack.append((f"{prefix}{k}:", iter(v.items())))
                break
            yield f"{prefix}{k}", v
        else:
            stack.pop()
