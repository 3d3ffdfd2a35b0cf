"""Encoders of EXT_meshopt_compression's filters (Appendix B): values to the bytes the
attribute codec (:mod:`tweenkit.io.compression.meshopt_encode`) compresses.

Each encoder returns a :class:`Filtered`: the filtered bytes (``count`` elements of
``stride`` bytes) *and* the values a loader reads back from them, decoded by the very
decoder tweenkit reads files with (:data:`tweenkit.io.compression.meshopt.FILTER_FUNCTIONS`),
so a caller measures the error of exactly what it stores.

The arithmetic mirrors meshoptimizer's ``vertexfilter.cpp`` (float32, quantization
rounding half away from zero, the same tie-breaks), so for the same input and bit depth
the bytes equal meshoptimizer's encoder's; the tests compare them with its npm build.

* QUATERNION: unit quaternions, xyzw (glTF order), ``bits`` 4..16 per stored component.
  The three smallest components are stored, scaled by sqrt(2) (they lie in
  [-1/sqrt(2), 1/sqrt(2)]) as ``bits``-bit signed integers in 16-bit slots; the fourth
  slot holds the ``bits``-bit 1.0 with the index of the largest component in its two low
  bits. The sign is dropped (q and -q are one rotation). Loaders read the result as
  normalized SHORT xyzw.
* EXPONENTIAL: floats as ``2^e * m``, ``m`` a ``bits``-bit signed mantissa (1..24 bits)
  and ``e`` one signed byte, the exponent chosen per component (``separate``), per element
  (``shared_vector``), per component over the whole track (``shared_component``) or per
  component but never below 2^0 (``clamped``: absolute precision instead of relative).
* OCTAHEDRAL: unit 3-vectors (plus a fourth component, e.g. a tangent's sign) in 4 or 8
  bytes, ``bits`` 2..8 or 2..16 per stored coordinate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io.compression import meshopt as M

F32 = np.float32
#: Exponent modes of the EXPONENTIAL filter (the names of meshoptimizer's ``meshopt_EncodeExp*``).
EXP_MODES = ("separate", "shared_vector", "shared_component", "clamped")
#: The smallest exponent meshoptimizer's encoder gives a value (zero and denormals get it).
_MIN_EXP = -100


@dataclass(frozen=True)
class Filtered:
    """One filtered track: ``data`` the ``(count, stride)`` uint8 bytes to compress,
    ``output`` the bufferView's bytes a loader gets from them (the filter decoded; what a
    fallback buffer with data holds), ``decoded`` what the accessor reads from those
    (float32, ``(count, components)``: normalized integers already divided out),
    ``filter`` the extension's filter name."""

    data: np.ndarray
    output: np.ndarray
    decoded: np.ndarray
    filter: str

    @property
    def count(self) -> int:
        return self.data.shape[0]

    @property
    def stride(self) -> int:
        return self.data.shape[1]


def _values(values, width: int, what: str) -> np.ndarray:
    """``values`` as a finite float32 ``(count, width)`` array, else UsageError."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != width or not len(v):
        raise UsageError(f"{what}: expected a non-empty (count, {width}) array, got shape {v.shape}")
    if not np.isfinite(v).all():
        raise UsageError(f"{what}: values must be finite (row {int(np.flatnonzero(~np.isfinite(v).all(1))[0])})")
    return v.astype(F32)


def _filtered(data: np.ndarray, filter: str, read) -> Filtered:
    """``data`` through tweenkit's decoder of ``filter``; ``read`` turns the bytes into values."""
    output = M.FILTER_FUNCTIONS[filter](data) if filter != "NONE" else data
    return Filtered(data, output, read(output), filter)


def _bits(bits: int, low: int, high: int, what: str) -> int:
    if type(bits) is not int or not low <= bits <= high:
        raise UsageError(f"{what}: bits must be an integer from {low} to {high}, got {bits!r}")
    return bits


def quantize_snorm(v: np.ndarray, bits: int) -> np.ndarray:
    """meshopt_quantizeSnorm: ``v`` in [-1, 1] to a ``bits``-bit signed integer (int32),
    rounding half away from zero, in float32 as the reference does."""
    scale = F32((1 << (bits - 1)) - 1)
    half = np.where(v >= 0, F32(0.5), F32(-0.5))
    return np.trunc(np.clip(v, F32(-1), F32(1)) * scale + half).astype(np.int32)


def _snorm(ints: np.ndarray, top: int) -> np.ndarray:
    """glTF's normalized signed integers: ``max(c / top, -1)`` (float32)."""
    return np.maximum(ints.astype(F32) / F32(top), F32(-1))


def quaternion(quats, bits: int) -> Filtered:
    """QUATERNION filter of ``(count, 4)`` xyzw quaternions (normalized here when they are
    not unit: the filter rebuilds the largest component from unit length); ``decoded`` is
    xyzw in [-1, 1], possibly the negated quaternion (the same rotation)."""
    bits = _bits(bits, 4, 16, "QUATERNION filter")
    q = _values(quats, 4, "QUATERNION filter")
    norm = np.sqrt(np.einsum("ij,ij->i", q, q, dtype=np.float64))
    if (norm == 0).any():
        raise UsageError(f"QUATERNION filter: quaternion {int(np.flatnonzero(norm == 0)[0])} has length 0")
    # Rows already unit to float32 precision are kept as given (so the bytes are meshoptimizer's).
    off = np.abs(norm - 1) > 2.0 ** -20
    if off.any():
        q[off] = (q[off] / norm[off, None]).astype(F32)
    largest = np.argmax(np.abs(q), axis=1)  # first of equals, as the reference's strict >
    rows = np.arange(len(q))
    sign = np.where(q[rows, largest] < 0, F32(-1), F32(1))
    out = np.empty((len(q), 4), "<i2")
    for j in range(3):  # the others in cyclic order after the largest, so the order is recoverable
        out[:, j] = quantize_snorm(q[rows, (largest + 1 + j) & 3] * F32(np.sqrt(2)) * sign, bits)
    out[:, 3] = (int(quantize_snorm(F32(1), bits)) & ~3) | largest
    data = out.view(np.uint8)
    return _filtered(data, "QUATERNION", lambda b: _snorm(b.view("<i2"), 32767))


def _log2(v: np.ndarray) -> np.ndarray:
    """meshoptimizer's optlog2: the exponent ``e`` with ``|v| < 2^e`` read from the float32
    bits. Zeros and denormals come out at -126 and are clamped by the caller, so a zero
    never raises an exponent it shares with its neighbours."""
    return ((v.view(np.uint32) >> 23) & 0xFF).astype(np.int32) - 126


def exponential(values, bits: int, mode: str = "shared_vector", segments=None) -> Filtered:
    """EXPONENTIAL filter of ``(count, n)`` floats (``n`` 1..64) with ``bits`` of mantissa
    (1..24) and the exponent chosen by ``mode`` (one of :data:`EXP_MODES`). ``segments``
    (first rows, ascending from 0): the values are several tracks back to back, and
    ``shared_component`` shares each exponent within a track, as filtering each track on
    its own would (the other modes never look past a row or a column's previous values;
    ``separate`` is not allowed with segments)."""
    bits = _bits(bits, 1, 24, "EXPONENTIAL filter")
    if mode not in EXP_MODES:
        raise UsageError(f"EXPONENTIAL filter: mode must be one of {', '.join(EXP_MODES)}, got {mode!r}")
    v = np.asarray(values)
    v = _values(v, v.shape[1] if v.ndim == 2 and 1 <= v.shape[1] <= 64 else -1, "EXPONENTIAL filter")
    e = np.maximum(_log2(v), _MIN_EXP)
    if segments is not None and mode == "shared_component":
        starts = np.asarray(segments, np.int64)
        per = np.maximum.reduceat(e, starts, axis=0)
        e = np.repeat(per, np.diff(np.append(starts, len(v))), axis=0)
        mode = "given"
    elif segments is not None and mode == "separate":
        raise UsageError("EXPONENTIAL filter: the separate mode takes one track at a time")
    if mode == "separate":
        # A zero's exponent is free: like meshoptimizer 1.x, repeat the one of the component's
        # last non-zero value (0 before any), so runs of bytes repeat and compress.
        last = np.maximum.accumulate(np.where(v != 0, np.arange(len(v))[:, None], -1), axis=0)
        e = np.where(last >= 0, np.take_along_axis(e, np.maximum(last, 0), axis=0), 0)
    elif mode == "shared_vector":
        e = np.broadcast_to(e.max(axis=1, keepdims=True), e.shape)
    elif mode == "shared_component":
        e = np.broadcast_to(e.max(axis=0, keepdims=True), e.shape)
    elif mode == "clamped":
        e = np.maximum(e, 0)
    # The mantissa is a bits-bit signed integer: |v| < 2^e, so |m| <= 2^(bits-1) fits 24 bits.
    # An exponent that does not fit its signed byte (|v| >= 2^127 with few bits) is clamped.
    exp = np.minimum(e - (bits - 1), 127)
    scaled = np.ldexp(v.astype(np.float64), -exp)  # exact: a power-of-two scale of a float32
    m = np.trunc(scaled + np.copysign(0.5, scaled)).astype(np.int64)
    m = np.clip(m, -(1 << 23), (1 << 23) - 1)
    words = ((m & 0xFFFFFF) | ((exp.astype(np.int64) & 0xFF) << 24)).astype("<u4")
    data = words.view(np.uint8)
    return _filtered(data, "EXPONENTIAL", lambda b: b.view("<f4").copy())


def octahedral(vectors, bits: int, stride: int = 8) -> Filtered:
    """OCTAHEDRAL filter of ``(count, 4)`` values: a unit 3-vector and a fourth component in
    [-1, 1], into ``stride`` 4 (8-bit slots, ``bits`` 2..8) or 8 bytes (16-bit slots, 2..16)."""
    if stride not in (4, 8):
        raise UsageError(f"OCTAHEDRAL filter: stride must be 4 or 8, got {stride!r}")
    slot = stride * 2
    bits = _bits(bits, 2, slot, "OCTAHEDRAL filter")
    n = _values(vectors, 4, "OCTAHEDRAL filter")
    x, y, z, w = n.T
    length = np.abs(x) + np.abs(y) + np.abs(z)
    with np.errstate(divide="ignore"):
        s = np.where(length == 0, F32(0), F32(1) / length)
    x, y = x * s, y * s
    # The lower hemisphere folds over the diagonals of the octahedron's square.
    u = np.where(z >= 0, x, (F32(1) - np.abs(y)) * np.where(x >= 0, F32(1), F32(-1)))
    v = np.where(z >= 0, y, (F32(1) - np.abs(x)) * np.where(y >= 0, F32(1), F32(-1)))
    t = np.dtype("<i1" if stride == 4 else "<i2")
    out = np.stack([quantize_snorm(u, bits), quantize_snorm(v, bits),
                    np.full(len(n), int(quantize_snorm(F32(1), bits)), np.int32), quantize_snorm(w, slot)],
                   axis=1).astype(t)
    data = out.view(np.uint8)
    top = 127 if stride == 4 else 32767
    return _filtered(data, "OCTAHEDRAL", lambda b: _snorm(b.view(t), top))


def snorm16(values) -> Filtered:
    """No filter: ``(count, n)`` values in [-1, 1] as normalized SHORT (``round(v * 32767)``,
    what glTF's normalized integers mean), ``decoded`` as a loader reads them."""
    v = np.asarray(values)
    v = _values(v, v.shape[1] if v.ndim == 2 else -1, "snorm16 track")
    ints = quantize_snorm(v, 16).astype("<i2")   # float32 from _values; quantize_snorm clips to [-1, 1]
    if ints.shape[1] * 2 % 4:
        raise UsageError(f"snorm16 track: an element of {ints.shape[1] * 2} bytes is not a multiple of 4")
    return _filtered(np.ascontiguousarray(ints).view(np.uint8).reshape(len(ints), -1), "NONE",
                     lambda b: _snorm(b.view("<i2"), 32767))


def unfiltered(values, dtype="<f4") -> Filtered:
    """No filter: ``(count, n)`` values stored as ``dtype`` (the element must be a multiple
    of 4 bytes, as ATTRIBUTES mode needs); ``decoded`` is the stored values themselves."""
    v = np.asarray(values)
    v = _values(v, v.shape[1] if v.ndim == 2 else -1, "unfiltered track").astype(dtype)
    if v.shape[1] * v.itemsize % 4 or v.shape[1] * v.itemsize > 256:
        raise UsageError(f"unfiltered track: an element of {v.shape[1] * v.itemsize} bytes is not a multiple "
                         "of 4 up to 256")
    return _filtered(np.ascontiguousarray(v).view(np.uint8).reshape(len(v), -1), "NONE",
                     lambda b: b.view(v.dtype).astype(F32))
