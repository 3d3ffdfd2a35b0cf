"""Build small glTF files with exactly the accessor encodings a test needs.

Written by hand (json + numpy), independent of tweenkit's writer, so reader
tests do not trust the code they test.
"""
from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

CTYPE = {"f4": 5126, "i1": 5120, "u1": 5121, "i2": 5122, "u2": 5123, "u4": 5125}
TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
NORM = {"i1": 127, "u1": 255, "i2": 32767, "u2": 65535}


class Builder:
    def __init__(self):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0", "generator": "tests/gltf_builder.py"},
                    "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [], "accessors": [],
                    "bufferViews": [], "buffers": [], "animations": []}

    def view(self, raw: bytes, stride: int | None = None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        v = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw)}
        if stride:
            v["byteStride"] = stride
        self.blob.extend(raw)
        self.doc["bufferViews"].append(v)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values, dtype="f4", *, minmax=False, stride=None, normalized=False,
                 byte_offset=0, sparse=None, no_view=False) -> int:
        """Add an accessor for ``values`` (N, C) floats. Integer dtypes are
        quantized (normalized if asked). ``stride`` interleaves with padding;
        ``byte_offset`` puts junk before the data; ``sparse`` = (indices, values)
        substitutes entries."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 1:
            values = values[:, None]
        n, c = values.shape
        enc = _encode(values, dtype, normalized)
        acc = {"componentType": CTYPE[dtype], "count": n, "type": TYPE[c]}
        if normalized:
            acc["normalized"] = True
        if not no_view:
            elem = enc.dtype.itemsize * c
            if stride:
                rows = np.zeros((n, stride), dtype=np.uint8)
                rows[:, :elem] = np.frombuffer(enc.tobytes(), dtype=np.uint8).reshape(n, elem)
                raw = bytes(byte_offset) + rows.tobytes()
            else:
                raw = bytes(byte_offset) + enc.tobytes()
            acc["bufferView"] = self.view(raw, stride)
            if byte_offset:
                acc["byteOffset"] = byte_offset
        if sparse is not None:
            idx, vals = sparse
            idx = np.asarray(idx, dtype="<u2")
            sv = _encode(np.asarray(vals, dtype=np.float64).reshape(len(idx), c), dtype, normalized)
            acc["sparse"] = {"count": len(idx),
                             "indices": {"bufferView": self.view(idx.tobytes()), "componentType": 5123},
                             "values": {"bufferView": self.view(sv.tobytes())}}
        if minmax:
            f = values.astype(np.float32)
            acc["min"] = [float(v) for v in f.min(axis=0)]
            acc["max"] = [float(v) for v in f.max(axis=0)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def node(self, **kw) -> int:
        self.doc["nodes"].append(kw)
        return len(self.doc["nodes"]) - 1

    def animation(self, channels, name="anim") -> int:
        """channels: list of (node, path, input accessor, output accessor, interpolation)."""
        anim = {"name": name, "channels": [], "samplers": []}
        for node, path, inp, out, interp in channels:
            anim["samplers"].append({"input": inp, "output": out, "interpolation": interp})
            target = ({"path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": node}}}
                      if isinstance(node, str) else {"node": node, "path": path})
            anim["channels"].append({"sampler": len(anim["samplers"]) - 1, "target": target})
        self.doc["animations"].append(anim)
        return len(self.doc["animations"]) - 1

    def write(self, path: Path, mode: str = "auto") -> Path:
        """mode: "glb", "external" (.gltf + .bin) or "datauri"; "auto" picks by suffix."""
        path = Path(path)
        if mode == "auto":
            mode = "glb" if path.suffix == ".glb" else "external"
        doc = json.loads(json.dumps(self.doc))
        blob = bytes(self.blob)
        if blob:
            doc["buffers"] = [{"byteLength": len(blob)}]
        else:
            doc.pop("buffers")
        if mode == "glb":
            js = json.dumps(doc).encode()
            js += b" " * (-len(js) % 4)
            pad = blob + b"\0" * (-len(blob) % 4)
            body = struct.pack("<II", len(js), 0x4E4F534A) + js
            if blob:
                body += struct.pack("<II", len(pad), 0x004E4942) + pad
            path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
        else:
            if blob and mode == "external":
                bin_path = path.with_suffix(".bin")
                bin_path.write_bytes(blob)
                doc["buffers"][0]["uri"] = bin_path.name
            elif blob:
                doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                            + base64.b64encode(blob).decode())
            path.write_text(json.dumps(doc, indent=1))
        return path


def _encode(values: np.ndarray, dtype: str, normalized: bool) -> np.ndarray:
    if dtype == "f4":
        return values.astype("<f4")
    if normalized:
        return np.round(values * NORM[dtype]).astype("<" + dtype)
    return np.round(values).astype("<" + dtype)


def quats_about_y(degrees) -> np.ndarray:
    """x, y, z, w quaternions for rotations about +Y by ``degrees``."""
    h = np.radians(np.asarray(degrees, dtype=np.float64)) / 2
    return np.stack([np.zeros_like(h), np.sin(h), np.zeros_like(h), np.cos(h)], axis=1)
