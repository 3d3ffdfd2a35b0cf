"""Meshopt-compressed bufferViews in a glTF document: where they are, and the buffers they
decode into.

The one place decoded data enters the document is :meth:`GltfDocument.buffer
<tweenkit.io.gltf.document.GltfDocument.buffer>`: a buffer that compressed bufferViews
point into (their parent ``buffer``, usually a placeholder without data, the
*fallback buffer*) is served with every compressed view decoded at its own
``byteOffset``. Accessors, the check rules and the writer all read bufferViews
through it, so they see the same decoded bytes, and nothing else changes for them.
The compressed bytes themselves are read with :meth:`GltfDocument.raw_buffer`.

Hostile input: the JSON layout (``count``, ``byteStride``, ``mode``, ``filter``) is
checked against the spec's constraints and against the parent bufferView before
anything is decoded; a placeholder buffer's ``byteLength`` may not exceed what its
views decode to (plus alignment), so a JSON number cannot allocate memory the file
does not back; the codec (:mod:`tweenkit.io.compression.meshopt`) bounds every read.
"""
from __future__ import annotations

import numpy as np

from tweenkit.io.compression import meshopt as M

#: A placeholder buffer may be this much longer than its views, per view (alignment gaps).
SLACK_PER_VIEW = 16


def by_buffer(raw: dict) -> dict[int, list[int]]:
    """Parent buffer index -> the compressed bufferViews in it (in order)."""
    views = raw.get("bufferViews")
    out: dict[int, list[int]] = {}
    if not isinstance(views, list):
        return out
    for i, v in enumerate(views):
        if type(v) is dict and "extensions" in v and M.extension(v) is not None:
            b = v.get("buffer")
            if type(b) is int:
                out.setdefault(b, []).append(i)
    return out


class Compressed:
    """One compressed bufferView as its JSON says: where the compressed bytes are
    (``source`` buffer, ``offset``, ``length``), what they decode to (``count`` ×
    ``stride`` bytes by ``mode`` and ``filter``) and where that goes in the parent buffer
    (``target_offset``). Every field is type-checked, with the spec's constraints."""

    def __init__(self, doc, index: int):
        j = doc.json
        vw = f"/bufferViews/{index}"
        view = j.item("bufferViews", index, vw)
        self.name, ext = M.extension(view)
        self.where = ew = f"{vw}/extensions/{self.name}"
        if not isinstance(ext, dict):
            j.fail(ew, f"expected an object, got {type(ext).__name__}")
        self.index = index
        self.source = j.int(ext, "buffer", ew)
        if self.source is None:
            j.fail(ew + "/buffer", "the compressed data needs a buffer")
        self.offset = j.int(ext, "byteOffset", ew, 0)
        self.length = j.int(ext, "byteLength", ew, minimum=1)
        self.stride = j.int(ext, "byteStride", ew, minimum=1)
        self.count = j.int(ext, "count", ew, minimum=1)
        for key in ("byteLength", "byteStride", "count"):
            if ext.get(key) is None:
                j.fail(f"{ew}/{key}", f"{key} is required")
        self.mode = j.str(ext, "mode", ew)
        self.filter = j.str(ext, "filter", ew, "NONE")
        try:
            M.check_layout(self.count, self.stride, self.mode, self.filter)
        except M.StreamError as exc:
            self.fail(doc, exc)
        self.target_offset = j.int(view, "byteOffset", vw, 0)
        self.size = self.count * self.stride
        parent_length = j.int(view, "byteLength", vw, minimum=1)
        if parent_length != self.size:
            j.fail(vw + "/byteLength", f"byteLength {parent_length} must be count × byteStride of the compressed "
                                       f"data, {self.count} × {self.stride} = {self.size}")
        parent_stride = view.get("byteStride")
        if parent_stride is not None and parent_stride != self.stride:
            j.fail(vw + "/byteStride", f"byteStride {parent_stride!r} differs from the compressed data's "
                                       f"byteStride {self.stride}"[:200])

    def fail(self, doc, exc: M.StreamError):
        doc.json.fail(self.where + (f"/{exc.field}" if exc.field else ""), str(exc))

    def compressed(self, doc) -> bytes:
        """The compressed bytes (bounds-checked against their buffer)."""
        data = doc.raw_buffer(self.source, where=self.where + "/buffer")
        if self.offset + self.length > len(data):
            doc.json.fail(self.where + "/byteLength", f"compressed data runs past the end of buffer {self.source} "
                                                      f"({self.offset + self.length} > {len(data)} bytes)")
        return bytes(data[self.offset:self.offset + self.length])

    def decode(self, doc, unfiltered: bool = False) -> np.ndarray:
        """The bytes the view decodes to; ``unfiltered``: before its filter (what the filter
        stored, e.g. the QUATERNION filter's bit depth)."""
        try:
            return M.decode(self.compressed(doc), self.count, self.stride, self.mode,
                            "NONE" if unfiltered else self.filter)
        except M.StreamError as exc:
            self.fail(doc, exc)


def decoded_buffer(doc, index: int, data, views: list[int]) -> memoryview:
    """Buffer ``index`` with its compressed ``views`` decoded into place: over ``data``
    (its own bytes, a fallback with real data) or, when ``data`` is None (a placeholder),
    over zeros of its ``byteLength``. Read-only."""
    j = doc.json
    bw = f"/buffers/{index}"
    comp = [Compressed(doc, i) for i in views]
    if data is None:
        placeholder_only(doc, index, set(views))
        length = j.int(j.item("buffers", index, bw), "byteLength", bw, 0)
        cap = sum(c.size + SLACK_PER_VIEW for c in comp)
        if length > cap:
            j.fail(bw + "/byteLength", f"byteLength {length} of this buffer without data is more than its "
                                       f"{len(comp)} compressed bufferViews decode to ({cap} bytes with alignment)")
        out = np.zeros(length, np.uint8)
    else:
        out = np.frombuffer(data, np.uint8).copy()
    for c in comp:
        if c.target_offset + c.size > len(out):
            j.fail(f"/bufferViews/{c.index}/byteLength", f"bufferView runs past the end of buffer {index} "
                                                          f"({c.target_offset + c.size} > {len(out)} bytes)")
        out[c.target_offset:c.target_offset + c.size] = c.decode(doc)
    out.setflags(write=False)
    return memoryview(out)


def placeholder_only(doc, index: int, compressed: set[int]) -> None:
    """Refuse a plain bufferView on buffer ``index``, which has no data of its own."""
    for i, v in enumerate(doc.raw.get("bufferViews") or []):
        if type(v) is dict and v.get("buffer") == index and i not in compressed:
            doc.json.fail(f"/bufferViews/{i}/buffer", f"buffer {index} has no uri and is not the GLB binary chunk: "
                                                      "only meshopt-compressed bufferViews may use it")
