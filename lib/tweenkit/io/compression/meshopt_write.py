"""Meshopt-compressed bufferViews through a rewrite (:mod:`tweenkit.io.gltf.write`).

A compressed bufferView the output keeps (mesh data, untouched animation data) passes
through unchanged: its compressed bytes are copied into the output's one buffer and
its extension object's ``buffer`` and ``byteOffset`` point at them. Its parent
bufferView goes where its uncompressed data went in the source:

* a *placeholder* (a buffer without data, usually tagged ``fallback: true``): into one
  placeholder buffer of the output, index 1, tagged ``fallback: true``, packed in
  source order with each view's alignment (offset modulo 4) kept; the extension
  stays required, as the spec says it must be;
* a buffer with real data (gltfpack ``-cf``): the decoded data is written into the
  output buffer like any bufferView's, so loaders without the extension still read it.

New data (resampled animation) is never compressed. An extension no kept bufferView
uses any more leaves ``extensionsUsed`` and ``extensionsRequired``.
"""
from __future__ import annotations

from tweenkit.io.compression import meshopt as M
from tweenkit.io.compression.meshopt_views import Compressed

#: The output's placeholder buffer (buffer 0 holds all data, the GLB chunk or the .bin).
FALLBACK_BUFFER = 1


class Passthrough:
    """The compressed bufferViews of one rewrite of ``doc``."""

    def __init__(self, doc):
        self.doc = doc
        self.names: set[str] = set()           # extension names kept bufferViews use
        self.placeholder_names: set[str] = set()
        self.fallback_length = 0

    def view(self, index: int, view: dict, place) -> bool:
        """Pass compressed bufferView ``index`` (``view``: a copy of its JSON, rewritten here)
        through, or return False when it is not compressed (the caller copies it).
        ``place(data, residue)`` appends bytes to the output buffer, at an offset
        congruent to ``residue`` modulo 4, and returns that offset."""
        found = M.extension(view)
        if found is None:
            return False
        name = found[0]
        c = Compressed(self.doc, index)
        decoded = self.doc.buffer(view.get("buffer"), where=f"/bufferViews/{index}/buffer")  # checks every view
        ext = dict(view["extensions"][name])
        ext["buffer"], ext["byteOffset"] = 0, place(c.compressed(self.doc), 0)
        view["extensions"] = {**view["extensions"], name: ext}
        if self.doc.raw_buffer(view.get("buffer"), placeholder=True) is None:
            self.fallback_length += (c.target_offset - self.fallback_length) % 4
            view["buffer"], view["byteOffset"] = FALLBACK_BUFFER, self.fallback_length
            self.fallback_length += c.size
            self.placeholder_names.add(name)
        else:
            data = decoded[c.target_offset:c.target_offset + c.size]
            view["buffer"], view["byteOffset"] = 0, place(data, c.target_offset)
        self.names.add(name)
        return True

    def finish(self, d: dict) -> None:
        """Add the placeholder buffer to ``d["buffers"]`` (which holds the one data buffer)
        and bring the extension lists up to date."""
        if self.placeholder_names:
            d["buffers"].append({"byteLength": self.fallback_length,
                                 "extensions": {n: {"fallback": True} for n in sorted(self.placeholder_names)}})
        for key, must in (("extensionsUsed", self.names), ("extensionsRequired", self.placeholder_names)):
            names = [n for n in d.get(key) or [] if n not in M.EXTENSIONS or n in self.names]
            names += sorted(must - set(names))
            if names:
                d[key] = names
            else:
                d.pop(key, None)
