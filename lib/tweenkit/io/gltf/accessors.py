"""glTF accessor decoding and encoding, as numpy arrays.

Spec constants are tables, as in trimesh's glTF exchange. Decoding honours
``bufferView.byteStride``, both byte offsets, sparse substitution, accessors
without a bufferView (all zeros) and normalized integer components, which
are mapped to float per glTF 2.0 §3.11 (``max(c / 127, -1)`` for BYTE,
``c / 255`` for UNSIGNED_BYTE, ``max(c / 32767, -1)`` for SHORT,
``c / 65535`` for UNSIGNED_SHORT).
"""
from __future__ import annotations

from functools import cached_property
from itertools import chain, repeat

import numpy as np

from tweenkit.errors import InputError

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


#: Files with at most this many accessors check them one at a time (:func:`plain`):
#: below it, building the :class:`Layout` table costs more than it saves.
FEW_ACCESSORS = 32

#: Offsets, lengths and counts above this (bytes or elements) take the general path:
#: int64 arithmetic on them stays exact, and no real buffer is that large.
_LAYOUT_LIMIT = 1 << 48


def _int_table(columns: list[list], minimums: tuple[int, ...]) -> np.ndarray:
    """``(len(columns), n)`` int64 table of JSON value columns: ``-1`` where a value is not
    an int ``>=`` its column's minimum (bools, floats, None and the like), or is beyond
    :data:`_LAYOUT_LIMIT`. One conversion for all columns (few numpy calls for small files)."""
    flat = list(chain.from_iterable(columns))
    out = None
    if set(map(type, flat)) <= {int}:
        try:
            out = np.fromiter(flat, dtype=np.int64, count=len(flat))
        except OverflowError:  # a JSON integer beyond 64 bits
            pass
    if out is None:
        out = np.fromiter((v if type(v) is int and abs(v) < _LAYOUT_LIMIT else -1 for v in flat),
                          dtype=np.int64, count=len(flat))
    out = out.reshape(len(columns), -1)
    out[(out < np.array(minimums)[:, None]) | (out > _LAYOUT_LIMIT)] = -1
    return out


def _is_none(v) -> bool:
    return v is None


def _column(items: list[dict], key: str, default=None) -> list:
    return list(map(dict.get, items, repeat(key), repeat(default)))


def _dicts(raw: dict, name: str) -> tuple[list[dict], np.ndarray]:
    """``raw[name]`` as a list of dicts ({} for anything else) and which entries were dicts."""
    items = raw.get(name)
    if not isinstance(items, list):
        return [], np.zeros(0, dtype=bool)
    if set(map(type, items)) <= {dict}:
        return items, np.ones(len(items), dtype=bool)
    is_dict = np.array([type(o) is dict for o in items], dtype=bool)
    return (items if is_dict.all() else [o if type(o) is dict else {} for o in items]), is_dict


#: accessor.type -> code (``len(TYPE_CODE)``: unknown); per code the width (0: unknown type)
#: and whether it is a matrix.
TYPE_CODE = {name: i for i, name in enumerate(TYPE_WIDTH)}
_CODE_WIDTH = np.array(list(TYPE_WIDTH.values()) + [0], dtype=np.int64)
_CODE_MATRIX = np.array([name.startswith("MAT") for name in TYPE_WIDTH] + [False])
#: componentType - 5120 -> itemsize (0: unknown componentType).
_ITEMSIZE = np.array([COMPONENT_DTYPE[c].itemsize if c in COMPONENT_DTYPE else 0 for c in range(5120, 5127)] + [0])


class Layout:
    """Where every accessor of one file lives, validated for all accessors at once.

    :func:`decode` checks one accessor at a time with a dozen dict lookups and
    type tests; a file with 15,000 accessors pays that 15,000 times. Here each
    field becomes a column (one pass over the accessors per field, one over the
    bufferViews) and numpy checks the columns together. ``simple[i]`` is True
    when accessor ``i`` is the common case, on which :func:`decode` raises
    nothing and reads a tightly packed slice of one buffer: no sparse part, no
    byteStride other than the element size, every field present where required,
    of the right type and in range, the data inside its bufferView. The one check
    left is the buffer's actual length (``buffer_need`` bytes; buffers load on
    demand). Every other accessor goes to :func:`decode`, which stays the single
    source of error messages.

    Per accessor, as numpy columns (``*_a``) and as lists (for one accessor at a
    time): ``buffer`` index, ``start`` (bytes into the buffer), ``count``
    (elements), ``width`` (components), ``ctype`` (componentType, -1 when not an
    int), ``normalized`` (the JSON flag's truth value), ``type`` (the JSON value)
    and ``type_code_a`` (its :data:`TYPE_CODE`). Built once per document: like
    the decoded-accessor cache, it assumes the JSON is not edited after loading.
    """

    def __init__(self, raw: dict):
        accs, acc_is_dict = _dicts(raw, "accessors")
        views, view_is_dict = _dicts(raw, "bufferViews")
        buffers = raw.get("buffers")
        n_buffers = len(buffers) if isinstance(buffers, list) else 0
        self.n = len(accs)
        n_views = len(views)
        if not n_views:  # one stand-in view, never valid, keeps the indexing below simple
            views, view_is_dict = [{}], np.zeros(1, dtype=bool)

        # bufferViews: buffer index, byteOffset, byteLength, byteStride (-1: missing or invalid).
        vt = _int_table([_column(views, "buffer"), _column(views, "byteOffset", 0), _column(views, "byteLength"),
                         _column(views, "byteStride", 0)], (0, 0, 1, 0))
        view_ok = view_is_dict & (vt.min(axis=0) >= 0) & (vt[0] < n_buffers)

        # accessors: componentType, count, byteOffset, bufferView; type, sparse, normalized.
        at = _int_table([_column(accs, "componentType"), _column(accs, "count"), _column(accs, "byteOffset", 0),
                         _column(accs, "bufferView")], (0, 1, 0, 0))
        ctype, count, aoff, bv = at
        types = _column(accs, "type")
        unknown = len(TYPE_CODE)
        if set(map(type, types)) <= {str}:
            code = np.fromiter(map(TYPE_CODE.get, types, repeat(unknown)), dtype=np.int64, count=self.n)
        else:
            code = np.fromiter((TYPE_CODE.get(t, unknown) if type(t) is str else unknown for t in types),
                               dtype=np.int64, count=self.n)
        width, is_mat = _CODE_WIDTH[code], _CODE_MATRIX[code]
        itemsize = _ITEMSIZE[np.clip(ctype - 5120, -1, 7)]  # -1 and 7: the unknown entry
        no_sparse = ~np.fromiter(map(dict.__contains__, accs, repeat("sparse")), dtype=bool, count=self.n)
        if not no_sparse.all():  # "sparse": null reads as no sparse part
            no_sparse = np.fromiter(map(_is_none, _column(accs, "sparse")), dtype=bool, count=self.n)
        normalized = np.fromiter(map(bool, _column(accs, "normalized", False)), dtype=bool, count=self.n)

        ok = (acc_is_dict & (at.min(axis=0) >= 0) & (itemsize > 0) & (width > 0) & no_sparse & (bv < n_views)
              & ~(is_mat & (itemsize < 4)))
        # decode's size cap, divided out so nothing overflows: count * width * 8 <= MAX_DECODED_BYTES.
        ok &= count <= MAX_DECODED_BYTES // (8 * np.maximum(width, 1))
        v = np.where(ok, bv, 0)
        vbuf, voff, vlen, vstride = vt[:, v]
        elem = itemsize * width
        ok &= view_ok[v] & ((vstride == 0) | (vstride == elem)) & (aoff + elem * count <= vlen)

        self.simple_a, self.buffer_a = ok, vbuf
        self.start_a = voff + aoff
        self.buffer_need_a = voff + vlen  # decode's "bufferView runs past the end of buffer"
        self.ctype_a, self.width_a, self.count_a, self.type_code_a = ctype, width, count, code
        self.normalized_a = normalized
        self.type = types
        #: Simple FLOAT accessors (stored float32 is what decode(float32=True) returns), and
        #: among them the SCALAR, not normalized ones (what animation inputs must be).
        self.float_a = ok & (ctype == FLOAT)
        self.times_a = self.float_a & (width == 1) & ~normalized

    # Lists of the columns, made on first use (one accessor at a time is a list index away).
    simple = cached_property(lambda self: self.simple_a.tolist())
    buffer = cached_property(lambda self: self.buffer_a.tolist())
    start = cached_property(lambda self: self.start_a.tolist())
    buffer_need = cached_property(lambda self: self.buffer_need_a.tolist())
    count = cached_property(lambda self: self.count_a.tolist())
    width = cached_property(lambda self: self.width_a.tolist())
    ctype = cached_property(lambda self: self.ctype_a.tolist())
    normalized = cached_property(lambda self: self.normalized_a.tolist())

    def raws(self, indices: list[int], buffer, *, flat: bool = False, require: np.ndarray | None = None):
        """:meth:`raw` for many accessors (``flat``: as 1-D arrays), or None unless every
        one is simple (and marked in the boolean column ``require``, by default
        ``simple_a``) and inside its buffer. ``buffer(b)`` loads buffer ``b`` (it may
        raise InputError)."""
        if not indices:
            return []
        if min(indices) < 0 or max(indices) >= self.n:
            return None
        require = self.simple_a if require is None else require
        if len(indices) <= 32:  # a small file: list lookups beat a dozen numpy calls
            if not all(require[indices].tolist()):
                return None
            buffers, start, count, width, ctype, need = (self.buffer, self.start, self.count, self.width,
                                                         self.ctype, self.buffer_need)
            data = {b: buffer(b) for b in dict.fromkeys(buffers[i] for i in indices)}
            if any(need[i] > len(data[buffers[i]]) for i in indices):
                return None
            out = [np.frombuffer(data[buffers[i]], COMPONENT_DTYPE[ctype[i]], count[i] * width[i], start[i])
                   for i in indices]
            return out if flat else [a.reshape(count[i], width[i]) for a, i in zip(out, indices)]
        idx = np.asarray(indices, dtype=np.int64)
        if not require[idx].all():
            return None
        used, which = np.unique(self.buffer_a[idx], return_inverse=True)
        data = [buffer(b) for b in used.tolist()]
        if np.any(self.buffer_need_a[idx] > np.array([len(d) for d in data])[which]):
            return None
        start, count, width = self.start_a[idx].tolist(), self.count_a[idx].tolist(), self.width_a[idx].tolist()
        ctypes = self.ctype_a[idx]
        frombuffer = np.frombuffer
        if len(data) == 1 and (ctypes == ctypes[0]).all():  # the usual file: one buffer, one componentType
            d, dtype = data[0], COMPONENT_DTYPE[int(ctypes[0])]
            if flat:
                return [frombuffer(d, dtype, c * w, s) for s, c, w in zip(start, count, width)]
            return [frombuffer(d, dtype, c * w, s).reshape(c, w) for s, c, w in zip(start, count, width)]
        out = [frombuffer(data[k], COMPONENT_DTYPE[t], c * w, s)
               for k, t, s, c, w in zip(which.tolist(), ctypes.tolist(), start, count, width)]
        return out if flat else [a.reshape(c, w) for a, c, w in zip(out, count, width)]

    def finish(self, i: int, raw: np.ndarray, float32: bool) -> np.ndarray | None:
        """:func:`finish` for accessor ``i``."""
        return finish(raw, self.ctype[i], self.normalized[i], float32)

    def one(self, i: int) -> tuple | None:
        """:func:`plain`'s answer for accessor ``i``, from the table."""
        if not self.simple[i]:
            return None
        return (self.buffer[i], self.start[i], self.buffer_need[i], self.count[i], self.width[i], self.ctype[i],
                self.normalized[i])


def finish(raw: np.ndarray, ctype: int, normalized: bool, float32: bool) -> np.ndarray | None:
    """What :func:`decode` returns for the stored components ``raw`` of a simple accessor,
    or None when it would raise (a FLOAT accessor marked normalized, widened)."""
    if float32 and ctype == FLOAT:
        return raw
    out = raw.astype(np.float64)
    if normalized:
        if ctype not in NORMALIZED:
            return None
        div, low = NORMALIZED[ctype]
        out /= div
        np.maximum(out, low, out=out)
    return out


def _index(obj: dict, key: str, default, minimum: int):
    """``obj[key]`` when it is an int in ``[minimum, _LAYOUT_LIMIT)``, else None (as :func:`_int_table`)."""
    v = obj.get(key, default)
    return v if type(v) is int and minimum <= v < _LAYOUT_LIMIT else None


def plain(raw: dict, i: int) -> tuple | None:
    """One accessor by :class:`Layout`'s rules, in plain Python (for files with a few
    accessors, where a dozen numpy calls cost more than the checks themselves):
    (buffer, start, buffer_need, count, width, componentType, normalized) when accessor
    ``i`` is simple, else None."""
    accs, views, buffers = raw.get("accessors"), raw.get("bufferViews"), raw.get("buffers")
    if not isinstance(accs, list) or not isinstance(views, list) or not 0 <= i < len(accs) \
            or type(accs[i]) is not dict:
        return None
    a = accs[i]
    ctype, count, aoff, bv = (_index(a, "componentType", None, 0), _index(a, "count", None, 1),
                              _index(a, "byteOffset", 0, 0), _index(a, "bufferView", None, 0))
    t = a.get("type")
    if ctype is None or count is None or aoff is None or bv is None or type(t) is not str or t not in TYPE_WIDTH \
            or ctype not in COMPONENT_DTYPE or a.get("sparse") is not None or bv >= len(views):
        return None
    width, itemsize = TYPE_WIDTH[t], COMPONENT_DTYPE[ctype].itemsize
    if (t.startswith("MAT") and itemsize < 4) or count > MAX_DECODED_BYTES // (8 * width):
        return None
    v = views[bv]
    if type(v) is not dict:
        return None
    vbuf, voff, vlen, vstride = (_index(v, "buffer", None, 0), _index(v, "byteOffset", 0, 0),
                                 _index(v, "byteLength", None, 1), _index(v, "byteStride", 0, 0))
    elem = itemsize * width
    if vbuf is None or voff is None or vlen is None or vstride not in (0, elem) \
            or vbuf >= (len(buffers) if isinstance(buffers, list) else 0) or aoff + elem * count > vlen:
        return None
    return vbuf, voff + aoff, voff + vlen, count, width, ctype, bool(a.get("normalized", False))


def view(data: bytes, start: int, count: int, width: int, ctype: int) -> np.ndarray:
    """Stored components ``(count, width)`` of a simple accessor: a read-only view of ``data``."""
    return np.frombuffer(data, dtype=COMPONENT_DTYPE[ctype], count=count * width, offset=start).reshape(count, width)
