"""A glTF 2.0 document as read: the raw JSON (the source of truth for reading and writing),
typed access to it with JSON pointers in every error (:class:`JsonView`), the GLB container,
and lazily resolved buffers and accessors (:class:`GltfDocument`). Opened from a path
(:func:`load_document`) or from a ``pygltflib.GLTF2`` (:func:`load_gltf2`);
:mod:`tweenkit.io.gltf.read` builds the scene from it.
"""
from __future__ import annotations

import base64
import json
import os
import struct
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tweenkit.errors import InputError, MissingDependencyError
from tweenkit.io.gltf import accessors as A
from tweenkit.io.compression import draco
from tweenkit.io.compression import meshopt_views
from tweenkit.io.files import resources
from tweenkit.io.gltf.model import document_json
from tweenkit.io.files.resources import MAP_MIN_BYTES, is_data_uri

GLB_MAGIC = 0x46546C67
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942


#: Top-level glTF arrays -> the name of one element, for messages.
SINGULAR = {"accessors": "accessor", "animations": "animation", "buffers": "buffer", "bufferViews": "bufferView",
            "cameras": "camera", "images": "image", "materials": "material", "meshes": "mesh", "nodes": "node",
            "samplers": "sampler", "scenes": "scene", "skins": "skin", "textures": "texture"}


class JsonView:
    """Typed access to the raw glTF JSON: every wrong type is an InputError with its pointer."""

    def __init__(self, path: Path, raw: dict):
        self.path = path
        self.raw = raw

    def fail(self, where: str, message: str):
        raise InputError(self.path, where, message)

    def list(self, obj: dict, key: str, where: str) -> list:
        v = obj.get(key, [])
        if not isinstance(v, list):
            self.fail(f"{where}/{key}", f"expected an array, got {type(v).__name__}")
        return v

    def item(self, name: str, index, where: str) -> dict:
        """``raw[name][index]`` as a dict, or "does not exist" at ``where``."""
        arr = self.list(self.raw, name, "")
        if isinstance(index, bool) or not isinstance(index, int):
            self.fail(where, f"expected an index into /{name}, got {index!r}"[:200])
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(arr):
            self.fail(where, f"{SINGULAR.get(name, name)} {index!r} does not exist ({len(arr)} {name})")
        obj = arr[index]
        if not isinstance(obj, dict):
            self.fail(f"/{name}/{index}", f"expected an object, got {type(obj).__name__}")
        return obj

    def int(self, obj: dict, key: str, where: str, default=None, *, minimum: int = 0):
        v = obj.get(key, default)
        if v is None and default is None and key not in obj:
            return None
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            self.fail(f"{where}/{key}", f"expected an integer ≥ {minimum}, got {v!r}")
        return v

    def str(self, obj: dict, key: str, where: str, default=None):
        v = obj.get(key, default)
        if v is not None and not isinstance(v, str):
            self.fail(f"{where}/{key}", f"expected a string, got {v!r}")
        return v


@dataclass
class GltfDocument:
    """A loaded glTF: the raw JSON (source of truth for reading and writing) and
    lazily resolved buffers."""

    path: Path
    raw: dict
    glb_blob: bytes | memoryview | None
    is_glb: bool
    #: (animation index, channel index) -> the Track as read, so a writer can
    #: tell untouched channels (written back with their own accessors) from new ones.
    original_tracks: dict = field(default_factory=dict)
    _buffers: dict = field(default_factory=dict)
    _raw_buffers: dict = field(default_factory=dict)
    #: Parent buffer -> its meshopt-compressed bufferViews (found on first buffer access).
    _compressed: dict | None = field(default=None, repr=False, compare=False)
    _geometry: dict = field(default_factory=dict)
    _accessors: dict = field(default_factory=dict)
    #: Input accessor -> its times (float64, 1-D) as read(); accessor() serves them lazily.
    _times: dict = field(default_factory=dict, repr=False, compare=False)
    #: Output accessor of a LINEAR or STEP rotation channel -> max |‖q‖ − 1| over its stored
    #: rows (NaN or inf when one is not finite), as read() measured them.
    unit_error: dict = field(default_factory=dict, repr=False, compare=False)
    _json: JsonView | None = field(default=None, repr=False, compare=False)
    _layout: A.Layout | None = field(default=None, repr=False, compare=False)
    #: The folder every buffer and image URI must resolve into; None: the file's own folder.
    uri_root: str | None = None
    #: No folder (a GLTF2 given without base_dir): URIs naming files are refused, data URIs read.
    detached: bool = False
    #: Meshes measured from the POSITION min/max of Draco primitives DracoPy was not there to
    #: decode (:meth:`mesh_positions`); a command says so in one note.
    draco_estimated: set = field(default_factory=set, repr=False, compare=False)

    @property
    def json(self) -> JsonView:
        if self._json is None or self._json.raw is not self.raw:
            self._json = JsonView(self.path, self.raw)
        return self._json

    @property
    def checked_times(self) -> dict:
        """Input accessor -> its times (float64, 1-D), for the inputs read() decoded and found
        finite and strictly increasing (empty before read())."""
        return self._times

    @property
    def layout(self) -> A.Layout:
        """The accessor table of this file, validated in one vectorized pass (built on first use)."""
        if self._layout is None:
            self._layout = A.Layout(self.raw)
        return self._layout

    def accessor(self, index, *, where: str = "", float32: bool = False) -> np.ndarray:
        """Decoded accessor (float64 ``(count, width)``, or float32 for FLOAT data when
        ``float32``), cached and read-only: shared time accessors decode once."""
        key = (index, float32) if isinstance(index, int) and not isinstance(index, bool) else None
        out = None
        if key is not None:
            if key in self._accessors:
                return self._accessors[key]
            if not float32 and index in self._times:
                t = self._times[index]
                out = t.reshape(len(t), 1)
            else:
                out = self._simple(index, float32)
        if out is None:
            out = A.decode(self.raw, index, self.buffer, file=str(self.path), where=where, float32=float32)
        if key is not None:
            if out.flags.writeable:
                out.setflags(write=False)
            self._accessors[key] = out
        return out

    def few_accessors(self) -> bool:
        """Whether this file has so few accessors that checking one at a time beats the table."""
        accs = self.raw.get("accessors")
        return self._layout is None and (not isinstance(accs, list) or len(accs) <= A.FEW_ACCESSORS)

    def _simple(self, index: int, float32: bool) -> np.ndarray | None:
        """Accessor ``index`` by the layout rules when it is a plain packed one, else None.
        Loading its buffer may raise: the same error decode() would raise first."""
        if self.few_accessors():
            one = A.plain(self.raw, index)
        else:
            lay = self.layout
            one = lay.one(index) if 0 <= index < lay.n else None
        if one is None:
            return None
        b, start, need, count, width, ctype, normalized = one
        data = self._buffers[b] if b in self._buffers else self.buffer(b)
        if need > len(data):
            return None
        return A.finish(A.view(data, start, count, width, ctype), ctype, normalized, float32)

    def buffer(self, index, *, file: str = "", where: str = "") -> bytes:
        """Bytes of buffer ``index`` (GLB chunk, data URI or external file) as bufferViews
        read them: with meshopt-compressed bufferViews decoded into place
        (:mod:`tweenkit.io.compression.meshopt_views`), so every reader sees decoded data."""
        if type(index) is int and index in self._buffers:
            return self._buffers[index]
        if self._compressed is None:
            self._compressed = meshopt_views.by_buffer(self.raw)
        views = self._compressed.get(index) if type(index) is int else None
        if not views:
            data = self.raw_buffer(index, where=where)
        else:
            data = meshopt_views.decoded_buffer(self, index, self.raw_buffer(index, where=where, placeholder=True),
                                                views)
        self._buffers[index] = data
        return data

    def raw_buffer(self, index, *, where: str = "", placeholder: bool = False):
        """The stored bytes of buffer ``index``, compressed bufferViews as they are; with
        ``placeholder``, None for a buffer without data (no uri, not the GLB chunk)."""
        j = self.json
        if isinstance(index, bool) or not isinstance(index, int):
            j.fail(where or "/buffers", f"expected a buffer index, got {index!r}"[:200])
        if index in self._raw_buffers:
            return self._raw_buffers[index]
        bw = f"/buffers/{index}"
        buf = j.item("buffers", index, where or bw)
        uri = j.str(buf, "uri", bw)
        length = j.int(buf, "byteLength", bw, 0)
        if uri is None:
            if not (self.is_glb and index == 0 and self.glb_blob is not None):
                if placeholder:
                    return None
                j.fail(bw, "buffer has no uri and there is no GLB binary chunk")
            data = self.glb_blob
        else:
            data = self.resource(uri, where=bw + "/uri", length=length)
        if len(data) < length:
            j.fail(bw + "/byteLength", f"buffer holds {len(data)} bytes, byteLength says {length}")
        self._raw_buffers[index] = data
        return data

    def resource(self, uri: str, *, where: str, length: int | None = None) -> bytes:
        """Bytes behind a buffer or image URI: a data URI, or a regular file inside the root
        (:mod:`tweenkit.io.files.resources`); ``length`` bounds the read to a buffer's byteLength."""
        if is_data_uri(uri):
            head, _, payload = uri.partition(",")
            try:
                if head.endswith(";base64"):
                    return base64.b64decode(payload, validate=False)
                return urllib.parse.unquote_to_bytes(payload)
            except ValueError as exc:
                raise InputError(self.path, where, f"undecodable data URI ({exc})") from None
        self._refuse_detached(uri, where)
        return resources.read(self.path, uri, where, length=length, uri_root=self.uri_root)

    def resource_path(self, uri: str, where: str = "") -> Path:
        """The real path of a file URI of this document; refused when it leads outside the root."""
        self._refuse_detached(uri, where)
        return resources.resolve(self.path, uri, where, self.uri_root)

    def _refuse_detached(self, uri: str, where: str) -> None:
        if self.detached:
            raise InputError(self.path, where, f"{uri[:120]!r} names a file, and a GLTF2 given without a folder "
                                               "reads none; pass base_dir= (the folder its files are in), or "
                                               "embed the data (GLTF2.convert_buffers(BufferFormat.DATAURI))")

    # Geometry, for the error metrics (format-neutral protocol: USD offers the same) and convert.

    def vertex_attribute(self, prim: dict, name: str, where: str) -> np.ndarray | None:
        """Attribute ``name`` of the primitive ``prim`` at ``where`` as :meth:`accessor` gives it
        (float64 ``(count, width)``, normalized integers as fractions), or None when the
        primitive has none. A Draco-compressed attribute is decoded (DracoPy: a
        :class:`~tweenkit.errors.MissingDependencyError` without it)."""
        attrs = prim.get("attributes") if isinstance(prim, dict) else None
        index = attrs.get(name) if isinstance(attrs, dict) else None
        if index is None:
            return None
        body = draco.extension(prim)
        ids = body.get("attributes") if body is not None else None
        if isinstance(ids, dict) and name in ids:
            raw = self.draco_primitive(prim, where).attributes[name]
            acc = self.raw["accessors"][index]  # draco.decode checked it
            out = A.finish(raw, acc["componentType"], acc.get("normalized") is True, False)
            if out is None:
                self.json.fail(f"/accessors/{index}/normalized", "a FLOAT accessor cannot be normalized")
            return out
        return self.accessor(index, where=f"{where}/attributes/{name}")

    def primitive_indices(self, prim: dict, where: str) -> np.ndarray | None:
        """The primitive's vertex indices (int64, flat), decoded from Draco when it is
        compressed; None when it has no ``indices``."""
        if prim.get("indices") is None:
            return None
        if draco.extension(prim) is not None:
            return self.draco_primitive(prim, where).indices
        return np.asarray(self.accessor(prim["indices"], where=where + "/indices")).reshape(-1).astype(np.int64)

    def draco_primitive(self, prim: dict, where: str) -> draco.Decoded:
        """The decoded Draco primitive at ``where`` (:func:`tweenkit.io.compression.draco.decode`), cached."""
        key = ("draco", where)
        if self._geometry.get(key) is None:
            self._geometry[key] = draco.decode(self, prim, where)
        return self._geometry[key]

    @property
    def draco_recounted(self) -> list[tuple[str, int, int]]:
        """``(file: pointer, decoded, said)`` of each Draco primitive decoded so far whose vertex
        count is not its accessors' (measured with the decoded one: :func:`draco.recount_note`)."""
        return [(f"{self.path}: {key[1]}", *d.recounted) for key, d in self._geometry.items()
                if key[0] == "draco" and d is not None and d.recounted]

    def _undecodable(self, prim: dict, where: str, mesh: int) -> bool:
        """Whether ``prim`` is a Draco primitive that cannot be decoded here (no DracoPy):
        its mesh is then measured from POSITION min/max and counted in :attr:`draco_estimated`."""
        if draco.extension(prim) is None:
            return False
        try:
            self.draco_primitive(prim, where)
        except MissingDependencyError:
            self.draco_estimated.add(mesh)
            return True
        return False

    def _primitives(self, mesh: int):
        j = self.json
        m = j.item("meshes", mesh, f"/meshes/{mesh}")
        for pi, prim in enumerate(j.list(m, "primitives", f"/meshes/{mesh}")):
            yield f"/meshes/{mesh}/primitives/{pi}", prim

    def mesh_positions(self, mesh: int) -> np.ndarray:
        """All POSITION vertices of a mesh, ``(V, 3)`` in the mesh node's space; for a Draco
        primitive that cannot be decoded, the corners of its POSITION min/max box."""
        key = ("positions", mesh)
        if key not in self._geometry:
            parts = [draco.corners(self, p, w) if self._undecodable(p, w, mesh) else
                     self.vertex_attribute(p, "POSITION", w) for w, p in self._primitives(mesh)]
            parts = [p for p in parts if p is not None and p.shape[1] == 3]
            self._geometry[key] = np.concatenate(parts) if parts else np.zeros((0, 3))
        return self._geometry[key]

    def undecoded_corners(self, mesh: int) -> np.ndarray:
        """The POSITION min/max corners ``(C, 3)`` of the mesh's Draco primitives that cannot be
        decoded here (none with DracoPy): what bounds their vertices when
        :meth:`skinned_vertices` has to leave them out."""
        parts = [draco.corners(self, p, w) for w, p in self._primitives(mesh) if self._undecodable(p, w, mesh)]
        return np.concatenate(parts) if parts else np.zeros((0, 3))

    def skinned_vertices(self, mesh: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions ``(V, 3)``, joint slots ``(V, K)`` (int) and weights ``(V, K)`` of a
        skinned mesh's primitives (JOINTS_n / WEIGHTS_n sets side by side). Draco primitives
        that cannot be decoded here are left out (:meth:`undecoded_corners`)."""
        key = ("skinned", mesh)
        if key not in self._geometry:
            self._geometry[key] = self._skinned_vertices(mesh)
        return self._geometry[key]

    def _skinned_vertices(self, mesh: int):
        pos, joints, weights = [], [], []
        for where, prim in self._primitives(mesh):
            if self._undecodable(prim, where, mesh):
                continue
            p = self.vertex_attribute(prim, "POSITION", where)
            js, ws, n = [], [], 0
            while True:
                j = self.vertex_attribute(prim, f"JOINTS_{n}", where)
                w = self.vertex_attribute(prim, f"WEIGHTS_{n}", where)
                if j is None or w is None:
                    break
                js.append(j)
                ws.append(w)
                n += 1
            if p is None or not js:
                continue
            for n, (jj, ww) in enumerate(zip(js, ws)):
                if p.shape[1] != 3 or len(jj) != len(p) or len(ww) != len(p) or jj.shape[1] != ww.shape[1]:
                    raise InputError(self.path, f"{where}/attributes/JOINTS_{n}",
                                     f"JOINTS_{n} ({jj.shape[0]}×{jj.shape[1]}), WEIGHTS_{n} ({ww.shape[0]}×"
                                     f"{ww.shape[1]}) and POSITION ({p.shape[0]}×{p.shape[1]}) do not match")
            pos.append(p)
            joints.append(np.concatenate(js, axis=1).astype(np.int64))
            weights.append(np.concatenate(ws, axis=1))
        if not pos:
            return np.zeros((0, 3)), np.zeros((0, 4), np.int64), np.zeros((0, 4))
        k = max(j.shape[1] for j in joints)
        pad = lambda a: np.pad(a, ((0, 0), (0, k - a.shape[1])))  # noqa: E731
        return np.concatenate(pos), np.concatenate([pad(j) for j in joints]), np.concatenate([pad(w) for w in weights])


def _read_container(path: Path) -> tuple[dict, bytes | None, bool]:
    """(JSON, GLB binary chunk or None, is GLB) of a ``.gltf`` or ``.glb`` file, which must be
    a regular file (a FIFO or a device is refused before it is read)."""
    try:
        with resources.open_input(path) as f:
            size = os.fstat(f.fileno()).st_size
            if f.read(4) != b"glTF":
                if size > MAX_JSON_BYTES:
                    raise InputError(path, "", f"{size} bytes of JSON is more than the "
                                               f"{MAX_JSON_BYTES >> 20} MiB tweenkit reads")
                f.seek(0)
                return _parse_json(path, f.read(size)), None, False
            js, blob = _glb_chunks(path, f, size)
    except OSError as exc:
        raise InputError(path, "", f"cannot read file: {exc.strerror or exc}") from None
    return _parse_json(path, js), blob, True


#: The largest glTF JSON (a ``.gltf`` file or a GLB's JSON chunk) tweenkit parses: 1 GiB.
MAX_JSON_BYTES = 1 << 30


def _glb_chunks(path: Path, f, size: int) -> tuple[bytes, bytes | None]:
    """The first JSON and BIN chunks of the GLB open as ``f`` (``size`` bytes).

    Each chunk is read straight into its own bytes object: reading the file whole
    and then slicing the chunks out would copy a 20 MB binary chunk twice."""
    if size < 20:
        raise InputError(path, "", "truncated GLB header")
    _, version, length = struct.unpack("<III", b"glTF" + f.read(8))
    if version != 2:
        raise InputError(path, "", f"GLB version {version} is not supported (expected 2)")
    if length > size:
        raise InputError(path, "", f"GLB header says {length} bytes, file has {size}")
    off, js, blob = 12, None, None
    while off + 8 <= length:
        f.seek(off)
        clen, ctype = struct.unpack("<II", f.read(8))
        if off + 8 + clen > size:
            raise InputError(path, "", f"GLB chunk at byte {off} is truncated")
        if (ctype == CHUNK_JSON and js is not None) or (ctype == CHUNK_BIN and blob is not None):
            # A GLB holds one of each (glTF 2.0, 4.4.3). Readers differ on which one counts.
            kind = "JSON" if ctype == CHUNK_JSON else "BIN"
            raise InputError(path, "", f"GLB has a second {kind} chunk at byte {off} (a GLB holds one; "
                                       "readers differ on which one counts; GLB_DUPLICATE_CHUNK)")
        if ctype in (CHUNK_JSON, CHUNK_BIN):
            chunk = _mapped(f, off + 8, clen) if ctype == CHUNK_BIN and clen >= MAP_MIN_BYTES else None
            if chunk is None:
                chunk = f.read(clen)
            if len(chunk) < clen:  # the file shrank while being read
                raise InputError(path, "", f"GLB chunk at byte {off} is truncated")
            if ctype == CHUNK_JSON:
                js = chunk
            else:
                blob = chunk
        off += 8 + clen
    if js is None:
        raise InputError(path, "", "GLB has no JSON chunk")
    return js, blob


def _mapped(f, start: int, length: int) -> memoryview | None:
    """``length`` bytes of the open file ``f`` from byte ``start`` as a read-only view of a
    memory map, or None where mapping is not available or fails (the caller reads instead).

    Reading a 20 MB chunk copies it out of the page cache into fresh memory, and every
    page of the copy is first touched then; a mapping shares the cached pages. The
    mapping outlives ``f`` and keeps the file's data as it was when mapped even after
    an atomic writer renames a new file over it (the old inode lives on while mapped).
    Only POSIX systems map: on Windows a mapped file cannot be replaced (``--in-place``)."""
    if os.name != "posix":
        return None
    import mmap

    try:
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, ValueError):  # not a regular file, no mmap support, ...
        return None
    if len(mm) < start + length:
        return None
    return memoryview(mm)[start:start + length]


class _Repeated(dict):
    """An object in which a key came twice (:func:`_parse_json`): ``key`` is the first such."""

    key: str = ""


def _object_hook(repeats: list):
    """An ``object_pairs_hook`` making each object a dict, or a :class:`_Repeated` one
    (noted in ``repeats``) when a key comes twice."""

    def hook(pairs: list) -> dict:
        obj = dict(pairs)
        if len(obj) == len(pairs):
            return obj
        seen: set = set()
        out = _Repeated(obj)
        out.key = next(k for k, _ in pairs if k in seen or seen.add(k))
        repeats.append(out)
        return out

    return hook


def _repeated_key(doc) -> tuple[str, str] | None:
    """``(pointer of the object, key)`` of the first object, depth first, whose key came
    twice. Walked on a list (any depth), and only when a key did."""
    stack = [("", doc)]
    while stack:
        where, v = stack.pop()
        if isinstance(v, _Repeated):
            return where, v.key
        items = v.items() if isinstance(v, dict) else enumerate(v)
        stack.extend(reversed([(f"{where}/{_escape(str(k))}", x) for k, x in items if isinstance(x, (dict, list))]))
    return None


def _escape(key: str) -> str:
    """A key as a JSON pointer token (RFC 6901)."""
    return key.replace("~", "~0").replace("/", "~1")


def _parse_json(path: Path, raw: bytes) -> dict:
    """The glTF JSON of ``raw``. A key twice in one object is refused: RFC 8259 leaves its
    meaning open and readers differ (JavaScript keeps the last, others the first), so a
    duplicate ``"animations": []`` would silently decide what tweenkit reads and writes."""
    repeats: list = []
    try:
        doc = json.loads(raw.decode("utf-8-sig"), object_pairs_hook=_object_hook(repeats))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(path, "", f"not a glTF file: invalid JSON ({exc})") from None
    except RecursionError:
        raise InputError(path, "", "not a glTF file: invalid JSON (nested too deeply)") from None
    if repeats:
        where, key = _repeated_key(doc)
        raise InputError(path, f"{where}/{_escape(key)}"[:200],
                         f"the key {key[:60]!r} appears twice in one object (JSON readers differ on which counts)")
    return _check_top(path, doc)


def _check_top(path: Path, doc) -> dict:
    """``doc`` when it is a glTF 2.x document (an object with an asset version), else InputError."""
    if not isinstance(doc, dict):
        raise InputError(path, "", "not a glTF file: the top level is not a JSON object")
    asset = doc.get("asset")
    if not isinstance(asset, dict):
        raise InputError(path, "/asset", f"expected an object with a version, got {asset!r}"[:200])
    version = str(asset.get("version", ""))
    if not version.startswith("2."):
        raise InputError(path, "/asset/version", f"glTF version {version or 'missing'} is not supported (expected 2.x)")
    return doc


def load_document(path, *, uri_root=None) -> GltfDocument:
    """Parse ``path`` into a :class:`GltfDocument` (buffers and accessors are read on demand).

    ``uri_root``: the folder buffer and image URIs may resolve into (a trusted tree);
    default, the folder of ``path`` (:mod:`tweenkit.io.files.resources`)."""
    path = Path(path)
    doc, blob, is_glb = _read_container(path)
    _check_required(path, doc)
    return GltfDocument(path=path, raw=doc, glb_blob=blob, is_glb=is_glb,
                        uri_root=None if uri_root is None else str(uri_root))


def _check_required(path: Path, doc: dict) -> None:
    """Refuse an ``extensionsRequired`` that is not an array. Every extension that changes how
    buffer data decodes (Draco, meshopt) is read; others do not touch animation data."""
    required = doc.get("extensionsRequired", [])
    if not isinstance(required, list):
        raise InputError(path, "/extensionsRequired", f"expected an array, got {type(required).__name__}")


#: The file name a GLTF2's document goes by in messages (inside ``base_dir`` when given).
GLTF2_NAME = "<GLTF2>"


def load_gltf2(gltf, *, base_dir=None, uri_root=None) -> GltfDocument:
    """A :class:`GltfDocument` of a ``pygltflib.GLTF2``: its JSON (what ``gltf.to_json()``
    gives, :func:`tweenkit.io.gltf.model.document_json`), its binary blob
    (``gltf.binary_blob()``, buffer 0 when that has no URI, as in a GLB) and its data-URI
    buffers. The GLTF2 is read, never changed, and later changes to it do not reach the
    document.

    A GLTF2 has no folder of its own: URIs naming files (buffers, images) are read from
    ``base_dir`` under the containment rules of :mod:`tweenkit.io.files.resources` (inside
    ``base_dir``, or inside ``uri_root`` when given), and refused with an
    :class:`InputError` when ``base_dir`` is None. Messages name the document
    ``base_dir/<GLTF2>``."""

    path = Path(GLTF2_NAME) if base_dir is None else Path(base_dir) / GLTF2_NAME
    if base_dir is not None and not Path(base_dir).is_dir():
        raise InputError(path, "", f"base_dir {str(base_dir)!r} is not a folder")
    try:
        raw = document_json(gltf)
    except RecursionError:
        raise InputError(path, "", "not a glTF document: nested too deeply") from None
    _check_required(path, _check_top(path, raw))
    blob = gltf.binary_blob()
    if blob is not None and not isinstance(blob, bytes):
        try:
            blob = bytes(blob)  # a private copy: the caller's bytearray may change later
        except TypeError:
            raise InputError(path, "", f"expected the binary blob to be bytes, got {type(blob).__name__}") from None
    return GltfDocument(path=path, raw=raw, glb_blob=blob, is_glb=blob is not None,
                        uri_root=None if uri_root is None else str(uri_root), detached=base_dir is None)
