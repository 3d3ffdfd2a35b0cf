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
from tweenkit.io.usd.curves import (
    AXIS_OPS,
    EULER3_OPS,
    ROTATION_OPS,
    EulerOpTrack,
    MatrixScaleTrack,
    OpStackTrack,
    RotationOp,
    compose,
    matrix_trs,
)
from tweenkit.io.usd.blendshapes import weight_track
from tweenkit.io.usd.clips import read_clips
from tweenkit.io.usd.diagnostics import captured
from tweenkit.io.usd.stage import (
    XFORM_ANIMATION,
    UsdDocument,
    check_seconds,
    composition_problems,
    gf_matrix_to_numpy,
    gf_quat_to_xyzw,
    open_stage,
    pxr_modules,
    tf_message,
)
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.model.scene import Animation, Channel, Node, PassThrough, Scene, Skin

_PRECISION = {"PrecisionHalf": "half", "PrecisionFloat": "float", "PrecisionDouble": "double"}


# ---------------------------------------------------------------------------------------------
# Values


def _as_array(value, attr, code, shape, what: str, file) -> np.ndarray:
    """A sample as float64 of ``shape``; InputError (attribute path) when it is not one."""
    where = str(attr.GetPath())
    if value is None:
        raise InputError(file, where, f"time sample at time code {code:g} is blocked (None); "
                         "tweenkit cannot resample a curve with blocked samples")
    if isinstance(value, (str, bytes, bool)):
        raise InputError(file, where, f"value at time code {code:g} is {type(value).__name__} "
                         f"{value!r}; expected {what}")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(file, where, f"value at time code {code:g} is {type(value).__name__}; "
                         f"expected {what}") from None
    if arr.shape != shape:
        raise InputError(file, where, f"value at time code {code:g} has shape {arr.shape}; expected {what}")
    if not np.all(np.isfinite(arr)):
        raise InputError(file, where, f"value at time code {code:g} is not finite ({value})")
    return arr


_OP_SHAPES = {"translate": ((3,), "3 numbers"), "scale": ((3,), "3 numbers"),
              "transform": ((4, 4), "a 4x4 matrix"), "orient": ((4,), "a quaternion")}


def _op_shape(op_type: str):
    if op_type in AXIS_OPS or op_type in ("translateX", "translateY", "translateZ", "scaleX", "scaleY", "scaleZ"):
        return (), "a number (degrees)" if op_type in AXIS_OPS else "a number"
    if op_type in EULER3_OPS:
        return (3,), "3 numbers (degrees, packed X, Y, Z)"
    return _OP_SHAPES.get(op_type, ((), "a number"))


def _op_value(pxr, value, op_type, attr, code, file) -> np.ndarray:
    shape, what = _op_shape(op_type)
    if op_type == "orient":
        if value is None or not hasattr(value, "GetReal"):
            _as_array(value if value is None else str(value), attr, code, shape, what, file)
        return _as_array(gf_quat_to_xyzw(value), attr, code, shape, what, file)
    arr = _as_array(value, attr, code, shape, what, file)
    if op_type == "transform":
        return arr.T  # row-vector GfMatrix4d -> column-vector
    return arr


#: Gf value class name -> the Vt array class whose numpy view is a stack of such values
#: (quaternions convert as x, y, z, w: Gf stores the imaginary part first).
_VT_ARRAYS = {"float": "FloatArray", "Vec3f": "Vec3fArray", "Vec3d": "Vec3dArray", "Vec3h": "Vec3hArray",
              "Quatf": "QuatfArray", "Quatd": "QuatdArray", "Quath": "QuathArray", "Matrix4d": "Matrix4dArray"}


def _op_samples(pxr, op, op_type, file):
    """(codes, values) of an op: its time samples, or its single resolved value."""
    attr = op.GetAttr()
    codes = list(attr.GetTimeSamples())
    if codes:
        query = pxr.Usd.AttributeQuery(attr)  # resolves where the value comes from once, not per sample
        raw = [query.Get(c) for c in codes]
        return np.asarray(codes, dtype=np.float64), _op_values(pxr, raw, op_type, attr, codes, file), True
    value = attr.Get(pxr.Usd.TimeCode.Default())
    if value is None:
        raise InputError(file, str(attr.GetPath()), "xformOp has no value (neither a default nor time samples)")
    return np.zeros(1), _op_value(pxr, value, op_type, attr, 0.0, file)[None], False


def _op_values(pxr, raw: list, op_type, attr, codes, file) -> np.ndarray:
    """Samples ``raw`` (as USD returns them) -> ``(K, ...)`` float64 op values, converted in
    one step when every sample is a value of one Gf type of the op's shape, all finite;
    otherwise sample by sample, which names the first one that is not (:func:`_op_value`)."""
    shape, _ = _op_shape(op_type)
    kinds = {type(v) for v in raw}
    name = kinds.pop().__name__ if len(kinds) == 1 else None
    arr = None
    if name in _VT_ARRAYS:
        try:
            arr = np.array(getattr(pxr.Vt, _VT_ARRAYS[name])(raw), dtype=np.float64)
        except (TypeError, ValueError, pxr.Tf.ErrorException):
            arr = None
    if arr is None or arr.shape[1:] != shape or not np.all(np.isfinite(arr)):
        return np.stack([_op_value(pxr, v, op_type, attr, c, file) for c, v in zip(codes, raw)])
    return arr.transpose(0, 2, 1) if op_type == "transform" else arr  # row-vector GfMatrix4d -> column


def _rotation_values(op_type: str, raw: np.ndarray, attr, codes, file) -> np.ndarray:
    """Raw op values -> RotationOp.values (radians in the order's sequence; unit quats)."""

    if op_type in AXIS_OPS:
        return np.radians(raw).reshape(-1, 1)
    if op_type in EULER3_OPS:
        return E.unpack_xyz(np.radians(raw), EULER3_OPS[op_type])
    if op_type == "orient":
        q, zero = Q.normalize(raw, return_mask=True)
        if np.any(zero):
            k = int(np.argmax(zero))
            raise InputError(file, str(attr.GetPath()), f"orient at time code {codes[k]:g} is a zero-length quaternion")
        return q
    return raw


def _rest_matrix(pxr, xf) -> np.ndarray:
    """Local transform (column vectors) at the default time, or the earliest when an op has no default."""
    Usd = pxr.Usd
    ops = xf.GetOrderedXformOps()
    use_default = all(op.GetAttr().Get(Usd.TimeCode.Default()) is not None for op in ops)
    t = Usd.TimeCode.Default() if use_default else Usd.TimeCode.EarliestTime()
    try:
        m = xf.GetLocalTransformation(t)
    except Exception:  # noqa: BLE001 - pxr raises Tf errors for broken stacks; rest = identity
        return np.eye(4)
    m = gf_matrix_to_numpy(m)
    return m if np.all(np.isfinite(m)) else np.eye(4)


def _precision(op) -> str:
    p = str(op.GetPrecision())
    return next((v for k, v in _PRECISION.items() if p.endswith(k)), "float")


def _op_type_token(pxr, op) -> str:
    return str(pxr.UsdGeom.XformOp.GetOpTypeToken(op.GetOpType()))


# ---------------------------------------------------------------------------------------------
# Scene building


class _Builder:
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

    def _source(self, node: int, name, index) -> None:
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
        seconds = self.doc.seconds(codes)
        check_seconds(self.file, self.doc, codes, seconds, where)
        return seconds

    # xformables

    def xformable(self, prim):
        UsdGeom = self.pxr.UsdGeom
        xf = UsdGeom.Xformable(prim)
        parent = None if xf.GetResetXformStack() else self.parent_of(prim)
        node = self.add_node(prim.GetName(), parent, _rest_matrix(self.pxr, xf))
        self.by_path[str(prim.GetPath())] = node
        self._source(node, prim.GetCustomDataByKey("gltfName"), prim.GetCustomDataByKey("tweenkit:gltfIndex"))
        if prim.IsA(UsdGeom.Boundable):
            self.doc.mesh_prims.append(str(prim.GetPath()))
            self.nodes[node].mesh = len(self.doc.mesh_prims) - 1
        self.xform_channels(prim, xf, node)

    def xform_channels(self, prim, xf, node: int):
        pxr = self.pxr
        ops = xf.GetOrderedXformOps()
        if not any(op.GetNumTimeSamples() > 0 for op in ops):
            return
        prim_path = str(prim.GetPath())
        rot_ops: list[RotationOp] = []
        stack = []
        translate = scale = matrix_op = None
        for i, op in enumerate(ops):
            op_type = _op_type_token(pxr, op)
            attr = op.GetAttr()
            codes, raw, animated = _op_samples(pxr, op, op_type, self.file)
            entry = {"index": i, "name": str(attr.GetName()), "op_name": str(op.GetOpName()), "op_type": op_type,
                     "inverted": bool(op.IsInverseOp()), "precision": _precision(op),
                     "type_name": str(attr.GetTypeName()), "animated": animated}
            stack.append(entry)
            if animated:
                self.samples_span.append((str(attr.GetPath()), float(codes[0]), float(codes[-1])))
            if op_type in ROTATION_OPS:
                rot_ops.append(RotationOp(entry["name"], op_type, entry["inverted"], entry["precision"],
                                          entry["type_name"], self.times(codes, str(attr.GetPath())),
                                          _rotation_values(op_type, raw, attr, codes, self.file), animated))
                entry["rotation_index"] = len(rot_ops) - 1
                if op_type == "transform" and animated and matrix_op is None:
                    matrix_op = (entry, codes, raw)
                continue
            if not animated:
                continue
            if op_type == "translate" and not entry["inverted"] and translate is None:
                translate = (entry, codes, raw)
            elif op_type == "scale" and not entry["inverted"] and scale is None:
                scale = (entry, codes, raw)
            else:
                self.xform.passthrough.append(PassThrough(
                    str(attr.GetPath()), f"{prim_path} {entry['op_name']}",
                    "an animated op tweenkit does not map to a channel (the node's first translate and scale "
                    "ops are its channels); its samples are kept as they are",
                    source={"kind": "xform", "prim": prim_path, "op": entry}))
        source = {"kind": "xform", "prim": prim_path, "stack": stack}
        self.doc.xform_ops[prim_path] = rot_ops
        animated_rot = [op for op in rot_ops if op.animated]
        if animated_rot:
            meta = {"usd_attributes": [op.name for op in animated_rot]}
            if len(animated_rot) == 1 and animated_rot[0].op_type == "orient":
                times = animated_rot[0].times

                track = Track(times, compose(rot_ops, times), "LINEAR", True, meta=meta)
            elif any(op.is_euler for op in animated_rot):
                track = EulerOpTrack.from_ops(rot_ops, meta)
            else:
                track = OpStackTrack.from_ops(rot_ops, meta)
            where = f"{prim_path}.{animated_rot[0].name}"
            src = dict(source, authored_order=getattr(track, "authored_order", None))
            self.add_channel(self.xform, node, "rotation", track, where, src)
        if translate is None and matrix_op is not None:
            entry, codes, raw = matrix_op
            translate = (entry, codes, raw[:, :3, 3])
        if translate is not None:
            entry, codes, raw = translate
            track = Track(self.times(codes, f"{prim_path}.{entry['name']}"), raw, "LINEAR", False,
                          meta={"usd_attributes": [entry["name"]]})
            self.add_channel(self.xform, node, "translation", track, f"{prim_path}.{entry['name']}", source)
        if scale is not None:
            entry, codes, raw = scale
            track = Track(self.times(codes, f"{prim_path}.{entry['name']}"), raw, "LINEAR", False,
                          meta={"usd_attributes": [entry["name"]]})
            self.add_channel(self.xform, node, "scale", track, f"{prim_path}.{entry['name']}", source)
        elif matrix_op is not None:
            entry, codes, raw = matrix_op
            mats = raw
            track = MatrixScaleTrack(self.times(codes, f"{prim_path}.{entry['name']}"), matrix_trs(mats)[2], "LINEAR", False,
                                     meta={"usd_attributes": [entry["name"]]}, matrices=mats)
            self.add_channel(self.xform, node, "scale", track, f"{prim_path}.{entry['name']}", source)

    def add_channel(self, anim: Animation, node: int, path: str, track: Track, where: str, source: dict):
        anim.channels.append(Channel(node=node, path=path, track=track, where=where, source=source))
        self.doc.original_tracks[(path, where)] = track

    # skeletons

    def skeleton(self, prim):
        UsdSkel = self.pxr.UsdSkel
        node = self.by_path.get(str(prim.GetPath()))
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
            ids[token] = self.add_node(token.split("/")[-1], par, local[j])
            if len(names) == n and len(indices) == n:  # written by tweenkit convert
                self._source(ids[token], names[j], indices[j])
        self.joint_nodes[str(prim.GetPath())] = ids
        inv_bind = None
        if bind is not None and len(bind) == n:
            inv_bind = np.stack([np.linalg.inv(gf_matrix_to_numpy(m)) for m in bind])
        self.doc.skinning.setdefault("_skeletons", {})[str(prim.GetPath())] = (joints, inv_bind)

    def blend_shape_weights(self, anim_prim, skeleton_path: str | None) -> list:
        """``[(node, weights track, blend shape tokens)]``: one per Mesh under the skeleton's
        SkelRoot with ``skel:blendShapes`` that ``anim_prim`` animates all of (UsdSkel blend
        shapes, as ``tweenkit convert`` writes glTF morph targets). The node is the nearest
        prim, the mesh or above it, that ``tweenkit convert`` made from a glTF node (that node
        held the mesh), else the mesh's own."""
        UsdSkel, UsdGeom = self.pxr.UsdSkel, self.pxr.UsdGeom
        if not skeleton_path or anim_prim.GetAttribute("blendShapeWeights").GetNumTimeSamples() == 0:
            return []
        root = self.doc.stage.GetPrimAtPath(skeleton_path)
        while root and not root.IsA(UsdSkel.Root):
            root = root.GetParent()
        if not root:
            return []
        out = []
        for mesh in self.pxr.Usd.PrimRange(root):
            if not mesh.IsA(UsdGeom.Mesh):
                continue
            tokens = [str(t) for t in (UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Get() or [])]
            if not tokens:
                continue
            where = str(anim_prim.GetPath())
            track = weight_track(self.pxr, anim_prim, tokens, lambda codes: self.times(codes, where), self.file)
            if track is None:
                continue
            holder = mesh
            while holder and holder.GetCustomDataByKey("tweenkit:gltfIndex") is None:
                holder = holder.GetParent()
            node = self.by_path.get(str((holder or mesh).GetPath()), self.by_path.get(str(mesh.GetPath())))
            if node is not None:
                track.meta["usd_attributes"] = ["blendShapeWeights"]
                out.append((node, track, tokens))
        return out

    def skel_animation(self, prim, skeleton_path: str | None, index: int):
        UsdSkel = self.pxr.UsdSkel
        anim_path = str(prim.GetPath())
        anim = UsdSkel.Animation(prim)
        joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
        result = Animation(anim_path, index, source={"kind": "skel", "prim": anim_path})
        gltf_name = prim.GetCustomDataByKey("gltfName")  # the clip's name before tweenkit convert
        if gltf_name is not None:
            result.source["source_name"] = str(gltf_name)
        gltf_index = prim.GetCustomDataByKey("tweenkit:gltfAnimation")  # convert's: the clip's glTF index
        if gltf_index is not None:
            result.source["source_index"] = int(gltf_index)
        attrs = [(n, p) for n, p in (("rotations", "rotation"), ("translations", "translation"),
                                     ("scales", "scale")) if prim.GetAttribute(n).GetNumTimeSamples() > 0]
        weights = self.blend_shape_weights(prim, skeleton_path)
        for node, track, tokens in weights:
            source = {"kind": "skel_weights", "prim": anim_path, "attr": "blendShapeWeights", "tokens": tokens}
            self.add_channel(result, node, "weights", track, f"{anim_path}.blendShapeWeights", source)
        if not attrs:
            return result if weights else None
        if not joints:
            raise InputError(self.file, anim_path, "SkelAnimation has time samples but no joints")
        ids = dict(self.joint_nodes.get(skeleton_path, {})) if skeleton_path else {}
        missing = [j for j in joints if j not in ids]
        if missing:
            holder = self.add_node(prim.GetName(), self.by_path.get(skeleton_path) if skeleton_path else None, None)
            topo = UsdSkel.Topology(joints)
            parents = list(topo.GetParentIndices())
            for j, token in enumerate(joints):
                if token in ids:
                    continue
                par = ids.get(joints[parents[j]], holder) if parents[j] >= 0 else holder
                ids[token] = self.add_node(token.split("/")[-1], par, None)
            if skeleton_path:
                self.notes.append(f"{anim_path}: {len(missing)} joint(s) not in the bound skeleton "
                                  f"{skeleton_path}; they get nodes of their own")
        node_of = [ids[j] for j in joints]
        for name, path in attrs:
            attr = prim.GetAttribute(name)
            codes = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
            self.samples_span.append((str(attr.GetPath()), float(codes[0]), float(codes[-1])))
            data = []
            for c in codes:
                v = attr.Get(c)
                where = str(attr.GetPath())
                if v is None:
                    raise InputError(self.file, where, f"time sample at time code {c:g} is blocked (None); "
                                     "tweenkit cannot resample a curve with blocked samples")
                if len(v) != len(joints):
                    raise InputError(self.file, where, f"time sample at time code {c:g} holds {len(v)} "
                                     f"{name} for {len(joints)} joints; UsdSkel needs one per joint")
                width = 4 if path == "rotation" else 3
                try:
                    # Vt quaternion arrays convert as x, y, z, w (Gf stores the imaginary part first).
                    arr = np.array(v, dtype=np.float64).reshape(len(joints), width)
                except (TypeError, ValueError):
                    raise InputError(self.file, where, f"value at time code {c:g} is not an array of "
                                     f"{'quaternions' if width == 4 else '3-vectors'}") from None
                if not np.all(np.isfinite(arr)):
                    raise InputError(self.file, where, f"value at time code {c:g} holds NaN or infinite numbers")
                data.append(arr)
            data = np.stack(data)  # (K, J, C)
            times = self.times(codes, str(attr.GetPath()))
            type_name = str(attr.GetTypeName())
            for j, token in enumerate(joints):
                values = data[:, j]
                meta = {"usd_attributes": [name], "joint": token}
                if path == "rotation":
                    values, zero = Q.normalize(values, return_mask=True)
                    if np.any(zero):
                        k = int(np.argmax(zero))
                        raise InputError(self.file, str(attr.GetPath()),
                                         f"rotation of joint {token} at time code {codes[k]:g} is a "
                                         "zero-length quaternion")
                track = Track(times, values, "LINEAR", path == "rotation", meta=meta)
                source = {"kind": "skel", "prim": anim_path, "attr": name, "type_name": type_name,
                          "joint": token, "joint_index": j, "joints": len(joints)}
                self.add_channel(result, node_of[j], path, track, f"{attr.GetPath()}[{j}]", source)
        # Rest pose from the animation's own static values where it has them.
        for name, path in (("rotations", "rotation"), ("translations", "translation"), ("scales", "scale")):
            attr = prim.GetAttribute(name)
            if (name, path) in attrs or not attr:
                continue
            v = attr.Get(self.pxr.Usd.TimeCode.Default())
            if v is None or len(v) != len(joints):
                continue
            arr = np.array(v, dtype=np.float64).reshape(len(joints), -1)
            if not np.all(np.isfinite(arr)):
                continue
            for j in range(len(joints)):
                n = self.nodes[node_of[j]]
                if path == "rotation":
                    n.rotation = Q.normalize(arr[j], return_mask=True)[0]
                elif path == "translation":
                    n.translation = arr[j]
                else:
                    n.scale = arr[j]
                n.matrix = None
        return result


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
        b.skeleton(prim)
    bound = _bound_skeletons(pxr, stage)
    animations = [b.xform] if b.xform.channels or b.xform.passthrough else []
    for prim in sorted(anim_prims, key=lambda p: str(p.GetPath())):
        skels = bound.get(str(prim.GetPath()), [])
        marked = prim.GetCustomDataByKey("tweenkit:skeleton")  # tweenkit convert: another clip of it
        if not skels and marked is not None and str(marked) in b.joint_nodes:
            skels = [str(marked)]
        anim = b.skel_animation(prim, skels[0] if skels else None, len(animations))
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
