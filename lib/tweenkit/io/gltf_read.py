"""glTF 2.0 (``.gltf``, ``.glb``) -> :class:`~tweenkit.scene.Scene`.

pygltflib holds the document; buffers (GLB chunk, data URIs, external files)
and accessors are decoded here with numpy. Every failure is an
:class:`~tweenkit.errors.InputError` naming the file and the JSON pointer.
"""
from __future__ import annotations

import base64
import json
import re
import struct
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import quat as Q
from ..curves import INTERPOLATIONS, Track
from ..errors import InputError
from ..scene import Animation, Channel, Node, PassThrough, Scene, Skin
from . import accessors as A

GLB_MAGIC = 0x46546C67
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

#: Rotation keys closer than this to unit length are used as stored (float32 rounding).
UNIT_SLACK = 1e-6

#: KHR_animation_pointer targets that are node properties tweenkit resamples.
NODE_POINTER = re.compile(r"^/nodes/(\d+)/(rotation|translation|scale|weights)$")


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
    """A loaded glTF: the raw JSON (source of truth for reading and writing),
    lazily resolved buffers, and pygltflib's document model on demand."""

    path: Path
    raw: dict
    glb_blob: bytes | None
    is_glb: bool
    #: (animation index, channel index) -> the Track as read, so a writer can
    #: tell untouched channels (written back with their own accessors) from new ones.
    original_tracks: dict = field(default_factory=dict)
    _buffers: dict = field(default_factory=dict)
    _geometry: dict = field(default_factory=dict)
    _accessors: dict = field(default_factory=dict)
    _gltf: object = None

    @property
    def json(self) -> JsonView:
        return JsonView(self.path, self.raw)

    @property
    def gltf(self):
        """pygltflib's ``GLTF2`` for this document, built on first use (it is not on the
        hot path: 15,000 accessors cost ~0.3 s even without dataclasses_json)."""
        if self._gltf is None:
            from .gltf_model import gltf_from_dict

            try:
                self._gltf = gltf_from_dict(self.raw)
            except Exception as exc:  # pygltflib raises assorted types on schema surprises
                raise InputError(self.path, "", f"not a valid glTF document ({type(exc).__name__}: {exc})") from None
        return self._gltf

    def accessor(self, index, *, where: str = "", float32: bool = False) -> np.ndarray:
        """Decoded accessor (float64 ``(count, width)``, or float32 for FLOAT data when
        ``float32``), cached and read-only: shared time accessors decode once."""
        key = (index, float32) if isinstance(index, int) and not isinstance(index, bool) else None
        if key is not None and key in self._accessors:
            return self._accessors[key]
        out = A.decode(self.raw, index, self.buffer, file=str(self.path), where=where, float32=float32)
        if key is not None:
            if out.flags.writeable:
                out.setflags(write=False)
            self._accessors[key] = out
        return out

    def buffer(self, index, *, file: str = "", where: str = "") -> bytes:
        """Bytes of buffer ``index`` (GLB chunk, data URI or external file)."""
        j = self.json
        if isinstance(index, bool) or not isinstance(index, int):
            j.fail(where or "/buffers", f"expected a buffer index, got {index!r}"[:200])
        if index in self._buffers:
            return self._buffers[index]
        bw = f"/buffers/{index}"
        buf = j.item("buffers", index, where or bw)
        uri = j.str(buf, "uri", bw)
        if uri is None:
            if not (self.is_glb and index == 0 and self.glb_blob is not None):
                j.fail(bw, "buffer has no uri and there is no GLB binary chunk")
            data = self.glb_blob
        else:
            data = self.resource(uri, where=bw + "/uri")
        length = j.int(buf, "byteLength", bw, 0)
        if len(data) < length:
            j.fail(bw + "/byteLength", f"buffer holds {len(data)} bytes, byteLength says {length}")
        self._buffers[index] = data
        return data

    def resource(self, uri: str, *, where: str) -> bytes:
        """Bytes behind a buffer or image URI: a data URI or a file relative to the glTF."""
        if uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            try:
                if head.endswith(";base64"):
                    return base64.b64decode(payload, validate=False)
                return urllib.parse.unquote_to_bytes(payload)
            except ValueError as exc:
                raise InputError(self.path, where, f"undecodable data URI ({exc})") from None
        path = self.resource_path(uri)
        try:
            return path.read_bytes()
        except OSError as exc:
            raise InputError(self.path, where, f"cannot read {uri!r}: {exc.strerror or exc}") from None

    def resource_path(self, uri: str) -> Path:
        return self.path.parent / urllib.parse.unquote(uri)

    # Geometry, for the error metrics (format-neutral protocol: USD offers the same).

    def _attribute(self, prim: dict, name: str, where: str):
        attrs = prim.get("attributes") if isinstance(prim, dict) else None
        index = attrs.get(name) if isinstance(attrs, dict) else None
        if index is None:
            return None
        return self.accessor(index, where=f"{where}/attributes/{name}")

    def _primitives(self, mesh: int):
        j = self.json
        m = j.item("meshes", mesh, f"/meshes/{mesh}")
        for pi, prim in enumerate(j.list(m, "primitives", f"/meshes/{mesh}")):
            yield f"/meshes/{mesh}/primitives/{pi}", prim

    def mesh_positions(self, mesh: int) -> np.ndarray:
        """All POSITION vertices of a mesh, ``(V, 3)`` in the mesh node's space."""
        key = ("positions", mesh)
        if key not in self._geometry:
            parts = [self._attribute(p, "POSITION", w) for w, p in self._primitives(mesh)]
            parts = [p for p in parts if p is not None and p.shape[1] == 3]
            self._geometry[key] = np.concatenate(parts) if parts else np.zeros((0, 3))
        return self._geometry[key]

    def skinned_vertices(self, mesh: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions ``(V, 3)``, joint slots ``(V, K)`` (int) and weights ``(V, K)`` of a
        skinned mesh's primitives (JOINTS_n / WEIGHTS_n sets side by side)."""
        key = ("skinned", mesh)
        if key not in self._geometry:
            self._geometry[key] = self._skinned_vertices(mesh)
        return self._geometry[key]

    def _skinned_vertices(self, mesh: int):
        pos, joints, weights = [], [], []
        for where, prim in self._primitives(mesh):
            p = self._attribute(prim, "POSITION", where)
            js, ws, n = [], [], 0
            while True:
                j = self._attribute(prim, f"JOINTS_{n}", where)
                w = self._attribute(prim, f"WEIGHTS_{n}", where)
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
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, "", f"cannot read file: {exc.strerror or exc}") from None
    if data[:4] == b"glTF":
        if len(data) < 20:
            raise InputError(path, "", "truncated GLB header")
        _, version, length = struct.unpack_from("<III", data, 0)
        if version != 2:
            raise InputError(path, "", f"GLB version {version} is not supported (expected 2)")
        if length > len(data):
            raise InputError(path, "", f"GLB header says {length} bytes, file has {len(data)}")
        off, js, blob = 12, None, None
        while off + 8 <= length:
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + clen]
            if len(chunk) < clen:
                raise InputError(path, "", f"GLB chunk at byte {off} is truncated")
            if ctype == CHUNK_JSON and js is None:
                js = chunk
            elif ctype == CHUNK_BIN and blob is None:
                blob = chunk
            off += 8 + clen
        if js is None:
            raise InputError(path, "", "GLB has no JSON chunk")
        return _parse_json(path, js), blob, True
    return _parse_json(path, data), None, False


def _parse_json(path: Path, raw: bytes) -> dict:
    try:
        doc = json.loads(raw.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(path, "", f"not a glTF file: invalid JSON ({exc})") from None
    except RecursionError:
        raise InputError(path, "", "not a glTF file: invalid JSON (nested too deeply)") from None
    if not isinstance(doc, dict):
        raise InputError(path, "", "not a glTF file: the top level is not a JSON object")
    asset = doc.get("asset")
    if not isinstance(asset, dict):
        raise InputError(path, "/asset", f"expected an object with a version, got {asset!r}"[:200])
    version = str(asset.get("version", ""))
    if not version.startswith("2."):
        raise InputError(path, "/asset/version", f"glTF version {version or 'missing'} is not supported (expected 2.x)")
    return doc


#: Extensions that change how buffer data must be decoded; a file that *requires*
#: one cannot be read or rewritten faithfully without a decoder tweenkit lacks.
UNDECODABLE_EXTENSIONS = ("EXT_meshopt_compression", "KHR_meshopt_compression", "KHR_draco_mesh_compression")


def load_document(path) -> GltfDocument:
    """Parse ``path`` into a :class:`GltfDocument` (buffers and accessors are read on demand)."""
    path = Path(path)
    doc, blob, is_glb = _read_container(path)
    required = doc.get("extensionsRequired", [])
    if not isinstance(required, list):
        raise InputError(path, "/extensionsRequired", f"expected an array, got {type(required).__name__}")
    for i, name in enumerate(required):
        if name in UNDECODABLE_EXTENSIONS:
            raise InputError(path, f"/extensionsRequired/{i}",
                             f"{name} is required by this file and tweenkit cannot decode it; "
                             "decompress the file first (e.g. gltfpack without -c, or glTF-Transform)")
    return GltfDocument(path=path, raw=doc, glb_blob=blob, is_glb=is_glb)


def _vec(j: JsonView, obj: dict, key: str, n: int, default, where: str) -> np.ndarray:
    value = obj.get(key)
    if value is None:
        return np.array(default, dtype=np.float64)
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        j.fail(f"{where}/{key}", f"expected {n} numbers, got {value!r}")
    if arr.size != n or not np.all(np.isfinite(arr)):
        j.fail(f"{where}/{key}", f"expected {n} finite numbers, got {value!r}")
    return arr


def _nodes(doc: GltfDocument) -> list[Node]:
    j = doc.json
    meshes = j.list(doc.raw, "meshes", "")
    nodes = []
    for i, n in enumerate(j.list(doc.raw, "nodes", "")):
        nw = f"/nodes/{i}"
        if not isinstance(n, dict):
            j.fail(nw, f"expected an object, got {type(n).__name__}")
        matrix = None
        if n.get("matrix") is not None:
            m = _vec(j, n, "matrix", 16, np.eye(4).ravel(), nw).reshape(4, 4).T  # column-major in the file
            if not np.allclose(m, np.eye(4)):
                matrix = m
        mesh = j.int(n, "mesh", nw)
        targets = 0
        if mesh is not None and mesh < len(meshes) and isinstance(meshes[mesh], dict):
            prims = j.list(meshes[mesh], "primitives", f"/meshes/{mesh}")
            for pi, p in enumerate(prims):
                if isinstance(p, dict):
                    targets = max(targets, len(j.list(p, "targets", f"/meshes/{mesh}/primitives/{pi}")))
        children = j.list(n, "children", nw)
        for ci, c in enumerate(children):
            if isinstance(c, bool) or not isinstance(c, int):
                j.fail(f"{nw}/children/{ci}", f"expected a node index, got {c!r}")
        name = j.str(n, "name", nw, "") or ""
        nodes.append(Node(
            index=i, name=name, children=list(children),
            translation=_vec(j, n, "translation", 3, [0, 0, 0], nw),
            rotation=_vec(j, n, "rotation", 4, [0, 0, 0, 1], nw),
            scale=_vec(j, n, "scale", 3, [1, 1, 1], nw),
            matrix=matrix, mesh=mesh, skin=j.int(n, "skin", nw), morph_targets=targets,
        ))
    for node in nodes:
        for ci, c in enumerate(node.children):
            if not 0 <= c < len(nodes):
                j.fail(f"/nodes/{node.index}/children/{ci}", f"node {c} does not exist ({len(nodes)} nodes)")
            if nodes[c].parent is not None and nodes[c].parent != node.index:
                j.fail(f"/nodes/{node.index}/children/{ci}", f"node {c} already has parent {nodes[c].parent}")
            nodes[c].parent = node.index
    _refuse_loops(j, nodes)
    return nodes


def _refuse_loops(j: JsonView, nodes: list[Node]) -> None:
    """The hierarchy must be a forest (the validator's NODE_LOOP): every parent chain ends."""
    state = [0] * len(nodes)  # 0 unseen, 1 on the current chain, 2 known to end
    for start in range(len(nodes)):
        chain, i = [], start
        while i is not None and state[i] == 0:
            state[i] = 1
            chain.append(i)
            i = nodes[i].parent
        if i is not None and state[i] == 1:
            loop, k = [i], nodes[i].parent
            while k != i:
                loop.append(k)
                k = nodes[k].parent
            # Name the edge leaving the loop's smallest node: the same pointer whichever node started the walk.
            p = min(loop)
            child = next(c for c in nodes[p].children if c in loop)
            j.fail(f"/nodes/{p}/children/{nodes[p].children.index(child)}",
                   f"node {child} is its own ancestor (a loop in the hierarchy)")
        for k in chain:
            state[k] = 2


def _target(doc: GltfDocument, ch: dict, where: str):
    """(node, path, pointer) for a channel tweenkit resamples, or (None, target, reason)."""
    j = doc.json
    t = ch.get("target")
    if not isinstance(t, dict):
        j.fail(where + "/target", "channel has no target object")
    path = t.get("path")
    if path == "pointer":
        exts = t.get("extensions") if isinstance(t.get("extensions"), dict) else {}
        ext = exts.get("KHR_animation_pointer") if isinstance(exts.get("KHR_animation_pointer"), dict) else {}
        pointer = ext.get("pointer")
        if not isinstance(pointer, str):
            j.fail(where + "/target/extensions/KHR_animation_pointer", "pointer channel without a pointer string")
        m = NODE_POINTER.match(pointer)
        if m is None:
            return None, pointer, "KHR_animation_pointer target other than a node transform or weights"
        return int(m.group(1)), m.group(2), pointer
    if path not in ("rotation", "translation", "scale", "weights"):
        return None, str(path), f"unknown target path {path!r}"
    node = t.get("node")
    if node is None:
        return None, str(path), "channel target has no node"
    if isinstance(node, bool) or not isinstance(node, int):
        j.fail(where + "/target/node", f"expected a node index, got {node!r}")
    return node, path, None


@dataclass
class _Spec:
    """One channel to read: where it is, what it targets, and its sampler's parts."""

    anim: int
    channel: int
    where: str
    node: int
    path: str
    pointer: str | None
    sampler: int
    sw: str
    interp: str
    inp: int
    outp: int


def _spec(doc: GltfDocument, ai: int, ci: int, ch: dict, node: int, path: str, pointer, samplers: list) -> _Spec:
    j = doc.json
    where = f"/animations/{ai}/channels/{ci}"
    si = ch.get("sampler")
    if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
        j.fail(where + "/sampler", f"sampler {si!r} does not exist ({len(samplers)} samplers)")
    sw = f"/animations/{ai}/samplers/{si}"
    s = samplers[si]
    if not isinstance(s, dict):
        j.fail(sw, f"expected an object, got {type(s).__name__}")
    interp = s.get("interpolation", "LINEAR")
    if interp not in INTERPOLATIONS:
        j.fail(sw + "/interpolation", f"unknown interpolation {interp!r}")
    for key in ("input", "output"):
        v = s.get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            j.fail(f"{sw}/{key}", f"expected an accessor index, got {v!r}"[:200])
    return _Spec(ai, ci, where, node, path, pointer, si, sw, interp, s.get("input"), s.get("output"))


def _check_inputs(doc: GltfDocument, specs: list[_Spec]) -> dict[int, np.ndarray]:
    """Decode every input accessor once and check them all together:
    SCALAR, finite, strictly increasing (one vectorized pass over the concatenation)."""
    j = doc.json
    times: dict[int, np.ndarray] = {}
    for sp in specs:
        if sp.inp not in times:
            a = doc.accessor(sp.inp, where=sp.sw + "/input")
            if a.shape[1] != 1:
                j.fail(f"/accessors/{sp.inp}", "animation input must be SCALAR")
            times[sp.inp] = a[:, 0]
    if not times:
        return times
    keys = list(times)
    cat = np.concatenate([times[k] for k in keys])
    ends = np.cumsum([len(times[k]) for k in keys])
    if not np.all(np.isfinite(cat)):
        bad = int(np.searchsorted(ends, int(np.argmax(~np.isfinite(cat))), side="right"))
        j.fail(f"/accessors/{keys[bad]}", "animation input holds NaN or infinite times")
    steps = np.diff(cat)
    steps[ends[:-1] - 1] = 1.0  # the jump from one accessor to the next is not a step
    if np.any(steps <= 0):
        pos = int(np.argmax(steps <= 0))
        acc = int(np.searchsorted(ends, pos, side="right"))
        t = times[keys[acc]]
        k = pos + 1 - (ends[acc - 1] if acc else 0)
        j.fail(f"/accessors/{keys[acc]}",
               f"animation input times must increase strictly (key {k}: {t[k]:g} after {t[k - 1]:g})")
    return times


def _outputs(doc: GltfDocument, sp: _Spec, times: np.ndarray, node: Node):
    """Values (keys, per_key, width) of one channel's output, with format and count checks."""
    j = doc.json
    out = doc.accessor(sp.outp, where=sp.sw + "/output", float32=True)
    ow = f"/accessors/{sp.outp}"
    acc = doc.raw["accessors"][sp.outp]
    want_type, formats = A.OUTPUT_FORMATS[sp.path]
    ctype, normalized = acc.get("componentType"), bool(acc.get("normalized", False))
    if acc.get("type") != want_type or (ctype, normalized) not in formats:
        j.fail(ow, f"invalid output format for {sp.path}: {acc.get('type')} "
                   f"{A.COMPONENT_NAME.get(ctype, ctype)}{' normalized' if normalized else ''}")
    keys = len(times)
    per_key = 3 if sp.interp == "CUBICSPLINE" else 1
    if sp.interp == "CUBICSPLINE" and keys < 2:
        j.fail(sp.sw, "CUBICSPLINE needs at least 2 keys")
    if sp.path == "weights":
        total = out.shape[0]
        if total % (keys * per_key):
            j.fail(ow, f"{total} weights do not divide into {keys} keys"
                       f"{' × 3 (CUBICSPLINE)' if per_key == 3 else ''}")
        width = total // (keys * per_key)
        if node.morph_targets and width != node.morph_targets:
            j.fail(ow, f"{width} weights per key, but node {node.index} has {node.morph_targets} morph targets")
        return out.reshape(keys, per_key, width), ctype, normalized
    if out.shape[0] != keys * per_key:
        j.fail(ow, f"output has {out.shape[0]} elements, expected {keys * per_key} for {keys} {sp.interp} keys")
    return out.reshape(keys, per_key, out.shape[1]), ctype, normalized


def _tracks(doc: GltfDocument, specs: list[_Spec], nodes: list[Node]) -> list[Track]:
    """Tracks for all channels; the numeric checks run once over all data, not per channel."""
    j = doc.json
    times = _check_inputs(doc, specs)
    parts = [_outputs(doc, sp, times[sp.inp], nodes[sp.node]) for sp in specs]
    seen: set[int] = set()
    for sp, (values, _, _) in zip(specs, parts):
        if sp.outp not in seen:
            seen.add(sp.outp)
            if not np.all(np.isfinite(values)):
                j.fail(f"/accessors/{sp.outp}", "animation output holds NaN or infinite values")
    # Rotation keys (LINEAR/STEP: the values; CUBICSPLINE: the spline vertices), normalized in one pass.
    rot = [i for i, sp in enumerate(specs) if sp.path == "rotation"]
    norm_of: dict[int, np.ndarray] = {}
    if rot:
        key_values = [parts[i][0][:, 1 if specs[i].interp == "CUBICSPLINE" else 0] for i in rot]
        cat = np.concatenate(key_values)
        # float32 norms resolve 1e-7: enough for the 1e-6 slack and the validator's 0.00769.
        norms = np.sqrt(np.einsum("ij,ij->i", cat, cat)).astype(np.float64)
        offsets = np.concatenate([[0], np.cumsum([len(v) for v in key_values])])
        for n, i in enumerate(rot):
            norm_of[i] = norms[offsets[n]:offsets[n + 1]]
    tracks = []
    for i, (sp, (values, ctype, normalized)) in enumerate(zip(specs, parts)):
        inp_acc = doc.raw["accessors"][sp.inp]
        meta = {"input": sp.inp, "output": sp.outp, "output_type": ctype, "normalized": normalized,
                "sampler": sp.sampler, "input_has_bounds": "min" in inp_acc and "max" in inp_acc}
        t = times[sp.inp]
        rotation = sp.path == "rotation"
        if rotation:
            norms = norm_of[i]
            dev = np.abs(norms - 1.0)
            k = int(np.argmax(dev))
            meta["max_norm_error"], meta["max_norm_error_key"] = float(dev[k]), k
        if sp.interp == "CUBICSPLINE":
            tracks.append(Track(t, values[:, 1], sp.interp, rotation, values[:, 0], values[:, 2], meta=meta))
            continue
        v = values[:, 0]
        if rotation:
            if np.any(norms < Q.ZERO_NORM):
                j.fail(f"/accessors/{sp.outp}",
                       f"rotation key {int(np.argmax(norms < Q.ZERO_NORM))} is a zero-length quaternion")
            # Normalizing never changes a rotation; only keys off unit beyond float32
            # rounding need it (and a copy) for component-wise blends to stay unit.
            if meta["max_norm_error"] > UNIT_SLACK:
                v = (v / norms[:, None]).astype(v.dtype)
        tracks.append(Track(t, v, sp.interp, rotation, meta=meta))
    return tracks


def _skins(doc: GltfDocument) -> list[Skin]:
    j = doc.json
    skins = []
    for i, sk in enumerate(j.list(doc.raw, "skins", "")):
        sw = f"/skins/{i}"
        if not isinstance(sk, dict):
            j.fail(sw, f"expected an object, got {type(sk).__name__}")
        joints = j.list(sk, "joints", sw)
        n_nodes = len(j.list(doc.raw, "nodes", ""))
        for ji, jn in enumerate(joints):
            if isinstance(jn, bool) or not isinstance(jn, int) or not 0 <= jn < n_nodes:
                j.fail(f"{sw}/joints/{ji}", f"expected a node index below {n_nodes}, got {jn!r}")
        ibm_index = sk.get("inverseBindMatrices")
        if ibm_index is not None:
            ibm = doc.accessor(ibm_index, where=sw + "/inverseBindMatrices")
            if ibm.shape != (len(joints), 16):
                j.fail(sw + "/inverseBindMatrices", f"expected {len(joints)} MAT4 matrices, got {ibm.shape[0]}")
            ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major in the file
        else:
            ibm = np.broadcast_to(np.eye(4), (len(joints), 4, 4)).copy()
        skins.append(Skin(index=i, joints=list(joints), inverse_bind=ibm))
    return skins


def read(path) -> Scene:
    """Read a ``.gltf`` or ``.glb`` into a :class:`Scene` with ``document`` set."""
    doc = load_document(path)
    j = doc.json
    nodes = _nodes(doc)
    animations, specs = [], []
    for ai, anim in enumerate(j.list(doc.raw, "animations", "")):
        aw = f"/animations/{ai}"
        if not isinstance(anim, dict):
            j.fail(aw, f"expected an object, got {type(anim).__name__}")
        result = Animation(name=j.str(anim, "name", aw, "") or "", index=ai)
        samplers = j.list(anim, "samplers", aw)
        for ci, ch in enumerate(j.list(anim, "channels", aw)):
            where = f"{aw}/channels/{ci}"
            if not isinstance(ch, dict):
                j.fail(where, f"expected an object, got {type(ch).__name__}")
            node, path_or_target, pointer_or_reason = _target(doc, ch, where)
            if node is None:
                si = ch.get("sampler")
                if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
                    j.fail(where + "/sampler", f"sampler {si!r} does not exist ({len(samplers)} samplers)")
                result.passthrough.append(PassThrough(where, path_or_target, pointer_or_reason,
                                                      source={"channel": ci, "sampler": ch.get("sampler")}))
                continue
            if not 0 <= node < len(nodes):
                j.fail(where + "/target/node", f"node {node} does not exist")
            specs.append(_spec(doc, ai, ci, ch, node, path_or_target, pointer_or_reason, samplers))
        animations.append(result)
    for sp, track in zip(specs, _tracks(doc, specs, nodes)):
        doc.original_tracks[(sp.anim, sp.channel)] = track
        animations[sp.anim].channels.append(Channel(
            node=sp.node, path=sp.path, track=track, where=sp.where, pointer=sp.pointer,
            source={"channel": sp.channel, "sampler": sp.sampler}))
    return Scene(path=Path(path), format="gltf", nodes=nodes, animations=animations, document=doc,
                 skins=_skins(doc))
