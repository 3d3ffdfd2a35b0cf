"""USD stage -> a new glTF document: Xforms as nodes, Meshes as primitives, UsdSkel as skins.

The reverse of :mod:`tweenkit.io.convert.usd_from_gltf` (the mapping is the one
:mod:`tweenkit.pipelines.convert` states): names come back from ``customData["gltfName"]``,
wrapper prims are dropped, a stage that is not Y-up in metres gets a root node
``usd_stage_axes``. The document is returned as data; :func:`tweenkit.io.gltf.write.write_document`
writes it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tweenkit.errors import OutputError, UsageError
from tweenkit.io.convert import gltf_from_usd_animations as A
from tweenkit.io.convert.gltf_buffer import GltfBuffer, f32
from tweenkit.io.convert.gltf_primitive import mesh_primitive
from tweenkit.io.usd import blendshapes as B
from tweenkit.io.gltf.order import restore_hierarchy, restore_order
from tweenkit.io.usd.curves import matrix_trs, trs_matrix
from tweenkit.io.convert.usd_from_gltf import (
    CHILDREN_KEY,
    INDEX_KEY,
    JOINT_INDICES_KEY,
    MESH_INDEX_KEY,
    MESH_NAME_KEY,
    NAME_KEY,
    ROOTS_KEY,
    SKIN_INDEX_KEY,
    UNNAMED_KEY,
    WRAPPER_KEY,
)
from tweenkit.io.usd.stage import gf_matrix_to_numpy, pxr_modules
from tweenkit.maths import quat as Q


@dataclass
class _Stage:
    """What the passes read: the stage's Xformable prims in traversal order (prim ``i`` is
    scene node ``i``, ``index`` its path -> ``i``), the nodes any Xform animation moves
    (``tracks``: ``{i: {path: Track}}``), the default prim (None without one), the glTF
    indices of nodes that had no name, and the notes to return."""
    pxr: object
    scene: object
    stage: object
    prims: list
    index: dict[str, int]
    tracks: dict[int, dict]
    dp: object
    unnamed: set[int]
    notes: list[str]


@dataclass
class _Skeletons:
    """UsdSkel as :func:`_skel_info` reads it: skeletons (path -> :func:`_skeleton`), the skin
    binding of each mesh prim (path -> :func:`_influences`), the morph skeleton of each rigid
    morph mesh (path -> UsdSkel.Skeleton) and the UsdSkel cache."""
    skels: dict
    bound: dict
    morph: dict
    cache: object


@dataclass
class _Out:
    """The glTF document as the passes build it. ``gl_index``: prim position -> output node;
    ``parent_of``: output node -> output parent (None: a root); ``origin``: each output node's
    glTF index when the stage came from glTF; ``joint_gl``: skeleton path -> its joints' nodes;
    ``weight_sources``: per morph mesh ``(node, blend shape tokens, SkelAnimation prims)``."""
    b: GltfBuffer = field(default_factory=GltfBuffer)
    nodes: list[dict] = field(default_factory=list)
    origin: list = field(default_factory=list)
    gl_index: dict[int, int] = field(default_factory=dict)
    parent_of: dict[int, int | None] = field(default_factory=dict)
    joint_gl: dict[str, list[int]] = field(default_factory=dict)
    meshes: list[dict] = field(default_factory=list)
    mesh_origin: list = field(default_factory=list)
    skins: list[dict] = field(default_factory=list)
    skin_of: dict[str, int] = field(default_factory=dict)
    skin_origin: list = field(default_factory=list)
    weight_sources: list[tuple] = field(default_factory=list)


def gltf_from_usd(scene, resampled: bool = False) -> tuple[dict, bytes, list[str]]:
    """A USD ``scene`` (read by :mod:`tweenkit.io.usd.read`) as a new glTF document: its JSON,
    the bytes of its one buffer (empty when it has none) and notes on what was not converted.

    ``resampled``: the scene's skeleton tracks were resampled (``fps``) and replace the
    SkelAnimation samples. Raises :class:`~tweenkit.errors.UsageError` naming the prim path
    for what has no glTF form."""
    pxr = pxr_modules()
    notes: list[str] = list(getattr(scene.document, "diagnostics", []))  # what USD said while it was read
    prims = _xformable_prims(pxr, scene)
    skel = _skel_info(pxr, scene.document.stage, scene.path)
    resampled_skel = A.resampled_skel_tracks(scene, resampled)
    xclips = A.xform_clips(scene)
    src = _stage(pxr, scene, prims, A.moved_nodes(xclips), notes)
    out = _Out()
    _prim_nodes(src, out)
    _joint_nodes(src, skel, out)
    _meshes(src, skel, out)
    roots = _stage_axes(src, out, _hierarchy(out))
    clips = A.collect_clips(src, skel, out, xclips, resampled_skel)
    gltf = _document(src, out, roots, A.animations_json(src, out, clips))
    return gltf, bytes(out.b.blob), notes


def _xformable_prims(pxr, scene) -> list:
    """The stage's Xformable prims, which must be the scene's nodes in order (OutputError if not)."""
    prims = [p for p in scene.document.stage.Traverse() if p.IsA(pxr.UsdGeom.Xformable)]
    if len(prims) > len(scene.nodes) or any(scene.nodes[i].name != p.GetName() for i, p in enumerate(prims)):
        raise OutputError(f"{scene.path}: the prims and the scene's nodes do not match")  # reader changed
    return prims


def _stage(pxr, scene, prims: list, tracks: dict, notes: list[str]) -> _Stage:
    stage = scene.document.stage
    dp = stage.GetDefaultPrim()
    unnamed = {int(x) for x in (dp.GetCustomDataByKey(UNNAMED_KEY) or [])} if dp else set()
    return _Stage(pxr, scene, stage, prims, {str(p.GetPath()): i for i, p in enumerate(prims)}, tracks,
                  dp, unnamed, notes)


def _skel_info(pxr, stage, file) -> _Skeletons:
    """Every Skeleton of the stage (a rigid morph mesh's one-joint skeleton aside) and the
    skin binding of every Mesh a SkelRoot binds, in one traversal."""
    UsdSkel = pxr.UsdSkel
    skel = _Skeletons({}, {}, {}, UsdSkel.Cache())
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Skeleton) and prim.GetCustomDataByKey(B.MORPH_SKELETON_KEY):
            continue  # a rigid morph mesh's one-joint skeleton: no skin, no joint nodes
        if prim.IsA(UsdSkel.Skeleton):
            skel.skels[str(prim.GetPath())] = _skeleton(pxr, prim, file)
        if prim.IsA(UsdSkel.Root):
            _root_bindings(pxr, prim, skel, file)
    return skel


def _skeleton(pxr, prim, file) -> dict:
    """A Skeleton's joints, parents, bind (world) and rest (local) matrices, joint names and
    the glTF node index of each joint (None: not from glTF)."""
    UsdSkel = pxr.UsdSkel
    sk = UsdSkel.Skeleton(prim)
    joints = [str(j) for j in (sk.GetJointsAttr().Get() or [])]
    n = len(joints)
    parents = list(UsdSkel.Topology(joints).GetParentIndices()) if n else []
    bind = sk.GetBindTransformsAttr().Get()
    rest = sk.GetRestTransformsAttr().Get()
    if bind is None or len(bind) != n:
        raise UsageError(f"{file}: {prim.GetPath()}: bindTransforms has {0 if bind is None else len(bind)} "
                         f"matrices for {n} joints")
    bind = [gf_matrix_to_numpy(m) for m in bind]
    if rest is not None and len(rest) == n:
        local = [gf_matrix_to_numpy(m) for m in rest]
    else:
        local = [bind[j] if parents[j] < 0 else np.linalg.solve(bind[parents[j]], bind[j]) for j in range(n)]
    names = prim.GetCustomDataByKey("tweenkit:jointNames")
    names = [str(x) for x in names] if names is not None and len(names) == n else \
        [j.split("/")[-1] for j in joints]
    indices = prim.GetCustomDataByKey(JOINT_INDICES_KEY)
    indices = [int(x) for x in indices] if indices is not None and len(indices) == n else [None] * n
    return {"joints": joints, "parents": parents, "bind": bind, "local": local,
            "names": names, "prim": prim, "gltf": indices}


def _root_bindings(pxr, prim, skel: _Skeletons, file) -> None:
    """The bindings under a SkelRoot: each skinned Mesh's influences into ``skel.bound``, each
    rigid morph mesh's skeleton into ``skel.morph``."""
    Usd, UsdSkel = pxr.Usd, pxr.UsdSkel
    root = UsdSkel.Root(prim)
    skel.cache.Populate(root, Usd.PrimDefaultPredicate)
    for binding in skel.cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
        skel_path = str(binding.GetSkeleton().GetPrim().GetPath())
        if binding.GetSkeleton().GetPrim().GetCustomDataByKey(B.MORPH_SKELETON_KEY):
            skel.morph.update({str(t.GetPrim().GetPath()): binding.GetSkeleton() for t in binding.GetSkinningTargets()})
            continue
        joints = [str(j) for j in (binding.GetSkeleton().GetJointsAttr().Get() or [])]
        slot = {j: i for i, j in enumerate(joints)}
        for target in binding.GetSkinningTargets():
            if target.GetPrim().IsA(pxr.UsdGeom.Mesh):
                skel.bound[str(target.GetPrim().GetPath())] = _influences(target, slot, skel_path, file)


def _influences(target, slot: dict[str, int], skel_path: str, file) -> tuple:
    """``(skeleton path, joint indices (V, K) into the skeleton, weights (V, K),
    geomBindTransform 4×4, rigid)`` of one skinning target."""
    mp = target.GetPrim()
    res = target.ComputeJointInfluences()
    if not res:
        raise UsageError(f"{file}: {mp.GetPath()}: cannot read its joint influences")
    k = target.GetNumInfluencesPerComponent()
    idx = np.array(res[0], dtype=np.int64).reshape(-1, k)
    w = np.array(res[1], dtype=np.float64).reshape(-1, k)
    order = target.GetJointOrder()
    if order:
        missing = [str(t) for t in order if str(t) not in slot]
        if missing:
            raise UsageError(f"{file}: {mp.GetPath()}: skel:joints {missing[0]!r} is not a joint of "
                             f"{skel_path}")
        idx = np.array([slot[str(t)] for t in order], dtype=np.int64)[idx]
    geom = gf_matrix_to_numpy(target.GetGeomBindTransform())
    return skel_path, idx, w, geom, target.IsRigidlyDeformed()


# ---------------------------------------------------------------------------------------------
# Nodes


def _is_wrapper(src: _Stage, p) -> bool:
    """A prim ``tweenkit convert`` wrapped around a glTF node that still has no transform of its own."""
    return bool(p.GetCustomDataByKey(WRAPPER_KEY)) and not src.pxr.UsdGeom.Xformable(p).GetOrderedXformOps() \
        and src.index[str(p.GetPath())] not in src.tracks


def _absorbed(src: _Stage, p) -> bool:
    """A transform-less, childless Mesh: a primitive of its parent node."""
    UsdGeom = src.pxr.UsdGeom
    if not p.IsA(UsdGeom.Mesh) or UsdGeom.Xformable(p).GetOrderedXformOps():
        return False
    if any(c.IsA(UsdGeom.Xformable) for c in p.GetAllChildren()):
        return False
    par = src.scene.nodes[src.index[str(p.GetPath())]].parent
    return par is not None and not _is_wrapper(src, src.prims[par]) and src.index[str(p.GetPath())] not in src.tracks


def _prim_nodes(src: _Stage, out: _Out) -> None:
    """One output node per kept prim (not a wrapper, not absorbed), parented to the nearest kept ancestor."""
    for i, p in enumerate(src.prims):
        if _is_wrapper(src, p) or _absorbed(src, p):
            continue
        out.gl_index[i] = len(out.nodes)
        gi = p.GetCustomDataByKey(INDEX_KEY)
        out.origin.append(int(gi) if gi is not None else None)
        out.nodes.append(_node_json(src, i, p, out.origin[-1]))
    for i, g in out.gl_index.items():
        out.parent_of[g] = _kept_ancestor(src, out, i)


def _node_json(src: _Stage, i: int, p, origin) -> dict:
    """Node ``i``'s name and rest transform: its matrix when it is static, else T, R, S, which
    must recompose it (UsageError for pivots or shear)."""
    n = src.scene.nodes[i]
    name = p.GetCustomDataByKey(NAME_KEY)
    out = {} if origin in src.unnamed else {"name": str(name) if name is not None else p.GetName()}
    if n.matrix is not None and i not in src.tracks:
        out["matrix"] = [float(x) for x in np.asarray(n.matrix, dtype=np.float64).T.reshape(-1)]
        return out
    if n.matrix is not None:
        recomposed = trs_matrix(*(np.asarray(v, dtype=np.float64)[None] for v in
                                  (n.translation, n.rotation, n.scale)))[0]
        if not np.allclose(recomposed, n.matrix, atol=1e-6):
            raise UsageError(f"{src.scene.path}: {p.GetPath()}: animated op stack with pivots or shear is not "
                             "translate · rotate · scale; not representable in glTF")
    _set_trs(out, n.translation, n.rotation, n.scale)
    return out


def _kept_ancestor(src: _Stage, out: _Out, i: int) -> int | None:
    """The output node of prim ``i``'s nearest kept ancestor (None: a root)."""
    par = src.scene.nodes[i].parent
    while par is not None and par not in out.gl_index:
        par = src.scene.nodes[par].parent
    return None if par is None else out.gl_index[par]


def _joint_nodes(src: _Stage, skel: _Skeletons, out: _Out) -> None:
    """Skeleton joints: nodes under the Skeleton prim's node (or its nearest kept ancestor), at rest."""
    for sp, info in skel.skels.items():
        si = src.index[sp]
        base = out.gl_index[si] if si in out.gl_index else _kept_ancestor(src, out, si)
        ids = []
        for j, (name, m) in enumerate(zip(info["names"], info["local"])):
            t, q, s = matrix_trs(np.asarray(m)[None])
            out.origin.append(info["gltf"][j])
            node = {} if out.origin[-1] in src.unnamed else {"name": name}
            _set_trs(node, t[0], q[0], s[0])
            ids.append(len(out.nodes))
            out.nodes.append(node)
            out.parent_of[ids[-1]] = base if info["parents"][j] < 0 else ids[info["parents"][j]]
        out.joint_gl[sp] = ids


def _hierarchy(out: _Out) -> list[int]:
    """Each node's ``children`` from ``parent_of``; returns the roots."""
    roots = [g for g in range(len(out.nodes)) if out.parent_of.get(g) is None]
    for g in range(len(out.nodes)):
        par = out.parent_of.get(g)
        if par is not None:
            out.nodes[par].setdefault("children", []).append(g)
    return roots


def _stage_axes(src: _Stage, out: _Out, roots: list[int]) -> list[int]:
    """glTF is Y-up in metres: a stage that is not gets one root node ``usd_stage_axes`` that
    carries its axes and units. Returns the scene's roots."""
    UsdGeom = src.pxr.UsdGeom
    up = UsdGeom.GetStageUpAxis(src.stage)
    mpu = UsdGeom.GetStageMetersPerUnit(src.stage)
    if not roots or (up == UsdGeom.Tokens.y and mpu == 1.0):
        return roots
    axes = {"name": "usd_stage_axes", "children": roots}
    if up != UsdGeom.Tokens.y:
        axes["rotation"] = [-float(np.sqrt(0.5)), 0.0, 0.0, float(np.sqrt(0.5))]  # Z-up -> Y-up
    if mpu != 1.0:
        axes["scale"] = [float(mpu)] * 3
    out.nodes.append(axes)
    out.origin.append(None)
    src.notes.append(f"the stage is {up}-up with metersPerUnit {mpu:g}; a root node 'usd_stage_axes' converts "
                     "it to glTF's Y-up metres")
    return [len(out.nodes) - 1]


# ---------------------------------------------------------------------------------------------
# Meshes and skins


def _mesh_groups(src: _Stage, out: _Out) -> dict[int, list]:
    """Mesh prims grouped by their output node (an absorbed mesh: its parent's); a Gprim that
    is not a Mesh is noted and stays an empty node."""
    UsdGeom = src.pxr.UsdGeom
    groups: dict[int, list] = {}
    for i, p in enumerate(src.prims):
        if not p.IsA(UsdGeom.Mesh):
            if p.IsA(UsdGeom.Gprim) and i in out.gl_index:
                src.notes.append(f"{p.GetPath()}: {p.GetTypeName()} is not a Mesh; written as an empty node")
            continue
        g = out.gl_index[i] if i in out.gl_index else out.gl_index[src.scene.nodes[i].parent]
        groups.setdefault(g, []).append(p)
    return groups


def _meshes(src: _Stage, skel: _Skeletons, out: _Out) -> None:
    """One glTF mesh per group of mesh prims, its primitives in prim order; a morph mesh's
    weight sources are kept for the animation passes."""
    prim_of = {g: src.prims[i] for i, g in out.gl_index.items()}
    for g, mprims in _mesh_groups(src, out).items():
        prims_out = _group_primitives(src, skel, out, g, mprims)
        out.nodes[g]["mesh"] = len(out.meshes)
        out.meshes.append({"primitives": prims_out})
        if any("targets" in p for p in prims_out):
            out.weight_sources.append(_morph_weights(src.pxr, mprims[0], skel.morph.get(str(mprims[0].GetPath())), g,
                                                     prim_of.get(g), out.nodes[g], out.meshes[-1]))
        out.mesh_origin.append(mprims[0].GetCustomDataByKey(MESH_INDEX_KEY))
        mesh_name = mprims[0].GetCustomDataByKey(MESH_NAME_KEY)
        if mesh_name is None and out.origin[g] is None:
            mesh_name = out.nodes[g].get("name")  # not from glTF: the node's name
        if mesh_name is not None:
            out.meshes[-1]["name"] = str(mesh_name)


def _group_primitives(src: _Stage, skel: _Skeletons, out: _Out, g: int, mprims: list) -> list[dict]:
    """The primitives of output node ``g``: unskinned; rigidly bound to one joint (the node
    moves under it); or skinned, with the skeleton's skin on the node."""
    path = src.scene.path
    binds = [skel.bound.get(str(p.GetPath())) for p in mprims]
    if any(x is None for x in binds) and any(x is not None for x in binds):
        raise UsageError(f"{path}: {mprims[0].GetPath()}: skinned and unskinned meshes in one node")
    if binds[0] is None:
        return [mesh_primitive(src.pxr, p, out.b, path) for p in mprims]
    if len({x[0] for x in binds}) > 1:
        raise UsageError(f"{path}: {mprims[0].GetPath()}: meshes of one node bound to several skeletons")
    sp = binds[0][0]
    rigid = [x for x in binds if x[4] and x[1].shape == (1, 1) and abs(x[2][0, 0] - 1) < 1e-6]
    same = len(rigid) == len(binds) and all(int(x[1][0, 0]) == int(binds[0][1][0, 0]) and
                                            np.allclose(x[3], binds[0][3]) for x in binds)
    if same and not any(gi == g for gi in out.parent_of.values()) and \
            not any(out.gl_index.get(i) == g for i in src.tracks):
        _attach_to_joint(skel, out, g, sp, binds[0])
        return [mesh_primitive(src.pxr, p, out.b, path) for p in mprims]
    prims_out = []
    for p, x in zip(mprims, binds):
        n_pts = len(src.pxr.UsdGeom.Mesh(p).GetPointsAttr().Get() or [])
        idx, w = x[1], x[2]
        if x[4] or len(idx) == 1:
            idx, w = np.repeat(idx[:1], n_pts, 0), np.repeat(w[:1], n_pts, 0)
        prims_out.append(mesh_primitive(src.pxr, p, out.b, path, (idx, w, x[3])))
    out.nodes[g]["skin"] = _skin(skel, out, sp)
    return prims_out


def _attach_to_joint(skel: _Skeletons, out: _Out, g: int, sp: str, bind: tuple) -> None:
    """A rigidly bound mesh's node: a child of its joint, at inverse(bind) · geomBindTransform."""
    j = int(bind[1][0, 0])
    local = np.linalg.inv(skel.skels[sp]["bind"][j]) @ bind[3]
    t, q, s = matrix_trs(local[None])
    for key in ("translation", "rotation", "scale", "matrix"):
        out.nodes[g].pop(key, None)
    _set_trs(out.nodes[g], t[0], q[0], s[0])
    out.parent_of[g] = out.joint_gl[sp][j]


def _skin(skel: _Skeletons, out: _Out, sp: str) -> int:
    """The skin of skeleton ``sp`` (made on first use): its joints and inverse bind matrices
    (column-major 4×4), named as in glTF or after the skeleton."""
    if sp not in out.skin_of:
        info = skel.skels[sp]
        ibm = np.stack([np.linalg.inv(m) for m in info["bind"]]).transpose(0, 2, 1)  # column-major
        acc = out.b.add(f32(ibm.reshape(-1, 16)), "MAT4", 5126, None)
        out.skin_of[sp] = len(out.skins)
        holder = info["prim"].GetParent()
        out.skins.append({"joints": out.joint_gl[sp], "inverseBindMatrices": acc})
        out.skin_origin.append(holder.GetCustomDataByKey(SKIN_INDEX_KEY))
        name = A.clip_name(holder.GetCustomDataByKey, NAME_KEY) if out.skin_origin[-1] is not None else \
            str(holder.GetCustomDataByKey(NAME_KEY) or info["prim"].GetName())
        if name is not None:
            out.skins[-1]["name"] = name
    return out.skin_of[sp]


def _morph_weights(pxr, mesh_prim, skel, g: int, node_prim, node: dict, mesh: dict):
    """``(g, blend shape tokens, SkelAnimation prims)`` of a morph mesh of output node ``g``: the
    animations bound to (or marked for) its skeleton. Sets the node's and the mesh's glTF rest
    ``weights`` kept in customData."""
    for key, out in (("nodes", node), ("meshes", mesh)):
        value = node_prim.GetCustomDataByKey(f"{B.WEIGHTS_KEY}:{key}") if node_prim else None
        if value is not None:
            out["weights"] = [float(x) for x in value]
    tokens = [str(t) for t in (pxr.UsdSkel.BindingAPI(mesh_prim).GetBlendShapesAttr().Get() or [])]
    anims = []
    if skel is not None:
        src = pxr.UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSource()
        if src:
            anims.append(src)
        sp = str(skel.GetPrim().GetPath())
        anims += [p for p in mesh_prim.GetStage().Traverse() if p.IsA(pxr.UsdSkel.Animation)
                  and p.GetCustomDataByKey("tweenkit:skeleton") == sp and p not in anims]
    return g, tokens, anims


def _document(src: _Stage, out: _Out, roots: list[int], animations: list[dict]) -> dict:
    """The glTF JSON (its one buffer padded to 4 bytes), in the order and hierarchy the source
    glTF had when the stage came from one."""
    b = out.b
    while len(b.blob) % 4:
        b.blob.append(0)
    gltf = {"asset": {"version": "2.0", "generator": "tweenkit convert"},
            "scene": 0, "scenes": [{"nodes": roots} if roots else {}]}
    if out.nodes:
        gltf["nodes"] = out.nodes
    if out.meshes:
        gltf["meshes"] = out.meshes
    if out.skins:
        gltf["skins"] = out.skins
    if animations:
        gltf["animations"] = animations
    if b.accessors:
        gltf["accessors"] = b.accessors
        gltf["bufferViews"] = b.views
        gltf["buffers"] = [{"byteLength": len(b.blob)}]
    if src.dp:
        restore_hierarchy(gltf, out.origin, src.dp.GetCustomDataByKey(CHILDREN_KEY),
                          src.dp.GetCustomDataByKey(ROOTS_KEY))
    restore_order(gltf, out.origin, out.skin_origin, out.mesh_origin)
    return gltf


def _set_trs(out: dict, t, r, s) -> None:
    t, r, s = (np.asarray(v, dtype=np.float64) for v in (t, r, s))
    if np.any(t != 0):
        out["translation"] = [float(x) for x in t]
    r = Q.normalize(r, return_mask=True)[0]
    if np.any(r != np.array([0, 0, 0, 1.0])):
        out["rotation"] = [float(x) for x in r]
    if np.any(s != 1):
        out["scale"] = [float(x) for x in s]
