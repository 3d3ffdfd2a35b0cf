"""The default scene and its roots, checked in one place: the validator's code and pointer for
each problem, the reader's refusal of what it cannot read, convert's of every one."""
from __future__ import annotations

import json

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y

import tweenkit as tk
from tweenkit.errors import InputError
from tweenkit.io.gltf.scenes import default_roots, scene_problems

NODES = [{"children": [1]}, {}]

#: (scene properties, what the Khronos validator reports: code, pointer), as it reported them
#: for these files (tests/validator/validate.js).
VALIDATOR = [
    ({"scene": 7, "scenes": [{"nodes": [0]}]}, [("UNRESOLVED_REFERENCE", "/scene")]),
    ({"scene": 0, "scenes": [{"nodes": [0, 44]}]}, [("UNRESOLVED_REFERENCE", "/scenes/0/nodes/1")]),
    ({"scene": 0, "scenes": [{"nodes": "x"}]}, [("TYPE_MISMATCH", "/scenes/0/nodes")]),
    ({"scene": 0, "scenes": "x"}, [("TYPE_MISMATCH", "/scenes"), ("UNRESOLVED_REFERENCE", "/scene")]),
    ({"scene": "0", "scenes": [{"nodes": [0]}]}, [("TYPE_MISMATCH", "/scene")]),
    ({"scene": 0, "scenes": [{"nodes": [-1]}]}, [("INVALID_INDEX", "/scenes/0/nodes/0")]),
    ({"scene": 0, "scenes": [{"nodes": [0, "a"]}]}, [("INVALID_INDEX", "/scenes/0/nodes/1")]),
    ({"scene": 0, "scenes": [{"nodes": [0, 0]}]}, [("DUPLICATE_ELEMENTS", "/scenes/0/nodes/1")]),
    ({"scene": 0, "scenes": [{"nodes": [0, 1]}]}, [("SCENE_NON_ROOT_NODE", "/scenes/0/nodes/1")]),
    ({"scene": 0, "scenes": [{"nodes": [0]}, 5]}, [("TYPE_MISMATCH", "/scenes/1")]),
    ({"scene": 0, "scenes": [{"nodes": [0]}]}, []),
    ({}, []),
]


@pytest.mark.parametrize("props,expected", VALIDATOR)
def test_problems_are_the_validators(props, expected):
    got = [(p.code, p.pointer) for p in scene_problems({"nodes": NODES, **props})]
    assert sorted(got) == sorted(expected)


def test_default_roots():
    assert default_roots("f", {"nodes": NODES}) is None
    assert default_roots("f", {"nodes": NODES + [{}], "scenes": [{"nodes": [2]}, {"nodes": [0]}], "scene": 1}) == [0]
    listed = {"nodes": NODES, "scenes": [{"nodes": [0, 1]}]}
    assert default_roots("f", listed, listing=False) == [0, 1]   # readable: only convert refuses it
    with pytest.raises(InputError) as info:
        default_roots("f", listed)
    assert (info.value.where, "not a root node" in info.value.message) == ("/scenes/0/nodes/1", True)


def _file(tmp_path, props):
    b = Builder()
    b.node()
    b.node()
    b.doc["nodes"][0]["children"] = [1]
    t = b.accessor(np.array([0.0, 1.0]), minmax=True)
    b.animation([(1, "rotation", t, b.accessor(quats_about_y(np.array([0, 90]))), "LINEAR")])
    path = b.write(tmp_path / "s.gltf")
    doc = json.loads(path.read_text())
    doc.pop("scene", None)
    doc.update(props)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("props,expected", [v for v in VALIDATOR if v[1] and v[1][0][0] in
                                            ("UNRESOLVED_REFERENCE", "TYPE_MISMATCH", "INVALID_INDEX")])
def test_the_reader_refuses_a_scene_it_cannot_read(tmp_path, props, expected):
    with pytest.raises(InputError) as info:
        tk.load(_file(tmp_path, props))
    assert info.value.where in {p for _, p in expected}


@pytest.mark.parametrize("props,expected", VALIDATOR)
def test_check_reports_each_under_its_code(tmp_path, props, expected):
    result = tk.check_file(_file(tmp_path, props))
    got = {(f.code, f.pointer) for f in result.findings if f.severity == "error"}
    assert got == set(expected)
    assert result.status == ("failed" if expected else "passed")
