"""The attribute walk as tweenkit had it before it was vectorized (issue #29): one Python step
per byte group, straight from Appendix A. Kept as the oracle the two-pass walk of
tweenkit.io.compression.meshopt (_chain, then _gather) is tested against, on random streams
of every mode (test_meshopt.py); same signature and results as ``meshopt._walk``."""
from __future__ import annotations

import numpy as np

from tweenkit.io.compression import meshopt as M


def walk(src: bytes, count: int, stride: int, version: int, end: int, groups: int):
    per = M.block_elements(stride)
    pos_of = {1: [], 2: [], 4: [], 8: []}
    slot_of = {1: [], 2: [], 4: [], 8: []}
    literal = []
    s2, s4, pop = M._SENT2, M._SENT4, M._POP
    pos = 1
    try:
        for first in range(0, count, per):
            n = min(count - first, per)
            n_groups = (n + 15) >> 4
            header_size = (n_groups + 3) >> 2
            control = pos
            if version:
                pos += stride >> 2
            for k in range(stride):
                if version:
                    cm = (src[control + (k >> 2)] >> ((k & 3) << 1)) & 3
                    if cm == 2:
                        continue
                    if cm == 3:
                        literal.append((pos, k, first, n))
                        pos += n
                        continue
                    widths = M._BITS_V1[cm]
                else:
                    widths = M._BITS_V0
                header = pos
                pos += header_size
                slot = k * groups + (first >> 4)
                for g in range(n_groups):
                    bits = widths[(src[header + (g >> 2)] >> ((g & 3) << 1)) & 3]
                    if not bits:
                        continue
                    pos_of[bits].append(pos)
                    slot_of[bits].append(slot + g)
                    if bits == 8:
                        pos += 16
                    elif bits == 4:
                        pos += 8 + sum(s4[src[pos + i]] for i in range(8))
                    elif bits == 2:
                        pos += 4 + sum(s2[src[pos + i]] for i in range(4))
                    else:
                        pos += 2 + pop[src[pos]] + pop[src[pos + 1]]
                if pos > end:
                    raise IndexError
    except IndexError:
        raise M.StreamError(f"attribute data is truncated (blocks run past byte {end})", "byteLength") from None
    if pos != end:
        raise M.StreamError(f"attribute data has {end - pos} bytes between its blocks and its tail", "byteLength")
    found = {bits: (np.array(pos_of[bits], np.int64), np.array(slot_of[bits], np.int64)) for bits in pos_of}
    return found, literal


def synthesize(rng: np.random.Generator, count: int, stride: int, version: int, sentinels: float) -> bytes:
    """A well-formed attribute stream of ``count`` elements of ``stride`` bytes with random
    structure: every group width of the version, in version 1 every control mode (including
    verbatim and all-zero blocks) and channel mode with a random rotation; unused header
    bits random. ``sentinels`` is the chance a packed field is the sentinel (escaped)."""
    per = M.block_elements(stride)
    out = bytearray([0xA0 | version])
    for first in range(0, count, per):
        n = min(count - first, per)
        n_groups = (n + 15) // 16
        modes = rng.integers(0, 4, stride)
        if version:
            out += bytes(int(sum(int(m) << (2 * i) for i, m in enumerate(modes[c:c + 4]))) for c in range(0, stride, 4))
        for k in range(stride):
            widths = M._BITS_V0
            if version:
                if modes[k] == 2:
                    continue
                if modes[k] == 3:
                    out += rng.bytes(n)
                    continue
                widths = M._BITS_V1[modes[k]]
            codes = rng.integers(0, 4, 4 * ((n_groups + 3) // 4))
            out += bytes(int(sum(int(c) << (2 * i) for i, c in enumerate(codes[b:b + 4])))
                         for b in range(0, len(codes), 4))
            for code in codes[:n_groups]:
                bits = widths[code]
                if bits == 8:
                    out += rng.bytes(16)
                elif bits:
                    fields = rng.integers(0, (1 << bits) - 1, 16)  # below the sentinel
                    fields[rng.random(16) < sentinels] = (1 << bits) - 1
                    shifts = M._UNPACK[bits][1]
                    per_byte = len(shifts)
                    out += bytes(int(sum(int(f) << s for f, s in zip(fields[b:b + per_byte], shifts)))
                                 for b in range(0, 16, per_byte))
                    out += rng.bytes(int((fields == (1 << bits) - 1).sum()))
    size, padded = M._tail(stride, version)
    out += bytes(padded - size) + rng.bytes(stride)
    if version:
        out += bytes(int(rng.integers(0, 3)) | int(rng.integers(0, 16)) << 4 for _ in range(stride // 4))
    return bytes(out)
