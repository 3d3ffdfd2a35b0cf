"""One glTF buffer being written: its bytes, bufferViews and accessors (JSON objects), each
view 4-aligned. Used by :mod:`tweenkit.io.convert.gltf_from_usd`, which writes a new document."""
from __future__ import annotations

import numpy as np


class GltfBuffer:
    """The growing buffer: ``add`` appends an array as a new bufferView and accessor."""

    def __init__(self):
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, data: np.ndarray, type_: str, component: int, target=None, minmax=False, normalized=False) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        raw = np.ascontiguousarray(data).tobytes()
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.blob += raw
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": int(len(data)),
               "type": type_}
        if minmax:
            d = np.asarray(data).reshape(len(data), -1)
            acc["min"] = [float(x) for x in d.min(0)]
            acc["max"] = [float(x) for x in d.max(0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def f32(a) -> np.ndarray:
    """``a`` as C-contiguous float32 (what glTF's FLOAT accessors hold)."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32))
