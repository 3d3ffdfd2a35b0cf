"""Decoding of meshopt-compressed bufferViews (EXT_meshopt_compression and its ratified
twin KHR_meshopt_compression, which share the bitstream), vectorized with numpy.

Written against the extension's specification (KhronosGroup/glTF,
``extensions/2.0/Vendor/EXT_meshopt_compression/README.md``: Appendix A, the
bitstream of the three modes; Appendix B, the filters) and, for what
KHR_meshopt_compression adds (attribute codec version 1, header ``0xa1``, with
per-byte control modes and per-channel 1-, 2- and 4-byte deltas; the COLOR filter),
against meshoptimizer's reference decoder (``js/meshopt_decoder_reference.js``) and
``src/vertexcodec.cpp``. The test oracle is meshoptimizer's own decoder (npm).

Every function takes the compressed bytes and the layout the JSON gives (``count``
elements of ``stride`` bytes) and returns ``count * stride`` bytes (a ``uint8``
array). Every read is bounds-checked: before anything is allocated the stream must
be at least as long as the shortest stream that can encode ``count`` elements (so a
few bytes cannot claim gigabytes), and it must end exactly where the format says
(no trailing bytes). A malformed stream raises :class:`StreamError` (a message and
the extension field it concerns); :mod:`tweenkit.io.gltf.document` turns it into an
:class:`~tweenkit.errors.InputError` with the JSON pointer.

How the attribute codec is vectorized: the position of each byte group (16 deltas)
depends on the lengths of all before it, and a 2-, 4- or 1-bit group's length on its
own bytes (one escape byte per sentinel field), so the stream is one chain. numpy
computes, for every byte position, the length a group of each width would have there
(:func:`_group_lengths`); one Python loop then follows the chain a channel block (a
header and up to 16 groups) at a time, with one table lookup per data-dependent group
and none for the others (:func:`_chain`); numpy finds every group from the headers,
all channel blocks in lockstep (:func:`_gather`). The unpacking of all groups, the
zigzag decoding, the running sums over elements (``cumsum``, or XOR ``accumulate``
for version 1's 4-byte channels) and the filters are numpy operations over the whole
view.
"""
from __future__ import annotations

import numpy as np

#: The extension names, in the order a bufferView's ``extensions`` is searched.
EXTENSIONS = ("EXT_meshopt_compression", "KHR_meshopt_compression")
MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
FILTERS = ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "COLOR")
#: The largest view this decoder will produce (bytes): a JSON count cannot take more memory.
MAX_VIEW_BYTES = 1 << 31


class StreamError(ValueError):
    """A compressed view that cannot be decoded: ``field`` is the extension property at
    fault ("" for the data itself)."""

    def __init__(self, message: str, field: str = ""):
        super().__init__(message)
        self.field = field


def extension(view) -> tuple[str, object] | None:
    """``(name, extension object)`` of a bufferView compressed by either extension, else None."""
    ext = view.get("extensions") if isinstance(view, dict) else None
    if isinstance(ext, dict):
        for name in EXTENSIONS:
            if name in ext:
                return name, ext[name]
    return None


def check_layout(count: int, stride: int, mode: str, filter: str) -> None:
    """The spec's constraints on ``count``, ``byteStride``, ``mode`` and ``filter``."""
    if mode not in MODES:
        raise StreamError(f"unknown mode {mode!r} (expected one of {', '.join(MODES)})"[:200], "mode")
    if filter not in FILTERS:
        raise StreamError(f"unknown filter {filter!r} (expected one of {', '.join(FILTERS)})"[:200], "filter")
    if mode == "ATTRIBUTES":
        if stride % 4 or not 4 <= stride <= 256:
            raise StreamError(f"ATTRIBUTES byteStride must be a multiple of 4 up to 256, got {stride}", "byteStride")
        need = {"OCTAHEDRAL": (4, 8), "QUATERNION": (8,), "COLOR": (4, 8)}.get(filter)
        if need is not None and stride not in need:
            raise StreamError(f"filter {filter} needs byteStride {' or '.join(map(str, need))}, got {stride}",
                              "byteStride")
    else:
        if stride not in (2, 4):
            raise StreamError(f"{mode} byteStride must be 2 or 4, got {stride}", "byteStride")
        if filter != "NONE":
            raise StreamError(f"{mode} takes no filter, got {filter}", "filter")
        if mode == "TRIANGLES" and count % 3:
            raise StreamError(f"TRIANGLES count must be a multiple of 3, got {count}", "count")
    if count * stride > MAX_VIEW_BYTES:
        raise StreamError(f"count {count} × byteStride {stride} is more than the {MAX_VIEW_BYTES >> 20} MiB "
                          "tweenkit decodes into one bufferView", "count")


def decode(data, count: int, stride: int, mode: str, filter: str = "NONE") -> np.ndarray:
    """The ``count * stride`` bytes a compressed view decodes to (``uint8``, 1-D)."""
    check_layout(count, stride, mode, filter)
    src = bytes(data)
    if mode == "ATTRIBUTES":
        out = decode_attributes(src, count, stride)
        if filter != "NONE":
            out = FILTER_FUNCTIONS[filter](out)
        return out.reshape(-1)
    if mode == "TRIANGLES":
        values = decode_triangles(src, count)
    else:
        values = decode_indices(src, count)
    return values.astype("<u2" if stride == 2 else "<u4").view(np.uint8)


# ---------------------------------------------------------------------------------------------
# Mode 0: attributes (Appendix A; version 1 per meshoptimizer's reference decoder)

#: Per byte value: how many of its 2-bit (4-bit) fields are the sentinel 3 (15), and its set bits.
_SENT2 = [sum(((b >> s) & 3) == 3 for s in (0, 2, 4, 6)) for b in range(256)]
_SENT4 = [((b >> 4) == 15) + ((b & 15) == 15) for b in range(256)]
_POP = [bin(b).count("1") for b in range(256)]
#: Group header bits -> bits per delta: version 0, and version 1 by control mode 0 and 1.
_BITS_V0 = (0, 2, 4, 8)
_BITS_V1 = ((0, 1, 2, 4), (1, 2, 4, 8))
#: Bits per delta -> (fixed bytes, shifts that take the deltas out of a byte, sentinel).
#: 2- and 4-bit deltas are packed from the most significant bit, 1-bit deltas from the least.
_UNPACK = {1: (2, (0, 1, 2, 3, 4, 5, 6, 7), 1), 2: (4, (6, 4, 2, 0), 3), 4: (8, (4, 0), 15)}
#: Bits per delta -> per byte value, the fields it packs, in delta order (``uint8``, (256, 8 / bits)).
_FIELDS = {bits: ((np.arange(256, dtype=np.uint8)[:, None] >> np.array(shifts, np.uint8)) & sentinel)
           for bits, (_, shifts, sentinel) in _UNPACK.items()}


def block_elements(stride: int) -> int:
    """Elements per attribute block: ``min((8192 / byteStride) & ~15, 256)``."""
    return min((8192 // stride) & ~15, 256)


def _tail(stride: int, version: int) -> tuple[int, int]:
    """(tail bytes that carry data, tail bytes with padding): the baseline element, and in
    version 1 a channel-mode byte per 4 bytes of element; padded to 32 (24) bytes."""
    size = stride if version == 0 else stride + stride // 4
    return size, max(size, 32 if version == 0 else 24)


def min_attributes_size(count: int, stride: int, version: int) -> int:
    """The shortest stream that encodes ``count`` elements: every group all-zero (version 0:
    only the 2-bit headers; version 1: only the control bytes)."""
    per = block_elements(stride)
    full, rest = divmod(count, per)
    if version == 0:
        body = stride * (full * ((per // 16 + 3) // 4) + (((rest + 15) // 16 + 3) // 4 if rest else 0))
    else:
        body = (stride // 4) * (full + (1 if rest else 0))
    return 1 + body + _tail(stride, version)[1]


def decode_attributes(src: bytes, count: int, stride: int) -> np.ndarray:
    """Mode 0: ``(count, stride)`` bytes from the attribute stream ``src``."""
    if not src or src[0] not in (0xA0, 0xA1):
        raise StreamError(f"attribute data must start with 0xa0 or 0xa1, got {src[:1].hex() or 'nothing'}")
    version = src[0] & 0x0F
    tail, tail_padded = _tail(stride, version)
    least = min_attributes_size(count, stride, version)
    if len(src) < least:
        raise StreamError(f"{len(src)} bytes cannot hold {count} elements of {stride} bytes "
                          f"(at least {least})", "byteLength")
    end = len(src) - tail_padded  # where the blocks must stop
    baseline = np.frombuffer(src, np.uint8, stride, len(src) - tail)
    channels = src[len(src) - tail + stride:]
    groups = (count + 15) // 16
    found, literal = _walk(src, count, stride, version, end, groups)
    deltas = np.zeros((stride, groups * 16), np.uint8)
    _unpack(np.frombuffer(src, np.uint8), found, deltas.reshape(-1, 16))
    flat = deltas.reshape(-1)
    for pos, k, first, n in literal:  # version 1 control mode 3: a data block stored verbatim
        flat[k * groups * 16 + first:k * groups * 16 + first + n] = np.frombuffer(src, np.uint8, n, pos)
    deltas = deltas[:, :count]
    out = np.empty((stride, count), np.uint8)
    modes = [0] * (stride // 4) if version == 0 else [c & 3 for c in channels]
    if 3 in modes:
        raise StreamError(f"channel {modes.index(3)} has the reserved delta mode 3")
    for c, m in enumerate(modes):
        rows = slice(4 * c, 4 * c + 4)
        if m == 0:
            out[rows] = _running(_unzigzag(deltas[rows]), baseline[rows])
        elif m == 1:
            d = np.ascontiguousarray(deltas[rows].T).view("<u2")  # (count, 2) 16-bit deltas
            v = _running(_unzigzag(d.T), baseline[rows].view("<u2"))
            out[rows] = np.ascontiguousarray(v.T).view(np.uint8).T
        else:  # 4-byte XOR deltas, each rotated right by the channel byte's high nibble
            d = np.ascontiguousarray(deltas[rows].T).view("<u4")[:, 0]
            rot = channels[c] >> 4
            if rot:
                d = (d >> np.uint32(rot)) | (d << np.uint32(32 - rot))
            v = np.bitwise_xor.accumulate(d) ^ baseline[rows].view("<u4")[0]
            out[rows] = v.view(np.uint8).reshape(count, 4).T
    return np.ascontiguousarray(out.T)


def _walk(src: bytes, count: int, stride: int, version: int, end: int, groups: int):
    """Walk the attribute blocks: per delta width, the stream positions of its groups and
    their slots (``byte * groups + group``) in the deltas array; and the verbatim data
    blocks of version 1 as ``(position, byte, first element, elements)``.

    Two passes. :func:`_chain` follows the stream in Python one byte channel of one block
    (a *channel block*: a header and up to 16 groups) at a time, stepping only over the
    groups whose length depends on their bytes (2-, 4- and 1-bit deltas: a table lookup
    each); it yields where each channel block's header is. :func:`_gather` then finds
    every group of every channel block with numpy, the channel blocks in lockstep (one
    step per group index, at most 16)."""
    arr = np.frombuffer(src, np.uint8)
    lengths = _group_lengths(arr, version)
    heads, controls, literal = _chain(src, count, stride, version, end, lengths)
    return _gather(arr, heads, controls, count, stride, groups, lengths), literal


#: Bits per delta -> sentinel fields per byte value (a 1-bit delta escapes on a set bit).
_SENTINELS = {1: np.array(_POP, np.uint8), 2: np.array(_SENT2, np.uint8), 4: np.array(_SENT4, np.uint8)}
#: Width tables of the channel blocks, by the index :func:`_chain` records: version 0,
#: version 1 control mode 0, version 1 control mode 1.
_WIDTHS = (_BITS_V0, *_BITS_V1)
_WIDTH_TABLE = np.array(_WIDTHS, np.uint8)
#: Bits per delta -> its row among the group lengths of :func:`_gather` (0, 1, 2, 4, 8 bits).
_WIDTH_ROW = np.array([0, 1, 2, 0, 3, 0, 0, 0, 4], np.uint8)


def _sentinels(src: np.ndarray, bits: int) -> np.ndarray:
    """Per byte of ``src``: how many of its ``bits``-bit fields are the sentinel (all ones)."""
    count = getattr(np, "bitwise_count", None)  # numpy 2; a table lookup before
    if count is None:
        return _SENTINELS[bits][src]
    if bits == 1:
        return count(src)
    both = src & (src >> 1)
    if bits == 4:
        both &= both >> 2
    return count(both & (0x55 if bits == 2 else 0x11))


def _group_lengths(src: np.ndarray, version: int) -> list:
    """Indexed by bits per delta (1 only in version 1; 2, 4): for every byte position ``p`` of
    the stream, the bytes a group of that width takes when it starts at ``p`` (its fixed
    part and one byte per sentinel field in it), as ``bytes`` (which a Python loop indexes
    fastest). Window sums by doubling (2, 4, 8 bytes), in ``uint8`` (at most 8 + 16).
    Past the stream's end the window reads zeros: such a group runs past the blocks, and
    :func:`_chain` refuses it."""
    n = len(src)
    out = [None] * 9
    for bits, (fixed, _, _) in _UNPACK.items():
        if bits == 1 and version == 0:
            continue
        w = np.zeros(n + fixed, np.uint8)
        w[:n] = _sentinels(src, bits)
        span = 1
        while span < fixed:
            w = w[:-span] + w[span:]
            span *= 2
        w = w[:n]
        w += fixed
        out[bits] = w.tobytes()
    return out


def _programs(widths: tuple) -> tuple:
    """For one width table: indexed by how many groups a header byte covers (1-4), then by
    the header byte, ``(steps, trail)``: ``steps`` are ``(bytes before, bits)`` per group of
    data-dependent length, ``trail`` the fixed bytes after the last one (0- and 8-bit groups
    take 0 and 16 bytes whatever they hold)."""
    out = [None]
    for r in range(1, 5):
        table = []
        for hb in range(256):
            steps, off = [], 0
            for g in range(r):
                bits = widths[(hb >> (2 * g)) & 3]
                if bits in (0, 8):
                    off += 2 * bits
                else:
                    steps.append((off, bits))
                    off = 0
            table.append((tuple(steps), off))
        out.append(tuple(table))
    return tuple(out)


_PROGRAMS = tuple(_programs(w) for w in _WIDTHS)
#: Groups in a block -> groups covered by each of its header bytes.
_HEADER_SHAPE = [()] + [(4,) * (n >> 2) + ((n & 3,) if n & 3 else ()) for n in range(1, 17)]


def _chain(src: bytes, count: int, stride: int, version: int, end: int, lengths: list):
    """The sequential pass of :func:`_walk`: the header position of every channel block in
    stream order (block by block, byte by byte; -1 where version 1 stores none), the
    position of each block's control bytes (version 1), and the verbatim data blocks.
    Every channel block must end by ``end``."""
    per = block_elements(stride)
    heads, controls, literal = [], [], []
    head = heads.append
    pos = 1
    table = 0
    try:
        for first in range(0, count, per):
            n = min(count - first, per)
            n_groups = (n + 15) >> 4
            header_size = (n_groups + 3) >> 2
            by_table = [[p[r] for r in _HEADER_SHAPE[n_groups]] for p in _PROGRAMS]
            control = pos
            if version:
                controls.append(pos)
                pos += stride >> 2
            for k in range(stride):
                if version:
                    cm = (src[control + (k >> 2)] >> ((k & 3) << 1)) & 3
                    if cm >= 2:
                        head(-1)
                        if cm == 3:  # a data block stored verbatim (cm 2: all deltas 0, nothing stored)
                            literal.append((pos, k, first, n))
                            pos += n
                        continue
                    table = cm + 1
                head(pos)
                header = pos
                pos += header_size
                for hb, programs in zip(src[header:header + header_size], by_table[table]):
                    steps, trail = programs[hb]
                    for off, bits in steps:
                        pos += off
                        pos += lengths[bits][pos]
                    pos += trail
                if pos > end:
                    raise IndexError
    except IndexError:
        raise StreamError(f"attribute data is truncated (blocks run past byte {end})", "byteLength") from None
    if pos != end:
        raise StreamError(f"attribute data has {end - pos} bytes between its blocks and its tail", "byteLength")
    return np.array(heads, np.int64), np.array(controls, np.int64), literal


def _gather(src: np.ndarray, heads: np.ndarray, controls: np.ndarray, count: int, stride: int, groups: int,
            lengths: list) -> dict:
    """The vectorized pass of :func:`_walk`: from the channel blocks' headers, every group's
    position and slot, per delta width. Each step takes group ``g`` of every channel block
    that has one: its width from its header bits, its length from :func:`_group_lengths`.
    :func:`_chain` checked that every channel block ends by the tail, so every read is in
    the stream."""
    per = block_elements(stride)
    j = np.flatnonzero(heads >= 0)
    block, k = np.divmod(j, stride)
    header, first = heads[j], block * per
    if len(controls):  # version 1: width table 1 or 2 by the channel block's control mode
        table = 1 + ((src[controls[block] + (k >> 2)] >> ((k & 3) << 1)) & 3)
    else:
        table = np.zeros(len(j), np.int64)
    n_groups = (np.minimum(count - first, per) + 15) >> 4
    pos = header + ((n_groups + 3) >> 2)
    slot = k * groups + (first >> 4)
    # Every group's width at once (a channel block of the last block may have fewer than 16:
    # its missing groups read header bits past its header, inside the stream, and are dropped).
    g = np.arange(16, dtype=np.uint8)  # the per-group arrays in bytes: 16 per channel block
    codes = (src[header[:, None] + (g >> 2)] >> ((g & 3) << 1)) & 3
    widths = _WIDTH_TABLE[table[:, None], codes]
    rows = np.where(g < n_groups[:, None], _WIDTH_ROW[widths], 0)  # length 0 past a block's groups
    # a group's length by its row: 0, the tables of 1-, 2-, 4-bit groups, 16
    tables = [np.frombuffer(lengths[b], np.uint8) if lengths[b] is not None else None for b in (1, 2, 4)]
    at = np.empty((len(pos), 16), np.int64)
    for i in range(16):
        at[:, i] = pos
        pos = pos + np.choose(rows[:, i], [0] + [t[pos] if t is not None else 0 for t in tables] + [16])
    found = {}
    for b in (1, 2, 4, 8):
        cb, i = np.nonzero((widths == b) & (rows > 0))
        found[b] = (at[cb, i], slot[cb] + i)
    return found


def _unpack(src: np.ndarray, found: dict, slots: np.ndarray) -> None:
    """Fill ``slots`` (one row of 16 deltas per group) from the groups :func:`_walk` found;
    every byte read lies before the tail (the walk checked the sizes). Rows of bytes are
    taken from a sliding-window view (no index array per byte); a packed byte becomes its
    fields by a lookup table; the escaped deltas, usually few, are looked up one by one."""
    pos, slot = found[8]
    if len(pos):
        slots[slot] = np.lib.stride_tricks.sliding_window_view(src, 16)[pos]
    for bits, (fixed, _, sentinel) in _UNPACK.items():
        pos, slot = found[bits]
        if not len(pos):
            continue
        v = _FIELDS[bits][np.lib.stride_tricks.sliding_window_view(src, fixed)[pos]].reshape(len(pos), 16)
        rows, cols = np.nonzero(v == sentinel)  # row by row, in field order
        if len(rows):  # each group's escaped deltas follow its fixed part, one whole byte each
            before = np.cumsum(np.bincount(rows, minlength=len(pos))) - np.bincount(rows, minlength=len(pos))
            v[rows, cols] = src[pos[rows] + fixed + np.arange(len(rows)) - before[rows]]
        slots[slot] = v


def _unzigzag(v: np.ndarray) -> np.ndarray:
    """Zigzag decoding in the array's own unsigned width: ``(v >> 1) ^ -(v & 1)``."""
    return (v >> 1) ^ (np.zeros_like(v) - (v & 1))


def _running(deltas: np.ndarray, start: np.ndarray) -> np.ndarray:
    """``start + cumsum(deltas)`` along elements (axis 1), wrapping in the unsigned width."""
    return np.cumsum(deltas, axis=1, dtype=deltas.dtype) + start[:, None]


# ---------------------------------------------------------------------------------------------
# Filters (Appendix B), on the decoded (count, stride) bytes; float32 maths as the reference
# C++ decoder (vertexfilter.cpp), rounding half away from zero. Results match it to 1 ULP.

def _round(x: np.ndarray) -> np.ndarray:
    return np.trunc(x + np.copysign(np.float32(0.5), x))


def _octahedral(data: np.ndarray) -> np.ndarray:
    stride = data.shape[1]
    t = np.dtype("<i1" if stride == 4 else "<i2")
    top = np.float32(127 if stride == 4 else 32767)
    v = data.view(t).astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = v[:, 0] / v[:, 2], v[:, 1] / v[:, 2]  # input[2] is the K-bit 1.0
        z = np.float32(1) - np.abs(x) - np.abs(y)
        neg = np.maximum(-z, np.float32(0))  # fold the lower hemisphere back
        x = x - np.copysign(neg, x)
        y = y - np.copysign(neg, y)
        s = top / np.sqrt(x * x + y * y + z * z)
        out = data.view(t).copy()
        for i, c in enumerate((x, y, z)):
            out[:, i] = _clip(_round(c * s), t)
    return out.view(np.uint8)


def _quaternion(data: np.ndarray) -> np.ndarray:
    v = data.view("<i2")
    w_in = v[:, 3].astype(np.int32)
    s = np.float32(np.sqrt(0.5)) / (w_in | 3).astype(np.float32)
    xyz = v[:, :3].astype(np.float32) * s[:, None]
    w = np.sqrt(np.maximum(np.float32(0), np.float32(1) - (xyz * xyz).sum(axis=1, dtype=np.float32)))
    comps = np.concatenate([w[:, None], xyz], axis=1) * np.float32(32767)
    # input[3]'s low bits name the largest component, stored as the implied w; the
    # three others follow it cyclically.
    order = (np.arange(4)[None, :] + (w_in & 3)[:, None]) % 4
    out = np.empty_like(v)
    np.put_along_axis(out, order, _clip(_round(comps), np.dtype("<i2")), axis=1)
    return out.view(np.uint8)


def _exponential(data: np.ndarray) -> np.ndarray:
    v = data.view("<i4")
    e = v >> 24
    m = (v << 8) >> 8
    with np.errstate(over="ignore"):
        return np.ldexp(m.astype(np.float32), e).astype("<f4").view(np.uint8)


def _color(data: np.ndarray) -> np.ndarray:
    """KHR_meshopt_compression's COLOR filter: YCoCg with a scaled alpha, to 8 or 16 bits."""
    stride = data.shape[1]
    u, s = (np.dtype("<u1"), np.dtype("<i1")) if stride == 4 else (np.dtype("<u2"), np.dtype("<i2"))
    top = np.float32((1 << (stride * 2)) - 1)
    y = data.view(u)[:, 0].astype(np.int32)
    co, cg = data.view(s)[:, 1].astype(np.int32), data.view(s)[:, 2].astype(np.int32)
    a_in = data.view(u)[:, 3].astype(np.int32)
    bit = np.zeros(len(a_in), np.int32)  # the highest set bit of the alpha input gives its scale
    nz = a_in > 0
    bit[nz] = np.floor(np.log2(a_in[nz])).astype(np.int32)
    bit[~nz] = -1
    a_scale = (np.left_shift(1, bit + 1) - 1).astype(np.int32)
    a = a_in & (a_scale >> 1)
    a = (a << 1) | (a & 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ss = top / a_scale.astype(np.float32)
        rgba = np.stack([y + co - cg, y + cg, y - co - cg, a], axis=1).astype(np.float32) * ss[:, None]
        out = np.floor(rgba + np.float32(0.5))
    out = np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(out, 0, float(top)).astype(u).view(np.uint8)


def _clip(x: np.ndarray, t: np.dtype) -> np.ndarray:
    """``x`` as integers of ``t``: unspecified inputs (NaN, out of range) land inside it."""
    info = np.iinfo(t)
    return np.clip(np.nan_to_num(x, nan=0.0), info.min, info.max).astype(t)


FILTER_FUNCTIONS = {"OCTAHEDRAL": _octahedral, "QUATERNION": _quaternion, "EXPONENTIAL": _exponential,
                    "COLOR": _color}


# ---------------------------------------------------------------------------------------------
# Mode 1: triangles; mode 2: indices (Appendix A)

def _varint(src: bytes, pos: int) -> tuple[int, int]:
    """An unsigned LEB128 value of at most 5 bytes (32 bits) at ``pos``, and the position after it."""
    v = shift = 0
    for i in range(5):
        b = src[pos + i]
        v |= (b & 0x7F) << shift
        if b < 0x80:
            return v & 0xFFFFFFFF, pos + i + 1
        shift += 7
    raise StreamError(f"a variable-length index at byte {pos} is longer than 5 bytes")


def decode_triangles(src: bytes, count: int) -> np.ndarray:
    """Mode 1: ``count`` indices (uint32) of a triangle list. The codec is a state machine
    (edge and vertex FIFOs), so this is one Python step per triangle."""
    tris = count // 3
    if len(src) < 1 + tris + 16:
        raise StreamError(f"{len(src)} bytes cannot hold {tris} triangles (at least {1 + tris + 16})", "byteLength")
    if src[0] != 0xE1:
        raise StreamError(f"triangle data must start with 0xe1, got {src[:1].hex()}")
    end = len(src) - 16
    aux = src[end:]
    out = [0] * count
    edges = [0] * 32  # 16 edges, two vertices each; position & 31 is a ring
    verts = [0] * 16
    ep = vp = 0
    nxt = last = 0
    data = 1 + tris
    try:
        for i in range(tris):
            code = src[1 + i]
            hi, lo = code >> 4, code & 15
            if hi < 15:
                a, b = edges[(ep - 1 - 2 * hi) & 31], edges[(ep - 2 - 2 * hi) & 31]
                if lo == 0:
                    c = nxt
                    nxt += 1
                elif lo < 13:
                    c = verts[(vp - 1 - lo) & 15]
                elif lo < 15:
                    last = c = (last - 1 if lo == 13 else last + 1) & 0xFFFFFFFF
                else:
                    z, data = _varint(src, data)
                    last = c = (last + ((z >> 1) ^ -(z & 1))) & 0xFFFFFFFF
                if lo == 0 or lo >= 13:
                    verts[vp & 15] = c
                    vp += 1
                edges[ep & 31], edges[(ep + 1) & 31] = b, c  # read back as (a, c), then (c, b)
                edges[(ep + 2) & 31], edges[(ep + 3) & 31] = c, a
                ep += 4
            else:
                if lo < 14:
                    e = aux[lo]
                    explicit = False
                else:
                    e = src[data]
                    data += 1
                    if e == 0:
                        nxt = 0
                    explicit = True
                z, w = e >> 4, e & 15
                if lo == 15:
                    v, data = _varint(src, data)
                    last = a = (last + ((v >> 1) ^ -(v & 1))) & 0xFFFFFFFF
                else:
                    a = nxt
                    nxt += 1
                abc = [a]
                for f in (z, w):
                    if f == 0:
                        x = nxt
                        nxt += 1
                    elif f == 15 and explicit:
                        v, data = _varint(src, data)
                        last = x = (last + ((v >> 1) ^ -(v & 1))) & 0xFFFFFFFF
                    else:
                        x = verts[(vp - f) & 15]  # read before this triangle's pushes
                    abc.append(x)
                a, b, c = abc
                verts[vp & 15] = a
                vp += 1
                for f, x in ((z, b), (w, c)):
                    if f == 0 or (f == 15 and explicit):
                        verts[vp & 15] = x
                        vp += 1
                for j, x in enumerate((a, b, b, c, c, a)):  # read back as (a, c), (c, b), (b, a)
                    edges[(ep + j) & 31] = x
                ep += 6
            out[3 * i], out[3 * i + 1], out[3 * i + 2] = a & 0xFFFFFFFF, b & 0xFFFFFFFF, c & 0xFFFFFFFF
            if data > end:
                raise IndexError
    except IndexError:
        raise StreamError("triangle data is truncated (its extra bytes run into the 16-byte table)",
                          "byteLength") from None
    if data != end:
        raise StreamError(f"triangle data has {end - data} unread bytes before its 16-byte table", "byteLength")
    return np.array(out, np.uint32)


def decode_indices(src: bytes, count: int) -> np.ndarray:
    """Mode 2: ``count`` indices (uint32), each a LEB128 delta from one of two baselines;
    vectorized (varint boundaries by ``flatnonzero``, each baseline a ``cumsum``)."""
    if len(src) < 1 + count + 4:
        raise StreamError(f"{len(src)} bytes cannot hold {count} indices (at least {1 + count + 4})", "byteLength")
    if src[0] != 0xD1:
        raise StreamError(f"index data must start with 0xd1, got {src[:1].hex()}")
    body = np.frombuffer(src, np.uint8, len(src) - 5, 1)
    ends = np.flatnonzero(body < 0x80)
    if len(ends) != count or ends[-1] != len(body) - 1:
        raise StreamError(f"index data holds {len(ends)} indices before its 4-byte tail, count says {count}",
                          "byteLength")
    starts = np.concatenate([[0], ends[:-1] + 1])
    lengths = ends - starts + 1
    if lengths.max() > 5:
        raise StreamError(f"a variable-length index at byte {1 + int(starts[lengths.argmax()])} is longer than 5 bytes")
    # Each byte's 7 bits, shifted by its place in its varint.
    place = np.arange(len(body)) - np.repeat(starts, lengths)
    parts = (body.astype(np.uint64) & 0x7F) << (7 * place).astype(np.uint64)
    v = (np.add.reduceat(parts, starts) & 0xFFFFFFFF).astype(np.uint32)
    which = v & 1
    z = v >> 1
    delta = (z >> 1) ^ (np.uint32(0) - (z & 1))
    out = np.empty(count, np.uint32)
    for base in (0, 1):
        mine = which == base
        out[mine] = np.cumsum(delta[mine], dtype=np.uint32)
    return out
