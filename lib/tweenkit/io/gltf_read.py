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

#: KHR_animation_pointer targets that are node properties tweenkit resamples.
NODE_POINTER = re.compile(r"^/nodes/(\d+)/(rotation|translation|scale|weights)$")


@dataclass
class GltfDocument:
    """A loaded glTF: the pygltflib document plus lazily resolved buffers."""

    path: Path
    raw: dict
    gltf: object
    glb_blob: bytes | None
    is_glb: bool
    #: (animation index, channel index) -> the Track as read, so a writer can
    #: tell untouched channels (written back with their own accessors) from new ones.
    original_tracks: dict = field(default_factory=dict)
    _buffers: dict = field(default_factory=dict)
    _geometry: dict = field(default_factory=dict)

    def buffer(self, index, *, file: str = "", where: str = "") -> bytes:
        """Bytes of buffer ``index`` (GLB chunk, data URI or external file)."""
        if index in self._buffers:
            return self._buffers[index]
        file = file or str(self.path)
        buffers = self.gltf.buffers or []
        if not isinstance(index, int) or not 0 <= index < len(buffers):
            raise InputError(file, where or f"/buffers/{index}", f"buffer {index} does not exist")
        buf = buffers[index]
        bw = f"/buffers/{index}"
        if buf.uri is None:
            if not (self.is_glb and index == 0 and self.glb_blob is not None):
                raise InputError(file, bw, "buffer has no uri and there is no GLB binary chunk")
            data = self.glb_blob
        else:
            data = self.resource(buf.uri, where=bw + "/uri")
        if buf.byteLength is not None and len(data) < buf.byteLength:
            raise InputError(file, bw + "/byteLength",
                             f"buffer holds {len(data)} bytes, byteLength says {buf.byteLength}")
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

    def _attribute(self, prim, name: str, where: str):
        index = (prim.attributes.__dict__ if hasattr(prim.attributes, "__dict__") else prim.attributes).get(name)
        if index is None:
            return None
        return A.decode(self.gltf, index, self.buffer, file=str(self.path))

    def mesh_positions(self, mesh: int) -> np.ndarray:
        """All POSITION vertices of a mesh, ``(V, 3)`` in the mesh node's space."""
        key = ("positions", mesh)
        if key not in self._geometry:
            self._geometry[key] = self._mesh_positions(mesh)
        return self._geometry[key]

    def _mesh_positions(self, mesh: int) -> np.ndarray:
        meshes = self.gltf.meshes or []
        if not 0 <= mesh < len(meshes):
            return np.zeros((0, 3))
        parts = [self._attribute(p, "POSITION", f"/meshes/{mesh}") for p in meshes[mesh].primitives or []]
        parts = [p for p in parts if p is not None and p.shape[1] == 3]
        return np.concatenate(parts) if parts else np.zeros((0, 3))

    def skinned_vertices(self, mesh: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions ``(V, 3)``, joint slots ``(V, K)`` (int) and weights ``(V, K)`` of a
        skinned mesh's primitives (JOINTS_n / WEIGHTS_n sets side by side)."""
        key = ("skinned", mesh)
        if key not in self._geometry:
            self._geometry[key] = self._skinned_vertices(mesh)
        return self._geometry[key]

    def _skinned_vertices(self, mesh: int):
        pos, joints, weights = [], [], []
        for prim in (self.gltf.meshes or [])[mesh].primitives or []:
            p = self._attribute(prim, "POSITION", "")
            js, ws, n = [], [], 0
            while True:
                j = self._attribute(prim, f"JOINTS_{n}", "")
                w = self._attribute(prim, f"WEIGHTS_{n}", "")
                if j is None or w is None:
                    break
                js.append(j)
                ws.append(w)
                n += 1
            if p is None or not js:
                continue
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
    if not isinstance(doc, dict):
        raise InputError(path, "", "not a glTF file: the top level is not a JSON object")
    version = str((doc.get("asset") or {}).get("version", ""))
    if not version.startswith("2."):
        raise InputError(path, "/asset/version", f"glTF version {version or 'missing'} is not supported (expected 2.x)")
    return doc


def load_document(path) -> GltfDocument:
    """Parse ``path`` into a :class:`GltfDocument` (buffers are read on demand)."""
    from .gltf_model import gltf_from_dict

    path = Path(path)
    doc, blob, is_glb = _read_container(path)
    try:
        gltf = gltf_from_dict(doc)
    except Exception as exc:  # pygltflib raises assorted types on schema surprises
        raise InputError(path, "", f"not a valid glTF document ({type(exc).__name__}: {exc})") from None
    return GltfDocument(path=path, raw=doc, gltf=gltf, glb_blob=blob, is_glb=is_glb)


def _vec(value, n, default):
    if value is None:
        return np.array(default, dtype=np.float64)
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    return arr if arr.size == n else np.array(default, dtype=np.float64)


def _nodes(doc: GltfDocument) -> list[Node]:
    g = doc.gltf
    meshes = g.meshes or []
    nodes = []
    for i, n in enumerate(g.nodes or []):
        matrix = None
        if n.matrix is not None and len(n.matrix) == 16:
            m = np.asarray(n.matrix, dtype=np.float64).reshape(4, 4).T  # glTF stores column-major
            if not np.allclose(m, np.eye(4)):
                matrix = m
        targets = 0
        if isinstance(n.mesh, int) and 0 <= n.mesh < len(meshes):
            targets = max((len(p.targets or []) for p in meshes[n.mesh].primitives or []), default=0)
        nodes.append(Node(
            index=i, name=n.name or "", children=list(n.children or []),
            translation=_vec(n.translation, 3, [0, 0, 0]),
            rotation=_vec(n.rotation, 4, [0, 0, 0, 1]),
            scale=_vec(n.scale, 3, [1, 1, 1]),
            matrix=matrix, mesh=n.mesh, skin=n.skin, morph_targets=targets,
        ))
    for node in nodes:
        for c in node.children:
            if isinstance(c, int) and 0 <= c < len(nodes):
                nodes[c].parent = node.index
    return nodes


def _target(doc: GltfDocument, ch, where: str):
    """(node, path, pointer) for a channel tweenkit resamples, or (None, target, reason)."""
    t = ch.target
    if t is None:
        raise InputError(doc.path, where + "/target", "channel has no target")
    if t.path == "pointer":
        ext = (t.extensions or {}).get("KHR_animation_pointer") or {}
        pointer = ext.get("pointer")
        if not isinstance(pointer, str):
            raise InputError(doc.path, where + "/target/extensions/KHR_animation_pointer",
                             "pointer channel without a pointer string")
        m = NODE_POINTER.match(pointer)
        if m is None:
            return None, pointer, "KHR_animation_pointer target other than a node transform or weights"
        return int(m.group(1)), m.group(2), pointer
    if t.path not in ("rotation", "translation", "scale", "weights"):
        return None, str(t.path), f"unknown target path {t.path!r}"
    if t.node is None:
        return None, str(t.path), "channel target has no node"
    return t.node, t.path, None


def _track(doc: GltfDocument, anim_i: int, sampler_i: int, path: str, node: Node) -> Track:
    g = doc.gltf
    file = str(doc.path)
    sw = f"/animations/{anim_i}/samplers/{sampler_i}"
    samplers = g.animations[anim_i].samplers or []
    if not isinstance(sampler_i, int) or not 0 <= sampler_i < len(samplers):
        raise InputError(file, sw, f"sampler {sampler_i} does not exist")
    s = samplers[sampler_i]
    interp = s.interpolation or "LINEAR"
    if interp not in INTERPOLATIONS:
        raise InputError(file, sw + "/interpolation", f"unknown interpolation {interp!r}")
    buffers = doc.buffer
    times = A.decode(g, s.input, buffers, file=file)
    if times.shape[1] != 1:
        raise InputError(file, f"/accessors/{s.input}", "animation input must be SCALAR")
    times = times[:, 0]
    if not np.all(np.isfinite(times)):
        raise InputError(file, f"/accessors/{s.input}", "animation input holds NaN or infinite times")
    if np.any(np.diff(times) <= 0):
        k = int(np.argmax(np.diff(times) <= 0)) + 1
        raise InputError(file, f"/accessors/{s.input}",
                         f"animation input times must increase strictly (key {k}: {times[k]:g} after {times[k - 1]:g})")
    out = A.decode(g, s.output, buffers, file=file)
    ow = f"/accessors/{s.output}"
    acc = g.accessors[s.output]
    want_type, formats = A.OUTPUT_FORMATS[path]
    if acc.type != want_type or (acc.componentType, bool(acc.normalized)) not in formats:
        raise InputError(file, ow, f"invalid output format for {path}: {acc.type} "
                         f"{A.COMPONENT_NAME.get(acc.componentType, acc.componentType)}"
                         f"{' normalized' if acc.normalized else ''}")
    if not np.all(np.isfinite(out)):
        raise InputError(file, ow, "animation output holds NaN or infinite values")
    keys = len(times)
    per_key = 3 if interp == "CUBICSPLINE" else 1
    if interp == "CUBICSPLINE" and keys < 2:
        raise InputError(file, sw, "CUBICSPLINE needs at least 2 keys")
    if path == "weights":
        total = out.shape[0]
        if total % (keys * per_key):
            raise InputError(file, ow, f"{total} weights do not divide into {keys} keys"
                             f"{' × 3 (CUBICSPLINE)' if per_key == 3 else ''}")
        width = total // (keys * per_key)
        if node.morph_targets and width != node.morph_targets:
            raise InputError(file, ow, f"{width} weights per key, but node {node.index} has "
                             f"{node.morph_targets} morph targets")
        values = out.reshape(keys, per_key, width)
    else:
        if out.shape[0] != keys * per_key:
            raise InputError(file, ow, f"output has {out.shape[0]} elements, expected {keys * per_key} "
                             f"for {keys} {interp} keys")
        values = out.reshape(keys, per_key, out.shape[1])
    inp = g.accessors[s.input]
    meta = {"input": s.input, "output": s.output, "output_type": int(acc.componentType),
            "normalized": bool(acc.normalized), "sampler": sampler_i,
            "input_has_bounds": inp.min is not None and inp.max is not None}
    rotation = path == "rotation"
    if interp == "CUBICSPLINE":
        if rotation:
            dev = np.abs(np.linalg.norm(values[:, 1], axis=1) - 1.0)
            meta["max_norm_error"] = float(dev.max())
            meta["max_norm_error_key"] = int(np.argmax(dev))
        return Track(times, values[:, 1], interp, rotation, values[:, 0], values[:, 2], meta=meta)
    values = values[:, 0]
    if rotation:
        dev = np.abs(np.linalg.norm(values, axis=1) - 1.0)
        meta["max_norm_error"] = float(dev.max())
        meta["max_norm_error_key"] = int(np.argmax(dev))
        values, zero = Q.normalize(values, return_mask=True)
        if np.any(zero):
            k = int(np.argmax(zero))
            raise InputError(file, ow, f"rotation key {k} is a zero-length quaternion")
    return Track(times, values, interp, rotation, meta=meta)


def _skins(doc: GltfDocument) -> list[Skin]:
    skins = []
    for i, sk in enumerate(doc.gltf.skins or []):
        joints = list(sk.joints or [])
        if sk.inverseBindMatrices is not None:
            ibm = A.decode(doc.gltf, sk.inverseBindMatrices, doc.buffer, file=str(doc.path))
            if ibm.shape != (len(joints), 16):
                raise InputError(doc.path, f"/skins/{i}/inverseBindMatrices",
                                 f"expected {len(joints)} MAT4 matrices, got {ibm.shape[0]}")
            ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major in the file
        else:
            ibm = np.broadcast_to(np.eye(4), (len(joints), 4, 4)).copy()
        skins.append(Skin(index=i, joints=joints, inverse_bind=ibm))
    return skins


def read(path) -> Scene:
    """Read a ``.gltf`` or ``.glb`` into a :class:`Scene` with ``document`` set."""
    doc = load_document(path)
    g = doc.gltf
    nodes = _nodes(doc)
    animations = []
    for ai, anim in enumerate(g.animations or []):
        aw = f"/animations/{ai}"
        result = Animation(name=anim.name or "", index=ai)
        for ci, ch in enumerate(anim.channels or []):
            where = f"{aw}/channels/{ci}"
            node, path_or_target, pointer_or_reason = _target(doc, ch, where)
            if node is None:
                result.passthrough.append(PassThrough(where, path_or_target, pointer_or_reason,
                                                      source={"channel": ci, "sampler": ch.sampler}))
                continue
            if not isinstance(node, int) or not 0 <= node < len(nodes):
                raise InputError(doc.path, where + "/target/node", f"node {node} does not exist")
            track = _track(doc, ai, ch.sampler, path_or_target, nodes[node])
            doc.original_tracks[(ai, ci)] = track
            result.channels.append(Channel(node=node, path=path_or_target, track=track, where=where,
                                           pointer=pointer_or_reason,
                                           source={"channel": ci, "sampler": ch.sampler}))
        animations.append(result)
    return Scene(path=Path(path), format="gltf", nodes=nodes, animations=animations, document=doc,
                 skins=_skins(doc))
