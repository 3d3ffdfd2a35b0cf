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
  ``customData["gltfName"]`` and used on the way back.
* **Time.** timeCodesPerSecond is 24 (or ``fps``); a key at ``t`` seconds is the
  time code ``t * tcps``, a double (fractional when needed; codes within
  float32 rounding of four decimals are snapped, as in the USD writer), so
  keys land where they were whatever the source rate. start/endTimeCode
  span the keys; upAxis Y, metersPerUnit 1, framesPerSecond = tcps.
* **Curves.** glTF LINEAR rotations are slerped on the short arc; USD slerps
  ``orient`` and SkelAnimation quaternions, and keys are unflipped
  (neighbours with a positive dot) so both evaluate one curve. CUBICSPLINE
  has no USD equivalent: it needs ``fps`` (:func:`tweenkit.resample` first);
  STEP (held per attribute) has none at all and is refused. From USD, only sampled ``orient`` /
  ``translate`` / ``scale`` ops and SkelAnimations are exact; Euler and
  ``transform`` ops need ``fps``.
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
  ``SkelAnimation`` per glTF animation (joints, rotations quatf[],
  translations float3[], scales half3[] at the union of the channel key
  times — exact, a slerp/lerp split at its own values is the same curve; the
  first bound as ``skel:animationSource``, each marked with
  ``customData["tweenkit"]["skeleton"]``), and the skinned meshes with
  SkelBindingAPI (``skel:skeleton``, ``primvars:skel:jointIndices`` /
  ``jointWeights``, vertex interpolation). A rigid mesh hanging off a joint
  becomes a rigid skin (one joint, weight 1, constant interpolation,
  ``geomBindTransform`` = bind · local) and comes back as a child of that
  joint. From USD, every Skeleton's joints become nodes, each skinned Mesh a
  skinned primitive (geomBindTransform baked into the points) and each
  SkelAnimation bound to (or marked for) a skeleton an animation.
* **Axes.** A USD stage that is not Y-up in metres gets a root node
  ``usd_stage_axes`` carrying the rotation / scale to glTF's frame.

Refused: morph targets, several animations when one moves a non-joint node
(one USD timeline), KHR_animation_pointer channels, non-triangle primitives,
nodes under joints other than childless rigid meshes, ``.usdz`` output.
Not converted (a note says so): materials, cameras; non-Mesh gprims become
empty nodes.
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from tweenkit.budget import animation_where, check, curves
from tweenkit.errors import InputError, OutputError, UsageError
from tweenkit.io import GLTF_SUFFIXES, USD_SUFFIXES, draco, load, output_format
from tweenkit.io.files import same_file, write_atomically
from tweenkit.io.usd_curves import matrix_trs
from tweenkit.io.usd_diagnostics import captured, tf_error_text
from tweenkit.io.usd_stage import (
    XFORM_ANIMATION,
    gf_matrix_to_numpy,
    pxr_modules,
    quats_from_vt,
)
from tweenkit.io.usd_write import (  # seconds -> time codes, float32 rounding snapped (0.8, not 0.80000001)
    WriteResult,
    export_bytes,
    time_codes,
    write_output,
)
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.operations.repair import load_checked

#: USD time codes per second when --fps is not given.
DEFAULT_TCPS = 24.0
WRAPPER_KEY = "tweenkit:wrapper"
NAME_KEY = "gltfName"


def convert(input_path, output_path, fps: float | None = None, force: bool = False) -> WriteResult:
    """Convert ``input_path`` (glTF or USD) to ``output_path`` (the other format).

    ``fps``: resample every animation to this rate first (and use it as the
    USD timeCodesPerSecond); ``None`` keeps the keys as they are. The input is
    read as every command reads it (:func:`tweenkit.operations.repair.load_checked`): spec
    errors are refused, or with ``force`` repaired where they have one repair.
    """

    src, dst = Path(input_path), Path(output_path)
    out_fmt = output_format(dst)
    if src.suffix.lower() not in GLTF_SUFFIXES + USD_SUFFIXES:
        load(src)  # raises the reader's own message (unknown file type)
    in_fmt = output_format(src)
    if in_fmt == out_fmt:
        raise UsageError(f"{dst}: convert goes between glTF and USD; for {in_fmt} -> {in_fmt} use "
                         "`tweenkit resample`")
    if same_file(src, dst):
        raise UsageError(f"{dst}: would overwrite the input")
    if out_fmt == "usd" and dst.suffix.lower() == ".usdz":
        raise UsageError(f"{dst}: .usdz output is not supported by convert; write .usda or .usdc")
    resampling = None
    if fps is not None:
        from tweenkit.operations.resample import ResampleOptions

        resampling = ResampleOptions(fps=fps).validated()   # before the input is read

    scene, repairs = load_checked(src, force=force)
    if resampling is not None and scene.animations:
        from tweenkit.operations.resample import resample

        scene, _ = resample(scene, resampling)

    for anim in scene.animations:  # every key becomes a time sample (a Python value) before the write
        n = sum(c.track.keys * curves(c.track, c.path) for c in anim.channels)
        check(src, animation_where(anim), n, "time samples to write", "convert with a lower `fps`", held=True)

    pxr = pxr_modules()
    with captured() as diag:  # USD's own messages: one error line or one note, never stderr
        try:
            if out_fmt == "usd":
                result = _gltf_to_usd(scene, dst, fps)
            else:
                result = _usd_to_gltf(scene, dst, fps is not None)
        except pxr.Tf.ErrorException as exc:
            if out_fmt == "usd":
                raise OutputError(f"{dst}: cannot write: USD failed while building the stage: "
                                  f"{tf_error_text(exc)}") from None
            raise InputError(src, "", f"USD cannot read it: {tf_error_text(exc)}") from None
    result.notes[:0] = [f"repaired: {r}" for r in repairs]
    result.notes.extend(diag.notes(f"converting {src.name}"))
    return result


# ---------------------------------------------------------------------------------------------
# glTF -> USD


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


def _gltf_to_usd(scene, dst: Path, fps) -> WriteResult:

    pxr = pxr_modules()
    Usd, UsdGeom, Gf = pxr.Usd, pxr.UsdGeom, pxr.Gf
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
                attr = op.GetAttr()
                if kind == "rotation":
                    vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
                    for c, v in zip(codes, vals):
                        attr.Set(Gf.Quatf(float(v[3]), Gf.Vec3f(*map(float, v[:3]))), float(c))
                else:
                    for c, v in zip(codes, vals):
                        attr.Set(Gf.Vec3f(*map(float, v)), float(c))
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
    return _export_usd(stage, dst, notes)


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
    return _trs(node.translation, node.rotation, node.scale)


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
                from tweenkit.io.usd_curves import matrix_trs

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
        for i, c in enumerate(codes):
            # Vt quaternion arrays take x, y, z, w rows (Gf stores the imaginary part first).
            ra.Set(Vt.QuatfArray.FromNumpy(np.ascontiguousarray(rot[i], dtype=np.float32)), float(c))
            ta.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(tra[i], dtype=np.float32)), float(c))
            sc.Set(Vt.Vec3hArray.FromNumpy(np.ascontiguousarray(sca[i], dtype=np.float16)), float(c))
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


def _export_usd(stage, dst: Path, notes) -> WriteResult:
    """The stage's root layer as bytes (in memory, or in a private temporary folder: never
    next to ``dst``), then written atomically; a full disk or a read-only folder is one
    OutputError naming ``dst`` (the extension picks the format; .usd: crate, pxr's default)."""

    data = export_bytes(pxr_modules(), stage.GetRootLayer(), dst)
    return WriteResult(write_output(dst, data), notes)


# ---------------------------------------------------------------------------------------------
# USD -> glTF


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
        W = np.pad(W, ((0, 0), (0, k - W.shape[1])))
        for n in range(k // 4):
            attrs[f"JOINTS_{n}"] = b.add(np.ascontiguousarray(J[:, 4 * n:4 * n + 4], dtype=np.uint16), "VEC4", 5123,
                                         34962)
            attrs[f"WEIGHTS_{n}"] = b.add(_f32(W[:, 4 * n:4 * n + 4]), "VEC4", 5126, 34962)
    n = len(P)
    if n < 65536:
        ind = b.add(np.ascontiguousarray(indices, dtype=np.uint16), "SCALAR", 5123, 34963)
    else:
        ind = b.add(np.ascontiguousarray(indices, dtype=np.uint32), "SCALAR", 5125, 34963)
    return {"attributes": attrs, "indices": ind, "mode": 4}


def _skel_info(pxr, stage, file):
    """Skeletons (path -> joints, parents, rest locals, binds, names) and the skin binding of
    each mesh prim (path -> (skeleton path, joint indices (V, K) into the skeleton, weights,
    geomBindTransform, rigid))."""
    Usd, UsdSkel = pxr.Usd, pxr.UsdSkel

    skels, bound = {}, {}
    cache = UsdSkel.Cache()
    for prim in stage.Traverse():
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
            skels[str(prim.GetPath())] = {"joints": joints, "parents": parents, "bind": bind, "local": local,
                                          "names": names, "prim": prim}
        if prim.IsA(UsdSkel.Root):
            root = UsdSkel.Root(prim)
            cache.Populate(root, Usd.PrimDefaultPredicate)
            for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
                skel_path = str(binding.GetSkeleton().GetPrim().GetPath())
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
    return skels, bound, cache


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
            for attr, path in ((sa.GetRotationsAttr(), "rotation"), (sa.GetTranslationsAttr(), "translation"),
                               (sa.GetScalesAttr(), "scale")):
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
                    if tok not in slot:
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
                name = prim.GetCustomDataByKey(NAME_KEY)
                result.append((str(name) if name is not None else prim.GetName(), chans))
        if not chosen:
            continue
        out[sp] = result
    return out


def _usd_to_gltf(scene, dst: Path, resampled: bool) -> WriteResult:

    pxr = pxr_modules()
    UsdGeom = pxr.UsdGeom
    doc = scene.document
    stage = doc.stage
    notes: list[str] = list(getattr(doc, "diagnostics", []))  # what USD said while the input was read
    prims = [p for p in stage.Traverse() if p.IsA(UsdGeom.Xformable)]
    if len(prims) > len(scene.nodes) or any(scene.nodes[i].name != p.GetName() for i, p in enumerate(prims)):
        raise OutputError(f"{scene.path}: the prims and the scene's nodes do not match")  # reader changed
    skels, bound, cache = _skel_info(pxr, stage, scene.path)
    resampled_skel = {(c.source["prim"], c.source["joint"], c.path): c.track for a in scene.animations
                      for c in a.channels if resampled and c.source.get("kind") == "skel"}
    xanims = [a for a in scene.animations if a.name == XFORM_ANIMATION and (a.channels or a.passthrough)]
    anim = xanims[0] if xanims else None
    if anim is not None and anim.passthrough:
        p = anim.passthrough[0]
        raise UsageError(f"{scene.path}: {p.where}: {p.target!r} ({p.reason}) cannot be converted")
    tracks: dict[int, dict] = {}
    if anim is not None:
        for ch in anim.channels:
            exact = type(ch.track) is Track and ch.track.interpolation in ("LINEAR", "STEP")
            if not exact:
                raise UsageError(f"{scene.path}: {ch.where}: this {ch.path} is not a sampled orient / translate / "
                                 "scale op (rotate or transform ops interpolate differently from glTF); give "
                                 "`fps` to sample it")
            tracks.setdefault(ch.node, {})[ch.path] = ch.track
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
    gl_index: dict[int, int] = {}
    parent_of: dict[int, int | None] = {}  # glTF node -> glTF parent
    for i, p in enumerate(prims):
        if is_wrapper(p) or absorbed(p):
            continue
        gl_index[i] = len(nodes_out)
        n = scene.nodes[i]
        name = p.GetCustomDataByKey(NAME_KEY)
        out = {"name": str(name) if name is not None else p.GetName()}
        if n.matrix is not None and i not in tracks:
            out["matrix"] = [float(x) for x in np.asarray(n.matrix, dtype=np.float64).T.reshape(-1)]
        else:
            if n.matrix is not None:
                recomposed = _trs(n.translation, n.rotation, n.scale)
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
            out = {"name": name}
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
    meshes, skins, skin_of = [], [], {}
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
                    skins.append({"joints": joint_gl[sp], "inverseBindMatrices": acc,
                                  "name": str(info["prim"].GetParent().GetCustomDataByKey(NAME_KEY) or
                                              info["prim"].GetName())})
                nodes_out[g]["skin"] = skin_of[sp]
        nodes_out[g]["mesh"] = len(meshes)
        meshes.append({"name": nodes_out[g]["name"], "primitives": prims_out})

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
        roots = [len(nodes_out) - 1]
        notes.append(f"the stage is {up}-up with metersPerUnit {mpu:g}; a root node 'usd_stage_axes' converts "
                     "it to glTF's Y-up metres")

    # Animations: each SkelAnimation is one; the Xform samples join the first.
    gl_anims: list[tuple[str, dict]] = []
    for sp, result in _skel_animations(pxr, stage, skels, cache, doc.tcps, scene.path, notes,
                                            resampled_skel).items():
        for name, chans in result:
            gl_anims.append((name, {(joint_gl[sp][j], path): tr for (j, path), tr in chans.items()}))
    if tracks:
        x = {}
        for i, per in tracks.items():
            if i not in gl_index:
                raise UsageError(f"{scene.path}: {prims[i].GetPath()}: animated wrapper prim")
            for path, tr in per.items():
                x[(gl_index[i], path)] = tr
        if gl_anims:
            gl_anims[0][1].update(x)
        else:
            dp = stage.GetDefaultPrim()
            name = dp.GetCustomDataByKey("tweenkit:animation") if dp else None
            gl_anims.append((str(name) if name is not None else "animation", x))
    animations = []
    time_acc: dict[bytes, int] = {}
    for name, chans in gl_anims:
        samplers, channels = [], []
        order = ("translation", "rotation", "scale")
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
            out_acc = b.add(_f32(vals), "VEC4" if path == "rotation" else "VEC3", 5126, None)
            samplers.append({"input": time_acc[key], "output": out_acc, "interpolation": tr.interpolation})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": g, "path": path}})
        animations.append({"name": name, "samplers": samplers, "channels": channels})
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
    files = []
    if dst.suffix.lower() == ".glb":
        js = json.dumps(gltf, separators=(",", ":")).encode()
        js += b" " * (-len(js) % 4)
        body = struct.pack("<II", len(js), 0x4E4F534A) + js
        if b.accessors:
            body += struct.pack("<II", len(b.blob), 0x004E4942) + bytes(b.blob)
        data = struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body
        files.append((dst, data))
    else:
        if b.accessors:
            bin_path = dst.with_suffix(".bin")
            gltf["buffers"][0]["uri"] = bin_path.name
            files.append((bin_path, bytes(b.blob)))
        files.append((dst, json.dumps(gltf, indent=1).encode()))
    return WriteResult(write_atomically(files), notes)


def _set_trs(out: dict, t, r, s) -> None:
    t, r, s = (np.asarray(v, dtype=np.float64) for v in (t, r, s))
    if np.any(t != 0):
        out["translation"] = [float(x) for x in t]
    r = Q.normalize(r, return_mask=True)[0]
    if np.any(r != np.array([0, 0, 0, 1.0])):
        out["rotation"] = [float(x) for x in r]
    if np.any(s != 1):
        out["scale"] = [float(x) for x in s]


def _trs(t, q, s) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Q.to_matrix(np.asarray(q, dtype=np.float64)) * np.asarray(s, dtype=np.float64)[None, :]
    m[:3, 3] = t
    return m
