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


#: Refuse accessors whose decoded size would exceed this (bytes) before allocating anything.
MAX_DECODED_BYTES = 1 << 33
#: The same for accessors without a bufferView (all zeros): nothing in the file backs
#: their size, so a lower cap (256 MiB decoded) keeps a hostile count from taking the machine.
MAX_IMPLICIT_BYTES = 1 << 28


def _int(obj: dict, key: str, default, file, where, minimum=0) -> int:
    v = obj.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise InputError(file, f"{where}/{key}", f"expected an integer ≥ {minimum}, got {v!r}")
    return v


def _obj(doc: dict, name: str, index, file, ref_where, what) -> dict:
    arr = doc.get(name, [])
    if not isinstance(arr, list):
        raise InputError(file, f"/{name}", f"expected an array, got {type(arr).__name__}")
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(arr):
        raise InputError(file, ref_where, f"{what} {index!r} does not exist ({len(arr)} {name})")
    obj = arr[index]
    if not isinstance(obj, dict):
        raise InputError(file, f"/{name}/{index}", f"expected an object, got {type(obj).__name__}")
    return obj


def decode(doc: dict, index, buffers, *, file: str = "", where: str = "", float32: bool = False) -> np.ndarray:
    """Decode accessor ``index`` of the raw glTF JSON ``doc`` to a float64 ``(count, width)`` array.

    With ``float32``, FLOAT data comes back as float32 instead, and as a
    read-only view of the buffer (no copy) when it is tightly packed and not
    sparse: animation data is stored in float32, so widening it only costs
    memory.

    ``buffers(i, where=...)`` returns the bytes of buffer ``i``. ``where`` is
    the JSON pointer of the reference (for "does not exist"). Raises
    :class:`~tweenkit.errors.InputError` with a JSON pointer for unresolved
    references, wrong types, absurd counts and data that runs past its buffer.
    """
    aw = f"/accessors/{index}"
    acc = _obj(doc, "accessors", index, file, where or aw, "accessor")
    ctype = acc.get("componentType")
    if isinstance(ctype, bool) or not isinstance(ctype, int) or ctype not in COMPONENT_DTYPE:
        raise InputError(file, aw + "/componentType", f"unknown componentType {ctype!r}"[:200])
    if not isinstance(acc.get("type"), str) or acc.get("type") not in TYPE_WIDTH:
        raise InputError(file, aw + "/type", f"unknown accessor type {acc.get('type')!r}")
    width = TYPE_WIDTH[acc["type"]]
    dtype = COMPONENT_DTYPE[ctype]
    count = _int(acc, "count", None, file, aw, minimum=1)
    if count * width * 8 > (MAX_DECODED_BYTES if "bufferView" in acc else MAX_IMPLICIT_BYTES):
        raise InputError(file, aw + "/count", f"count {count} is too large to decode")
    if acc["type"].startswith("MAT") and dtype.itemsize < 4:
        raise InputError(file, aw, "matrix accessors with 1- or 2-byte components are not supported")
    if "bufferView" in acc:
        raw = _read_view(doc, acc["bufferView"], _int(acc, "byteOffset", 0, file, aw), count, width, dtype,
                         buffers, file=file, where=aw)
    else:
        raw = np.zeros((count, width), dtype=dtype)
    sparse = acc.get("sparse")
    if sparse is not None:
        sw = aw + "/sparse"
        if not isinstance(sparse, dict) or not isinstance(sparse.get("indices"), dict) \
                or not isinstance(sparse.get("values"), dict):
            raise InputError(file, sw, "sparse needs count, indices and values objects")
        n = _int(sparse, "count", None, file, sw, minimum=1)
        if n > count:
            raise InputError(file, sw + "/count", f"sparse count {n} exceeds accessor count {count}")
        ind, val = sparse["indices"], sparse["values"]
        ict = ind.get("componentType")
        if isinstance(ict, bool) or ict not in (5121, 5123, 5125):
            raise InputError(file, sw + "/indices/componentType", f"invalid sparse index componentType {ict!r}")
        idx = _read_view(doc, ind.get("bufferView"), _int(ind, "byteOffset", 0, file, sw + "/indices"),
                         n, 1, COMPONENT_DTYPE[ict], buffers, file=file, where=sw + "/indices", strided=False)[:, 0]
        vals = _read_view(doc, val.get("bufferView"), _int(val, "byteOffset", 0, file, sw + "/values"),
                          n, width, dtype, buffers, file=file, where=sw + "/values", strided=False)
        if idx.max() >= count:
            raise InputError(file, sw + "/indices", f"sparse index {int(idx.max())} is out of range (count {count})")
        raw = raw.copy()
        raw[idx.astype(np.int64)] = vals
    if float32 and ctype == FLOAT:
        return raw
    out = raw.astype(np.float64)
    if acc.get("normalized", False):
        if ctype not in NORMALIZED:
            raise InputError(file, aw + "/normalized", f"{COMPONENT_NAME[ctype]} cannot be normalized")
        div, low = NORMALIZED[ctype]
        out /= div
        np.maximum(out, low, out=out)
    return out


def _read_view(doc, view_index, byte_offset, count, width, dtype, buffers, *, file, where, strided=True):
    view = _obj(doc, "bufferViews", view_index, file, where + "/bufferView", "bufferView")
    vw = f"/bufferViews/{view_index}"
    data = buffers(view.get("buffer"), file=file, where=vw + "/buffer")
    start = _int(view, "byteOffset", 0, file, vw)
    length = _int(view, "byteLength", None, file, vw, minimum=1)
    if start + length > len(data):
        raise InputError(file, vw, f"bufferView runs past the end of buffer {view.get('buffer')} "
                         f"({start + length} > {len(data)} bytes)")
    elem = dtype.itemsize * width
    stride = _int(view, "byteStride", 0, file, vw) if strided else 0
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
