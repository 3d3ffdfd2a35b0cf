"""tweenkit.io.gltf.write_check: the writer's type check reports the first malformed item, in the
order it walks the kinds (meshes, extensionsUsed, skins, nodes, images, bufferViews, accessors,
animations, buffers), each with its JSON pointer; nothing is written, the input never changed."""
from __future__ import annotations

import pytest

from gltf_builder import Builder, quats_about_y

import tweenkit as tk
from tweenkit.errors import InputError

#: One fault of each kind the reader leaves to the writer, in the order they must be reported:
#: (pointer, the top-level array, a malformed item appended to it).
FAULTS = [
    ("/meshes/0/primitives/0/attributes/POSITION", "meshes", {"primitives": [{"attributes": {"POSITION": "0"}}]}),
    ("/extensionsUsed/0", "extensionsUsed", 3),
    ("/nodes/1/extensions", "nodes", {"extensions": []}),
    ("/images/0/uri", "images", {"uri": 7}),
    ("/accessors/2/sparse", "accessors", {"componentType": 5126, "count": 1, "type": "SCALAR", "sparse": []}),
    ("/buffers/1/uri", "buffers", {"byteLength": 4, "uri": 4}),
]


def test_first_fault_in_walk_order_is_reported_with_its_pointer(tmp_path):
    b = Builder()
    t = b.accessor([0.0, 1.0], minmax=True)
    q = b.accessor(quats_about_y([0.0, 90.0]))
    b.node(name="n")
    b.animation([(0, "rotation", t, q, "LINEAR")])
    src = b.write(tmp_path / "in.gltf")
    before = src.read_bytes()
    scene = tk.load(src)
    raw = scene.document.raw
    for _, kind, item in FAULTS:  # the loaded JSON, as a caller might have changed it
        raw.setdefault(kind, []).append(item)
    for where, kind, _ in FAULTS:
        with pytest.raises(InputError, match=where):
            tk.save(scene, tmp_path / "out.glb")
        assert not (tmp_path / "out.glb").exists()
        raw[kind].pop()  # mend this fault: the next one is reported next
    tk.save(scene, tmp_path / "out.glb")
    assert src.read_bytes() == before
