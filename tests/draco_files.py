"""Test files with KHR_draco_mesh_compression, and what a test compares in them.

:func:`draco_box` builds a small Draco file by hand (DracoPy's encoder and
:class:`gltf_builder.Builder`), so the unit tier needs no corpus; :func:`draco_views`
reads back what must pass through a writer untouched (by hand, not with tweenkit's
reader); :func:`with_view_bytes` makes a copy with other bytes in a Draco view.
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from gltf_builder import Builder, quats_about_y

EXT = "KHR_draco_mesh_compression"
#: A unit cube, 8 vertices and 12 triangles, centred on (0, 0.5, 0): its radius is sqrt(0.25 * 2 + 1).
CUBE = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (0.0, 1.0) for z in (-0.5, 0.5)], dtype=np.float32)
FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], dtype=np.uint32)


def draco_box(path: Path, *, edit=None) -> Path:
    """One node ``box`` with a Draco cube (POSITION, NORMAL, TEXCOORD_0, indices; the
    extension required) and a LINEAR rotation 0 -> 90° about Y over 1 s; ``edit(doc)``
    changes the JSON before it is written (``.glb`` or ``.gltf`` + ``.bin`` by suffix)."""
    import DracoPy

    normals = (CUBE - [0, 0.5, 0]) / np.linalg.norm(CUBE - [0, 0.5, 0], axis=1, keepdims=True)
    uv = (CUBE[:, [0, 2]] + 0.5).astype(np.float64)
    data = DracoPy.encode(CUBE, FACES, quantization_bits=16, preserve_order=True, normals=normals, tex_coord=uv)
    ids = {a["attribute_type"]: a["unique_id"] for a in DracoPy.decode(data).attributes}
    b = Builder()
    view = b.view(data)
    accs = b.doc["accessors"]
    accs += [{"componentType": 5125, "count": FACES.size, "type": "SCALAR"},
             {"componentType": 5126, "count": len(CUBE), "type": "VEC3",
              "min": CUBE.min(0).tolist(), "max": CUBE.max(0).tolist()},
             {"componentType": 5126, "count": len(CUBE), "type": "VEC3"},
             {"componentType": 5126, "count": len(CUBE), "type": "VEC2"}]
    b.doc["meshes"] = [{"primitives": [{
        "attributes": {"POSITION": 1, "NORMAL": 2, "TEXCOORD_0": 3}, "indices": 0, "mode": 4,
        "extensions": {EXT: {"bufferView": view, "attributes": {"POSITION": ids[0], "NORMAL": ids[1],
                                                                 "TEXCOORD_0": ids[3]}}}}]}]
    b.node(name="box", mesh=0)
    t = b.accessor(np.array([0.0, 1.0]), minmax=True)
    q = b.accessor(quats_about_y([0.0, 90.0]))
    b.animation([(0, "rotation", t, q, "LINEAR")], name="turn")
    b.doc["extensionsUsed"] = [EXT]
    b.doc["extensionsRequired"] = [EXT]
    if edit is not None:
        edit(b.doc)
    return b.write(Path(path))


def _container(path: Path) -> tuple[dict, list[bytes]]:
    """(JSON, bytes of each buffer) of a .glb, or of a .gltf with its files beside it."""
    raw = Path(path).read_bytes()
    if raw[:4] != b"glTF":
        doc = json.loads(raw)
        return doc, [(Path(path).parent / b["uri"]).read_bytes() for b in doc.get("buffers", [])]
    length, = struct.unpack_from("<I", raw, 12)
    doc = json.loads(raw[20:20 + length])
    blobs = []
    if len(raw) > 20 + length:
        blob_length, = struct.unpack_from("<I", raw, 20 + length)
        blobs.append(raw[28 + length:28 + length + blob_length])
    return doc, blobs


def draco_views(path: Path) -> list[tuple[str, dict, bytes]]:
    """``(primitive pointer, its extension object without the view index, the view's bytes)``
    of every Draco primitive: what a writer must keep byte for byte."""
    doc, blobs = _container(path)
    out = []
    for mi, mesh in enumerate(doc.get("meshes", [])):
        for pi, prim in enumerate(mesh["primitives"]):
            ext = (prim.get("extensions") or {}).get(EXT)
            if ext is None:
                continue
            v = doc["bufferViews"][ext["bufferView"]]
            start = v.get("byteOffset", 0)
            out.append((f"/meshes/{mi}/primitives/{pi}", {k: x for k, x in ext.items() if k != "bufferView"},
                        blobs[v["buffer"]][start:start + v["byteLength"]]))
    return out


def required(path: Path) -> tuple[list, list]:
    """(extensionsUsed, extensionsRequired) of a file."""
    doc, _ = _container(path)
    return doc.get("extensionsUsed", []), doc.get("extensionsRequired", [])


def with_view_bytes(src: Path, dst: Path, fill: bytes = b"\xa5") -> Path:
    """A copy of the ``.glb`` ``src`` whose first Draco view holds ``fill`` repeated, past its
    first 8 bytes (the Draco header stays, the compressed data is garbage)."""
    raw = bytearray(Path(src).read_bytes())
    doc, _ = _container(src)
    length, = struct.unpack_from("<I", raw, 12)
    prim = next(p for m in doc["meshes"] for p in m["primitives"] if EXT in (p.get("extensions") or {}))
    v = doc["bufferViews"][prim["extensions"][EXT]["bufferView"]]
    start = 28 + length + v.get("byteOffset", 0) + 8
    n = v["byteLength"] - 8
    raw[start:start + n] = (fill * n)[:n]
    Path(dst).write_bytes(bytes(raw))
    return Path(dst)
