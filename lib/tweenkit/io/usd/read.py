"""USD (``.usda``, ``.usdc``, ``.usd``, ``.usdz``) -> :class:`~tweenkit.model.scene.Scene`.

pxr (usd-core) is imported lazily, inside the functions. What becomes what:

* **Time.** timeCodesPerSecond is resolved in USD's order: session layer
  tcps, root layer tcps, session fps, root fps, then 24. It is read from the
  layers' metadata (``Sdf.Layer``) *before* any time-sample query, and a value
  that is not a finite positive number is refused (usd-core 26.11 never
  returns from a time-sample query on a root layer with tcps = 0). Every
  layer the stage uses is checked the same way. Time codes become seconds
  (``code / tcps``) here; nothing past this module sees time codes. A rate
  that makes a sample's time infinite, or maps distinct samples of one
  attribute to one time in seconds (float64 or float32), is refused too
  (:func:`check_seconds`): ``timeCodesPerSecond = 1e300`` would merge keys.
* **Nodes.** Every Xformable prim is a node; its parent is the nearest
  Xformable ancestor (none with ``!resetXformStack!``). The rest transform
  is the local transform at the default time (or, when an op has no default
  value, at its first sample); ``Node.matrix`` keeps it exactly (pivots,
  shear), and translation / rotation / scale are its decomposition. Skeleton
  joints are nodes under their Skeleton's node, with the Skeleton's
  ``restTransforms`` (or ``bindTransforms`` made local) as rest.
* **Channels of Xformables** (one :class:`Animation`, ``"xformOps"``):
  - ``rotation``: the combined rotation of every rotation op in the stack
    (orient, rotateX/Y/Z, rotateXYZ … rotateZYX, transform), ``!invert!``
    applied, when at least one of them has time samples. One animated orient
    op is a plain slerped :class:`~tweenkit.model.curves.Track` (slerp is
    bi-invariant, so static ops around it change nothing); an animated Euler
    op makes an :class:`~tweenkit.io.usd.curves.EulerOpTrack` (angles
    interpolated per component, as authored); anything else an
    :class:`~tweenkit.io.usd.curves.OpStackTrack`.
  - ``translation``: the first animated (non-inverted) ``translate`` op, or
    an animated ``transform`` op's translation; ``scale`` likewise. Other
    animated ops are listed as pass-through (written back unchanged).

* **UsdSkel.** Each SkelAnimation with time samples is one
  :class:`Animation` named by its prim path; every joint gets a rotation
  (``rotations``, quatf[] per sample, slerped as USD does), translation and
  scale channel for each attribute that has samples. The joints are those
  of the first Skeleton bound to the animation (UsdSkel binding, resolved
  with ``UsdSkel.Cache``), matched by joint path.

Refused, as :class:`~tweenkit.errors.InputError` naming the prim or attribute
path: an input that is not a regular file (a FIFO, a device, a socket, or a
symlink to one: checked with ``os.stat`` before pxr sees the path, so it never
blocks), a sublayer / reference / payload whose local path is one of those,
syntax errors, layers or references that cannot be opened, blocked
(``None``) samples in an animated op or SkelAnimation attribute, values that
are not numbers of the op's type, NaN or infinite values, zero-length
quaternions, and SkelAnimation samples whose array length differs from the
joint count. Samples outside the declared start/end are read (they are part
of what USD evaluates) and a note says so.

USD's own messages never reach stderr: every pxr call runs inside
:func:`~tweenkit.io.usd.diagnostics.captured`; a failure is one InputError line
(USD's first error, trimmed), warnings of a file that reads are one note.

The scene model composes ``T · R · S`` per node; op stacks in another order
(scale before rotate, pivots) are exact for each channel's own values but
only approximate for world-space metrics.
"""
from __future__ import annotations

from pathlib import Path

from dataclasses import replace

import numpy as np

from tweenkit.errors import InputError
from tweenkit.io.files.resources import check_input
from tweenkit.io.usd.curves import matrix_trs
from tweenkit.io.usd.clips import read_clips
from tweenkit.io.usd.diagnostics import captured
from tweenkit.io.usd.read_skel import skel_animation, skeleton
from tweenkit.io.usd.read_xform import rest_matrix, xform_channels
from tweenkit.io.usd.stage import (
    XFORM_ANIMATION,
    UsdDocument,
    check_seconds,
    composition_problems,
    gf_matrix_to_numpy,
    open_stage,
    pxr_modules,
    tf_message,
)
from tweenkit.model.curves import Track
from tweenkit.model.scene import Animation, Channel, Node, Scene, Skin

# ---------------------------------------------------------------------------------------------
# Scene building


class _Builder:
    """The scene as the passes read it: nodes (by prim path in ``by_path``), the Xform
    animation, skins, joint nodes per skeleton, notes, and every animated attribute's span of
    time codes. The op-stack passes are in :mod:`tweenkit.io.usd.read_xform`, the UsdSkel
    passes in :mod:`tweenkit.io.usd.read_skel`; they add nodes and channels through it."""

    def __init__(self, pxr, doc: UsdDocument, path: Path):
        self.pxr = pxr
        self.doc = doc
        self.file = path
        self.nodes: list[Node] = []
        self.by_path: dict[str, int] = {}
        self.xform = Animation(XFORM_ANIMATION, 0)
        self.skel_anims: list[Animation] = []
        self.notes: list[str] = []
        self.skins: list[Skin] = []
        self.joint_nodes: dict[str, dict[str, int]] = {}  # skeleton path -> joint token -> node
        self.samples_span: list[tuple[str, float, float]] = []
        # glTF indices of the nodes that had no name (tweenkit convert's root customData)
        root = doc.stage.GetDefaultPrim()
        unnamed = root.GetCustomDataByKey("tweenkit:unnamedNodes") if root else None
        self.unnamed = {int(i) for i in (unnamed or [])}

    # nodes

    def keep_source(self, node: int, name, index) -> None:
        """The glTF name and index ``tweenkit convert`` kept for ``node`` (customData), if any; an
        index listed as unnamed (``tweenkit:unnamedNodes`` on the stage's root) had no name."""
        if index is None and name is None:
            return
        n = self.nodes[node]
        n.source_index = int(index) if index is not None else None
        if name is not None:
            n.source_name = str(name)
        elif n.source_index is not None and n.source_index in self.unnamed:
            n.source_name = ""

    def add_node(self, name: str, parent: int | None, matrix: np.ndarray | None) -> int:
        i = len(self.nodes)
        node = Node(index=i, name=name, parent=parent)
        if matrix is not None:
            t, q, s = matrix_trs(matrix[None])
            node.translation, node.rotation, node.scale = t[0], q[0], s[0]
            if not np.allclose(matrix, np.eye(4), atol=0, rtol=0):
                node.matrix = matrix
        self.nodes.append(node)
        if parent is not None:
            self.nodes[parent].children.append(i)
        return i

    def parent_of(self, prim) -> int | None:
        p = prim.GetParent()
        while p and not p.IsPseudoRoot():
            k = str(p.GetPath())
            if k in self.by_path:
                return self.by_path[k]
            p = p.GetParent()
        return None

    def times(self, codes: np.ndarray, where: str = "") -> np.ndarray:
        """Time codes -> seconds, refused (:func:`check_seconds`) when they overflow or merge."""
        seconds = self.doc.seconds(codes)
        check_seconds(self.file, self.doc, codes, seconds, where)
        return seconds

    # xformables

    def xformable(self, prim):
        """A node for an Xformable prim (parent: nearest Xformable ancestor), and its channels."""
        UsdGeom = self.pxr.UsdGeom
        xf = UsdGeom.Xformable(prim)
        parent = None if xf.GetResetXformStack() else self.parent_of(prim)
        node = self.add_node(prim.GetName(), parent, rest_matrix(self.pxr, xf))
        self.by_path[str(prim.GetPath())] = node
        self.keep_source(node, prim.GetCustomDataByKey("gltfName"), prim.GetCustomDataByKey("tweenkit:gltfIndex"))
        if prim.IsA(UsdGeom.Boundable):
            self.doc.mesh_prims.append(str(prim.GetPath()))
            self.nodes[node].mesh = len(self.doc.mesh_prims) - 1
        xform_channels(self, prim, xf, node)

    def add_channel(self, anim: Animation, node: int, path: str, track: Track, where: str, source: dict):
        anim.channels.append(Channel(node=node, path=path, track=track, where=where, source=source))
        self.doc.original_tracks[(path, where)] = track


def xform_animation(scene) -> Animation:
    """The Xform channels of a USD ``scene``'s stage as it composes now (after a variant
    selection changed in its session layer), with the scene's node indices; ``scene`` and its
    document are not changed."""
    pxr = pxr_modules()
    doc = replace(scene.document, original_tracks={}, xform_ops={}, mesh_prims=[], skinning={}, _geometry={})
    b = _Builder(pxr, doc, scene.path)
    with captured():
        for prim in doc.stage.Traverse():
            if prim.IsA(pxr.UsdGeom.Xformable):
                b.xformable(prim)
    return b.xform


def every_clip(scene):
    """``scene`` with one Xform animation per clip when its stage is one ``tweenkit convert``
    wrote with several glTF animations (the variant set ``animation``,
    :func:`tweenkit.io.usd.clips.read_clips`), named by the clips' glTF names; any other
    scene, glTF included, as it is."""
    if scene.format != "usd":
        return scene
    return read_clips(pxr_modules(), scene, xform_animation)


def _bound_skeletons(pxr, stage) -> dict[str, list[str]]:
    """SkelAnimation prim path -> Skeleton prim paths bound to it (sorted)."""
    UsdSkel, Usd = pxr.UsdSkel, pxr.Usd
    cache = UsdSkel.Cache()
    out: dict[str, list[str]] = {}
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Root):
            cache.Populate(UsdSkel.Root(prim), Usd.PrimDefaultPredicate)
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Skeleton):
            continue
        anim_prim = None
        query = cache.GetSkelQuery(UsdSkel.Skeleton(prim))
        if query:
            aq = query.GetAnimQuery()
            if aq:
                anim_prim = aq.GetPrim()
        if anim_prim is None:
            src = UsdSkel.BindingAPI(prim).GetAnimationSource()
            if src and src.IsA(UsdSkel.Animation):
                anim_prim = src
        if anim_prim is not None:
            out.setdefault(str(anim_prim.GetPath()), []).append(str(prim.GetPath()))
    return {k: sorted(v) for k, v in out.items()}


def _skin_meshes(pxr, b: _Builder, stage):
    """Skins (one per skinned mesh) and their bind-space vertices, for the skinned-vertex metric."""
    UsdSkel, Usd = pxr.UsdSkel, pxr.Usd
    cache = UsdSkel.Cache()
    skeletons = b.doc.skinning.pop("_skeletons", {})
    for root in stage.Traverse():
        if not root.IsA(UsdSkel.Root):
            continue
        cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
        try:
            bindings = cache.ComputeSkelBindings(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
        except Exception:  # noqa: BLE001
            continue
        for binding in bindings:
            skel_path = str(binding.GetSkeleton().GetPrim().GetPath())
            joints, inv_bind = skeletons.get(skel_path, (None, None))
            ids = b.joint_nodes.get(skel_path)
            if not joints or ids is None or inv_bind is None:
                continue
            for target in binding.GetSkinningTargets():
                prim = target.GetPrim()
                node = b.by_path.get(str(prim.GetPath()))
                if node is None or b.nodes[node].mesh is None:
                    continue
                try:
                    got = _skinned(pxr, b, target, prim, joints, ids, inv_bind)
                except Exception:  # noqa: BLE001 - geometry is optional for the metrics
                    got = None
                if got is None:
                    continue
                skin_joints, ibm, data = got
                skin = Skin(index=len(b.skins), joints=skin_joints, inverse_bind=ibm)
                b.skins.append(skin)
                b.nodes[node].skin = skin.index
                b.doc.skinning[b.nodes[node].mesh] = data


def _skinned(pxr, b, target, prim, joints, ids, inv_bind):
    Usd = pxr.Usd
    points = prim.GetAttribute("points").Get(Usd.TimeCode.Default()) if prim.GetAttribute("points") else None
    if points is None and prim.GetAttribute("points"):
        points = prim.GetAttribute("points").Get(Usd.TimeCode.EarliestTime())
    if points is None:
        return None
    pts = np.array(points, dtype=np.float64).reshape(-1, 3)
    res = target.ComputeJointInfluences()
    if not res:
        return None
    indices, weights = res
    k = target.GetNumInfluencesPerComponent()
    idx = np.array(indices, dtype=np.int64).reshape(-1, k)
    w = np.array(weights, dtype=np.float64).reshape(-1, k)
    if target.IsRigidlyDeformed() or len(idx) == 1:
        idx = np.repeat(idx[:1], len(pts), axis=0)
        w = np.repeat(w[:1], len(pts), axis=0)
    if len(idx) != len(pts):
        return None
    order = target.GetJointOrder()
    mesh_joints = [str(j) for j in order] if order else list(joints)
    slot_of = {j: i for i, j in enumerate(joints)}
    nodes, ibm = [], []
    for token in mesh_joints:
        if token not in ids or token not in slot_of:
            return None
        nodes.append(ids[token])
        ibm.append(inv_bind[slot_of[token]])
    geom = gf_matrix_to_numpy(target.GetGeomBindTransform())
    bind_pts = pts @ geom[:3, :3].T + geom[:3, 3]
    idx = np.clip(idx, 0, len(nodes) - 1)
    return nodes, np.stack(ibm), (bind_pts, idx, w)


def _instance_notes(pxr, stage) -> list[str]:
    """Animation inside instance prototypes is not read (instance proxies cannot be edited in place)."""
    UsdGeom, UsdSkel, Usd = pxr.UsdGeom, pxr.UsdSkel, pxr.Usd
    instances = [p for p in stage.Traverse() if p.IsInstance()]
    if not instances:
        return []
    animated = []
    for proto in stage.GetPrototypes():
        for p in Usd.PrimRange(proto):
            if (p.IsA(UsdSkel.Animation) and any(p.GetAttribute(n).GetNumTimeSamples() > 0
                                                   for n in ("rotations", "translations", "scales"))) or \
                    (p.IsA(UsdGeom.Xformable) and any(op.GetNumTimeSamples() > 0
                                                      for op in UsdGeom.Xformable(p).GetOrderedXformOps())):
                animated.append(p)
                break
    if not animated:
        return []
    return [f"{len(instances)} instanced prim(s) (first {instances[0].GetPath()}) share prototypes with animated "
            "prims inside; tweenkit reads and writes only prims outside instances"]


def read(path) -> Scene:
    """Read a USD file into a :class:`Scene` with ``document`` a :class:`UsdDocument`.

    Only a regular file is opened (a FIFO or device is refused before pxr sees
    it). USD's own messages never reach stderr
    (:func:`~tweenkit.io.usd.diagnostics.captured`): a failure becomes one
    :class:`~tweenkit.errors.InputError`, warnings of a file that reads become
    one note in ``Scene.notes``.
    """
    path = Path(path)
    check_input(path)
    pxr = pxr_modules()
    with captured() as diag:
        try:
            scene = _read(pxr, path, diag)
        except pxr.Tf.ErrorException as exc:  # e.g. a corrupt value in a crate file, read lazily
            where, msg = tf_message(exc)
            raise InputError(path, where, f"USD cannot read it: {msg}") from None
    scene.document.diagnostics = diag.notes(f"reading {path.name}")
    scene.notes.extend(scene.document.diagnostics)
    return scene


def _read(pxr, path: Path, diag) -> Scene:
    stage, root, tcps, tcps_source = open_stage(path, diag)
    notes = composition_problems(stage, path)
    start = root.startTimeCode if root.HasStartTimeCode() else None
    end = root.endTimeCode if root.HasEndTimeCode() else None
    doc = UsdDocument(path=path, stage=stage, root_layer=root, tcps=tcps, tcps_source=tcps_source,
                      start_code=start, end_code=end)
    b = _Builder(pxr, doc, path)
    UsdGeom, UsdSkel = pxr.UsdGeom, pxr.UsdSkel
    skel_prims, anim_prims = [], []
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Xformable):
            b.xformable(prim)
        if prim.IsA(UsdSkel.Skeleton):
            skel_prims.append(prim)
        elif prim.IsA(UsdSkel.Animation):
            anim_prims.append(prim)
    for prim in skel_prims:
        skeleton(b, prim)
    bound = _bound_skeletons(pxr, stage)
    animations = [b.xform] if b.xform.channels or b.xform.passthrough else []
    for prim in sorted(anim_prims, key=lambda p: str(p.GetPath())):
        skels = bound.get(str(prim.GetPath()), [])
        marked = prim.GetCustomDataByKey("tweenkit:skeleton")  # tweenkit convert: another clip of it
        if not skels and marked is not None and str(marked) in b.joint_nodes:
            skels = [str(marked)]
        anim = skel_animation(b, prim, skels[0] if skels else None, len(animations))
        if anim is not None:
            if len(skels) > 1:
                b.notes.append(f"{prim.GetPath()}: bound to {len(skels)} skeletons; its joints are the nodes of "
                               f"{skels[0]} (the others stay at rest in the scene model)")
            animations.append(anim)
    try:
        _skin_meshes(pxr, b, stage)
    except Exception:  # noqa: BLE001 - skin geometry only feeds the metrics
        b.doc.skinning.pop("_skeletons", None)
    b.doc.skinning.pop("_skeletons", None)
    if start is not None and end is not None and b.samples_span:
        lo, hi = min(s[1] for s in b.samples_span), max(s[2] for s in b.samples_span)
        outside = [s for s in b.samples_span if s[1] < min(start, end) or s[2] > max(start, end)]
        if outside:
            notes.append(f"{len(outside)} animated attribute(s) have samples outside startTimeCode–endTimeCode "
                         f"{start:g}–{end:g} (time codes {lo:g}–{hi:g}, first {outside[0][0]}); "
                         "they are read and resampled like the others")
    notes += _instance_notes(pxr, stage)
    if start is not None and end is not None and start > end:
        notes.append(f"startTimeCode {start:g} is after endTimeCode {end:g}")
    doc.gltf_parents = _gltf_parents(stage)
    return Scene(path=path, format="usd", nodes=b.nodes, animations=animations, document=doc,
                 notes=notes + b.notes, skins=b.skins)


def _gltf_parents(stage) -> dict | None:
    """The glTF hierarchy ``tweenkit convert`` kept on the default prim (``tweenkit:gltfChildren``
    and ``tweenkit:gltfRoots``): ``{node index: parent index or None}``; None when absent."""
    root = stage.GetDefaultPrim()
    roots = root.GetCustomDataByKey("tweenkit:gltfRoots") if root else None
    if roots is None:
        return None
    out = {int(r): None for r in roots}
    for parent, kids in dict(root.GetCustomDataByKey("tweenkit:gltfChildren") or {}).items():
        for k in kids:
            out[int(k)] = int(parent)
        out.setdefault(int(parent), None)
    return out
