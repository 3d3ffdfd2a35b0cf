"""The precision a meshopt-compressed glTF stores its animation at, read back from the bytes.

EXT_meshopt_compression does not record the bit depth an encoder chose, but its filters
leave it in the data: the QUATERNION filter stores the ``bits``-bit 1.0 (``2^(bits-1) - 1``)
in each element's fourth 16-bit slot (its two low bits name the largest component), and the
EXPONENTIAL filter's mantissas are ``bits``-bit signed integers, so the largest magnitude
among them gives ``bits`` (at most: a track whose values never fill the mantissa reads a
bit or two short, which the callers' verification covers where a bound applies). The
exponent mode is read from the exponents: equal across each element (``shared_vector``),
constant down each component (``shared_component``), or neither (``separate``).

:func:`sampler_precisions` gives, per source channel ``(animation index, channel index)``
whose sampler output is in a compressed bufferView, ``(bits, mode)`` for
:func:`tweenkit.io.compression.meshopt_track.encode_track`: ``bits`` None when the view
has no filter (float32, stored losslessly), ``(16, "snorm")`` for rotations stored as
normalized SHORT without a filter (gltfpack ``-c``). A document without compressed animation data
gives ``{}``. Every view is decoded once, through the checked reader
(:class:`~tweenkit.io.compression.meshopt_views.Compressed`); anything unusual (a strided
or sparse accessor, a filter the path cannot take) leaves the channel out.
"""
from __future__ import annotations

import numpy as np

from tweenkit.io.compression import meshopt as M
from tweenkit.io.compression.meshopt_views import Compressed

SHORT = 5122

#: Sampler output paths and the filter each may be re-encoded with.
FILTERS = {"rotation": "QUATERNION", "translation": "EXPONENTIAL", "scale": "EXPONENTIAL",
           "weights": "EXPONENTIAL"}


def _quaternion_bits(raw: np.ndarray) -> int:
    one = int((raw.view("<i2")[:, 3].astype(np.int32) | 3).max())
    return int(min(max(one.bit_length() + 1, 4), 16))


def _exponential(raw: np.ndarray, width: int) -> tuple[int, str]:
    words = raw.view("<i4").reshape(len(raw), -1)[:, :width]
    m = (words << 8) >> 8
    e = words >> 24
    bits = int(min(max(int(np.abs(m).max()).bit_length() + 1, 2), 24))
    if (e == e[:, :1]).all():
        mode = "shared_vector"
    elif (e == e[:1, :]).all():
        mode = "shared_component"
    else:
        mode = "separate"
    return bits, mode


def animation_bytes(doc) -> int:
    """Bytes of the bufferViews ``doc``'s animation samplers use, a compressed view counted
    at its compressed length (``EXT_meshopt_compression.byteLength``), each view once."""
    raw = doc.raw
    views, accessors = raw.get("bufferViews") or [], raw.get("accessors") or []
    used = set()
    for anim in raw.get("animations") or []:
        for s in (anim.get("samplers") or []) if type(anim) is dict else []:
            for key in ("input", "output"):
                try:
                    used.add(accessors[s[key]]["bufferView"])
                except (KeyError, IndexError, TypeError):
                    pass
    total = 0
    for vi in used:
        if type(vi) is int and 0 <= vi < len(views) and type(views[vi]) is dict:
            found = M.extension(views[vi])
            ext = found[1] if found else None
            n = ext.get("byteLength") if isinstance(ext, dict) else views[vi].get("byteLength")
            total += n if type(n) is int and n > 0 else 0
    return total


def sampler_precisions(doc) -> dict[tuple[int, int], tuple[int | None, str]]:
    """``(animation index, channel index) -> (bits, mode)`` of the channels whose sampler
    output is meshopt-compressed in ``doc`` (a :class:`~tweenkit.io.gltf.document.GltfDocument`)."""
    raw = doc.raw
    views = raw.get("bufferViews") or []
    accessors = raw.get("accessors") or []
    decoded: dict[int, tuple[Compressed, np.ndarray]] = {}
    out = {}
    for ai, anim in enumerate(raw.get("animations") or []):
        if type(anim) is not dict:
            continue
        samplers = anim.get("samplers") or []
        for ci, ch in enumerate(anim.get("channels") or []):
            try:
                path = ch["target"]["path"]
                acc = accessors[samplers[ch["sampler"]]["output"]]
                vi = acc["bufferView"]
                view = views[vi]
            except (KeyError, IndexError, TypeError):
                continue
            if path not in FILTERS or type(vi) is not int or type(view) is not dict or "sparse" in acc \
                    or M.extension(view) is None:
                continue
            if vi not in decoded:
                c = Compressed(doc, vi)
                if c.mode != "ATTRIBUTES":
                    continue
                decoded[vi] = (c, c.decode(doc, unfiltered=True).reshape(c.count, c.stride))
            c, data = decoded[vi]
            offset, count = acc.get("byteOffset", 0), acc.get("count")
            if type(offset) is not int or type(count) is not int or offset % c.stride or count < 1:
                continue
            rows = data[offset // c.stride:offset // c.stride + count]
            if not len(rows):
                continue
            if c.filter == "NONE" and path == "rotation" and acc.get("componentType") == SHORT \
                    and acc.get("normalized") is True:
                out[(ai, ci)] = (16, "snorm")
            elif c.filter == "NONE":
                out[(ai, ci)] = (None, "shared_vector")
            elif c.filter == "QUATERNION" and path == "rotation":
                out[(ai, ci)] = (_quaternion_bits(rows), "shared_vector")
            elif c.filter == "EXPONENTIAL" and path != "rotation":
                out[(ai, ci)] = _exponential(rows, 1 if path == "weights" else 3)
    return out
