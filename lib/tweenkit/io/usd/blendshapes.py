"""glTF morph targets <-> UsdSkel blend shapes (``convert``).

glTF → USD: a mesh node with morph targets (not skinned) becomes a ``SkelRoot`` prim (it keeps
the node's xformOps) holding the minimal skeleton UsdSkel needs to apply blend shapes: a
``Skeleton`` with one joint ``root`` at identity (bind and rest), marked
``customData["tweenkit:morphSkeleton"]``, to which each primitive's ``UsdGeom.Mesh`` is bound
rigidly (joint 0, weight 1). Each morph target of a primitive is a ``UsdSkel.BlendShape`` child
of its Mesh (``offsets`` = POSITION deltas, ``normalOffsets`` = NORMAL deltas, every point, no
``pointIndices``); the Mesh lists them in ``skel:blendShapes`` (tokens ``target_<k>``) and
``skel:blendShapeTargets``. Each glTF animation with a ``weights`` channel on the node gets a
``SkelAnimation`` with ``blendShapes`` (the same tokens) and ``blendShapeWeights`` (float[] time
samples at the channel's keys; linear, as glTF's LINEAR weights). The glTF ``weights`` of the
mesh and of the node are kept in customData (``tweenkit:gltfWeights``) and are the animations'
default. TANGENT deltas have no BlendShape field and are not converted (a note says so).

USD → glTF: a Mesh's BlendShapes become the primitive's ``targets`` (offsets expanded where
``pointIndices`` names a subset), and the ``blendShapeWeights`` of a SkelAnimation bound to (or
marked for) its skeleton become the node's ``weights`` channel.
"""
from __future__ import annotations

import numpy as np

from tweenkit.errors import InputError, UsageError
from tweenkit.io.usd.write import set_time_samples, time_codes
from tweenkit.model.curves import Track

#: Skeleton customData marking the one-joint skeleton a rigid morph mesh is bound to (it is
#: no glTF skin and its joint is no node on the way back).
MORPH_SKELETON_KEY = "tweenkit:morphSkeleton"
#: customData on a Mesh or node prim: its glTF ``weights`` (the rest weights).
WEIGHTS_KEY = "tweenkit:gltfWeights"


def target_tokens(count: int) -> list[str]:
    """The blend shape names of a mesh with ``count`` morph targets."""
    return [f"target_{k}" for k in range(count)]


def define_minimal_skeleton(pxr, stage, path):
    """The one-joint Skeleton at ``path`` (identity bind and rest) that rigidly binds a morph
    mesh, so UsdSkel applies its blend shapes."""
    UsdSkel, Vt, Gf = pxr.UsdSkel, pxr.Vt, pxr.Gf
    skel = UsdSkel.Skeleton.Define(stage, path)
    skel.GetPrim().SetCustomDataByKey(MORPH_SKELETON_KEY, True)
    skel.CreateJointsAttr(Vt.TokenArray(["root"]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    UsdSkel.BindingAPI.Apply(skel.GetPrim())
    return skel


def define_blend_shapes(pxr, stage, mesh, targets: list[dict], notes: list[str], where: str) -> None:
    """BlendShape children of UsdGeom.Mesh ``mesh`` for glTF ``targets`` (each
    ``{"POSITION": (V, 3) deltas, "NORMAL": (V, 3) or None, "TANGENT": bool}``) and the Mesh's
    ``skel:blendShapes`` / ``skel:blendShapeTargets`` (SkelBindingAPI already applied)."""
    UsdSkel, Vt = pxr.UsdSkel, pxr.Vt
    tokens = target_tokens(len(targets))
    paths = []
    for tok, t in zip(tokens, targets):
        shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(tok))
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(t["POSITION"], dtype=np.float32)))
        if t.get("NORMAL") is not None:
            shape.CreateNormalOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(t["NORMAL"],
                                                                                     dtype=np.float32)))
        paths.append(shape.GetPath())
    if any(t.get("TANGENT") for t in targets):
        notes.append(f"{where}: morph target TANGENT deltas not converted (a BlendShape has none)")
    binding = UsdSkel.BindingAPI(mesh.GetPrim())
    binding.CreateBlendShapesAttr(Vt.TokenArray(tokens))
    binding.CreateBlendShapeTargetsRel().SetTargets(paths)


def define_weight_samples(pxr, sa, track, count: int, rest, tcps: float) -> np.ndarray:
    """A glTF ``weights`` track (``count`` weights per key; None: none) as SkelAnimation
    ``sa``'s ``blendShapes`` and ``blendShapeWeights`` time samples (``rest``, the glTF rest
    weights, as the default); returns the time codes."""
    Vt = pxr.Vt
    sa.CreateBlendShapesAttr(Vt.TokenArray(target_tokens(count)))
    attr = sa.CreateBlendShapeWeightsAttr()
    attr.Set(Vt.FloatArray([float(x) for x in rest]))
    if track is None:
        return np.zeros(0)
    codes = time_codes(track.times, tcps)
    values = np.ascontiguousarray(np.asarray(track.values, dtype=np.float32).reshape(len(codes), count))
    set_time_samples(pxr, attr, codes, (Vt.FloatArray.FromNumpy(v) for v in values))
    return codes


def rest_weights(raw: dict, node_index: int, count: int) -> list[float]:
    """The glTF rest weights of a node: its own ``weights``, else its mesh's, else zeros."""
    node = raw["nodes"][node_index]
    w = node.get("weights") or raw["meshes"][node["mesh"]].get("weights") or [0.0] * count
    return [float(x) for x in w]


# ---------------------------------------------------------------------------------------------
# USD -> glTF


def mesh_blend_shapes(pxr, prim, n_points: int, file) -> tuple[list[str], list[tuple]]:
    """The blend shape tokens of Mesh ``prim`` and, per token, ``(offsets (V, 3), normal offsets
    (V, 3) or None)`` over all ``n_points`` points ([] and [] when it has none)."""
    UsdSkel = pxr.UsdSkel
    binding = UsdSkel.BindingAPI(prim)
    tokens = binding.GetBlendShapesAttr().Get() if binding.GetBlendShapesAttr() else None
    if not tokens:
        return [], []
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    if len(targets) != len(tokens):
        raise UsageError(f"{file}: {prim.GetPath()}: {len(tokens)} skel:blendShapes for {len(targets)} "
                         "skel:blendShapeTargets")
    out = []
    for path in targets:
        shape = UsdSkel.BlendShape(prim.GetStage().GetPrimAtPath(path))
        offsets = np.array(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        normals = shape.GetNormalOffsetsAttr().Get() if shape.GetNormalOffsetsAttr().HasAuthoredValue() else None
        normals = None if normals is None else np.array(normals, dtype=np.float64).reshape(-1, 3)
        indices = shape.GetPointIndicesAttr().Get() if shape.GetPointIndicesAttr().HasAuthoredValue() else None
        full = []
        for values in (offsets, normals):
            if values is None:
                full.append(None)
                continue
            if indices is not None:
                idx = np.array(indices, dtype=np.int64)
                if len(idx) != len(values) or (len(idx) and (idx.min() < 0 or idx.max() >= n_points)):
                    raise UsageError(f"{file}: {path}: pointIndices do not match the offsets or the points")
                dense = np.zeros((n_points, 3))
                dense[idx] = values
                values = dense
            if len(values) != n_points:
                raise UsageError(f"{file}: {path}: {len(values)} offsets for {n_points} points")
            full.append(values)
        out.append((full[0], full[1]))
    return [str(t) for t in tokens], out


def weight_track(pxr, anim_prim, tokens: list[str], seconds, file) -> Track | None:
    """The ``weights`` track of a mesh with blend shapes ``tokens`` in SkelAnimation
    ``anim_prim`` (None when the animation has no weights for all of them); ``seconds(codes)``
    turns its time codes into seconds (the document's rate, and the reader's checks)."""
    sa = pxr.UsdSkel.Animation(anim_prim)
    names = [str(t) for t in (sa.GetBlendShapesAttr().Get() or [])]
    if not names or not set(tokens) <= set(names):
        return None
    attr = sa.GetBlendShapeWeightsAttr()
    codes = attr.GetTimeSamples()
    if not codes:
        return None
    cols = [names.index(t) for t in tokens]
    values = []
    for c in codes:
        v = attr.Get(c)
        if v is None or len(v) != len(names):
            raise InputError(file, str(attr.GetPath()), f"sample at {c} holds {0 if v is None else len(v)} "
                                                        f"weights for {len(names)} blendShapes")
        values.append(np.array(v, dtype=np.float64)[cols])
    return Track(seconds(np.asarray(codes, dtype=np.float64)), np.stack(values), "LINEAR", False)
