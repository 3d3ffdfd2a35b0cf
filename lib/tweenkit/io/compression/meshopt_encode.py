"""The attribute codec's encoder (EXT_meshopt_compression mode 0, ATTRIBUTES, codec
version 0: header ``0xa0``), vectorized with numpy; the decoder is
:func:`tweenkit.io.compression.meshopt.decode_attributes`.

The stream, per the extension's Appendix A: the header byte; blocks of
:func:`~tweenkit.io.compression.meshopt.block_elements` elements, each holding, per byte
of the element, 2-bit group headers and then the groups of 16 zigzag-encoded byte
deltas (each group all zero, 2- or 4-bit with whole-byte escapes, or 16 bytes); the tail:
zeros up to 32 bytes and the first element (the baseline the first delta is taken from).

Every group's width is chosen as meshoptimizer's ``encodeBytes`` chooses it (the
smallest encoding; on a tie the first of 8, 0, 2 and 4 bits), so the stream is byte for
byte what meshoptimizer writes for version 0 (the tests compare with its npm build).

Version 0 is the one EXT_meshopt_compression defines (version 1, header ``0xa1``, is
KHR_meshopt_compression's): every loader of the extension reads it.

How it is vectorized: the deltas run across block boundaries (each block starts from
the last element of the one before), so they are one ``diff`` over the whole view. Every
group's width and size are computed at once; the stream position of every piece
(group headers, groups) is a ``cumsum`` of sizes in stream order, and the pieces are
scattered into one output array. No Python loop runs per group or element.
"""
from __future__ import annotations

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io.compression import meshopt as M

#: The group widths (bits) in the order of the reference's choice; the header code of each.
_WIDTHS = np.array([8, 0, 2, 4])
_CODES = np.array([3, 0, 1, 2], np.uint8)


def encode_attributes(data) -> bytes:
    """The version 0 ATTRIBUTES stream of ``data``: a ``(count, stride)`` uint8 array
    (``stride`` a multiple of 4 up to 256, ``count`` at least 1)."""
    a = np.ascontiguousarray(data, dtype=np.uint8)
    if a.ndim != 2 or not len(a) or a.shape[1] % 4 or not 4 <= a.shape[1] <= 256:
        raise UsageError(f"ATTRIBUTES data must be (count >= 1, stride) bytes with stride a multiple of 4 "
                         f"up to 256, got shape {a.shape}")
    count, stride = a.shape
    groups = (count + 15) // 16
    per_block = M.block_elements(stride) // 16  # groups per full block
    # Zigzag byte deltas from the previous element (the first element's own, 0), byte-major,
    # padded with zero deltas to whole groups: (stride, groups, 16).
    d = np.zeros((stride, groups * 16), np.uint8)
    delta = np.diff(a, axis=0, prepend=a[:1]).T.view(np.int8)
    d[:, :count] = ((delta.astype(np.int16) << 1) ^ (delta >> 7)).astype(np.uint8)
    d = d.reshape(stride, groups, 16)

    # Sizes of each group in each width; the width chosen as the reference chooses it.
    esc2, esc4 = (d >= 3).sum(axis=2), (d >= 15).sum(axis=2)
    big = np.iinfo(np.int64).max
    sizes = np.stack([np.full(esc2.shape, 16), np.where(d.any(axis=2), big, 0), 4 + esc2, 8 + esc4])
    pick = np.argmin(sizes, axis=0)  # first of equals: 8, then 0, 2, 4 bits
    block = np.arange(groups) // per_block
    _favour_runs(pick, sizes[2] == sizes[3], block * per_block)
    width = _WIDTHS[pick]
    size = np.take_along_axis(sizes, pick[None], 0)[0]

    # Stream order: block by block; in a block, byte by byte, a header then its groups.
    blocks = int(block[-1]) + 1
    in_block = np.bincount(block)  # groups per block
    header = (in_block + 3) // 4
    first_group = np.concatenate([[0], np.cumsum(in_block)[:-1]])
    # Segment (block, byte) lengths, in stream order.
    group_bytes = np.add.reduceat(size, first_group, axis=1)  # (stride, blocks)
    segment = (group_bytes + header[None, :]).T.reshape(-1)  # (blocks * stride)
    seg_start = 1 + np.concatenate([[0], np.cumsum(segment)[:-1]]).reshape(blocks, stride).T  # (stride, blocks)
    # Where each group starts: its segment's start, the header, the groups before it in the segment.
    before = np.cumsum(size, axis=1) - size
    before -= before[:, first_group][:, block]
    start = seg_start[:, block] + header[block][None, :] + before
    body_end = 1 + int(segment.sum())
    tail = max(stride, 32)
    out = np.zeros(body_end + tail, np.uint8)
    # Positions in the stream: 32-bit unless the stream is longer (halves the index arrays).
    start = start.astype(np.int32 if len(out) < 2**31 else np.int64)
    seg_start = seg_start.astype(start.dtype)
    out[0] = 0xA0
    out[-stride:] = a[0]

    # Headers: 2 bits per group, four groups a byte from the least significant bits.
    local = np.arange(groups) - first_group[block]
    codes = _CODES[pick]
    pos = seg_start[:, block] + (local // 4).astype(start.dtype)
    np.add.at(out, pos.reshape(-1), (codes << (2 * (local % 4)).astype(np.uint8)).reshape(-1))

    vals, where, w = d.reshape(-1, 16), start.reshape(-1), width.reshape(-1)
    full = w == 8
    out[where[full, None] + np.arange(16, dtype=start.dtype)] = vals[full]
    for bits, per_byte, sentinel in ((2, 4, 3), (4, 2, 15)):
        sel = w == bits
        if not sel.any():
            continue
        v, at = vals[sel], where[sel]
        packed = np.minimum(v, sentinel).reshape(len(v), 16 // per_byte, per_byte).astype(np.uint8)
        shifts = (bits * np.arange(per_byte - 1, -1, -1)).astype(np.uint8)  # the first delta in the high bits
        fixed = 16 * bits // 8
        out[at[:, None] + np.arange(fixed, dtype=at.dtype)] = np.bitwise_or.reduce(packed << shifts, axis=2)
        escaped = v >= sentinel  # stored whole after the fixed part, in order
        slot = at[:, None] + (np.cumsum(escaped, axis=1, dtype=at.dtype) + (fixed - 1))
        out[slot[escaped]] = v[escaped]
    return out.tobytes()


def _favour_runs(pick: np.ndarray, tie: np.ndarray, segment_start: np.ndarray) -> None:
    """meshoptimizer (since 0.23) breaks a tie of the 2- and 4-bit encodings (smaller than 16
    bytes) by the width of the group before it in the same data block: 4 bits after a
    4-bit group, else 2 (consistent widths compress better afterwards). A run of ties thus
    follows the last group before it that was not a tie; ``pick`` (byte, group) is updated
    in place."""
    tie = tie & (pick == 2)
    if not tie.any():
        return
    at = np.arange(pick.shape[1])
    last = np.maximum.accumulate(np.where(tie, -1, at[None, :]), axis=1)  # last non-tie group so far
    follows = (last >= segment_start[None, :]) & (np.take_along_axis(pick, np.maximum(last, 0), 1) == 3)
    pick[tie & follows] = 3
