"""UsdSkel -> the joint nodes and SkelAnimation channels of :mod:`tweenkit.io.usd.read`.

Joint transforms are column-vector 4×4 matrices; rotations xyzw unit quaternions (Vt quaternion
arrays convert as x, y, z, w: Gf stores the imaginary part first), times seconds through the
builder (``b.times``). A SkelAnimation's joints are the nodes of the skeleton bound to it,
matched by joint path; joints it names that the skeleton lacks get nodes of their own.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tweenkit.errors import InputError
from tweenkit.io.usd.blendshapes import weight_track
from tweenkit.io.usd.stage import gf_matrix_to_numpy
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.model.scene import Animation

if TYPE_CHECKING:
    from tweenkit.io.usd.read import _Builder

#: SkelAnimation attributes and the channel each one animates.
SKEL_ATTRS = (("rotations", "rotation"), ("translations", "translation"), ("scales", "scale"))


def skeleton(b: _Builder, prim) -> None:
    """A Skeleton's joints as nodes under its prim's node, at ``restTransforms`` (else
    ``bindTransforms`` made local, else identity); its joints and inverse binds kept for the skins."""
    UsdSkel = b.pxr.UsdSkel
    node = b.by_path.get(str(prim.GetPath()))
    skel = UsdSkel.Skeleton(prim)
    joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    if not joints:
        return
    rest = skel.GetRestTransformsAttr().Get()
    bind = skel.GetBindTransformsAttr().Get()
    n = len(joints)
    local = None
    if rest is not None and len(rest) == n:
        local = [gf_matrix_to_numpy(m) for m in rest]
    topo = UsdSkel.Topology(joints)
    parents = list(topo.GetParentIndices())
    if local is None and bind is not None and len(bind) == n:
        world = [gf_matrix_to_numpy(m) for m in bind]
        local = [world[j] if parents[j] < 0 else np.linalg.solve(world[parents[j]], world[j]) for j in range(n)]
    if local is None:
        local = [np.eye(4)] * n
    ids = {}
    names = list(prim.GetCustomDataByKey("tweenkit:jointNames") or [])
    indices = list(prim.GetCustomDataByKey("tweenkit:jointIndices") or [])
    for j, token in enumerate(joints):
        par = node if parents[j] < 0 else ids.get(joints[parents[j]], node)
        ids[token] = b.add_node(token.split("/")[-1], par, local[j])
        if len(names) == n and len(indices) == n:  # written by tweenkit convert
            b.keep_source(ids[token], names[j], indices[j])
    b.joint_nodes[str(prim.GetPath())] = ids
    inv_bind = None
    if bind is not None and len(bind) == n:
        inv_bind = np.stack([np.linalg.inv(gf_matrix_to_numpy(m)) for m in bind])
    b.doc.skinning.setdefault("_skeletons", {})[str(prim.GetPath())] = (joints, inv_bind)


def blend_shape_weights(b: _Builder, anim_prim, skeleton_path: str | None) -> list:
    """``[(node, weights track, blend shape tokens)]``: one per Mesh under the skeleton's
    SkelRoot with ``skel:blendShapes`` that ``anim_prim`` animates all of (UsdSkel blend
    shapes, as ``tweenkit convert`` writes glTF morph targets). The node is the nearest
    prim, the mesh or above it, that ``tweenkit convert`` made from a glTF node (that node
    held the mesh), else the mesh's own."""
    UsdSkel, UsdGeom = b.pxr.UsdSkel, b.pxr.UsdGeom
    if not skeleton_path or anim_prim.GetAttribute("blendShapeWeights").GetNumTimeSamples() == 0:
        return []
    root = b.doc.stage.GetPrimAtPath(skeleton_path)
    while root and not root.IsA(UsdSkel.Root):
        root = root.GetParent()
    if not root:
        return []
    out = []
    for mesh in b.pxr.Usd.PrimRange(root):
        if not mesh.IsA(UsdGeom.Mesh):
            continue
        tokens = [str(t) for t in (UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Get() or [])]
        if not tokens:
            continue
        where = str(anim_prim.GetPath())
        track = weight_track(b.pxr, anim_prim, tokens, lambda codes: b.times(codes, where), b.file)
        if track is None:
            continue
        holder = mesh
        while holder and holder.GetCustomDataByKey("tweenkit:gltfIndex") is None:
            holder = holder.GetParent()
        node = b.by_path.get(str((holder or mesh).GetPath()), b.by_path.get(str(mesh.GetPath())))
        if node is not None:
            track.meta["usd_attributes"] = ["blendShapeWeights"]
            out.append((node, track, tokens))
    return out


def skel_animation(b: _Builder, prim, skeleton_path: str | None, index: int) -> Animation | None:
    """A SkelAnimation as one :class:`Animation` named by its prim path: a channel per joint and
    animated attribute, blend shape weights, the rest pose from its static values. None when
    it animates nothing."""
    anim_path = str(prim.GetPath())
    joints = [str(j) for j in (b.pxr.UsdSkel.Animation(prim).GetJointsAttr().Get() or [])]
    result = _clip(prim, anim_path, index)
    attrs = [(n, p) for n, p in SKEL_ATTRS if prim.GetAttribute(n).GetNumTimeSamples() > 0]
    weights = blend_shape_weights(b, prim, skeleton_path)
    for node, track, tokens in weights:
        source = {"kind": "skel_weights", "prim": anim_path, "attr": "blendShapeWeights", "tokens": tokens}
        b.add_channel(result, node, "weights", track, f"{anim_path}.blendShapeWeights", source)
    if not attrs:
        return result if weights else None
    if not joints:
        raise InputError(b.file, anim_path, "SkelAnimation has time samples but no joints")
    node_of = _joint_nodes(b, prim, joints, skeleton_path)
    for name, path in attrs:
        _joint_channels(b, result, prim.GetAttribute(name), name, path, joints, node_of)
    _rest_pose(b, prim, attrs, joints, node_of)
    return result


def _clip(prim, anim_path: str, index: int) -> Animation:
    """The empty Animation of a SkelAnimation prim, with the glTF name and index ``tweenkit
    convert`` kept in its customData."""
    result = Animation(anim_path, index, source={"kind": "skel", "prim": anim_path})
    gltf_name = prim.GetCustomDataByKey("gltfName")  # the clip's name before tweenkit convert
    if gltf_name is not None:
        result.source["source_name"] = str(gltf_name)
    gltf_index = prim.GetCustomDataByKey("tweenkit:gltfAnimation")  # convert's: the clip's glTF index
    if gltf_index is not None:
        result.source["source_index"] = int(gltf_index)
    return result


def _joint_nodes(b: _Builder, prim, joints: list[str], skeleton_path: str | None) -> list[int]:
    """The node of each animated joint: the bound skeleton's, else a new one under a holder
    node named after the animation (noted when a bound skeleton lacks it)."""
    ids = dict(b.joint_nodes.get(skeleton_path, {})) if skeleton_path else {}
    missing = [j for j in joints if j not in ids]
    if missing:
        holder = b.add_node(prim.GetName(), b.by_path.get(skeleton_path) if skeleton_path else None, None)
        parents = list(b.pxr.UsdSkel.Topology(joints).GetParentIndices())
        for j, token in enumerate(joints):
            if token in ids:
                continue
            par = ids.get(joints[parents[j]], holder) if parents[j] >= 0 else holder
            ids[token] = b.add_node(token.split("/")[-1], par, None)
        if skeleton_path:
            b.notes.append(f"{prim.GetPath()}: {len(missing)} joint(s) not in the bound skeleton "
                           f"{skeleton_path}; they get nodes of their own")
    return [ids[j] for j in joints]


def _joint_samples(b: _Builder, attr, name: str, path: str, joints: list[str], codes: np.ndarray) -> np.ndarray:
    """An attribute's samples as ``(K, J, C)`` float64 (C: 4 for rotations, else 3); refused when
    blocked, of another length than the joints, not numbers, or not finite."""
    data = []
    where = str(attr.GetPath())
    width = 4 if path == "rotation" else 3
    for c in codes:
        v = attr.Get(c)
        if v is None:
            raise InputError(b.file, where, f"time sample at time code {c:g} is blocked (None); "
                             "tweenkit cannot resample a curve with blocked samples")
        if len(v) != len(joints):
            raise InputError(b.file, where, f"time sample at time code {c:g} holds {len(v)} "
                             f"{name} for {len(joints)} joints; UsdSkel needs one per joint")
        try:
            # Vt quaternion arrays convert as x, y, z, w (Gf stores the imaginary part first).
            arr = np.array(v, dtype=np.float64).reshape(len(joints), width)
        except (TypeError, ValueError):
            raise InputError(b.file, where, f"value at time code {c:g} is not an array of "
                             f"{'quaternions' if width == 4 else '3-vectors'}") from None
        if not np.all(np.isfinite(arr)):
            raise InputError(b.file, where, f"value at time code {c:g} holds NaN or infinite numbers")
        data.append(arr)
    return np.stack(data)


def _joint_channels(b: _Builder, result: Animation, attr, name: str, path: str, joints: list[str],
                    node_of: list[int]) -> None:
    """One LINEAR channel per joint of an animated attribute (rotations normalized, slerped)."""
    anim_path = result.source["prim"]
    codes = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
    b.samples_span.append((str(attr.GetPath()), float(codes[0]), float(codes[-1])))
    data = _joint_samples(b, attr, name, path, joints, codes)
    times = b.times(codes, str(attr.GetPath()))
    type_name = str(attr.GetTypeName())
    for j, token in enumerate(joints):
        values = data[:, j]
        meta = {"usd_attributes": [name], "joint": token}
        if path == "rotation":
            values, zero = Q.normalize(values, return_mask=True)
            if np.any(zero):
                k = int(np.argmax(zero))
                raise InputError(b.file, str(attr.GetPath()),
                                 f"rotation of joint {token} at time code {codes[k]:g} is a "
                                 "zero-length quaternion")
        track = Track(times, values, "LINEAR", path == "rotation", meta=meta)
        source = {"kind": "skel", "prim": anim_path, "attr": name, "type_name": type_name,
                  "joint": token, "joint_index": j, "joints": len(joints)}
        b.add_channel(result, node_of[j], path, track, f"{attr.GetPath()}[{j}]", source)


def _rest_pose(b: _Builder, prim, attrs: list[tuple], joints: list[str], node_of: list[int]) -> None:
    """Rest pose from the animation's own static values where it has them."""
    for name, path in SKEL_ATTRS:
        attr = prim.GetAttribute(name)
        if (name, path) in attrs or not attr:
            continue
        v = attr.Get(b.pxr.Usd.TimeCode.Default())
        if v is None or len(v) != len(joints):
            continue
        arr = np.array(v, dtype=np.float64).reshape(len(joints), -1)
        if not np.all(np.isfinite(arr)):
            continue
        for j in range(len(joints)):
            n = b.nodes[node_of[j]]
            if path == "rotation":
                n.rotation = Q.normalize(arr[j], return_mask=True)[0]
            elif path == "translation":
                n.translation = arr[j]
            else:
                n.scale = arr[j]
            n.matrix = None
