"""Xformable op stacks -> the Xform channels of :mod:`tweenkit.io.usd.read`.

An op's samples are read as float64 (angles in degrees as authored, converted to radians for
:class:`~tweenkit.io.usd.curves.RotationOp`; quaternions xyzw, unit length; ``transform`` ops
as column-vector 4×4 matrices), and refused (:class:`~tweenkit.errors.InputError` naming the
attribute) when blocked, not numbers of the op's shape, or not finite. Time codes become
seconds through the builder (``b.times``). Which channels an op stack makes is stated in
:mod:`tweenkit.io.usd.read`'s docstring.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tweenkit.errors import InputError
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
from tweenkit.io.usd.stage import gf_matrix_to_numpy, gf_quat_to_xyzw
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.model.scene import PassThrough

if TYPE_CHECKING:
    from tweenkit.io.usd.read import _Builder

_PRECISION = {"PrecisionHalf": "half", "PrecisionFloat": "float", "PrecisionDouble": "double"}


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


def rest_matrix(pxr, xf) -> np.ndarray:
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
# Channels


@dataclass
class _OpStack:
    """An Xformable's op stack as read: each op's entry (index, attribute and op names, op type,
    inversion, precision, type name, animated), its rotation ops, and ``(entry, codes, values)``
    of the first animated non-inverted translate and scale ops and the first animated
    transform op (None: none)."""
    stack: list[dict] = field(default_factory=list)
    rot_ops: list[RotationOp] = field(default_factory=list)
    translate: tuple | None = None
    scale: tuple | None = None
    matrix_op: tuple | None = None


def xform_channels(b: _Builder, prim, xf, node: int) -> None:
    """The rotation, translation and scale channels of ``node`` from ``prim``'s op stack, when
    an op has time samples; other animated ops are pass-through."""
    ops = xf.GetOrderedXformOps()
    if not any(op.GetNumTimeSamples() > 0 for op in ops):
        return
    prim_path = str(prim.GetPath())
    st = _read_ops(b, prim_path, ops)
    source = {"kind": "xform", "prim": prim_path, "stack": st.stack}
    b.doc.xform_ops[prim_path] = st.rot_ops
    _rotation_channel(b, node, prim_path, st.rot_ops, source)
    _translation_channel(b, node, prim_path, st, source)
    _scale_channel(b, node, prim_path, st, source)


def _read_ops(b: _Builder, prim_path: str, ops) -> _OpStack:
    """Every op's samples, in stack order: rotation ops as :class:`RotationOp`, the others
    claimed as a channel or passed through."""
    pxr = b.pxr
    st = _OpStack()
    for i, op in enumerate(ops):
        op_type = _op_type_token(pxr, op)
        attr = op.GetAttr()
        codes, raw, animated = _op_samples(pxr, op, op_type, b.file)
        entry = {"index": i, "name": str(attr.GetName()), "op_name": str(op.GetOpName()), "op_type": op_type,
                 "inverted": bool(op.IsInverseOp()), "precision": _precision(op),
                 "type_name": str(attr.GetTypeName()), "animated": animated}
        st.stack.append(entry)
        if animated:
            b.samples_span.append((str(attr.GetPath()), float(codes[0]), float(codes[-1])))
        if op_type in ROTATION_OPS:
            st.rot_ops.append(RotationOp(entry["name"], op_type, entry["inverted"], entry["precision"],
                                         entry["type_name"], b.times(codes, str(attr.GetPath())),
                                         _rotation_values(op_type, raw, attr, codes, b.file), animated))
            entry["rotation_index"] = len(st.rot_ops) - 1
            if op_type == "transform" and animated and st.matrix_op is None:
                st.matrix_op = (entry, codes, raw)
        elif animated:
            _claim(b, prim_path, st, entry, attr, codes, raw)
    return st


def _claim(b: _Builder, prim_path: str, st: _OpStack, entry: dict, attr, codes, raw) -> None:
    """An animated op that is not a rotation: the node's first translate or scale channel, or
    pass-through (written back unchanged)."""
    op_type = entry["op_type"]
    if op_type == "translate" and not entry["inverted"] and st.translate is None:
        st.translate = (entry, codes, raw)
    elif op_type == "scale" and not entry["inverted"] and st.scale is None:
        st.scale = (entry, codes, raw)
    else:
        b.xform.passthrough.append(PassThrough(
            str(attr.GetPath()), f"{prim_path} {entry['op_name']}",
            "an animated op tweenkit does not map to a channel (the node's first translate and scale "
            "ops are its channels); its samples are kept as they are",
            source={"kind": "xform", "prim": prim_path, "op": entry}))


def _rotation_channel(b: _Builder, node: int, prim_path: str, rot_ops: list[RotationOp], source: dict) -> None:
    """The combined rotation of every rotation op, when one is animated: one animated orient
    op is slerped (a plain Track), an animated Euler op an EulerOpTrack, else an OpStackTrack."""
    animated_rot = [op for op in rot_ops if op.animated]
    if not animated_rot:
        return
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
    b.add_channel(b.xform, node, "rotation", track, where, src)


def _translation_channel(b: _Builder, node: int, prim_path: str, st: _OpStack, source: dict) -> None:
    """The first animated translate op, else an animated transform op's translation."""
    translate = st.translate
    if translate is None and st.matrix_op is not None:
        entry, codes, raw = st.matrix_op
        translate = (entry, codes, raw[:, :3, 3])
    if translate is not None:
        entry, codes, raw = translate
        track = Track(b.times(codes, f"{prim_path}.{entry['name']}"), raw, "LINEAR", False,
                      meta={"usd_attributes": [entry["name"]]})
        b.add_channel(b.xform, node, "translation", track, f"{prim_path}.{entry['name']}", source)


def _scale_channel(b: _Builder, node: int, prim_path: str, st: _OpStack, source: dict) -> None:
    """The first animated scale op, else an animated transform op's scale (a MatrixScaleTrack
    that keeps the matrices)."""
    if st.scale is not None:
        entry, codes, raw = st.scale
        track = Track(b.times(codes, f"{prim_path}.{entry['name']}"), raw, "LINEAR", False,
                      meta={"usd_attributes": [entry["name"]]})
        b.add_channel(b.xform, node, "scale", track, f"{prim_path}.{entry['name']}", source)
    elif st.matrix_op is not None:
        entry, codes, mats = st.matrix_op
        track = MatrixScaleTrack(b.times(codes, f"{prim_path}.{entry['name']}"), matrix_trs(mats)[2], "LINEAR",
                                 False, meta={"usd_attributes": [entry["name"]]}, matrices=mats)
        b.add_channel(b.xform, node, "scale", track, f"{prim_path}.{entry['name']}", source)
