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

* :class:`Stored` / :func:`store` / :func:`stored`: how a :class:`~tweenkit.model.curves.Track`
  asks the glTF writer to write it compressed. The track's ``values`` become the very
  decoded array (so every measurement of the track is a measurement of the bytes written),
  and the writer (:mod:`tweenkit.io.gltf.write`) puts the view's stream in the file as it
  is. A track whose values are no longer that array (a later operation replaced them) is
  written as float32 again: a stale encoding is never written.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io.compression import meshopt_filter_encode as F
from tweenkit.io.compression.meshopt_encode import encode_attributes
from tweenkit.model.curves import STORED

EXTENSION = "EXT_meshopt_compression"
FLOAT, SHORT = 5126, 5122
#: glTF path -> (components per key, accessor type).
PATHS = {"rotation": (4, "VEC4"), "translation": (3, "VEC3"), "scale": (3, "VEC3"), "weights": (1, "SCALAR")}


@dataclass(frozen=True)
class CompressedView:
    """One track, compressed: ``filtered`` the filter's output (its ``decoded`` values are
    what the accessor reads), the accessor's ``component_type``, ``type`` and ``normalized``,
    and ``stream``, the ATTRIBUTES bytes (encoded when first asked for: a writer that packs
    many tracks into one view (:func:`pack`) never needs each one's)."""

    filtered: F.Filtered
    component_type: int
    type: str
    normalized: bool = False

    @cached_property
    def stream(self) -> bytes:
        return encode_attributes(self.filtered.data)

    @property
    def count(self) -> int:
        return self.filtered.count

    @property
    def stride(self) -> int:
        return self.filtered.stride

    @property
    def decoded(self) -> np.ndarray:
        return self.filtered.decoded

    @property
    def output(self) -> np.ndarray:
        """The bytes the view decodes to (what a fallback buffer with data holds)."""
        return self.filtered.output

    def extension(self, buffer: int, byte_offset: int) -> dict:
        """The bufferView's extension object, the stream being at ``byte_offset`` in ``buffer``."""
        return _extension(buffer, byte_offset, self.stream, self.stride, self.count, self.filtered.filter)

    def accessor(self, buffer_view: int) -> dict:
        """An accessor of the whole view (with min/max, which glTF requires of sampler inputs)."""
        acc = {"bufferView": buffer_view, "componentType": self.component_type, "count": self.count,
               "type": self.type}
        if self.normalized:
            acc["normalized"] = True
        if self.type == "SCALAR":
            acc["min"], acc["max"] = [float(self.decoded.min())], [float(self.decoded.max())]
        return acc


#: Rotation keys further than this from unit length are normalized by the glTF reader
#: (:data:`tweenkit.io.gltf.read.UNIT_SLACK`), and so by :func:`store`.
UNIT_SLACK = 1e-6
#: The :attr:`Track.meta <tweenkit.model.curves.Track.meta>` key of a track's :class:`Stored`.
META_KEY = STORED


@dataclass(frozen=True)
class Stored:
    """One track's compressed storage: ``output`` the sampler output's view, ``values`` the
    track's values as the accessor reads them (``output.decoded``, reshaped to the track's
    ``(keys, width)``), ``times`` the time view (None: the writer encodes the times
    losslessly, one view per distinct time array)."""

    output: CompressedView
    values: np.ndarray
    times: CompressedView | None = None


def store(track, view: CompressedView, times: CompressedView | None = None):
    """A copy of ``track`` (LINEAR or STEP) whose values are what ``view`` decodes to and
    which the glTF writer writes as ``view``."""
    from tweenkit.model.curves import Track

    if view.normalized:   # as the glTF reader widens normalized integers (float64), so a
        # measurement of the track is one of the file read back, to the last bit
        from tweenkit.io.gltf.accessors import finish

        values = finish(view.filtered.output.reshape(-1).view("<i2"), view.component_type, True, False)
        values = values.reshape(track.values.shape[0], -1)
        if track.rotation:   # and as it then makes keys off unit length by > 1e-6 unit
            norms = np.sqrt(np.einsum("ij,ij->i", values, values))
            if np.abs(norms - 1.0).max() > UNIT_SLACK:
                values = values / norms[:, None]
    else:
        values = np.asarray(view.decoded).reshape(track.values.shape[0], -1)
    if values.shape != track.values.shape or track.interpolation == "CUBICSPLINE":
        raise UsageError(f"a view of {values.shape} values cannot store a {track.interpolation} "
                         f"track of {track.values.shape}")
    times_array = track.times if times is None else np.asarray(times.decoded, np.float64).reshape(-1)
    meta = {**track.meta, META_KEY: Stored(view, values, times)}
    return Track.trusted(times_array, values, track.interpolation, track.rotation, meta)


def stored(track) -> Stored | None:
    """The :class:`Stored` of ``track``, if it has one that still holds its values."""
    s = track.meta.get(META_KEY) if track.meta else None
    return s if s is not None and s.values is track.values else None


def _view(filtered: F.Filtered, component_type: int, type_: str, normalized: bool = False) -> CompressedView:
    return CompressedView(filtered, component_type, type_, normalized)


def encode_times(times, bits: int | None = None) -> CompressedView:
    """An animation's time track (seconds, float32): lossless unless ``bits`` (1..24) asks
    for the EXPONENTIAL filter (the spec advises 23 if so)."""
    t = np.asarray(times, dtype=np.float64).reshape(-1, 1)
    filtered = F.unfiltered(t) if bits is None else F.exponential(t, bits, "separate")
    return _view(filtered, FLOAT, "SCALAR")


def encode_track(path: str, values, bits: int | None, mode: str = "shared_vector") -> CompressedView:
    """A sampler output of glTF ``path`` (rotation xyzw, translation, scale: ``(keys, n)``;
    weights: any shape, flattened) with ``bits`` per component: 4..16 for rotation (the
    QUATERNION filter), 1..24 of mantissa otherwise (EXPONENTIAL with exponent ``mode``;
    weights always take one exponent per value); ``None``: lossless (float32, no filter).
    A rotation with ``mode`` ``"snorm"`` is stored as normalized SHORT without a filter."""
    if path not in PATHS:
        raise UsageError(f"no meshopt encoding for animation path {path!r} (expected one of {', '.join(PATHS)})")
    width, type_ = PATHS[path]
    v = np.asarray(values, dtype=np.float64).reshape(-1, width)
    if bits is None:
        return _view(F.unfiltered(v), FLOAT, type_)
    if path == "rotation" and mode == "snorm":   # normalized SHORT without a filter (gltfpack -c)
        return _view(F.snorm16(v), SHORT, type_, normalized=True)
    if path == "rotation":
        return _view(F.quaternion(v, bits), SHORT, type_, normalized=True)
    return _view(F.exponential(v, bits, "separate" if path == "weights" else mode), FLOAT, type_)


@dataclass(frozen=True)
class Packed:
    """Tracks of one filter and element size in one compressed bufferView: ``stream`` the
    ATTRIBUTES bytes of all their elements back to back, ``output`` what the view decodes
    to, ``count`` and ``stride`` its elements, ``filter``, and each track's first element
    (``starts``, in the order given). One stream per kind of track rather than one per
    track: each stream pays a header and a tail of at least 32 bytes, more than a short
    track's data."""

    stream: bytes
    output: bytes
    count: int
    stride: int
    filter: str
    starts: list[int]

    def extension(self, buffer: int, byte_offset: int) -> dict:
        """The bufferView's extension object, the stream being at ``byte_offset`` in ``buffer``."""
        return _extension(buffer, byte_offset, self.stream, self.stride, self.count, self.filter)


def _extension(buffer: int, byte_offset: int, stream: bytes, stride: int, count: int, filter_: str) -> dict:
    """An ATTRIBUTES view's extension object: ``stream`` at ``byte_offset`` in ``buffer``."""
    ext = {"buffer": buffer, "byteOffset": byte_offset, "byteLength": len(stream),
           "byteStride": stride, "count": count, "mode": "ATTRIBUTES"}
    if filter_ != "NONE":
        ext["filter"] = filter_
    return ext


def pack(views: list[CompressedView]) -> list[tuple[Packed, list[int]]]:
    """``views`` grouped by (filter, element size), each group as one :class:`Packed` with
    the positions in ``views`` of its members. The stream is decoded again by tweenkit's
    decoder and must give the bytes the filters produced: what is written is what was
    measured (an OutputError otherwise, never a silently different file)."""
    from tweenkit.errors import OutputError
    from tweenkit.io.compression.meshopt import decode

    out = []
    for (filter_, stride), members in _kinds(views).items():
        data = np.concatenate([views[i].filtered.data for i in members])
        output = np.concatenate([views[i].filtered.output.reshape(-1) for i in members])
        counts = [views[i].count for i in members]
        stream = encode_attributes(data)
        if not np.array_equal(decode(stream, len(data), stride, "ATTRIBUTES", filter_), output):
            raise OutputError(f"meshopt: a {filter_} stream of {len(data)} elements does not decode to what "
                              "was encoded (a tweenkit bug; nothing was written)")
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int).tolist()
        out.append((Packed(stream, output.tobytes(), len(data), stride, filter_, starts), members))
    return out


def packed_size(views: list[CompressedView]) -> int:
    """Bytes of the streams :func:`pack` would write for ``views`` (without the round trip)."""
    return sum(len(encode_attributes(np.concatenate([views[i].filtered.data for i in members])))
               for members in _kinds(views).values())


def _kinds(views: list[CompressedView]) -> dict[tuple, list[int]]:
    """(filter, element size) -> the positions in ``views`` of the views of that kind, in order:
    the groups :func:`pack` writes one stream each."""
    groups: dict[tuple, list[int]] = {}
    for i, v in enumerate(views):
        groups.setdefault((v.filtered.filter, v.stride), []).append(i)
    return groups


def _align(n: int) -> int:
    return (n + 3) & ~3


class Layout:
    """Compressed views of one glTF file (:class:`CompressedView` or :class:`Packed`): each
    stream appended to ``data`` (the bytes of buffer ``buffer`` from byte ``base`` on, a
    multiple of 4) at a 4-byte boundary, each parent bufferView placed in the fallback buffer
    (index ``fallback``, free from ``fallback_start`` on) at a 4-byte boundary, so every
    accessor is aligned.

    ``fallback_data``: when given (a bytearray), the fallback buffer holds real data: each
    view's decoded bytes are appended to it, so loaders without the extension (and the
    Khronos validator, which does not know it) read the same values, and the extension
    may stay optional. Without it the fallback buffer is a placeholder."""

    def __init__(self, data: bytearray, buffer: int = 0, fallback: int = 1, fallback_data: bytearray | None = None,
                 base: int = 0, fallback_start: int = 0):
        if buffer == fallback:
            raise UsageError("the fallback buffer cannot hold the compressed data (the spec forbids it)")
        self.data, self.buffer, self.fallback, self.base = data, buffer, fallback, base
        self.fallback_data = fallback_data
        self.fallback_length = fallback_start if fallback_data is None else len(fallback_data)

    def add(self, view) -> dict:
        """The bufferView JSON of ``view``; its stream is appended to ``data`` (and its decoded
        bytes to ``fallback_data``). ``fallback_length`` is then the fallback buffer's end."""
        offset = self.base + _append(self.data, view.stream)
        size = view.count * view.stride
        if self.fallback_data is None:
            parent_offset = _align(self.fallback_length)
            self.fallback_length = parent_offset + size
        else:
            parent_offset = _append(self.fallback_data, bytes(view.output))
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
