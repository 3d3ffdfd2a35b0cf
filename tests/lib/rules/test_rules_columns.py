"""The document rules' columns (rules/data.py, issue #29): one pass over each JSON list in C,
no Python frame per accessor, bufferView, sampler, channel or node; and the columns read
hostile JSON values exactly as the per-item definitions do."""
from __future__ import annotations

import collections
import json
import sys

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y

from tweenkit.io.gltf.document import load_document
from tweenkit.rules import check_document
from tweenkit.rules.data import code_column, has_key, index_column, int_column, is_none, json_field


def _doc(tmp_path, n: int):
    """``n`` nodes (a third with a mesh), each with a LINEAR rotation and a STEP translation
    channel (2n + 1 accessors and bufferViews), and nothing to find; the scene lists node 0
    only, so the scene checks do not grow with ``n``."""
    b = Builder()
    t = b.accessor(np.array([0.0, 0.5, 1.0]), minmax=True)
    channels = []
    for i in range(n):
        b.node(name=f"n{i}", **({"mesh": 0} if i % 3 == 0 else {}))
        channels.append((i, "rotation", t, b.accessor(quats_about_y(np.array([0.0, 45.0, 90.0 + i]))), "LINEAR"))
        channels.append((i, "translation", t, b.accessor(np.full((3, 3), float(i))), "STEP"))
    b.doc["meshes"] = [{"primitives": [{"attributes": {}}]}]
    b.animation(channels)
    return load_document(b.write(tmp_path / f"n{n}.glb"))


def _python_calls(doc) -> collections.Counter:
    """Python-level calls (function, generator step) of one rules pass, by function."""
    check_document(doc)  # lazy imports and caches out of the way
    calls: collections.Counter = collections.Counter()

    def profile(frame, event, arg):
        if event == "call":
            calls[(frame.f_code.co_filename, frame.f_code.co_name)] += 1

    sys.setprofile(profile)
    try:
        found, _ = check_document(doc)
    finally:
        sys.setprofile(None)
    assert found == []
    return calls


def test_the_rules_pass_makes_no_python_call_per_item(tmp_path):
    """30 times the channels, accessors, views and nodes: not one Python call more. A column
    built by a comprehension, a lambda or a helper per item shows here (the per-view
    ``_int_or`` of BUFFER_VIEW_TOO_LONG made 3 calls a view, ``_node_flags`` one a node)."""
    small, big = _python_calls(_doc(tmp_path, 10)), _python_calls(_doc(tmp_path, 300))
    grown = {k: (small.get(k, 0), v) for k, v in big.items() if v != small.get(k, 0)}
    assert grown == {}


HOSTILE = [None, True, False, -1, 0, 3, 4, 1 << 62, (1 << 62) - 1, 1 << 70, 2.0, "4", [], {}]


def _int_or(v, default):
    """The per-item definition BUFFER_VIEW_TOO_LONG reads its numbers by."""
    return v if isinstance(v, int) and not isinstance(v, bool) and 0 <= v < (1 << 62) else default


@pytest.mark.parametrize("field", ["buffer", "byteOffset", "byteLength", "blen"])
def test_buffer_view_too_long_reads_hostile_values_as_its_definition(tmp_path, field):
    """Each hostile value in turn in one view's field (or the buffer's byteLength): the
    findings are those of the per-view definition, pointer and message."""
    for value in HOSTILE:
        b = Builder()
        b.node(name="a")
        t = b.accessor(np.array([0.0, 1.0]), minmax=True)
        b.animation([(0, "rotation", t, b.accessor(quats_about_y(np.array([0.0, 90.0]))), "LINEAR")])
        path = b.write(tmp_path / "v.gltf")
        doc = json.loads(path.read_text())
        doc["bufferViews"].append({"buffer": 0, "byteOffset": 16, "byteLength": 40})
        if field == "blen":
            doc["buffers"][0]["byteLength"] = value
        else:
            doc["bufferViews"][-1][field] = value
        path.write_text(json.dumps(doc))
        found = [f for f in check_document(load_document(path))[0] if f.code == "BUFFER_VIEW_TOO_LONG"]
        want = []
        cap = _int_or(doc["buffers"][0].get("byteLength"), -1)
        for i, v in enumerate(doc["bufferViews"]):
            vb, off, n = _int_or(v.get("buffer"), -1), _int_or(v.get("byteOffset", 0), 0), _int_or(v.get("byteLength"), 0)
            if vb == 0 and cap >= 0 and off + n > cap:
                want.append(f"{path}: /bufferViews/{i}/byteLength: bufferView {i} (bytes {off} to {off + n}) "
                            f"does not fit buffer 0 (byteLength {cap})")
        assert [f.message for f in found] == want, value


def test_the_column_helpers_read_any_json_value():
    values = [None, True, 0, -1, 1 << 62, 1 << 70, 2.5, "VEC4", "x", [], {}]
    objs = [{"k": v} for v in values] + [{}]
    assert json_field(objs, "k", "d") == values + ["d"]
    assert is_none(json_field(objs, "k")).tolist() == [True] + [False] * 10 + [True]
    assert has_key(objs, "k").tolist() == [True] * 11 + [False]
    assert code_column(values, {"VEC4": 3}).tolist() == [-1] * 7 + [3] + [-1] * 3
    assert code_column(["VEC4", "x"], {"VEC4": 3}).tolist() == [3, -1]   # the all-strings path
    assert index_column(values).tolist() == [-1, -1, 0, -1, 1 << 62, 1 << 62, -1, -1, -1, -1, -1]
    assert int_column(values).tolist() == [-1, -1, 0, -1, -1, -1, -1, -1, -1, -1, -1]
