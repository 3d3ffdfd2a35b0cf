"""glTF scene -> USD stage: Xforms, rigid meshes and UsdSkel, keys as time samples.

The mapping, and what is refused, is the one :mod:`tweenkit.pipelines.convert` states;
:mod:`tweenkit.io.convert.gltf_from_usd` reads it back. Time: a key at ``t`` seconds is the time
code ``t * timeCodesPerSecond``. Quaternions are x, y, z, w here and real-first in Gf,
converted where they are set.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from tweenkit import budget
from tweenkit.errors import UsageError
from tweenkit.io.compression import draco
from tweenkit.io.gltf.scenes import default_roots
from tweenkit.io.usd import blendshapes as B
from tweenkit.io.usd.clips import author_variants
from tweenkit.io.usd.curves import matrix_trs, trs_matrix
from tweenkit.io.usd.stage import pxr_modules
from tweenkit.io.usd.write import (
    set_time_samples,  # batched, in the stage's edit target
    time_codes,  # seconds -> time codes, float32 rounding snapped
)
from tweenkit.maths import quat as Q
from tweenkit.model.pose import topological

#: USD time codes per second when no ``fps`` is given.
DEFAULT_TCPS = 24.0
#: customData key marking prims that exist only to hold others (dropped on the way back).
WRAPPER_KEY = "tweenkit:wrapper"
#: customData key keeping a node's, skin's, animation's or mesh prim's glTF name (absent
#: when the glTF object has none: the way back then writes no ``name``).
NAME_KEY = "gltfName"
#: customData key keeping a node Xform's glTF node index (the way back restores the order).
INDEX_KEY = "tweenkit:gltfIndex"
#: Skeleton customData: the glTF node index of each joint, in joint order.
JOINT_INDICES_KEY = "tweenkit:jointIndices"
#: Root customData: the glTF indices of the nodes that have no name.
UNNAMED_KEY = "tweenkit:unnamedNodes"
#: Root customData: the glTF hierarchy, so the way back lists children and scene roots as
#: glTF did (a skinned mesh node sits under its SkelRoot in USD, anywhere in glTF):
#: ``{"<node index>": children}`` and the default scene's ``nodes``.
CHILDREN_KEY = "tweenkit:gltfChildren"
ROOTS_KEY = "tweenkit:gltfRoots"
#: customData keys on SkelRoot / SkelAnimation / UsdGeom.Mesh prims: the glTF skin index,
#: animation index, mesh name and mesh index.
SKIN_INDEX_KEY = "tweenkit:gltfSkin"
ANIMATION_INDEX_KEY = "tweenkit:gltfAnimation"
MESH_NAME_KEY = "tweenkit:gltfMeshName"
MESH_INDEX_KEY = "tweenkit:gltfMesh"
#: SkelAnimation customData: {path: indices into its ``joints``} of the joints each channel path
#: animates (the others hold their rest values, and are no channels on the way back).
ANIMATED_KEY = "tweenkit:animated"
#: Root customData: the glTF name of the animation the Xform time samples hold.
XFORM_ANIMATION_NAME_KEY = "tweenkit:animation"


def gltf_name(raw: dict, kind: str, index: int) -> str | None:
    """The ``name`` of ``raw[kind][index]`` as written (None when it has none)."""
    items = raw.get(kind) or []
    name = items[index].get("name") if 0 <= index < len(items) else None
    return name if isinstance(name, str) else None


def set_name(prim, name: str | None) -> None:
    """Keep a glTF name in ``customData`` (nothing when there is none)."""
    if name is not None:
        prim.SetCustomDataByKey(NAME_KEY, name)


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


@dataclass
class Plan:
    """What :func:`plan_conversion` decided about a glTF scene before any prim exists.

    ``skels``: one dict per glTF skin (:func:`_plan_skeletons`), ``skels_under`` the node each
    hangs under -> its skeletons in order (None: the root); ``joint_of`` joint node -> skeleton
    index; ``hidden`` the nodes that are no Xform of their own (joints, skinned and
    joint-attached meshes). ``anims`` the animations written, ``variants`` whether there are
    several (a variant set, io/usd/clips.py); per animation ``clips`` {(node, path): Track} of
    the non-joint nodes and ``weights`` {node: weights Track}; ``by_node`` node -> the paths
    any animation moves. ``roots`` the nodes written at the top, ``tcps`` the stage's time
    codes per second, ``notes`` what is not converted (the later passes add to it)."""
    tcps: float
    skels: list
    skels_under: dict
    joint_of: dict
    hidden: set
    anims: list
    variants: bool
    clips: list
    weights: list
    by_node: dict
    roots: list
    notes: list


@dataclass
class Built:
    """What :func:`define_prims` left for the animation pass: the time codes of every sample set
    authored so far (the stage's range), the nodes reached from the roots, ``op_attrs``
    {(node, path): (its xformOp attribute, the rest value)} and ``skel_clips`` {Skeleton path:
    {glTF animation index: SkelAnimation path}}."""
    codes: list = field(default_factory=list)
    reached: set = field(default_factory=set)
    op_attrs: dict = field(default_factory=dict)
    skel_clips: dict = field(default_factory=dict)


class NoSink:
    """Where :func:`stage_from_gltf` reports the samples it authors when the stage stays in
    memory: nowhere (:class:`tweenkit.io.convert.usd_output.CrateSink` saves to a file)."""
    layer = None

    def authored(self, values: int) -> None:
        pass


def stage_from_gltf(scene, fps: float | None = None, sink=None):
    """A ``Usd.Stage`` of a glTF ``scene`` and the notes on what was not converted.

    ``fps``: the stage's timeCodesPerSecond (default :data:`DEFAULT_TCPS`); keys stay at
    their times in seconds whatever the rate. Raises :class:`~tweenkit.errors.UsageError`
    naming the JSON pointer for what has no USD form (see :mod:`tweenkit.pipelines.convert`).
    ``sink``: None for a stage in memory, else a :class:`~tweenkit.io.convert.usd_output.CrateSink`
    whose layer becomes the root layer and is told the count of each attribute's samples.

    Four passes, each handing the next its data: :func:`plan_conversion` (checks, no USD),
    :func:`new_stage`, :func:`define_prims` (hierarchy, meshes, skeletons, joint samples),
    :func:`author_animations` (Xform samples, variants), then the stage's time range."""
    pxr = pxr_modules()
    sink = sink if sink is not None else NoSink()
    plan = plan_conversion(scene, fps)
    stage, root = new_stage(pxr, scene, plan, sink.layer)
    built = define_prims(pxr, stage, root, scene, plan, sink)
    author_animations(pxr, stage, root, scene, plan, built, sink)
    if built.codes:
        stage.SetStartTimeCode(float(min(c.min() for c in built.codes)))
        stage.SetEndTimeCode(float(max(c.max() for c in built.codes)))
    if scene.document.draco_recounted:
        plan.notes.append(draco.recount_note(scene.document.draco_recounted))
    return stage, plan.notes


def plan_conversion(scene, fps: float | None) -> Plan:
    """Pass 1: refuse what has no USD form (a UsageError naming the JSON pointer), in the order
    a reader meets it, and decide the skeletons, the animations and their split into Xform
    clips and morph weights. Makes no USD object."""
    raw = scene.document.raw
    _refuse_primitives(scene)
    skels = _plan_skeletons(scene)
    skels_under: dict = {}
    for sk in skels:
        skels_under.setdefault(sk["parent"], []).append(sk)
    for sk in skels:
        for m in sk["skinned"] + sk["rigid"]:
            if _morph_count(raw, scene.nodes[m].mesh):
                raise UsageError(f"{scene.path}: /meshes/{scene.nodes[m].mesh}: morph targets on a skinned mesh (or "
                                 "one under a joint) are not converted; only rigid meshes' are")
    joint_of = {j: k for k, sk in enumerate(skels) for j in sk["nodes"]}
    hidden = set(joint_of) | {m for sk in skels for m in sk["skinned"] + sk["rigid"]}
    anims = [a for a in scene.animations if a.channels or a.passthrough]
    for a in anims:
        if a.passthrough:
            p = a.passthrough[0]
            raise UsageError(f"{scene.path}: {p.where}: channel {p.target!r} ({p.reason}) cannot be converted")
        for ch in a.channels:
            if ch.node in hidden and ch.node not in joint_of:
                raise UsageError(f"{scene.path}: {ch.where}: an animated mesh node inside a skeleton cannot be "
                                 "converted")
    notes = [f"{len(raw[key])} {key} not converted (geometry and animation only)"
             for key in ("materials", "cameras") if raw.get(key)]
    clips, weights = _split_channels(scene, anims, joint_of)
    by_node: dict[int, set] = {}
    for clip in clips:
        for node, path in clip:
            by_node.setdefault(node, set()).add(path)
    roots = default_roots(scene.path, raw)   # each listed once, and a root: written once each
    if roots is None:
        roots = [n.index for n in scene.nodes if n.parent is None]
    _check_paths(scene, roots)
    return Plan(tcps=float(fps) if fps is not None else DEFAULT_TCPS, skels=skels, skels_under=skels_under,
                joint_of=joint_of, hidden=hidden, anims=anims, variants=len(anims) > 1, clips=clips,
                weights=weights, by_node=by_node, roots=roots, notes=notes)


def _refuse_primitives(scene) -> None:
    """Only triangle primitives with positions are converted."""
    for mi, m in enumerate(scene.document.raw.get("meshes", [])):
        for pi, prim in enumerate(m.get("primitives", [])):
            if prim.get("mode", 4) != 4:
                raise UsageError(f"{scene.path}: /meshes/{mi}/primitives/{pi}: mode {prim.get('mode')} "
                                 "(only triangles, mode 4, are converted)")
            if "POSITION" not in prim.get("attributes", {}):
                raise UsageError(f"{scene.path}: /meshes/{mi}/primitives/{pi}: no POSITION")


def _split_channels(scene, anims: list, joint_of: dict) -> tuple[list, list]:
    """Per animation, ``({(node, path): Track}`` of the non-joint nodes' TRS channels,
    ``{node: weights Track})``; refuses STEP and CUBICSPLINE (give ``fps`` to resample)."""
    clips: list[dict] = [{} for _ in anims]
    weights: list[dict] = [{} for _ in anims]
    for a, clip, wclip in zip(anims, clips, weights):
        for ch in a.channels:
            if ch.path == "weights" and ch.track.interpolation == "LINEAR":
                wclip[ch.node] = ch.track
            if ch.track.interpolation == "STEP":
                raise UsageError(f"{scene.path}: {ch.where}: STEP interpolation has no per-attribute USD "
                                 "equivalent (USD holds values only stage-wide, at run time); not converted")
            if ch.track.interpolation != "LINEAR":
                raise UsageError(f"{scene.path}: {ch.where}: {ch.track.interpolation} interpolation has no USD "
                                 "equivalent; give `fps` to resample it")
            if ch.node not in joint_of and ch.path != "weights":
                clip[(ch.node, ch.path)] = ch.track
    return clips, weights


def new_stage(pxr, scene, plan: Plan, layer=None):
    """Pass 2: the stage (in memory, or on ``layer``) with its metadata and the ``/Root`` wrapper
    that keeps the glTF hierarchy and unnamed nodes; returns ``(stage, root Xform)``."""
    Usd, UsdGeom = pxr.Usd, pxr.UsdGeom
    stage = Usd.Stage.CreateInMemory() if layer is None else Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(plan.tcps)
    stage.SetFramesPerSecond(plan.tcps)
    root = UsdGeom.Xform.Define(stage, "/Root")
    root.GetPrim().SetCustomDataByKey(WRAPPER_KEY, True)
    stage.SetDefaultPrim(root.GetPrim())
    unnamed = [i for i in range(len(scene.nodes)) if gltf_name(scene.document.raw, "nodes", i) is None]
    if unnamed:
        root.GetPrim().SetCustomDataByKey(UNNAMED_KEY, pxr.Vt.IntArray(unnamed))
    _keep_hierarchy(pxr, root.GetPrim(), scene, plan.roots)
    return stage, root


def define_prims(pxr, stage, root, scene, plan: Plan, sink) -> Built:
    """Pass 3: every node's prim under ``root`` depth first (each node's children, then the
    skeletons hanging under it), the skeletons under no node, and a note for the nodes
    outside the default scene. Joint and morph weight samples are authored here."""
    built = Built()
    prims = _PrimPass(pxr, stage, scene, plan, built, sink)
    top = [r for r in plan.roots if r not in plan.hidden]
    free = plan.skels_under.get(None, [])
    names = _unique_names(pxr, [scene.nodes[r].name for r in top] + [sk["name"] for sk in free])
    _walk([(prims.node, (r, root.GetPath(), rname)) for r, rname in zip(top, names)])
    for sk, sname in zip(free, names[len(top):]):
        prims.skeleton(sk, root.GetPath().AppendChild(sname))
    left = [n.index for n in scene.nodes if n.index not in built.reached and n.index not in plan.hidden]
    if left:
        animated = [i for i in left if i in plan.by_node]
        plan.notes.append(f"{len(left)} node(s) outside the default scene not converted"
                          + (f" ({len(animated)} animated, first {scene.node_name(animated[0])!r})"
                             if animated else ""))
    return built


class _PrimPass:
    """The state :func:`define_prims` shares between its node and skeleton steps."""

    def __init__(self, pxr, stage, scene, plan: Plan, built: Built, sink):
        self.pxr, self.stage, self.scene, self.plan, self.built, self.sink = pxr, stage, scene, plan, built, sink

    def node(self, index: int, parent_path, name: str) -> list:
        """Node ``index``'s prim under ``parent_path``; returns the work that follows it: its
        children's ``node`` calls, then its skeletons (:func:`_walk` runs them in that order)."""
        pxr, stage, scene, plan = self.pxr, self.stage, self.scene, self.plan
        UsdGeom, raw = pxr.UsdGeom, scene.document.raw
        node = scene.nodes[index]
        self.built.reached.add(index)
        path = parent_path.AppendChild(name)
        morphs = _morph_count(raw, node.mesh)
        # A mesh node with morph targets is a SkelRoot, for the skeleton its blend shapes need.
        xf = UsdGeom.Xformable(pxr.UsdSkel.Root.Define(stage, path)) if morphs else UsdGeom.Xform.Define(stage, path)
        prim = xf.GetPrim()
        set_name(prim, gltf_name(raw, "nodes", index))
        prim.SetCustomDataByKey(INDEX_KEY, index)
        self._xform_ops(xf, index)
        if morphs:
            self.built.codes.extend(_define_morph_skeleton(pxr, stage, scene, index, path, plan.anims, plan.weights,
                                                           plan.tcps, self.built.skel_clips, not plan.variants,
                                                           plan.notes, self.sink))
        elif node.mesh is not None:
            _define_meshes(pxr, stage, scene.document, path, node.mesh)
        kids = [c for c in node.children if c not in plan.hidden]
        under = plan.skels_under.get(index, [])
        names = _unique_names(pxr, (["Skeleton"] if morphs else []) + [scene.nodes[c].name for c in kids]
                              + [sk["name"] for sk in under])[1 if morphs else 0:]
        then = [(self.node, (c, path, cname)) for c, cname in zip(kids, names)]
        then.extend((self.skeleton, (sk, path.AppendChild(sname))) for sk, sname in zip(under, names[len(kids):]))
        return then

    def _xform_ops(self, xf, index: int) -> None:
        """A matrix op for a still node with a matrix, else translate / orient / scale ops
        holding the rest pose (with clips, each variant holds its own rest value of an animated
        op); the animated ones are listed in ``built.op_attrs`` for the animation pass."""
        Gf, UsdGeom = self.pxr.Gf, self.pxr.UsdGeom
        node = self.scene.nodes[index]
        tracks = self.plan.by_node.get(index, set())
        if node.matrix is not None and not tracks:
            m = np.asarray(node.matrix, dtype=np.float64)
            xf.AddTransformOp().Set(Gf.Matrix4d(*[float(x) for x in m.T.reshape(-1)]))
            return
        if node.matrix is not None:
            raise UsageError(f"{self.scene.path}: /nodes/{index}: animated node with a matrix")
        t_op = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat)
        r_op = xf.AddOrientOp(UsdGeom.XformOp.PrecisionFloat)
        s_op = xf.AddScaleOp(UsdGeom.XformOp.PrecisionFloat)
        q = np.asarray(node.rotation, dtype=np.float64)
        for kind, op, rest in (("translation", t_op, Gf.Vec3f(*map(float, node.translation))),
                               ("rotation", r_op, Gf.Quatf(float(q[3]), Gf.Vec3f(*map(float, q[:3])))),
                               ("scale", s_op, Gf.Vec3f(*map(float, node.scale)))):
            if kind in tracks:
                self.built.op_attrs[(index, kind)] = (op.GetAttr(), rest)
            if not (self.plan.variants and kind in tracks):
                op.Set(rest)

    def skeleton(self, sk, path) -> list:
        self.built.codes.extend(_define_skeleton(self.pxr, self.stage, self.scene, sk, path, self.plan.anims,
                                                 self.plan.tcps, self.built.skel_clips,
                                                 bind_first=not self.plan.variants, sink=self.sink))
        return []


def author_animations(pxr, stage, root, scene, plan: Plan, built: Built, sink) -> None:
    """Pass 4: each animation's Xform samples and skeleton bindings; with several animations,
    each inside its variant of ``root`` (io/usd/clips.py)."""
    raw = scene.document.raw

    def author_clip(k: int) -> None:
        a, clip = plan.anims[k], plan.clips[k]
        for key, (attr, rest) in built.op_attrs.items():
            if key in clip:
                codes = _author_op_samples(pxr, attr, key[1], clip[key], plan.tcps)
                built.codes.append(codes)
                sink.authored(len(codes))
            elif plan.variants:
                attr.Set(rest)
        if plan.variants:
            for skel_path, by_anim in built.skel_clips.items():
                rel = pxr.UsdSkel.BindingAPI(stage.GetPrimAtPath(skel_path)).CreateAnimationSourceRel()
                target = by_anim.get(a.index, by_anim.get(None))  # None: a morph mesh's rest weights
                rel.SetTargets([target] if target is not None else [])
        if clip or plan.variants:
            name = gltf_name(raw, "animations", a.index)  # the Xform samples' glTF animation
            if name is not None:
                root.GetPrim().SetCustomDataByKey(XFORM_ANIMATION_NAME_KEY, name)
            root.GetPrim().SetCustomDataByKey(ANIMATION_INDEX_KEY, a.index)

    if plan.variants:
        labels = _unique_names(pxr, [a.name or f"animation_{a.index}" for a in plan.anims])
        author_variants(root.GetPrim(), [(v, a.index) for v, a in zip(labels, plan.anims)], author_clip)
    elif plan.anims:
        author_clip(0)


def unit_weights(w: np.ndarray) -> np.ndarray:
    """Skin weights ``(V, K)`` as float32 rows that sum to 1 (glTF 2.0 §3.7.3.3; the Khronos
    validator's ACCESSOR_WEIGHTS_NON_NORMALIZED), divided by their sum in float64: a
    quantizing Draco encoder leaves decoded rows a little off. Rows that sum to 0 stay."""
    w = np.asarray(w, dtype=np.float64)
    s = w.sum(axis=1, keepdims=True)
    return np.where(s > 0, w / np.where(s > 0, s, 1.0), w).astype(np.float32)


def _check_paths(scene, roots: list) -> None:
    """Refuse, before the stage is made, prim paths out of proportion to the input
    (:func:`tweenkit.budget.check_paths`): the sum of the converted nodes' depths."""
    nodes = scene.nodes
    depth: dict[int, int] = {}
    stack = [(r, 1) for r in roots]
    while stack:
        i, d = stack.pop()
        depth[i] = d
        stack.extend((c, d + 1) for c in nodes[i].children)
    try:
        size = os.stat(scene.path).st_size if os.path.isfile(scene.path) else None
    except OSError:
        size = None
    budget.check_paths(scene.path, len(depth), max(depth.values(), default=0), sum(depth.values()), size)


def _walk(work: list) -> None:
    """Run ``(function, args)`` items depth first, each function returning the items that
    follow it, in order, before its later siblings: the order of a recursive walk, on a list
    instead of the call stack (a 5,000-deep chain of nodes is a valid glTF; Python's stack
    holds ~1,000 frames)."""
    stack = list(reversed(work))
    while stack:
        fn, args = stack.pop()
        stack.extend(reversed(fn(*args)))


def _morph_count(raw: dict, mesh_index) -> int:
    """How many morph targets the primitives of glTF mesh ``mesh_index`` have (0: none)."""
    if mesh_index is None:
        return 0
    return max([len(p.get("targets") or []) for p in raw["meshes"][mesh_index].get("primitives", [])] or [0])


def _define_morph_skeleton(pxr, stage, scene, index, path, anims, weights, tcps, skel_clips, bind_first,
                           notes, sink) -> list[np.ndarray]:
    """Under the SkelRoot ``path`` of mesh node ``index``: the minimal skeleton, the meshes bound
    to it with their blend shapes, and one SkelAnimation per glTF animation that animates the
    node's weights (a ``Rest`` one holding non-zero rest weights; see :mod:`usd_blendshapes`)."""
    UsdSkel = pxr.UsdSkel
    raw = scene.document.raw
    node = scene.nodes[index]
    count = _morph_count(raw, node.mesh)
    skel = B.define_minimal_skeleton(pxr, stage, path.AppendChild("Skeleton"))
    skel.GetPrim().SetCustomDataByKey(WRAPPER_KEY, True)
    rest = B.rest_weights(raw, index, count)
    for key, value in (("nodes", raw["nodes"][index].get("weights")), ("meshes", raw["meshes"][node.mesh].get("weights"))):
        if value is not None:
            prim = stage.GetPrimAtPath(path)
            prim.SetCustomDataByKey(f"{B.WEIGHTS_KEY}:{key}", pxr.Vt.FloatArray([float(x) for x in value]))
    _define_meshes(pxr, stage, scene.document, path, node.mesh, ("rigid", skel.GetPath(), 0, np.eye(4)), notes)
    codes, sources = [], {}
    used = [a for a, w in zip(anims, weights) if index in w]
    names = _unique_names(pxr, ["Skeleton"] + [a.name or f"animation_{a.index}" for a in used] + ["Rest"])
    for a, aname in zip(used, names[1:]):
        sa = UsdSkel.Animation.Define(stage, path.AppendChild("Anim_" + aname))
        set_name(sa.GetPrim(), gltf_name(raw, "animations", a.index))
        sa.GetPrim().SetCustomDataByKey(ANIMATION_INDEX_KEY, a.index)
        sa.GetPrim().SetCustomDataByKey("tweenkit:skeleton", str(skel.GetPath()))
        codes.append(B.define_weight_samples(pxr, sa, weights[anims.index(a)][index], count, rest, tcps))
        sink.authored(len(codes[-1]) * count)
        sources[a.index] = sa.GetPath()
    if any(rest):
        sa = UsdSkel.Animation.Define(stage, path.AppendChild(names[-1]))
        sa.GetPrim().SetCustomDataByKey("tweenkit:skeleton", str(skel.GetPath()))
        sink.authored(len(B.define_weight_samples(pxr, sa, None, count, rest, tcps)) * count)
        sources[None] = sa.GetPath()
    if sources:
        skel_clips[str(skel.GetPath())] = sources
        if bind_first:
            first = sources.get(used[0].index) if used else sources[None]
            UsdSkel.BindingAPI(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([first])
    return codes


def _keep_hierarchy(pxr, prim, scene, roots) -> None:
    children = {str(n.index): pxr.Vt.IntArray([int(c) for c in n.children]) for n in scene.nodes if n.children}
    if children:
        prim.SetCustomDataByKey(CHILDREN_KEY, children)
    prim.SetCustomDataByKey(ROOTS_KEY, pxr.Vt.IntArray([int(r) for r in roots]))


def _define_meshes(pxr, stage, doc, path, mesh_index: int, skin=None, notes=None):
    """``skin``: None, ("skinned", skeleton path, slot -> joint index) or
    ("rigid", skeleton path, joint index, geomBindTransform (column-vector 4×4)). Morph targets
    become blend shapes (``notes`` gets what is not converted)."""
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
        if isinstance(m.get("name"), str):
            mesh.GetPrim().SetCustomDataByKey(MESH_NAME_KEY, m["name"])
        mesh.GetPrim().SetCustomDataByKey(MESH_INDEX_KEY, mesh_index)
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
                w = unit_weights(np.concatenate(ws, axis=1))
                if slots.max(initial=0) >= len(skin[2]):
                    raise UsageError(f"{doc.path}: {where}/attributes/JOINTS_0: joint {slots.max()} is not in the skin")
                idx = np.asarray(skin[2], dtype=np.int32)[slots]
                k = idx.shape[1]
                binding.CreateJointIndicesPrimvar(False, k).Set(
                    Vt.IntArray.FromNumpy(np.ascontiguousarray(idx.reshape(-1))))
                binding.CreateJointWeightsPrimvar(False, k).Set(
                    Vt.FloatArray.FromNumpy(np.ascontiguousarray(w.reshape(-1))))
        if prim.get("targets"):
            targets = []
            for ti, t in enumerate(prim["targets"]):
                read = _vertex_reader(doc, {"attributes": t}, f"{where}/targets/{ti}")
                targets.append({"POSITION": read("POSITION") if "POSITION" in t else np.zeros_like(pts),
                                "NORMAL": read("NORMAL") if "NORMAL" in t and "NORMAL" in attrs else None,
                                "TANGENT": "TANGENT" in t})
            B.define_blend_shapes(pxr, stage, mesh, targets, notes if notes is not None else [], where)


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


def _joint_span(nodes, order_down: list, joints: list) -> tuple:
    """``(lca, parent, members)`` of a skin's ``joints``: their deepest common ancestor (None
    when they span several trees), the node the skeleton hangs under (the lca's parent when
    the lca is a joint, else the lca) and every node on the way from a joint up to it.

    In one pass up the hierarchy (``order_down`` reversed), counting the joints below each
    node: a walk from every joint to the root would cost joints x depth on a long chain."""
    below = [0] * len(nodes)
    for j in set(joints):
        below[j] += 1
    for i in reversed(order_down):
        p = nodes[i].parent
        if p is not None:
            below[p] += below[i]
    every = len(set(joints))
    # The nodes above every joint are one chain from a root down; the lca is its deepest.
    lca = next((i for i in reversed(order_down) if below[i] == every), None)
    parent = nodes[lca].parent if lca in set(joints) else lca
    above = set()
    i = parent
    while i is not None:
        above.add(i)
        i = nodes[i].parent
    return lca, parent, {i for i, b in enumerate(below) if b and i not in above}


def _bare_below(nodes, members: set, bare: list) -> set:
    """The nodes under ``members`` (a skeleton's joints) that are not members, in subtrees
    without a mesh or a skin: Blender's leaf ``*_end`` bones, Mixamo end bones, eye bind
    joints. They become joints of the skeleton that no vertex is bound to (bind transform:
    their rest pose), so a round trip gives the same nodes, names and order back."""
    out: set = set()
    stack = [c for i in members for c in nodes[i].children if c not in members and bare[c]]
    while stack:
        c = stack.pop()
        out.add(c)
        stack.extend(nodes[c].children)
    return out


def _plan_skeletons(scene) -> list[dict]:
    """One UsdSkel skeleton per glTF skin: its joints (the skin's joints and the nodes between
    them), the node it hangs under, its skinned meshes and the rigid meshes attached to joints."""
    raw = scene.document.raw
    nodes = scene.nodes
    out, taken = [], {}
    order_down = topological(scene)
    by_skin: dict = {}
    for n in nodes:
        if n.skin is not None:
            by_skin.setdefault(n.skin, []).append(n.index)
    bare = [False] * len(nodes)  # no mesh and no skin in the node's whole subtree
    for i in reversed(order_down):
        bare[i] = nodes[i].mesh is None and nodes[i].skin is None and all(bare[c] for c in nodes[i].children)

    for si, skin in enumerate(raw.get("skins", [])):
        joints = list(skin.get("joints", []))
        where = f"{scene.path}: /skins/{si}"
        if not joints:
            raise UsageError(f"{where}: a skin without joints")
        lca, parent, members = _joint_span(nodes, order_down, joints)
        members |= _bare_below(nodes, members, bare)
        for i in members:
            if i in taken:
                raise UsageError(f"{where}: shares node {nodes[i].name!r} with skin {taken[i]}; not supported")
            taken[i] = si
            if nodes[i].mesh is not None:
                raise UsageError(f"{where}: joint node {nodes[i].name!r} has a mesh; not supported")
        order = []

        def visit(i) -> list:
            order.append(i)
            return [(visit, (c,)) for c in nodes[i].children if c in members]

        _walk([(visit, (i,)) for i in sorted(members) if nodes[i].parent not in members])
        skinned = by_skin.get(si, [])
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
                                     f"{nodes[i].name!r} has meshes below it, or is skinned; not supported "
                                     "(childless rigid meshes and nodes without meshes are)")
                rigid.append(c)
        out.append({"skin": si, "nodes": order, "parent": parent, "skinned": skinned, "rigid": rigid,
                    "name": skin.get("name") or f"skin_{si}", "gltf_name": gltf_name(raw, "skins", si)})
    return out


def _define_skeleton(pxr, stage, scene, sk, path, anims, tcps, skel_clips, *, bind_first: bool,
                     sink) -> list[np.ndarray]:
    """SkelRoot at ``path`` with a Skeleton, one SkelAnimation per glTF animation that moves its
    joints (with ``bind_first``, the first one bound; each listed in ``skel_clips[skeleton path]`` by
    glTF animation index), its skinned meshes and its rigidly attached meshes."""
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
    set_name(root.GetPrim(), sk["gltf_name"])
    root.GetPrim().SetCustomDataByKey(SKIN_INDEX_KEY, sk["skin"])
    skel = UsdSkel.Skeleton.Define(stage, path.AppendChild("Skeleton"))
    skel.GetPrim().SetCustomDataByKey(WRAPPER_KEY, True)
    skel.GetPrim().SetCustomDataByKey("tweenkit:jointNames", Vt.StringArray([nodes[n].name for n in order]))
    skel.GetPrim().SetCustomDataByKey(JOINT_INDICES_KEY, Vt.IntArray([int(n) for n in order]))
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
        ap = path.AppendChild(aname)
        sa = UsdSkel.Animation.Define(stage, ap)
        set_name(sa.GetPrim(), gltf_name(doc.raw, "animations", a.index))
        sa.GetPrim().SetCustomDataByKey(ANIMATION_INDEX_KEY, a.index)
        sa.GetPrim().SetCustomDataByKey("tweenkit:skeleton", str(skel.GetPath()))
        codes_all.append(_define_joint_samples(pxr, sa, [nodes[n] for n in order], tokens, chans, tcps, sink))
        anim_paths.append(ap)
        skel_clips.setdefault(str(skel.GetPath()), {})[a.index] = ap
    if anim_paths:
        binding = UsdSkel.BindingAPI.Apply(skel.GetPrim())
        if bind_first:
            binding.CreateAnimationSourceRel().SetTargets([anim_paths[0]])
    members = sk["skinned"] + sk["rigid"]
    mnames = _unique_names(pxr, ["Skeleton"] + anim_names + [nodes[m].name for m in members])[1 + len(anim_names):]
    slot_map = [pos[j] for j in skin["joints"]]
    for m, mname in zip(members, mnames):
        xf = UsdGeom.Xform.Define(stage, path.AppendChild(mname))
        set_name(xf.GetPrim(), gltf_name(doc.raw, "nodes", m))
        xf.GetPrim().SetCustomDataByKey(INDEX_KEY, m)
        if m in sk["skinned"]:
            binding = ("skinned", skel.GetPath(), slot_map)
        else:
            j = pos[nodes[m].parent]
            binding = ("rigid", skel.GetPath(), j, bind[j] @ _local(nodes[m]))
        _define_meshes(pxr, stage, doc, xf.GetPath(), nodes[m].mesh, binding)
    return codes_all




def _author_op_samples(pxr, attr, kind: str, track, tcps: float) -> np.ndarray:
    """``track``'s keys as time samples of an ``xformOp`` attribute (orient quatf, translate or
    scale float3) in the current edit target; returns the time codes."""
    Vt = pxr.Vt
    codes = time_codes(track.times, tcps)
    vals = np.asarray(track.values, dtype=np.float64)
    if kind == "rotation":
        vals = Q.unflip(Q.normalize(vals, return_mask=True)[0])
        # Vt quaternion arrays take x, y, z, w rows (Gf stores the imaginary part first).
        samples = Vt.QuatfArray.FromNumpy(np.ascontiguousarray(vals, dtype=np.float32))
    else:
        samples = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(vals, dtype=np.float32))
    set_time_samples(pxr, attr, codes, samples)
    return codes


def _rest_trs(node):
    """A node's rest translation, rotation (x, y, z, w) and scale."""
    if node.matrix is not None:
        tt, qq, ss = matrix_trs(np.asarray(node.matrix)[None])
        return tt[0], qq[0], ss[0]
    return node.translation, node.rotation, node.scale


def _define_joint_samples(pxr, sa, joints, tokens, chans, tcps, sink) -> np.ndarray:
    """The joint curves of one glTF animation on SkelAnimation ``sa``; returns the time codes.

    ``joints``: the skeleton's nodes, ``tokens`` their joint paths, ``chans``
    ``{(node index, path): Track}``. Only the joints with a channel are the animation's
    ``joints`` (UsdSkel gives the others their restTransforms); an attribute that no channel
    animates holds one default value, the rest pose. Samples are at the union of the key times,
    which is exact (a slerp / lerp split at its own values is the same curve). Which joint has
    which channel is kept in ``customData["tweenkit:animated"]`` ({path: indices into
    ``joints``}), so the way back makes exactly these channels."""
    Vt = pxr.Vt
    moved = [k for k, n in enumerate(joints) if any((n.index, p) in chans for p in ("rotation", "translation",
                                                                                    "scale"))]
    times = np.unique(np.concatenate([tr.times for tr in chans.values()]))
    codes = time_codes(times, tcps)
    sa.CreateJointsAttr(Vt.TokenArray([tokens[k] for k in moved]))
    attrs = {"rotation": sa.CreateRotationsAttr(), "translation": sa.CreateTranslationsAttr(),
             "scale": sa.CreateScalesAttr()}
    # Vt quaternion arrays take x, y, z, w rows (Gf stores the imaginary part first).
    vt = {"rotation": (Vt.QuatfArray, np.float32), "translation": (Vt.Vec3fArray, np.float32),
          "scale": (Vt.Vec3hArray, np.float16)}
    animated = {}
    for slot, path in enumerate(("translation", "rotation", "scale")):
        rest = np.stack([np.asarray(_rest_trs(joints[k])[slot], dtype=np.float64) for k in moved])
        keyed = [i for i, k in enumerate(moved) if (joints[k].index, path) in chans]
        array, dtype = vt[path]
        if not keyed:
            attrs[path].Set(array.FromNumpy(np.ascontiguousarray(rest, dtype=dtype)))
            continue
        animated[path] = Vt.IntArray(keyed)
        values = np.repeat(rest[None], len(times), 0)
        for i in keyed:
            values[:, i] = chans[(joints[moved[i]].index, path)].evaluate(times)
        if path == "rotation":
            values = Q.unflip(Q.normalize(values, return_mask=True)[0])  # along time, per joint
        frames = np.ascontiguousarray(values, dtype=dtype)  # (T, J, C): one Vt array per time code
        set_time_samples(pxr, attrs[path], codes, (array.FromNumpy(f) for f in frames))
        sink.authored(frames.shape[0] * frames.shape[1])
    sa.GetPrim().SetCustomDataByKey(ANIMATED_KEY, animated)
    return codes
