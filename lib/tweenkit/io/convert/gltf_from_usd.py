"""USD stage -> a new glTF document: Xforms as nodes, Meshes as primitives, UsdSkel as skins.

The reverse of :mod:`tweenkit.io.convert.usd_from_gltf` (the mapping is the one
:mod:`tweenkit.pipelines.convert` states): names come back from ``customData["gltfName"]``,
wrapper prims are dropped, a stage that is not Y-up in metres gets a root node
``usd_stage_axes``. The document is returned as data; :func:`tweenkit.io.gltf.write.write_document`
writes it.
"""
from __future__ import annotations

import numpy as np

from tweenkit.errors import OutputError, UsageError
from tweenkit.io.usd import blendshapes as B
from tweenkit.io.gltf.order import restore_hierarchy, restore_order
from tweenkit.io.usd.curves import matrix_trs, trs_matrix
from tweenkit.io.convert.usd_from_gltf import (
    ANIMATED_KEY,
    ANIMATION_INDEX_KEY,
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
    XFORM_ANIMATION_NAME_KEY,
    unit_weights,
)
from tweenkit.io.usd.stage import (
    XFORM_ANIMATION,
    gf_matrix_to_numpy,
    pxr_modules,
    quats_from_vt,
)
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track


class _Bin:
    def __init__(self):
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, data: np.ndarray, type_: str, component: int, target=None, minmax=False, normalized=False) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        raw = np.ascontiguousarray(data).tobytes()
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.blob += raw
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": int(len(data)),
               "type": type_}
        if minmax:
            d = np.asarray(data).reshape(len(data), -1)
            acc["min"] = [float(x) for x in d.min(0)]
            acc["max"] = [float(x) for x in d.max(0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _f32(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32))


def _mesh_primitive(pxr, prim, b: _Bin, file, skin=None) -> dict:
    """A glTF primitive from a UsdGeom.Mesh prim (default-time values). ``skin``: None or
    (joint indices (V, K), weights (V, K), geomBindTransform 4×4 to bake into the points)."""
    UsdGeom = pxr.UsdGeom
    mesh = UsdGeom.Mesh(prim)
    where = str(prim.GetPath())
    pts = mesh.GetPointsAttr().Get()
    counts = mesh.GetFaceVertexCountsAttr().Get()
    fvi = mesh.GetFaceVertexIndicesAttr().Get()
    if pts is None or counts is None or fvi is None:
        raise UsageError(f"{file}: {where}: mesh without points, faceVertexCounts or faceVertexIndices")
    pts = np.array(pts, dtype=np.float64).reshape(-1, 3)
    geom = None if skin is None else np.asarray(skin[2], dtype=np.float64)
    if geom is not None and not np.array_equal(geom, np.eye(4)):
        pts = pts @ geom[:3, :3].T + geom[:3, 3]
    else:
        geom = None
    counts = np.array(counts, dtype=np.int64)
    fvi = np.array(fvi, dtype=np.int64)
    if counts.sum() != len(fvi) or (len(fvi) and (fvi.min() < 0 or fvi.max() >= len(pts))) or np.any(counts < 3):
        raise UsageError(f"{file}: {where}: faceVertexCounts / faceVertexIndices do not describe faces of the "
                         f"{len(pts)} points")
    n_interp = mesh.GetNormalsInterpolation()
    normals = mesh.GetNormalsAttr().Get() if mesh.GetNormalsAttr().HasAuthoredValue() else None
    if normals is None:
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
        if pv and pv.HasAuthoredValue():
            normals, n_interp = pv.ComputeFlattened(), pv.GetInterpolation()
    st, st_interp = None, None
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
    if pv and pv.HasAuthoredValue():
        st, st_interp = pv.ComputeFlattened(), pv.GetInterpolation()
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        raise UsageError(f"{file}: {where}: leftHanded orientation is not supported by convert")

    def per_corner(values, interp, name):
        if values is None:
            return None
        v = np.array(values, dtype=np.float64).reshape(len(values), -1)
        if interp in ("vertex", "varying") and len(v) == len(pts):
            return v[fvi]
        if interp == "faceVarying" and len(v) == len(fvi):
            return v
        if interp == "uniform" and len(v) == len(counts):
            return np.repeat(v, counts, axis=0)
        if interp == "constant" and len(v) >= 1:
            return np.repeat(v[:1], len(fvi), axis=0)
        raise UsageError(f"{file}: {where}: {name} has {len(v)} values for {interp} interpolation")

    vertex_only = all(x is None or (i in ("vertex", "varying") and len(x) == len(pts))
                      for x, i in ((normals, n_interp), (st, st_interp)))
    # Fan triangulation of each face (corner offsets).
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tri = []
    for s, c in zip(starts, counts):
        for k in range(1, c - 1):
            tri.append((s, s + k, s + k + 1))
    corners = np.array(tri, dtype=np.int64).reshape(-1)
    attrs = {}
    if vertex_only:
        P = pts
        N = None if normals is None else np.array(normals, dtype=np.float64).reshape(-1, 3)
        T = None if st is None else np.array(st, dtype=np.float64).reshape(-1, 2)
        indices = fvi[corners]
    else:
        P = pts[fvi]
        N = per_corner(normals, n_interp, "normals")
        T = per_corner(st, st_interp, "primvars:st")
        indices = corners
    attrs["POSITION"] = b.add(_f32(P), "VEC3", 5126, 34962, minmax=True)
    if N is not None and geom is not None:
        N = N @ np.linalg.inv(geom[:3, :3])  # normals: inverse transpose
    if N is not None:
        lengths = np.linalg.norm(N, axis=1, keepdims=True)
        N = np.where(lengths > 0, N / np.where(lengths > 0, lengths, 1), [[0.0, 1.0, 0.0]])
        attrs["NORMAL"] = b.add(_f32(N), "VEC3", 5126, 34962)
    if T is not None:
        attrs["TEXCOORD_0"] = b.add(_f32(np.stack([T[:, 0], 1.0 - T[:, 1]], axis=1)), "VEC2", 5126, 34962)
    if skin is not None:
        J, W = np.asarray(skin[0], dtype=np.int64), np.asarray(skin[1], dtype=np.float64)
        if len(J) != len(pts):
            raise UsageError(f"{file}: {where}: {len(J)} joint influences for {len(pts)} points")
        if not vertex_only:
            J, W = J[fvi], W[fvi]
        k = -(-J.shape[1] // 4) * 4
        J = np.pad(J, ((0, 0), (0, k - J.shape[1])))
        W = unit_weights(np.pad(W, ((0, 0), (0, k - W.shape[1]))))  # UsdSkel does not require sums of 1
        for n in range(k // 4):
            attrs[f"JOINTS_{n}"] = b.add(np.ascontiguousarray(J[:, 4 * n:4 * n + 4], dtype=np.uint16), "VEC4", 5123,
                                         34962)
            attrs[f"WEIGHTS_{n}"] = b.add(_f32(W[:, 4 * n:4 * n + 4]), "VEC4", 5126, 34962)
    n = len(P)
    if n < 65536:
        ind = b.add(np.ascontiguousarray(indices, dtype=np.uint16), "SCALAR", 5123, 34963)
    else:
        ind = b.add(np.ascontiguousarray(indices, dtype=np.uint32), "SCALAR", 5125, 34963)
    out = {"attributes": attrs, "indices": ind, "mode": 4}
    _, shapes = B.mesh_blend_shapes(pxr, prim, len(pts), file)
    if shapes:
        out["targets"] = []
        for off, nrm in shapes:
            if geom is not None:
                off = off @ geom[:3, :3].T
                nrm = None if nrm is None else nrm @ np.linalg.inv(geom[:3, :3])
            target = {"POSITION": b.add(_f32(off if vertex_only else off[fvi]), "VEC3", 5126, 34962, minmax=True)}
            if nrm is not None and N is not None:
                target["NORMAL"] = b.add(_f32(nrm if vertex_only else nrm[fvi]), "VEC3", 5126, 34962)
            out["targets"].append(target)
    return out


def _skel_info(pxr, stage, file):
    """Skeletons (path -> joints, parents, rest locals, binds, names), the skin binding of
    each mesh prim (path -> (skeleton path, joint indices (V, K) into the skeleton, weights,
    geomBindTransform, rigid)), the morph skeleton of each rigid morph mesh (path -> Skeleton)
    and the UsdSkel cache."""
    Usd, UsdSkel = pxr.Usd, pxr.UsdSkel

    skels, bound, morph = {}, {}, {}
    cache = UsdSkel.Cache()
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Skeleton) and prim.GetCustomDataByKey(B.MORPH_SKELETON_KEY):
            continue  # a rigid morph mesh's one-joint skeleton: no skin, no joint nodes
        if prim.IsA(UsdSkel.Skeleton):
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
            skels[str(prim.GetPath())] = {"joints": joints, "parents": parents, "bind": bind, "local": local,
                                          "names": names, "prim": prim, "gltf": indices}
        if prim.IsA(UsdSkel.Root):
            root = UsdSkel.Root(prim)
            cache.Populate(root, Usd.PrimDefaultPredicate)
            for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
                skel_path = str(binding.GetSkeleton().GetPrim().GetPath())
                if binding.GetSkeleton().GetPrim().GetCustomDataByKey(B.MORPH_SKELETON_KEY):
                    morph.update({str(t.GetPrim().GetPath()): binding.GetSkeleton() for t in binding.GetSkinningTargets()})
                    continue
                joints = [str(j) for j in (binding.GetSkeleton().GetJointsAttr().Get() or [])]
                slot = {j: i for i, j in enumerate(joints)}
                for target in binding.GetSkinningTargets():
                    mp = target.GetPrim()
                    if not mp.IsA(pxr.UsdGeom.Mesh):
                        continue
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
                    bound[str(mp.GetPath())] = (skel_path, idx, w, geom, target.IsRigidlyDeformed())
    return skels, bound, morph, cache


def _skel_animations(pxr, stage, skels, cache, tcps, file, notes, resampled=None):
    """glTF-side animations of each skeleton: {skeleton path: [(name, {(joint, path): Track})]}."""
    UsdSkel = pxr.UsdSkel

    out = {}
    anim_prims = [p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)]
    for sp, info in skels.items():
        chosen = []
        q = cache.GetSkelQuery(UsdSkel.Skeleton(info["prim"]))
        aq = q.GetAnimQuery() if q else None
        if aq:
            chosen.append(aq.GetPrim())
        for p in anim_prims:
            if p.GetCustomDataByKey("tweenkit:skeleton") == sp and p not in chosen:
                chosen.append(p)
        slot = {j: i for i, j in enumerate(info["joints"])}
        result = []
        for prim in chosen:
            sa = UsdSkel.Animation(prim)
            tokens = [str(j) for j in (sa.GetJointsAttr().Get() or [])]
            chans = {}
            keyed = prim.GetCustomDataByKey(ANIMATED_KEY)  # from glTF: exactly its channels
            keyed = None if keyed is None else {path: {int(k) for k in v} for path, v in keyed.items()}
            for attr, path in ((sa.GetRotationsAttr(), "rotation"), (sa.GetTranslationsAttr(), "translation"),
                               (sa.GetScalesAttr(), "scale")):
                if keyed is not None and path not in keyed:
                    continue
                codes = attr.GetTimeSamples()
                if not codes:
                    value = attr.Get()
                    if value is None:
                        continue
                    codes, values = [None], [value]
                else:
                    values = [attr.Get(c) for c in codes]
                arrays = []
                for c, v in zip(codes, values):
                    if v is None or len(v) != len(tokens):
                        raise UsageError(f"{file}: {attr.GetPath()}: sample at {c} holds "
                                         f"{0 if v is None else len(v)} values for {len(tokens)} joints")
                    arrays.append(quats_from_vt(v) if path == "rotation" else np.array(v, dtype=np.float64))
                data = np.stack(arrays)
                times = np.array([0.0 if c is None else c for c in codes]) / tcps
                for k, tok in enumerate(tokens):
                    if tok not in slot or (keyed is not None and k not in keyed[path]):
                        continue
                    vals = data[:, k]
                    if path == "rotation":
                        vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
                    tr = (resampled or {}).get((str(prim.GetPath()), tok, path))
                    if tr is not None:  # --fps: the resampled track of this joint
                        vals = np.asarray(tr.values, dtype=np.float64)
                        vals = Q.unflip(Q.normalize(vals, return_mask=True)[0]) if path == "rotation" else vals
                        chans[(slot[tok], path)] = Track(tr.times, vals, "LINEAR", path == "rotation")
                        continue
                    chans[(slot[tok], path)] = Track(times, vals, "LINEAR", path == "rotation")
            if chans:
                result.append((_clip_key(prim.GetCustomDataByKey, ANIMATION_INDEX_KEY),
                               _clip_name(prim.GetCustomDataByKey, NAME_KEY), chans))
        if not chosen:
            continue
        out[sp] = result
    return out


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


def gltf_from_usd(scene, resampled: bool = False) -> tuple[dict, bytes, list[str]]:
    """A USD ``scene`` (read by :mod:`tweenkit.io.usd.read`) as a new glTF document: its JSON,
    the bytes of its one buffer (empty when it has none) and notes on what was not converted.

    ``resampled``: the scene's skeleton tracks were resampled (``fps``) and replace the
    SkelAnimation samples. Raises :class:`~tweenkit.errors.UsageError` naming the prim path
    for what has no glTF form."""

    pxr = pxr_modules()
    UsdGeom = pxr.UsdGeom
    doc = scene.document
    stage = doc.stage
    notes: list[str] = list(getattr(doc, "diagnostics", []))  # what USD said while the input was read
    prims = [p for p in stage.Traverse() if p.IsA(UsdGeom.Xformable)]
    if len(prims) > len(scene.nodes) or any(scene.nodes[i].name != p.GetName() for i, p in enumerate(prims)):
        raise OutputError(f"{scene.path}: the prims and the scene's nodes do not match")  # reader changed
    skels, bound, morph, cache = _skel_info(pxr, stage, scene.path)
    resampled_skel = {(c.source["prim"], c.source["joint"], c.path): c.track for a in scene.animations
                      for c in a.channels if resampled and c.source.get("kind") == "skel"}
    xanims = [a for a in scene.animations if a.name == XFORM_ANIMATION and (a.channels or a.passthrough)]
    xclips = []  # per Xform animation (one, or one per clip variant): (customData getter, {node: {path: Track}})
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
    tracks: dict[int, dict] = {}  # every node any Xform animation moves
    for _, per_node in xclips:
        for node, per in per_node.items():
            tracks.setdefault(node, {}).update(per)
    index = {str(p.GetPath()): i for i, p in enumerate(prims)}

    def is_wrapper(p) -> bool:
        return bool(p.GetCustomDataByKey(WRAPPER_KEY)) and not UsdGeom.Xformable(p).GetOrderedXformOps() \
            and index[str(p.GetPath())] not in tracks

    def absorbed(p) -> bool:
        """A transform-less, childless Mesh: a primitive of its parent node."""
        if not p.IsA(UsdGeom.Mesh) or UsdGeom.Xformable(p).GetOrderedXformOps():
            return False
        if any(c.IsA(UsdGeom.Xformable) for c in p.GetAllChildren()):
            return False
        par = scene.nodes[index[str(p.GetPath())]].parent
        return par is not None and not is_wrapper(prims[par]) and index[str(p.GetPath())] not in tracks

    b = _Bin()
    nodes_out: list[dict] = []
    origin: list[int | None] = []  # each output node's glTF index when the stage came from glTF
    dp = stage.GetDefaultPrim()
    unnamed = {int(x) for x in (dp.GetCustomDataByKey(UNNAMED_KEY) or [])} if dp else set()
    gl_index: dict[int, int] = {}
    parent_of: dict[int, int | None] = {}  # glTF node -> glTF parent
    for i, p in enumerate(prims):
        if is_wrapper(p) or absorbed(p):
            continue
        gl_index[i] = len(nodes_out)
        n = scene.nodes[i]
        name = p.GetCustomDataByKey(NAME_KEY)
        gi = p.GetCustomDataByKey(INDEX_KEY)
        origin.append(int(gi) if gi is not None else None)
        out = {} if origin[-1] in unnamed else {"name": str(name) if name is not None else p.GetName()}
        if n.matrix is not None and i not in tracks:
            out["matrix"] = [float(x) for x in np.asarray(n.matrix, dtype=np.float64).T.reshape(-1)]
        else:
            if n.matrix is not None:
                recomposed = trs_matrix(*(np.asarray(v, dtype=np.float64)[None] for v in
                                          (n.translation, n.rotation, n.scale)))[0]
                if not np.allclose(recomposed, n.matrix, atol=1e-6):
                    raise UsageError(f"{scene.path}: {p.GetPath()}: animated op stack with pivots or shear is not "
                                     "translate · rotate · scale; not representable in glTF")
            _set_trs(out, n.translation, n.rotation, n.scale)
        nodes_out.append(out)

    def kept_ancestor(i):
        par = scene.nodes[i].parent
        while par is not None and par not in gl_index:
            par = scene.nodes[par].parent
        return None if par is None else gl_index[par]

    for i, g in gl_index.items():
        parent_of[g] = kept_ancestor(i)

    # Skeleton joints: nodes under the Skeleton prim's node (or its nearest kept ancestor).
    joint_gl: dict[str, list[int]] = {}
    for sp, info in skels.items():
        si = index[sp]
        base = gl_index[si] if si in gl_index else kept_ancestor(si)
        ids = []
        for j, (name, m) in enumerate(zip(info["names"], info["local"])):
            t, q, s = matrix_trs(np.asarray(m)[None])
            origin.append(info["gltf"][j])
            out = {} if origin[-1] in unnamed else {"name": name}
            _set_trs(out, t[0], q[0], s[0])
            ids.append(len(nodes_out))
            nodes_out.append(out)
            parent_of[ids[-1]] = base if info["parents"][j] < 0 else ids[info["parents"][j]]
        joint_gl[sp] = ids

    # Meshes: primitives grouped by their glTF node; skinned ones get a skin per skeleton.
    groups: dict[int, list] = {}
    for i, p in enumerate(prims):
        if not p.IsA(UsdGeom.Mesh):
            if p.IsA(UsdGeom.Gprim) and i in gl_index:
                notes.append(f"{p.GetPath()}: {p.GetTypeName()} is not a Mesh; written as an empty node")
            continue
        g = gl_index[i] if i in gl_index else gl_index[scene.nodes[i].parent]
        groups.setdefault(g, []).append(p)
    meshes, skins, skin_of, skin_origin, mesh_origin = [], [], {}, [], []
    weight_sources = []  # per morph mesh: (node, blend shape tokens, SkelAnimation prims)
    prim_of = {g: prims[i] for i, g in gl_index.items()}
    for g, mprims in groups.items():
        binds = [bound.get(str(p.GetPath())) for p in mprims]
        if any(x is None for x in binds) and any(x is not None for x in binds):
            raise UsageError(f"{scene.path}: {mprims[0].GetPath()}: skinned and unskinned meshes in one node")
        if binds[0] is None:
            prims_out = [_mesh_primitive(pxr, p, b, scene.path) for p in mprims]
        else:
            sps = {x[0] for x in binds}
            if len(sps) > 1:
                raise UsageError(f"{scene.path}: {mprims[0].GetPath()}: meshes of one node bound to several skeletons")
            sp = binds[0][0]
            rigid = [x for x in binds if x[4] and x[1].shape == (1, 1) and abs(x[2][0, 0] - 1) < 1e-6]
            same = len(rigid) == len(binds) and all(int(x[1][0, 0]) == int(binds[0][1][0, 0]) and
                                                    np.allclose(x[3], binds[0][3]) for x in binds)
            if same and not any(gi == g for gi in parent_of.values()) and \
                    not any(gl_index.get(i) == g for i in tracks):
                # A rigidly bound mesh: a child of its joint, at inverse(bind) · geomBindTransform.
                j = int(binds[0][1][0, 0])
                local = np.linalg.inv(skels[sp]["bind"][j]) @ binds[0][3]
                t, q, s = matrix_trs(local[None])
                for key in ("translation", "rotation", "scale", "matrix"):
                    nodes_out[g].pop(key, None)
                _set_trs(nodes_out[g], t[0], q[0], s[0])
                parent_of[g] = joint_gl[sp][j]
                prims_out = [_mesh_primitive(pxr, p, b, scene.path) for p in mprims]
            else:
                prims_out = []
                for p, x in zip(mprims, binds):
                    n_pts = len(UsdGeom.Mesh(p).GetPointsAttr().Get() or [])
                    idx, w = x[1], x[2]
                    if x[4] or len(idx) == 1:
                        idx, w = np.repeat(idx[:1], n_pts, 0), np.repeat(w[:1], n_pts, 0)
                    prims_out.append(_mesh_primitive(pxr, p, b, scene.path, (idx, w, x[3])))
                if sp not in skin_of:
                    info = skels[sp]
                    ibm = np.stack([np.linalg.inv(m) for m in info["bind"]]).transpose(0, 2, 1)  # column-major
                    acc = b.add(_f32(ibm.reshape(-1, 16)), "MAT4", 5126, None)
                    skin_of[sp] = len(skins)
                    holder = info["prim"].GetParent()
                    skins.append({"joints": joint_gl[sp], "inverseBindMatrices": acc})
                    skin_origin.append(holder.GetCustomDataByKey(SKIN_INDEX_KEY))
                    name = _clip_name(holder.GetCustomDataByKey, NAME_KEY) if skin_origin[-1] is not None else \
                        str(holder.GetCustomDataByKey(NAME_KEY) or info["prim"].GetName())
                    if name is not None:
                        skins[-1]["name"] = name
                nodes_out[g]["skin"] = skin_of[sp]
        nodes_out[g]["mesh"] = len(meshes)
        meshes.append({"primitives": prims_out})
        if any("targets" in p for p in prims_out):
            weight_sources.append(_morph_weights(pxr, mprims[0], morph.get(str(mprims[0].GetPath())), g,
                                                 prim_of.get(g), nodes_out[g], meshes[-1]))
        mesh_origin.append(mprims[0].GetCustomDataByKey(MESH_INDEX_KEY))
        mesh_name = mprims[0].GetCustomDataByKey(MESH_NAME_KEY)
        if mesh_name is None and origin[g] is None:
            mesh_name = nodes_out[g].get("name")  # not from glTF: the node's name
        if mesh_name is not None:
            meshes[-1]["name"] = str(mesh_name)

    roots = [g for g in range(len(nodes_out)) if parent_of.get(g) is None]
    for g in range(len(nodes_out)):
        par = parent_of.get(g)
        if par is not None:
            nodes_out[par].setdefault("children", []).append(g)

    up = UsdGeom.GetStageUpAxis(stage)
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    if roots and (up != UsdGeom.Tokens.y or mpu != 1.0):
        # glTF is Y-up in metres: one root node carries the stage's axes and units.
        axes = {"name": "usd_stage_axes", "children": roots}
        if up != UsdGeom.Tokens.y:
            axes["rotation"] = [-float(np.sqrt(0.5)), 0.0, 0.0, float(np.sqrt(0.5))]  # Z-up -> Y-up
        if mpu != 1.0:
            axes["scale"] = [float(mpu)] * 3
        nodes_out.append(axes)
        origin.append(None)
        roots = [len(nodes_out) - 1]
        notes.append(f"the stage is {up}-up with metersPerUnit {mpu:g}; a root node 'usd_stage_axes' converts "
                     "it to glTF's Y-up metres")

    # Animations: the clips of one glTF animation (its SkelAnimations, its Xform samples) become
    # one again, in glTF order; a SkelAnimation not from glTF is one of its own, and Xform
    # samples not from glTF join the first.
    clips: dict[tuple, list] = {}
    for sp, result in _skel_animations(pxr, stage, skels, cache, doc.tcps, scene.path, notes,
                                            resampled_skel).items():
        for n, (key, name, chans) in enumerate(result):
            clip = clips.setdefault(key if key is not None else (1, sp, n), [name, {}])
            clip[1].update({(joint_gl[sp][j], path): tr for (j, path), tr in chans.items()})
    for get, per_node in xclips:
        if not per_node:
            continue
        x = {}
        for i, per in per_node.items():
            if i not in gl_index:
                raise UsageError(f"{scene.path}: {prims[i].GetPath()}: animated wrapper prim")
            for path, tr in per.items():
                x[(gl_index[i], path)] = tr
        get = get or (dp.GetCustomDataByKey if dp else (lambda key: None))
        key = _clip_key(get, ANIMATION_INDEX_KEY)
        if key is None and clips:
            clips[min(clips)][1].update(x)
        else:
            name = _clip_name(get, XFORM_ANIMATION_NAME_KEY)
            if key is None and name is None:
                name = "animation"
            clips.setdefault(key if key is not None else (1, "", 0), [name, {}])[1].update(x)
    for g, tokens, anim_prims in weight_sources:
        for ap in anim_prims:
            tr = B.weight_track(pxr, ap, tokens, doc.seconds, scene.path)
            if tr is not None:
                key = _clip_key(ap.GetCustomDataByKey, ANIMATION_INDEX_KEY)
                clip = clips.setdefault(key if key is not None else (1, str(ap.GetPath()), 0),
                                        [_clip_name(ap.GetCustomDataByKey, NAME_KEY) if key is not None
                                         else ap.GetName(), {}])
                clip[1][(g, "weights")] = tr
    animations = []
    time_acc: dict[bytes, int] = {}
    for _, (name, chans) in sorted(clips.items()):
        samplers, channels = [], []
        order = ("translation", "rotation", "scale", "weights")
        for (g, path), tr in sorted(chans.items(), key=lambda kv: (kv[0][0], order.index(kv[0][1]))):
            times = _f32(tr.times)
            if len(times) > 1 and np.any(np.diff(times) <= 0):
                raise UsageError(f"{scene.path}: time samples of {nodes_out[g]['name']!r} {path} collide in "
                                 "float32 seconds")
            key = times.tobytes()
            if key not in time_acc:
                time_acc[key] = b.add(times, "SCALAR", 5126, None, minmax=True)
            vals = np.asarray(tr.values, dtype=np.float64)
            if path == "rotation":
                vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
            kind = {"rotation": "VEC4", "weights": "SCALAR"}.get(path, "VEC3")
            out_acc = b.add(_f32(vals).reshape(len(times), -1) if path != "weights" else _f32(vals).reshape(-1),
                            kind, 5126, None)
            samplers.append({"input": time_acc[key], "output": out_acc, "interpolation": tr.interpolation})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": g, "path": path}})
        animations.append({"samplers": samplers, "channels": channels})
        if name is not None:
            animations[-1]["name"] = name
    while len(b.blob) % 4:
        b.blob.append(0)
    gltf = {"asset": {"version": "2.0", "generator": "tweenkit convert"},
            "scene": 0, "scenes": [{"nodes": roots} if roots else {}]}
    if nodes_out:
        gltf["nodes"] = nodes_out
    if meshes:
        gltf["meshes"] = meshes
    if skins:
        gltf["skins"] = skins
    if animations:
        gltf["animations"] = animations
    if b.accessors:
        gltf["accessors"] = b.accessors
        gltf["bufferViews"] = b.views
        gltf["buffers"] = [{"byteLength": len(b.blob)}]
    if dp:
        restore_hierarchy(gltf, origin, dp.GetCustomDataByKey(CHILDREN_KEY), dp.GetCustomDataByKey(ROOTS_KEY))
    restore_order(gltf, origin, skin_origin, mesh_origin)
    return gltf, bytes(b.blob), notes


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


def _clip_key(get, key: str):
    """The glTF index a converted prim keeps under customData ``key`` (``get``: the prim's
    ``GetCustomDataByKey``), as a sort key (None: not from glTF)."""
    value = get(key)
    return None if value is None else (0, int(value))


def _clip_name(get, key: str) -> str | None:
    value = get(key)
    return None if value is None else str(value)


def _set_trs(out: dict, t, r, s) -> None:
    t, r, s = (np.asarray(v, dtype=np.float64) for v in (t, r, s))
    if np.any(t != 0):
        out["translation"] = [float(x) for x in t]
    r = Q.normalize(r, return_mask=True)[0]
    if np.any(r != np.array([0, 0, 0, 1.0])):
        out["rotation"] = [float(x) for x in r]
    if np.any(s != 1):
        out["scale"] = [float(x) for x in s]
