"""KHR_draco_mesh_compression: the vertices of a compressed mesh primitive.

tweenkit never rewrites a Draco primitive: the writer copies its extension object and
the bytes of its bufferView as they are (:mod:`tweenkit.io.gltf.write`), and no
command but a few measures needs its vertices. Those that do (the shell distance
taken from a mesh, the skinned-vertex error, ``convert`` to USD) decode it here with
DracoPy, the maintained Python wrapper of Google's Draco (the ``draco`` extra). The
accessors of a compressed attribute have no bufferView: their ``componentType``,
``type`` and ``normalized`` say what the decoded data must be, and decoded data that
does not match is refused, never trusted. Their ``count`` is what an encoder meant:
players (three.js) use the decoded vertices, and so does tweenkit when every
compressed attribute decodes the same other number of rows and the indices stay
within them (a Draco Monster decodes 784 rows where its accessors say 780); the
primitive is then measured with the decoded data and the command says so in one note
(:func:`recount_note`).

Without DracoPy the measures fall back to the POSITION accessor's ``min``/``max`` (the
eight corners of the box: no vertex of the primitive lies farther from any point than
the farthest corner, so radii taken from them are upper bounds), and the command says
so in one note (:func:`fallback_note`).
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from tweenkit import extras
from tweenkit.errors import InputError, MissingDependencyError
from tweenkit.io.gltf import accessors as A

EXTENSION = "KHR_draco_mesh_compression"


def extension(prim) -> dict | None:
    """The primitive's KHR_draco_mesh_compression object, or None when it has none."""
    ext = prim.get("extensions") if isinstance(prim, dict) else None
    body = ext.get(EXTENSION) if isinstance(ext, dict) else None
    return body if isinstance(body, dict) else None


def pointer(where: str) -> str:
    """The JSON pointer of the extension object of the primitive at ``where``."""
    return f"{where}/extensions/{EXTENSION}"


@dataclass(frozen=True)
class Decoded:
    """One decoded primitive: the raw components of each compressed attribute (by glTF
    semantic, ``(count, width)`` in the accessor's component type) and the triangle
    indices (``(3 × triangles,)`` int64, or None for a primitive without ``indices``)."""

    attributes: dict
    indices: np.ndarray | None
    #: ``(decoded rows, accessors' count)`` when they differ (the decoded data is used), else None
    recounted: tuple | None = None


def _dracopy():
    """The DracoPy module, imported on first use: only the few measures that need a Draco
    mesh's vertices pay for loading it, and the glTF tool
    works without it."""
    try:
        import DracoPy
    except ImportError:
        raise extras.missing("draco", "decoding a Draco-compressed mesh") from None
    return DracoPy


def available() -> bool:
    """Whether DracoPy can be imported (looked up, not imported)."""
    return extras.available("draco")


def decode(doc, prim: dict, where: str) -> Decoded:
    """Decode the Draco primitive ``prim`` at ``where`` (``/meshes/i/primitives/j``) of
    ``doc`` (a :class:`~tweenkit.io.gltf.document.GltfDocument`).

    Raises :class:`~tweenkit.errors.MissingDependencyError` without DracoPy, and
    :class:`~tweenkit.errors.InputError` at the extension's pointer for a bufferView
    that does not exist or runs past its buffer, bytes Draco cannot decode, and
    decoded data whose vertex count, width or index count is not what the accessors
    say. Memory is bounded by the JSON before anything is decoded: the accessors'
    decoded size must be within :data:`tweenkit.io.gltf.accessors.MAX_DECODED_BYTES`.
    """
    j = doc.json
    ew = pointer(where)
    body = extension(prim)
    if body is None:
        j.fail(ew, "expected an object")
    attrs = prim.get("attributes")
    ids = body.get("attributes")
    if not isinstance(attrs, dict) or not isinstance(ids, dict):
        j.fail(ew + "/attributes", "expected an object mapping attribute names to Draco ids")
    specs = {name: _spec(doc, attrs.get(name), uid, f"{ew}/attributes/{name}") for name, uid in ids.items()}
    counts = {s[1] for s in specs.values()}
    if len(counts) > 1:
        j.fail(ew + "/attributes", f"the compressed attributes' accessors disagree on the vertex count "
                                   f"({', '.join(f'{n}: {s[1]}' for n, s in specs.items())})")
    data = _view_bytes(doc, body, ew)
    faces = header_faces(data)
    limit = max([s[1] for s in specs.values()] + [_count(doc, prim, where)])
    if faces is not None and faces > limit:
        j.fail(ew, f"the Draco data says {faces} triangles, more than the {limit} the accessors allow")
    module = _dracopy()
    try:
        mesh = module.decode(data)
    except Exception as exc:  # DracoPy raises FileTypeException, TypeError, ... on corrupt bytes
        raise InputError(doc.path, ew, f"Draco cannot decode bufferView {body['bufferView']}: "
                                       f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
    out = {}
    for name, (uid, count, width, dtype) in specs.items():
        got = mesh.get_attribute_by_unique_id(uid)
        aw = f"{ew}/attributes/{name}"
        if got is None:
            j.fail(aw, f"the Draco data has no attribute with id {uid}")
        values = np.asarray(got.get("data"))
        if values.ndim == 1:
            values = values.reshape(-1, 1)
        if values.shape[1:] != (width,) or values.shape[0] * width * 8 > A.MAX_DECODED_BYTES:
            j.fail(aw, f"Draco decoded {values.shape[0]}×{values.shape[1] if values.ndim > 1 else 1} values, "
                       f"accessor {attrs[name]} says {count}×{width}")
        out[name] = values.astype(dtype, copy=False)
    rows = {v.shape[0] for v in out.values()}
    if len(rows) > 1:   # the attributes of one mesh have one vertex count
        j.fail(ew + "/attributes", "Draco decoded attributes of different lengths ("
                                   + ", ".join(f"{n}: {v.shape[0]}" for n, v in out.items()) + ")")
    decoded = rows.pop() if rows else next(iter(counts), 0)
    said = next(iter(counts), decoded)
    return Decoded(out, _indices(doc, prim, mesh, {decoded} if out else counts, where, ew),
                   (decoded, said) if decoded != said else None)


def _count(doc, prim: dict, where: str) -> int:
    """The indices accessor's count (0 without one)."""
    if prim.get("indices") is None:
        return 0
    acc = doc.json.item("accessors", prim["indices"], where + "/indices")
    count = acc.get("count")
    return count if isinstance(count, int) and not isinstance(count, bool) else 0


#: Nesting depth of Draco metadata :func:`header_faces` walks through.
MAX_METADATA_DEPTH = 32


def header_faces(data: bytes) -> int | None:
    """The triangle count a Draco mesh bitstream (version 2.x) states before its data, or
    None when it does not say (a point cloud, an unknown version, bytes too short).

    Read before decoding to bound the memory Draco will take: it allocates three
    corners per triangle and at most as many points. Layout (Draco's
    ``PointCloudDecoder::Decode``): ``DRACO``, version major and minor, encoder type
    (1: mesh), method (0: sequential, 1: edgebreaker), flags (u16; 0x8000: metadata
    follows); then for edgebreaker a traversal-type byte (and before 2.2 a u32), then
    the vertex and face counts (varints); for sequential the face count first.
    """
    if data[:5] != b"DRACO" or len(data) < 11 or data[5] != 2 or data[7] != 1 or data[8] not in (0, 1):
        return None
    minor, method, at = data[6], data[8], 11
    try:
        if int.from_bytes(data[9:11], "little") & 0x8000:
            n, at = _varint(data, at)
            for _ in range(n):
                _, at = _varint(data, at)  # the attribute's id
                at = _skip_metadata(data, at, 0)
            at = _skip_metadata(data, at, 0)
        if method == 1:
            at += 1 + (4 if minor < 2 else 0)
            _, at = _varint(data, at)
        faces, _ = _varint(data, at)
    except IndexError:
        return None
    return faces


def _varint(data: bytes, at: int) -> tuple[int, int]:
    """An unsigned LEB128 integer at ``at`` (Draco's ``DecodeVarint``) and the offset after it."""
    value = shift = 0
    while True:
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << shift
        if byte < 0x80 or shift > 63:
            return value, at
        shift += 7


def _skip_metadata(data: bytes, at: int, depth: int) -> int:
    """The offset after one Draco metadata block: entries of (u8 length, key, u8 length,
    value), then named sub-blocks."""
    if depth > MAX_METADATA_DEPTH:
        raise IndexError("metadata nested too deeply")
    n, at = _varint(data, at)
    for _ in range(min(n, len(data))):
        at += 1 + data[at]
        at += 1 + data[at]
    n, at = _varint(data, at)
    for _ in range(min(n, len(data))):
        at += 1 + data[at]
        at = _skip_metadata(data, at, depth + 1)
    if at > len(data):
        raise IndexError("metadata past the end")
    return at


def _spec(doc, index, uid, where: str) -> tuple[int, int, int, np.dtype]:
    """(Draco id, count, width, component dtype) of a compressed attribute's accessor."""
    j = doc.json
    if isinstance(uid, bool) or not isinstance(uid, int) or uid < 0:
        j.fail(where, f"expected a Draco attribute id, got {uid!r}"[:200])
    acc = j.item("accessors", index, where.replace(f"/extensions/{EXTENSION}", ""))
    aw = f"/accessors/{index}"
    ctype, kind = acc.get("componentType"), acc.get("type")
    if isinstance(ctype, bool) or ctype not in A.COMPONENT_DTYPE:
        j.fail(aw + "/componentType", f"unknown componentType {ctype!r}"[:200])
    if kind not in A.TYPE_WIDTH:
        j.fail(aw + "/type", f"unknown accessor type {kind!r}"[:200])
    count, width = j.int(acc, "count", aw, None, minimum=1), A.TYPE_WIDTH[kind]
    if count is None:
        j.fail(aw + "/count", "accessor has no count")
    if count * width * 8 > A.MAX_DECODED_BYTES:
        j.fail(aw + "/count", f"count {count} is too large to decode")
    return uid, count, width, A.COMPONENT_DTYPE[ctype]


def _view_bytes(doc, body: dict, ew: str) -> bytes:
    """The bytes of the extension's bufferView, which must lie inside its buffer."""
    j = doc.json
    vi = body.get("bufferView")
    view = j.item("bufferViews", vi, ew + "/bufferView")
    vw = f"/bufferViews/{vi}"
    start = j.int(view, "byteOffset", vw, 0)
    length = j.int(view, "byteLength", vw, None, minimum=1)
    if length is None:
        j.fail(vw + "/byteLength", "bufferView has no byteLength")
    data = doc.buffer(view.get("buffer"), where=vw + "/buffer")
    if start + length > len(data):
        j.fail(ew + "/bufferView", f"bufferView {vi} runs past the end of buffer {view.get('buffer')} "
                                   f"({start + length} > {len(data)} bytes)")
    return bytes(data[start:start + length])  # DracoPy takes bytes only; bounded by the file


def _indices(doc, prim: dict, mesh, counts: set, where: str, ew: str) -> np.ndarray | None:
    """The decoded triangle indices, checked against the indices accessor and the vertices."""
    if prim.get("indices") is None:
        return None
    faces = getattr(mesh, "faces", None)
    if faces is None:
        doc.json.fail(ew, "the Draco data is a point cloud, not a triangle mesh")
    idx = np.asarray(faces, dtype=np.int64).reshape(-1)
    acc = doc.json.item("accessors", prim["indices"], where + "/indices")
    if prim.get("mode", 4) == 4 and acc.get("count") != len(idx):
        doc.json.fail(ew, f"Draco decoded {len(idx)} indices, accessor {prim['indices']} says {acc.get('count')!r}")
    if counts and len(idx) and int(idx.max()) >= next(iter(counts)):
        doc.json.fail(ew, f"Draco decoded index {int(idx.max())}, past the {next(iter(counts))} vertices")
    return idx


@contextmanager
def required(doc, where: str, purpose: str):
    """Turn a missing DracoPy inside the block into an :class:`~tweenkit.errors.InputError` at
    the extension of the primitive at ``where``: for a job (``purpose``: "converting it")
    that cannot fall back to min/max."""
    try:
        yield
    except MissingDependencyError:
        raise InputError(doc.path, pointer(where), f"a Draco-compressed mesh; {purpose} needs DracoPy: "
                                                   f"{extras.install_hint('draco')}") from None


def corners(doc, prim: dict, where: str) -> np.ndarray:
    """The eight corners ``(8, 3)`` of the box the POSITION accessor's ``min``/``max`` give
    (no rows when either is missing or not three finite numbers)."""
    index = (prim.get("attributes") or {}).get("POSITION")
    acc = doc.json.item("accessors", index, where + "/attributes/POSITION")
    lo, hi = acc.get("min"), acc.get("max")
    try:
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    except (TypeError, ValueError):
        return np.zeros((0, 3))
    if lo.shape != (3,) or hi.shape != (3,) or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return np.zeros((0, 3))
    pick = np.array([[(k >> a) & 1 for a in range(3)] for k in range(8)], dtype=bool)
    return np.where(pick, hi, lo)


def recount_note(where: list[tuple[str, int, int]]) -> str:
    """The one note for Draco primitives measured with a decoded vertex count other than
    their accessors' (``where``: ``(place, decoded, said)`` per primitive, ``place`` naming
    the file and the primitive's pointer); the first is named."""
    place, decoded, said = where[0]
    more = f" (and {len(where) - 1} more)" if len(where) > 1 else ""
    return (f"{len(where)} Draco primitive(s) decode a vertex count other than their accessors say: "
            f"{place} decodes {decoded} vertices, its accessors say {said}{more}; measured with the "
            "decoded vertices, as players draw them")


def fallback_note(meshes: int, files: int = 1) -> str:
    """The one note of a command that measured ``meshes`` Draco meshes (in ``files`` files)
    from their POSITION min/max because DracoPy is missing."""
    one = meshes == 1
    where = f" in {files} files" if files > 1 else ""
    return (f"{meshes} Draco mesh{'' if one else 'es'}{where} measured from {'its' if one else 'their'} POSITION "
            f"min/max, not {'its' if one else 'their'} vertices ({extras.install_hint('draco')} decodes "
            f"{'it' if one else 'them'})")


__all__ = ["EXTENSION", "Decoded", "available", "corners", "decode", "extension", "fallback_note", "pointer",
           "required"]
