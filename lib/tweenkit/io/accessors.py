"""glTF accessor decoding and encoding, as numpy arrays.

Spec constants are tables, as in trimesh's glTF exchange. Decoding honours
``bufferView.byteStride``, both byte offsets, sparse substitution, accessors
without a bufferView (all zeros) and normalized integer components, which
are mapped to float per glTF 2.0 §3.11 (``max(c / 127, -1)`` for BYTE,
``c / 255`` for UNSIGNED_BYTE, ``max(c / 32767, -1)`` for SHORT,
``c / 65535`` for UNSIGNED_SHORT).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

#: componentType -> little-endian numpy dtype.
COMPONENT_DTYPE = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
COMPONENT_NAME = {5120: "BYTE", 5121: "UNSIGNED_BYTE", 5122: "SHORT",
                  5123: "UNSIGNED_SHORT", 5125: "UNSIGNED_INT", 5126: "FLOAT"}
FLOAT = 5126

#: accessor.type -> number of components.
TYPE_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

#: normalized componentType -> (divisor, lower clamp).
NORMALIZED = {5120: (127.0, -1.0), 5121: (255.0, 0.0), 5122: (32767.0, -1.0), 5123: (65535.0, 0.0)}

#: Animation sampler output formats the core spec allows, per target path:
#: (accessor type or None for "one per morph target", allowed (componentType, normalized)).
OUTPUT_FORMATS = {
    "rotation": ("VEC4", {(5126, False), (5120, True), (5121, True), (5122, True), (5123, True)}),
    "translation": ("VEC3", {(5126, False)}),
    "scale": ("VEC3", {(5126, False)}),
    "weights": ("SCALAR", {(5126, False), (5120, True), (5121, True), (5122, True), (5123, True)}),
}


def _get(obj, name, default=None):
    value = getattr(obj, name, default)
    return default if value is None else value


def decode(doc, index: int, buffers, *, file: str = "") -> np.ndarray:
    """Decode accessor ``index`` of pygltflib document ``doc`` to a float64 ``(count, width)`` array.

    ``buffers(i)`` returns the bytes of buffer ``i``. Raises
    :class:`~tweenkit.errors.InputError` with the accessor's JSON pointer
    for unresolved references and data that runs past its buffer.
    """
    where = f"/accessors/{index}"
    accessors = doc.accessors or []
    if not isinstance(index, int) or not 0 <= index < len(accessors):
        raise InputError(file, where, f"accessor {index} does not exist ({len(accessors)} accessors)")
    acc = accessors[index]
    ctype = acc.componentType
    if ctype not in COMPONENT_DTYPE:
        raise InputError(file, where + "/componentType", f"unknown componentType {ctype}")
    if acc.type not in TYPE_WIDTH:
        raise InputError(file, where + "/type", f"unknown accessor type {acc.type!r}")
    width = TYPE_WIDTH[acc.type]
    dtype = COMPONENT_DTYPE[ctype]
    count = int(acc.count or 0)
    if count < 1:
        raise InputError(file, where + "/count", f"count must be at least 1, got {count}")
    if acc.type.startswith("MAT") and dtype.itemsize < 4:
        raise InputError(file, where, "matrix accessors with 1- or 2-byte components are not supported")

    if acc.bufferView is None:
        raw = np.zeros((count, width), dtype=dtype)
    else:
        raw = _read_view(doc, acc.bufferView, int(_get(acc, "byteOffset", 0)), count, width, dtype,
                         buffers, file=file, where=where)
    sparse = acc.sparse
    if sparse is not None and int(_get(sparse, "count", 0)) > 0:
        raw = raw.copy()
        n = int(sparse.count)
        sw = where + "/sparse"
        ict = sparse.indices.componentType
        if ict not in (5121, 5123, 5125):
            raise InputError(file, sw + "/indices/componentType", f"invalid sparse index componentType {ict}")
        idx = _read_view(doc, sparse.indices.bufferView, int(_get(sparse.indices, "byteOffset", 0)),
                         n, 1, COMPONENT_DTYPE[ict], buffers, file=file, where=sw + "/indices",
                         strided=False)[:, 0]
        vals = _read_view(doc, sparse.values.bufferView, int(_get(sparse.values, "byteOffset", 0)),
                          n, width, dtype, buffers, file=file, where=sw + "/values", strided=False)
        if n and idx.max() >= count:
            raise InputError(file, sw + "/indices", f"sparse index {int(idx.max())} is out of range (count {count})")
        raw[idx.astype(np.int64)] = vals
    out = raw.astype(np.float64)
    if acc.normalized:
        if ctype not in NORMALIZED:
            raise InputError(file, where + "/normalized", f"{COMPONENT_NAME[ctype]} cannot be normalized")
        div, low = NORMALIZED[ctype]
        out = np.maximum(out / div, low)
    return out


def _read_view(doc, view_index, byte_offset, count, width, dtype, buffers, *, file, where, strided=True):
    views = doc.bufferViews or []
    if not isinstance(view_index, int) or not 0 <= view_index < len(views):
        raise InputError(file, where + "/bufferView", f"bufferView {view_index} does not exist")
    view = views[view_index]
    vw = f"/bufferViews/{view_index}"
    data = buffers(view.buffer, file=file, where=vw + "/buffer")
    start = int(_get(view, "byteOffset", 0))
    length = int(view.byteLength or 0)
    if start + length > len(data):
        raise InputError(file, vw, f"bufferView runs past the end of buffer {view.buffer} "
                         f"({start + length} > {len(data)} bytes)")
    elem = dtype.itemsize * width
    stride = int(_get(view, "byteStride", 0)) if strided else 0
    stride = stride or elem
    need = byte_offset + stride * (count - 1) + elem
    if need > length:
        raise InputError(file, where, f"accessor data runs past the end of bufferView {view_index} "
                         f"({need} > {length} bytes)")
    base = np.frombuffer(data, dtype=np.uint8, count=need, offset=start)
    if stride == elem:
        return base[byte_offset:byte_offset + elem * count].view(dtype).reshape(count, width)
    rows = np.lib.stride_tricks.as_strided(base[byte_offset:], shape=(count, elem), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(count, width)


def encode_float(values: np.ndarray) -> tuple[bytes, list[float], list[float]]:
    """Little-endian float32 bytes of ``values`` ``(count, width)`` with exact min/max.

    min and max are taken from the float32 values, so they match what a
    reader decodes bit for bit.
    """
    arr = np.ascontiguousarray(values, dtype="<f4")
    if arr.ndim == 1:
        arr = arr[:, None]
    return arr.tobytes(), [float(v) for v in arr.min(axis=0)], [float(v) for v in arr.max(axis=0)]
