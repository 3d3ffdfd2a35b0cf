"""glTF scene -> USD stage: Xforms, rigid meshes and UsdSkel, keys as time samples.

The mapping, and what is refused, is the one :mod:`tweenkit.pipelines.convert` states;
:mod:`tweenkit.io.gltf_from_usd` reads it back. Time: a key at ``t`` seconds is the time
code ``t * timeCodesPerSecond``. Quaternions are x, y, z, w here and real-first in Gf,
converted where they are set.
"""
from __future__ import annotations

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io import draco
from tweenkit.io.usd_curves import matrix_trs, trs_matrix
from tweenkit.io.usd_stage import pxr_modules
from tweenkit.io.usd_write import (
    set_time_samples,  # batched Sdf-level time samples
    time_codes,  # seconds -> time codes, float32 rounding snapped
)
from tweenkit.maths import quat as Q

#: USD time codes per second when no ``fps`` is given.
DEFAULT_TCPS = 24.0
#: customData key marking prims that exist only to hold others (dropped on the way back).
WRAPPER_KEY = "tweenkit:wrapper"
#: customData key keeping a node's, skin's or animation's glTF name.
NAME_KEY = "gltfName"


def _one_animation(scene):
    anims = [a for a in scene.animations if a.channels or a.passthrough]
    if len(anims) > 1:
        names = ", ".join(repr(a.label) for a in anims)
        raise UsageError(f"{scene.path}: {len(anims)} animations ({names}); convert writes one USD timeline and "
                         "takes a file with at most one animation")
    anim = anims[0] if anims else None
    if anim is not None and anim.passthrough:
        p = anim.passthrough[0]
        raise UsageError(f"{scene.path}: {p.where}: channel {p.target!r} ({p.reason}) cannot be converted")
    return anim


def _unique_names(pxr, names: list[str]) -> list[str]:
    out, used = [], set()
    for n in names:
        base = pxr.Tf.MakeValidIdentifier(n or "node")
        cand, k = base, 1
        while cand in used:
            cand = f"{base}_{k}"
            k += 1
        used.add(cand)
        out.append(cand)
    return out


def stage_from_gltf(scene, fps: float | None = None):
    """An in-memory ``Usd.Stage`` of a glTF ``scene`` and the notes on what was not converted.

    ``fps``: the stage's timeCodesPerSecond (default :data:`DEFAULT_TCPS`); keys stay at
    their times in seconds whatever the rate. Raises :class:`~tweenkit.errors.UsageError`
    naming the JSON pointer for what has no USD form (see :mod:`tweenkit.pipelines.convert`)."""

    pxr = pxr_modules()
    Usd, UsdGeom, Gf, Vt = pxr.Usd, pxr.UsdGeom, pxr.Gf, pxr.Vt
    doc = scene.document
    raw = doc.raw
    notes: list[str] = []
    for mi, m in enumerate(raw.get("meshes", [])):
        for pi, prim in enumerate(m.get("primitives", [])):
            if prim.get("targets"):
                raise UsageError(f"{scene.path}: /meshes/{mi}/primitives/{pi}: morph targets are not supported "
                                 "by convert")
            if prim.get("mode", 4) != 4:
                raise UsageError(f"{scene.path}: /meshes/{mi}/primitives/{pi}: mode {prim.get('mode')} "
                                 "(only triangles, mode 4, are converted)")
            if "POSITION" not in prim.get("attributes", {}):
                raise UsageError(f"{scene.path}: /meshes/{mi}/primitives/{pi}: no POSITION")
    skels = _plan_skeletons(scene)
    joint_of = {j: k for k, sk in enumerate(skels) for j in sk["nodes"]}
    hidden = set(joint_of) | {m for sk in skels for m in sk["skinned"]} | {m for sk in skels for m in sk["rigid"]}
    anims = [a for a in scene.animations if a.channels or a.passthrough]
    if len(anims) > 1 and any(ch.node not in joint_of for a in anims for ch in a.channels):
        _one_animation(scene)  # several animations of plain nodes: one USD timeline cannot hold them
    anim = anims[0] if len(anims) == 1 else None
    for a in anims:
        if a.passthrough:
            p = a.passthrough[0]
            raise UsageError(f"{scene.path}: {p.where}: channel {p.target!r} ({p.reason}) cannot be converted")
        for ch in a.channels:
            if ch.node in hidden and ch.node not in joint_of:
                raise UsageError(f"{scene.path}: {ch.where}: an animated mesh node inside a skeleton cannot be "
                                 "converted")
    for key in ("materials", "cameras"):
        if raw.get(key):
            notes.append(f"{len(raw[key])} {key} not converted (geometry and animation only)")
    tcps = float(fps) if fps is not None else DEFAULT_TCPS

    by_node: dict[int, dict] = {}
    for a in anims:
        for ch in a.channels:
            if ch.path not in ("rotation", "translation", "scale"):
                raise UsageError(f"{scene.path}: {ch.where}: {ch.path} channels (morph weights) are not supported "
                                 "by convert")
            if ch.track.interpolation == "STEP":
                raise UsageError(f"{scene.path}: {ch.where}: STEP interpolation has no per-attribute USD "
                                 "equivalent (USD holds values only stage-wide, at run time); not converted")
            if ch.track.interpolation != "LINEAR":
                raise UsageError(f"{scene.path}: {ch.where}: {ch.track.interpolation} interpolation has no USD "
                                 "equivalent; give `fps` to resample it")
            if ch.node not in joint_of:
                by_node.setdefault(ch.node, {})[ch.path] = ch.track

    scenes = raw.get("scenes") or []
    si = raw.get("scene", 0)
    if scenes:
        roots = list(scenes[si].get("nodes", []))
    else:
        roots = [n.index for n in scene.nodes if n.parent is None]
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(tcps)
    stage.SetFramesPerSecond(tcps)
    root = UsdGeom.Xform.Define(stage, "/Root")
    root.GetPrim().SetCustomDataByKey(WRAPPER_KEY, True)
    stage.SetDefaultPrim(root.GetPrim())
    codes_all: list[np.ndarray] = []
    reached = set()

    def define(index: int, parent_path, name: str):
        node = scene.nodes[index]
        reached.add(index)
        path = parent_path.AppendChild(name)
        xf = UsdGeom.Xform.Define(stage, path)
        prim = xf.GetPrim()
        prim.SetCustomDataByKey(NAME_KEY, node.name)
        tracks = by_node.get(index, {})
        if node.matrix is not None and not tracks:
            m = np.asarray(node.matrix, dtype=np.float64)
            xf.AddTransformOp().Set(Gf.Matrix4d(*[float(x) for x in m.T.reshape(-1)]))
        else:
            if node.matrix is not None:
                raise UsageError(f"{scene.path}: /nodes/{index}: animated node with a matrix")
            t_op = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat)
            r_op = xf.AddOrientOp(UsdGeom.XformOp.PrecisionFloat)
            s_op = xf.AddScaleOp(UsdGeom.XformOp.PrecisionFloat)
            t_op.Set(Gf.Vec3f(*map(float, node.translation)))
            q = np.asarray(node.rotation, dtype=np.float64)
            r_op.Set(Gf.Quatf(float(q[3]), Gf.Vec3f(*map(float, q[:3]))))
            s_op.Set(Gf.Vec3f(*map(float, node.scale)))
            for kind, op in (("translation", t_op), ("rotation", r_op), ("scale", s_op)):
                tr = tracks.get(kind)
                if tr is None:
                    continue
                codes = time_codes(tr.times, tcps)
                codes_all.append(codes)
                vals = np.asarray(tr.values, dtype=np.float64)
                if kind == "rotation":
                    vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
                    # Vt quaternion arrays take x, y, z, w rows (Gf stores the imaginary part first).
                    arr = Vt.QuatfArray.FromNumpy(np.ascontiguousarray(vals, dtype=np.float32))
                else:
                    arr = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(vals, dtype=np.float32))
                set_time_samples(pxr, op.GetAttr(), codes, arr)
        if node.mesh is not None:
            _define_meshes(pxr, stage, doc, path, node.mesh)
        kids = [c for c in node.children if c not in hidden]
        names = _unique_names(pxr, [scene.nodes[c].name for c in kids]
                              + [sk["name"] for sk in skels if sk["parent"] == index])
        for c, cname in zip(kids, names):
            define(c, path, cname)
        for sk, sname in zip([sk for sk in skels if sk["parent"] == index], names[len(kids):]):
            codes_all.extend(_define_skeleton(pxr, stage, scene, sk, path.AppendChild(sname), anims, tcps, notes))

    top = [r for r in roots if r not in hidden]
    names = _unique_names(pxr, [scene.nodes[r].name for r in top]
                          + [sk["name"] for sk in skels if sk["parent"] is None])
    for r, rname in zip(top, names):
        define(r, root.GetPath(), rname)
    for sk, sname in zip([sk for sk in skels if sk["parent"] is None], names[len(top):]):
        codes_all.extend(_define_skeleton(pxr, stage, scene, sk, root.GetPath().AppendChild(sname), anims, tcps,
                                          notes))
    left = [n.index for n in scene.nodes if n.index not in reached and n.index not in hidden]
    if left:
        animated = [i for i in left if i in by_node]
        notes.append(f"{len(left)} node(s) outside the default scene not converted"
                     + (f" ({len(animated)} animated, first {scene.node_name(animated[0])!r})" if animated else ""))
    if by_node and anim is not None:
        root.GetPrim().SetCustomDataByKey("tweenkit:animation", anim.name)  # the Xform samples' glTF name
    if codes_all:
        stage.SetStartTimeCode(float(min(c.min() for c in codes_all)))
        stage.SetEndTimeCode(float(max(c.max() for c in codes_all)))
    return stage, notes


def _define_meshes(pxr, stage, doc, path, mesh_index: int, skin=None):
    """``skin``: None, ("skinned", skeleton path, slot -> joint index) or
    ("rigid", skeleton path, joint index, geomBindTransform (column-vector 4×4))."""
    UsdGeom, Sdf, Vt = pxr.UsdGeom, pxr.Sdf, pxr.Vt
    m = doc.raw["meshes"][mesh_index]
    names = _unique_names(pxr, [f"mesh_{k}" for k in range(len(m.get("primitives", [])))])
    for k, prim in enumerate(m.get("primitives", [])):
        where = f"/meshes/{mesh_index}/primitives/{k}"
        attrs = prim["attributes"]
        vertex = _vertex_reader(doc, prim, where)
        pts = np.asarray(vertex("POSITION"), dtype=np.float32)
        if "indices" in prim:
            with draco.required(doc, where, "converting it"):
                idx = doc.primitive_indices(prim, where).astype(np.int32)
        else:
            idx = np.arange(len(pts), dtype=np.int32)
        if len(idx) % 3:
            raise UsageError(f"{doc.path}: {where}: {len(idx)} indices is not a whole number of triangles")
        mesh = UsdGeom.Mesh.Define(stage, path.AppendChild(names[k]))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pts)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(idx) // 3, 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(idx)))
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        if len(pts):
            mesh.CreateExtentAttr(Vt.Vec3fArray([pxr.Gf.Vec3f(*map(float, pts.min(0))),
                                                 pxr.Gf.Vec3f(*map(float, pts.max(0)))]))
        if "NORMAL" in attrs:
            n = np.asarray(vertex("NORMAL"), dtype=np.float32)
            mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(n)))
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if "TEXCOORD_0" in attrs:
            uv = np.asarray(vertex("TEXCOORD_0"), dtype=np.float64)
            st = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1).astype(np.float32)
            pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                         UsdGeom.Tokens.vertex)
            pv.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(st)))
        if skin is not None:
            binding = pxr.UsdSkel.BindingAPI.Apply(mesh.GetPrim())
            binding.CreateSkeletonRel().SetTargets([skin[1]])
            if skin[0] == "rigid":
                binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([int(skin[2])]))
                binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
                g = np.asarray(skin[3], dtype=np.float64)
                binding.CreateGeomBindTransformAttr(pxr.Gf.Matrix4d(*[float(x) for x in g.T.reshape(-1)]))
            else:
                js, ws, n = [], [], 0
                while f"JOINTS_{n}" in attrs and f"WEIGHTS_{n}" in attrs:
                    js.append(np.asarray(vertex(f"JOINTS_{n}")))
                    ws.append(np.asarray(vertex(f"WEIGHTS_{n}")))
                    n += 1
                if not js:
                    raise UsageError(f"{doc.path}: {where}: a skinned node's primitive without JOINTS_0/WEIGHTS_0")
                slots = np.concatenate(js, axis=1).astype(np.int64)
                w = np.concatenate(ws, axis=1).astype(np.float32)
                if slots.max(initial=0) >= len(skin[2]):
                    raise UsageError(f"{doc.path}: {where}/attributes/JOINTS_0: joint {slots.max()} is not in the skin")
                idx = np.asarray(skin[2], dtype=np.int32)[slots]
                k = idx.shape[1]
                binding.CreateJointIndicesPrimvar(False, k).Set(
                    Vt.IntArray.FromNumpy(np.ascontiguousarray(idx.reshape(-1))))
                binding.CreateJointWeightsPrimvar(False, k).Set(
                    Vt.FloatArray.FromNumpy(np.ascontiguousarray(w.reshape(-1))))


def _vertex_reader(doc, prim: dict, where: str):
    """``name -> (count, width)`` float64 values of the primitive's attribute, decoded from
    Draco when it is compressed (an InputError at the extension without DracoPy)."""
    def read(name: str) -> np.ndarray:
        with draco.required(doc, where, "converting it"):
            return doc.vertex_attribute(prim, name, where)
    return read


def _local(node) -> np.ndarray:
    if node.matrix is not None:
        return np.asarray(node.matrix, dtype=np.float64)
    return trs_matrix(np.asarray(node.translation, dtype=np.float64)[None],
                      np.asarray(node.rotation, dtype=np.float64)[None],
                      np.asarray(node.scale, dtype=np.float64)[None])[0]


def _plan_skeletons(scene) -> list[dict]:
    """One UsdSkel skeleton per glTF skin: its joints (the skin's joints and the nodes between
    them), the node it hangs under, its skinned meshes and the rigid meshes attached to joints."""
    raw = scene.document.raw
    nodes = scene.nodes
    out, taken = [], {}

    def chain(i):
        c = []
        while i is not None:
            c.append(i)
            i = nodes[i].parent
        return c

    for si, skin in enumerate(raw.get("skins", [])):
        joints = list(skin.get("joints", []))
        where = f"{scene.path}: /skins/{si}"
        if not joints:
            raise UsageError(f"{where}: a skin without joints")
        chains = [chain(j) for j in joints]
        common = set(chains[0]).intersection(*map(set, chains[1:]))
        lca = next((i for i in chains[0] if i in common), None)
        parent = nodes[lca].parent if lca in joints else lca
        members = set()
        for c in chains:
            for i in c:
                if i == parent:
                    break
                members.add(i)
        for i in members:
            if i in taken:
                raise UsageError(f"{where}: shares node {nodes[i].name!r} with skin {taken[i]}; not supported")
            taken[i] = si
            if nodes[i].mesh is not None:
                raise UsageError(f"{where}: joint node {nodes[i].name!r} has a mesh; not supported")
        order = []

        def visit(i):
            order.append(i)
            for c in nodes[i].children:
                if c in members:
                    visit(c)

        for i in sorted(members):
            if nodes[i].parent not in members:
                visit(i)
        skinned = [n.index for n in nodes if n.skin == si]
        for m in skinned:
            if nodes[m].children:
                raise UsageError(f"{scene.path}: /nodes/{m}: a skinned mesh node with children; not supported")
        rigid = []
        for i in order:
            for c in nodes[i].children:
                if c in members:
                    continue
                if nodes[c].mesh is None or nodes[c].children or nodes[c].skin is not None:
                    raise UsageError(f"{scene.path}: /nodes/{c}: node {nodes[c].name!r} under joint "
                                     f"{nodes[i].name!r} is not a childless rigid mesh; not supported")
                rigid.append(c)
        out.append({"skin": si, "nodes": order, "parent": parent, "skinned": skinned, "rigid": rigid,
                    "name": skin.get("name") or f"skin_{si}"})
    return out


def _define_skeleton(pxr, stage, scene, sk, path, anims, tcps, notes) -> list[np.ndarray]:
    """SkelRoot at ``path`` with a Skeleton, one SkelAnimation per glTF animation that moves its
    joints (the first one bound), its skinned meshes and its rigidly attached meshes."""
    UsdSkel, UsdGeom, Gf, Vt = pxr.UsdSkel, pxr.UsdGeom, pxr.Gf, pxr.Vt
    doc, nodes = scene.document, scene.nodes
    order = sk["nodes"]
    pos = {n: k for k, n in enumerate(order)}
    tokens = []
    for n in order:
        siblings = [c for c in (nodes[nodes[n].parent].children if nodes[n].parent in pos else
                                [m for m in order if nodes[m].parent not in pos])]
        names = dict(zip(siblings, _unique_names(pxr, [nodes[c].name for c in siblings])))
        par = nodes[n].parent
        tokens.append(names[n] if par not in pos else f"{tokens[pos[par]]}/{names[n]}")
    local = [_local(nodes[n]) for n in order]
    skel_space = []
    for k, n in enumerate(order):
        par = nodes[n].parent
        skel_space.append(local[k] if par not in pos else skel_space[pos[par]] @ local[k])
    skin = doc.raw["skins"][sk["skin"]]
    bind = list(skel_space)
    if "inverseBindMatrices" in skin:
        ibm = np.asarray(doc.accessor(skin["inverseBindMatrices"], where=f"/skins/{sk['skin']}/inverseBindMatrices"),
                         dtype=np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major -> matrices
        for slot, j in enumerate(skin["joints"]):
            bind[pos[j]] = np.linalg.inv(ibm[slot])
    else:
        for j in skin["joints"]:
            bind[pos[j]] = np.eye(4)  # glTF: identity inverse bind matrices

    def gf(m):
        return Gf.Matrix4d(*[float(x) for x in np.asarray(m).T.reshape(-1)])

    root = UsdSkel.Root.Define(stage, path)
    root.GetPrim().SetCustomDataByKey(WRAPPER_KEY, True)
    root.GetPrim().SetCustomDataByKey(NAME_KEY, sk["name"])
    skel = UsdSkel.Skeleton.Define(stage, path.AppendChild("Skeleton"))
    skel.GetPrim().SetCustomDataByKey(WRAPPER_KEY, True)
    skel.GetPrim().SetCustomDataByKey("tweenkit:jointNames", Vt.StringArray([nodes[n].name for n in order]))
    skel.CreateJointsAttr(Vt.TokenArray(tokens))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([gf(m) for m in bind]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([gf(m) for m in local]))
    codes_all = []
    anim_paths = []
    anim_names = _unique_names(pxr, ["Anim_" + (a.name or f"animation_{a.index}") for a in anims])
    for a, aname in zip(anims, anim_names):
        chans = {(ch.node, ch.path): ch.track for ch in a.channels if ch.node in pos}
        if not chans:
            continue
        times = np.unique(np.concatenate([tr.times for tr in chans.values()]))
        codes = time_codes(times, tcps)
        codes_all.append(codes)
        rot = np.empty((len(times), len(order), 4))
        tra = np.empty((len(times), len(order), 3))
        sca = np.empty((len(times), len(order), 3))
        for k, n in enumerate(order):
            node = nodes[n]
            t0, q0, s0 = node.translation, node.rotation, node.scale
            if node.matrix is not None:
                tt, qq, ss = matrix_trs(np.asarray(node.matrix)[None])
                t0, q0, s0 = tt[0], qq[0], ss[0]
            tr = chans.get((n, "rotation"))
            q = tr.evaluate(times) if tr is not None else np.repeat(np.asarray(q0, float)[None], len(times), 0)
            rot[:, k] = Q.unflip(Q.normalize(q, return_mask=True)[0])
            tr = chans.get((n, "translation"))
            tra[:, k] = tr.evaluate(times) if tr is not None else np.asarray(t0, float)[None]
            tr = chans.get((n, "scale"))
            sca[:, k] = tr.evaluate(times) if tr is not None else np.asarray(s0, float)[None]
        ap = path.AppendChild(aname)
        sa = UsdSkel.Animation.Define(stage, ap)
        sa.GetPrim().SetCustomDataByKey(NAME_KEY, a.name)
        sa.GetPrim().SetCustomDataByKey("tweenkit:skeleton", str(skel.GetPath()))
        sa.CreateJointsAttr(Vt.TokenArray(tokens))
        ra, ta, sc = sa.CreateRotationsAttr(), sa.CreateTranslationsAttr(), sa.CreateScalesAttr()
        # Vt quaternion arrays take x, y, z, w rows (Gf stores the imaginary part first).
        rot32, tra32, sca16 = rot.astype(np.float32), tra.astype(np.float32), sca.astype(np.float16)
        set_time_samples(pxr, ra, codes, (Vt.QuatfArray.FromNumpy(f) for f in rot32))
        set_time_samples(pxr, ta, codes, (Vt.Vec3fArray.FromNumpy(f) for f in tra32))
        set_time_samples(pxr, sc, codes, (Vt.Vec3hArray.FromNumpy(f) for f in sca16))
        anim_paths.append(ap)
    if anim_paths:
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim_paths[0]])
    members = sk["skinned"] + sk["rigid"]
    mnames = _unique_names(pxr, ["Skeleton"] + anim_names + [nodes[m].name for m in members])[1 + len(anim_names):]
    slot_map = [pos[j] for j in skin["joints"]]
    for m, mname in zip(members, mnames):
        xf = UsdGeom.Xform.Define(stage, path.AppendChild(mname))
        xf.GetPrim().SetCustomDataByKey(NAME_KEY, nodes[m].name)
        if m in sk["skinned"]:
            binding = ("skinned", skel.GetPath(), slot_map)
        else:
            j = pos[nodes[m].parent]
            binding = ("rigid", skel.GetPath(), j, bind[j] @ _local(nodes[m]))
        _define_meshes(pxr, stage, doc, xf.GetPath(), nodes[m].mesh, binding)
    return codes_all


