"""``convert``: glTF -> USD and USD -> glTF, keys as they are (no resampling unless ``fps``).

What becomes what (anything else is refused with a :class:`~tweenkit.errors.UsageError`
naming the JSON pointer or prim path, and nothing is written):

* **Nodes <-> Xforms.** Each node of the glTF default scene becomes a
  ``UsdGeom.Xform`` under one wrapper prim ``/Root`` (the defaultPrim; wrapper
  prims carry ``customData["tweenkit"]["wrapper"] = true`` and are dropped on
  the way back). Its transform is ``xformOp:translate`` (float3),
  ``xformOp:orient`` (quatf; Gf is real-first, converted here) and
  ``xformOp:scale`` (float3) in that order, rest values as defaults and keys
  as time samples; a static ``matrix`` node gets one ``xformOp:transform``.
  Names become valid prim names (``Tf.MakeValidIdentifier``; ``_1``, ``_2`` …
  for siblings that collide); the glTF name is kept in
  ``customData["gltfName"]`` (nothing for a node without one) and used on the
  way back. The glTF indices of nodes, joints, meshes, skins and animations,
  the unnamed nodes and the children lists are kept in customData too, so
  glTF -> USD -> glTF gives back the same nodes in the same order, the same
  hierarchy and names (:mod:`tweenkit.io.gltf.order`).
* **Time.** timeCodesPerSecond is 24 (or ``fps``); a key at ``t`` seconds is the
  time code ``t * tcps``, a double (fractional when needed; snapped to four
  decimals when that reads back within half a float32 step, as in the USD writer), so
  keys land where they were whatever the source rate. start/endTimeCode
  span the keys; upAxis Y, metersPerUnit 1, framesPerSecond = tcps.
* **Curves.** glTF LINEAR rotations are slerped on the short arc; USD slerps
  ``orient`` and SkelAnimation quaternions, and keys are unflipped
  (neighbours with a positive dot) so both evaluate one curve. CUBICSPLINE
  has no USD equivalent: it needs ``fps`` (:func:`tweenkit.resample` first);
  STEP (held per attribute) has none at all and is refused. From USD, only sampled ``orient`` /
  ``translate`` / ``scale`` ops and SkelAnimations are exact; animated Euler and
  ``transform`` ops need ``fps`` (Euler ops holding one value, even as time
  samples, beside at most one animated orient are exact: ``_as_slerp``).
* **Rigid meshes.** Each triangle primitive becomes a ``UsdGeom.Mesh`` child
  ``<node>/mesh_<k>``: points, faceVertexCounts, faceVertexIndices, vertex
  normals, ``primvars:st`` (v flipped: USD's origin is bottom-left), extent,
  ``subdivisionScheme = "none"``. Back in glTF, a transform-less childless
  Mesh is a primitive of its parent node (otherwise a node of its own):
  POSITION (min/max), NORMAL, TEXCOORD_0, indices; faceVarying values are
  de-indexed per corner and polygons fanned.
* **Skins <-> UsdSkel.** Each glTF skin becomes a ``SkelRoot`` (under the
  joints' common parent) holding a ``Skeleton`` (joint paths; bindTransforms
  = inverse(inverseBindMatrices); restTransforms = the joints' local rest
  matrices; the nodes between skin joints are joints too), one
  ``SkelAnimation`` per glTF animation (only the joints it moves, rotations
  quatf[], translations float3[], scales half3[] at the union of the channel
  key times — exact, a slerp/lerp split at its own values is the same curve;
  an attribute no channel animates is one default value; which joint has
  which channel in ``customData["tweenkit"]["animated"]``; the first bound
  as ``skel:animationSource``, each marked with
  ``customData["tweenkit"]["skeleton"]``), and the skinned meshes with
  SkelBindingAPI (``skel:skeleton``, ``primvars:skel:jointIndices`` /
  ``jointWeights``, vertex interpolation). A rigid mesh hanging off a joint
  becomes a rigid skin (one joint, weight 1, constant interpolation,
  ``geomBindTransform`` = bind · local) and comes back as a child of that
  joint. From USD, every Skeleton's joints become nodes, each skinned Mesh a
  skinned primitive (geomBindTransform baked into the points) and each
  SkelAnimation bound to (or marked for) a skeleton an animation.
* **Several animations** (:mod:`tweenkit.io.usd.clips`): one USD stage has one
  timeline, so two or more glTF animations become the variant set ``animation``
  on ``/Root``, one variant per clip (its xformOp samples and each Skeleton's
  ``skel:animationSource``), the first selected; every SkelAnimation prim is
  outside the variants. From USD, each variant of such a stage is one
  animation again, by its glTF name.
* **Morph targets** (:mod:`tweenkit.io.usd.blendshapes`): a rigid mesh node with
  targets is a ``SkelRoot`` holding a one-joint identity Skeleton the meshes are
  rigidly bound to; each target is a ``UsdSkel.BlendShape`` (offsets, normal
  offsets), the weights channels are SkelAnimation ``blendShapeWeights``. From
  USD, blend shapes become targets and ``blendShapeWeights`` weights channels.
* **Axes.** A USD stage that is not Y-up in metres gets a root node
  ``usd_stage_axes`` carrying the rotation / scale to glTF's frame.

Refused: KHR_animation_pointer channels, STEP samplers, morph targets on skinned
meshes, non-triangle primitives, skins sharing joints, joints with meshes,
nodes under joints with meshes below them (childless rigid meshes are carried, and
mesh-less subtrees such as ``*_end`` leaf bones become joints no vertex is bound to),
``.usdz`` output.
Not converted (a note says so): materials, cameras; non-Mesh gprims become
empty nodes.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from tweenkit.budget import animation_where, check, curves
from tweenkit.errors import InputError, OutputError, UsageError
from tweenkit.io import input_format, output_format
from tweenkit.io.files.atomic import WriteResult, guard_targets
from tweenkit.io.convert.gltf_from_usd import gltf_from_usd
from tweenkit.io.gltf.write import write_document
from tweenkit.io.usd.diagnostics import captured, tf_error_text
from tweenkit.io.convert.usd_output import write_usd_from_gltf
from tweenkit.io.usd.read import every_clip
from tweenkit.io.usd.stage import pxr_modules
from tweenkit.operations.repair import repair_notes
from tweenkit.pipelines.inputs import load_checked
from tweenkit.pipelines.request import Request
from tweenkit.values import Options
from tweenkit.operations.resample import ResampleOptions, resample


@dataclass(frozen=True)
class ConvertOptions(Options):
    """The options of ``convert``: ``fps``, resample every animation to this rate first
    (frames per second; also the USD timeCodesPerSecond); None keeps the keys as they are."""

    fps: float | None = None

    #: How each field is validated (:func:`tweenkit.values.validated`): ``fps`` as a resample's.
    CHECKS: ClassVar[dict] = {"fps": ResampleOptions.CHECKS["fps"]}


def run(request: Request, progress=None) -> WriteResult:
    """The convert pipeline (:func:`tweenkit.pipelines.request.run`): ``request.input`` into
    ``request.output``, in the other format."""
    if request.output is None:
        raise UsageError("give `output` OUTPUT, the file in the other format")
    return convert(request.input, request.output, request.options.fps, request.loading.force)


def convert(input_path, output_path, fps: float | None = None, force: bool = False) -> WriteResult:
    """Convert ``input_path`` (glTF or USD) to ``output_path`` (the other format).

    ``fps``: resample every animation to this rate first (and use it as the
    USD timeCodesPerSecond); ``None`` keeps the keys as they are. The input is
    read as every command reads it (:func:`tweenkit.pipelines.inputs.load_checked`): spec
    errors are refused, or with ``force`` repaired where they have one repair.
    """

    src, dst = Path(input_path), Path(output_path)
    out_fmt = output_format(dst)
    in_fmt = input_format(src)   # by extension, else by content (a .vrma is a glTF)
    if in_fmt == out_fmt:
        raise UsageError(f"{dst}: convert goes between glTF and USD; for {in_fmt} -> {in_fmt} use "
                         "`tweenkit resample`")
    guard_targets([dst], sources=[src])  # before the work; staging guards every file again
    if out_fmt == "usd" and dst.suffix.lower() == ".usdz":
        raise UsageError(f"{dst}: .usdz output is not supported by convert; write .usda or .usdc")
    resampling = None
    if fps is not None:
        resampling = ResampleOptions(fps=fps).validated()   # before the input is read

    scene, repairs = load_checked(src, force=force)
    scene = every_clip(scene)  # a USD stage with clip variants: one Xform animation per clip
    if resampling is not None and scene.animations:
        scene, _ = resample(scene, resampling)

    for anim in scene.animations:  # every key becomes a time sample (a Python value) before the write
        n = sum(c.track.keys * curves(c.track, c.path) for c in anim.channels)
        check(src, animation_where(anim), n, "time samples to write", "convert with a lower `fps`", held=True)

    pxr = pxr_modules()
    with captured() as diag:  # USD's own messages: one error line or one note, never stderr
        try:
            if out_fmt == "usd":
                # Made in memory or in a private temporary folder (never next to ``dst``), then
                # written atomically (the extension picks the format; .usdc is streamed).
                result = WriteResult(*write_usd_from_gltf(pxr, scene, fps, dst))
            else:
                gltf, blob, notes = gltf_from_usd(scene, resampled=fps is not None)
                result = WriteResult(write_document(gltf, blob, dst), notes)
        except pxr.Tf.ErrorException as exc:
            if out_fmt == "usd":
                raise OutputError(f"{dst}: cannot write: USD failed while building the stage: "
                                  f"{tf_error_text(exc)}") from None
            raise InputError(src, "", f"USD cannot read it: {tf_error_text(exc)}") from None
    result.notes[:0] = repair_notes(repairs)
    result.notes.extend(diag.notes(f"converting {src.name}"))
    return result


