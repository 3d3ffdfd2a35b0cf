"""Animation tracks as EXT_meshopt_compression bufferViews: what a glTF writer calls per
track, and the JSON the extension needs around the compressed bytes.

* :func:`encode_times`: one time track (an animation's shared sampler input), lossless
  by default (filter NONE: uniformly spaced float32 times still compress well, as the
  spec's non-normative advice says), or EXPONENTIAL with ``bits`` of mantissa.
* :func:`encode_track`: one sampler output by its glTF path: ``rotation`` through the
  QUATERNION filter (stored as normalized SHORT VEC4), ``translation`` and ``scale``
  through EXPONENTIAL with one exponent per key (FLOAT VEC3), ``weights`` through
  EXPONENTIAL per value (FLOAT SCALAR). The QUATERNION filter stores unit quaternions
  only, so CUBICSPLINE rotation tangents must go another way (EXPONENTIAL).
* :class:`Layout`: places each compressed stream in the data buffer and its parent
  bufferView in the *fallback buffer*: by default a buffer without data tagged
  ``{"fallback": true}`` whose ``byteLength`` holds every decoded view (the spec's
  "placeholder"; a file with one needs the extension in ``extensionsRequired``), or a
  buffer holding the decoded data itself, for loaders without the extension.

Each :class:`CompressedView` carries ``decoded``: the values a loader gets back, as the
accessor reads them, so the caller measures the error of exactly what it stores.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io.compression import meshopt_filter_encode as F
from tweenkit.io.compression.meshopt_encode import encode_attributes

EXTENSION = "EXT_meshopt_compression"
FLOAT, SHORT = 5126, 5122
#: glTF path -> (components per key, accessor type).
PATHS = {"rotation": (4, "VEC4"), "translation": (3, "VEC3"), "scale": (3, "VEC3"), "weights": (1, "SCALAR")}


@dataclass(frozen=True)
class CompressedView:
    """One track, compressed: ``stream`` the ATTRIBUTES bytes, ``filtered`` the filter's
    output (its ``decoded`` values are what the accessor reads), and the accessor's
    ``component_type``, ``type`` and ``normalized``."""

    stream: bytes
    filtered: F.Filtered
    component_type: int
    type: str
    normalized: bool = False

    @property
    def count(self) -> int:
        return self.filtered.count

    @property
    def stride(self) -> int:
        return self.filtered.stride

    @property
    def decoded(self) -> np.ndarray:
        return self.filtered.decoded

    def extension(self, buffer: int, byte_offset: int) -> dict:
        """The bufferView's extension object, the stream being at ``byte_offset`` in ``buffer``."""
        ext = {"buffer": buffer, "byteOffset": byte_offset, "byteLength": len(self.stream),
               "byteStride": self.stride, "count": self.count, "mode": "ATTRIBUTES"}
        if self.filtered.filter != "NONE":
            ext["filter"] = self.filtered.filter
        return ext

    def accessor(self, buffer_view: int) -> dict:
        """An accessor of the whole view (with min/max, which glTF requires of sampler inputs)."""
        acc = {"bufferView": buffer_view, "componentType": self.component_type, "count": self.count,
               "type": self.type}
        if self.normalized:
            acc["normalized"] = True
        if self.type == "SCALAR":
            acc["min"], acc["max"] = [float(self.decoded.min())], [float(self.decoded.max())]
        return acc


def _view(filtered: F.Filtered, component_type: int, type_: str, normalized: bool = False) -> CompressedView:
    return CompressedView(encode_attributes(filtered.data), filtered, component_type, type_, normalized)


def encode_times(times, bits: int | None = None) -> CompressedView:
    """An animation's time track (seconds, float32): lossless unless ``bits`` (1..24) asks
    for the EXPONENTIAL filter (the spec advises 23 if so)."""
    t = np.asarray(times, dtype=np.float64).reshape(-1, 1)
    filtered = F.unfiltered(t) if bits is None else F.exponential(t, bits, "separate")
    return _view(filtered, FLOAT, "SCALAR")


def encode_track(path: str, values, bits: int, mode: str = "shared_vector") -> CompressedView:
    """A sampler output of glTF ``path`` (rotation xyzw, translation, scale: ``(keys, n)``;
    weights: any shape, flattened) with ``bits`` per component: 4..16 for rotation (the
    QUATERNION filter), 1..24 of mantissa otherwise (EXPONENTIAL with exponent ``mode``;
    weights always take one exponent per value)."""
    if path not in PATHS:
        raise UsageError(f"no meshopt encoding for animation path {path!r} (expected one of {', '.join(PATHS)})")
    width, type_ = PATHS[path]
    v = np.asarray(values, dtype=np.float64).reshape(-1, width)
    if path == "rotation":
        return _view(F.quaternion(v, bits), SHORT, type_, normalized=True)
    return _view(F.exponential(v, bits, "separate" if path == "weights" else mode), FLOAT, type_)


def _align(n: int) -> int:
    return (n + 3) & ~3


class Layout:
    """Compressed views of one glTF file: each stream appended to ``data`` (the bytes of
    buffer ``buffer``) at a 4-byte boundary, each parent bufferView placed in the fallback
    buffer (index ``fallback``) at a 4-byte boundary, so every accessor is aligned.

    ``fallback_data``: when given (a bytearray), the fallback buffer holds real data: each
    view's decoded bytes are appended to it, so loaders without the extension (and the
    Khronos validator, which does not know it) read the same values, and the extension
    may stay optional. Without it the fallback buffer is a placeholder."""

    def __init__(self, data: bytearray, buffer: int = 0, fallback: int = 1, fallback_data: bytearray | None = None):
        if buffer == fallback:
            raise UsageError("the fallback buffer cannot hold the compressed data (the spec forbids it)")
        self.data, self.buffer, self.fallback = data, buffer, fallback
        self.fallback_data = fallback_data
        self.fallback_length = 0 if fallback_data is None else len(fallback_data)

    def add(self, view: CompressedView) -> dict:
        """The bufferView JSON of ``view``; its stream is appended to ``data`` (and its decoded
        bytes to ``fallback_data``)."""
        offset = _append(self.data, view.stream)
        size = view.count * view.stride
        if self.fallback_data is None:
            parent_offset = self.fallback_length
            self.fallback_length = _align(parent_offset + size)
        else:
            parent_offset = _append(self.fallback_data, view.filtered.output.tobytes())
            self.fallback_length = len(self.fallback_data)
        return {"buffer": self.fallback, "byteOffset": parent_offset, "byteLength": size,
                "extensions": {EXTENSION: view.extension(self.buffer, offset)}}

    def fallback_buffer(self) -> dict:
        """The fallback buffer's JSON: a placeholder (no ``uri``: the extension is then
        required) tagged ``fallback``, or, with ``fallback_data``, its ``byteLength`` (the
        caller gives it its ``uri`` or GLB chunk)."""
        if self.fallback_data is not None:
            return {"byteLength": len(self.fallback_data)}
        return {"byteLength": max(self.fallback_length, 1), "extensions": {EXTENSION: {"fallback": True}}}


def _append(buf: bytearray, data: bytes) -> int:
    """Append ``data`` to ``buf`` at a 4-byte boundary; its offset."""
    buf.extend(bytes(_align(len(buf)) - len(buf)))
    offset = len(buf)
    buf.extend(data)
    return offset
