"""glTF reading: containers, buffers, accessor layouts and channel targets."""
from __future__ import annotations

import json

import numpy as np
import pytest
from gltf_builder import NORM, Builder, quats_about_y

import tweenkit as tk
from tweenkit.errors import InputError
from tweenkit.maths import quat as Q

TIMES = np.array([0.0, 0.4, 1.0, 1.9])
DEG = np.array([0.0, 50.0, 120.0, 170.0])


def rotation_file(tmp_path, name="rot.glb", mode="auto", **acc_kw):
    b = Builder()
    b.node(name="spinner")
    t = b.accessor(TIMES, minmax=True)
    q = b.accessor(quats_about_y(DEG), **acc_kw)
    b.animation([(0, "rotation", t, q, "LINEAR")])
    return b.write(tmp_path / name, mode)


def max_angle_deg(a, b):
    return float(np.degrees(Q.angle(a, b)).max())


@pytest.mark.parametrize("name,mode", [("a.glb", "glb"), ("a.gltf", "external"), ("a.gltf", "datauri")])
def test_containers(tmp_path, name, mode):
    scene = tk.load(rotation_file(tmp_path, name, mode))
    (ch,) = scene.animations[0].channels
    assert ch.path == "rotation" and ch.node == 0 and scene.node_name(0) == "spinner"
    assert np.array_equal(ch.track.times, TIMES.astype(np.float32))
    assert max_angle_deg(ch.track.values, quats_about_y(DEG)) < 1e-5


@pytest.mark.parametrize("dtype", ["i1", "u1", "i2", "u2"])
def test_normalized_rotation_outputs(tmp_path, dtype):
    # Unsigned types cannot hold negative components: use the w > 0, y > 0 half (0..170 deg about Y).
    scene = tk.load(rotation_file(tmp_path, dtype=dtype, normalized=True))
    values = scene.animations[0].channels[0].track.values
    step = 1.0 / NORM[dtype]
    # Quantization error of one component is step/2; the angle error is at most ~2 * that in radians.
    assert max_angle_deg(values, quats_about_y(DEG)) < np.degrees(4 * step)
    assert np.allclose(np.linalg.norm(values, axis=1), 1.0)


def test_normalized_decoding_follows_the_spec(tmp_path):
    from tweenkit.io.gltf import accessors as A

    b = Builder()
    b.node(name="n")
    raw = np.array([[-128, -127, 0, 127]], dtype="<i1")
    b.doc["accessors"].append({"componentType": 5120, "normalized": True, "count": 1, "type": "VEC4",
                               "bufferView": b.view(raw.tobytes())})
    doc = json.loads(json.dumps({**b.doc, "buffers": [{"byteLength": 4}]}))
    out = A.decode(doc, 0, lambda i, **kw: bytes(b.blob))
    assert out.tolist() == [[-1.0, -1.0, 0.0, 1.0]]  # max(c / 127, -1)


def test_byte_stride_and_offsets(tmp_path):
    scene = tk.load(rotation_file(tmp_path, stride=24, byte_offset=8))
    assert max_angle_deg(scene.animations[0].channels[0].track.values, quats_about_y(DEG)) < 1e-5


def test_sparse_output_substitutes_keys(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor(TIMES, minmax=True)
    wrong = quats_about_y([0, 0, 0, 0])
    q = b.accessor(wrong, sparse=([1, 3], quats_about_y([50, 170])))
    b.animation([(0, "rotation", t, q, "LINEAR")])
    scene = tk.load(b.write(tmp_path / "s.glb"))
    got = scene.animations[0].channels[0].track.values
    assert max_angle_deg(got, quats_about_y([0, 50, 0, 170])) < 1e-5


def test_sparse_weights_without_buffer_view(tmp_path):
    b = Builder()
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 0}, {"POSITION": 0}]}]}]
    b.accessor(np.zeros((3, 3)), minmax=True)
    b.node(name="morph", mesh=0)
    t = b.accessor([0.0, 1.0], minmax=True)
    w = b.accessor(np.zeros(4), no_view=True, sparse=([1, 2], [0.5, 0.25]))
    b.animation([(0, "weights", t, w, "LINEAR")])
    scene = tk.load(b.write(tmp_path / "w.glb"))
    ch = scene.animations[0].channels[0]
    assert ch.path == "weights"
    assert ch.track.values.tolist() == [[0.0, 0.5], [0.25, 0.0]]


def test_every_channel_path_and_pointer_targets(tmp_path):
    b = Builder()
    b.node(name="a")
    b.node(name="b")
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}]
    b.doc["extensionsUsed"] = ["KHR_animation_pointer"]
    t = b.accessor(TIMES, minmax=True)
    q = b.accessor(quats_about_y(DEG))
    v = b.accessor(np.arange(12.0).reshape(4, 3))
    c = b.accessor(np.tile([1.0, 0.5, 0.25, 1.0], (4, 1)))
    b.animation([(0, "rotation", t, q, "LINEAR"), (0, "translation", t, v, "STEP"),
                 (1, "scale", t, v, "LINEAR"), ("/nodes/1/rotation", None, t, q, "LINEAR"),
                 ("/materials/0/pbrMetallicRoughness/baseColorFactor", None, t, c, "LINEAR")])
    scene = tk.load(b.write(tmp_path / "p.glb"))
    anim = scene.animations[0]
    got = [(c.node, c.path, c.pointer, c.track.interpolation) for c in anim.channels]
    assert got == [(0, "rotation", None, "LINEAR"), (0, "translation", None, "STEP"),
                   (1, "scale", None, "LINEAR"), (1, "rotation", "/nodes/1/rotation", "LINEAR")]
    (p,) = anim.passthrough
    assert p.target == "/materials/0/pbrMetallicRoughness/baseColorFactor"
    assert p.where == "/animations/0/channels/4"


def test_cubicspline_layout(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0, 3.0], minmax=True)
    # Per key: in-tangent, value, out-tangent.
    data = np.arange(27.0).reshape(9, 3)
    o = b.accessor(data)
    b.animation([(0, "translation", t, o, "CUBICSPLINE")])
    tr = tk.load(b.write(tmp_path / "c.glb")).animations[0].channels[0].track
    assert tr.in_tangents.tolist() == data[0::3].tolist()
    assert tr.values.tolist() == data[1::3].tolist()
    assert tr.out_tangents.tolist() == data[2::3].tolist()


def test_cubicspline_weights_grouped_layout(tmp_path):
    b = Builder()
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 0}] * 2}]}]
    b.accessor(np.zeros((3, 3)), minmax=True)
    b.node(name="m", mesh=0)
    t = b.accessor([0.0, 1.0], minmax=True)
    # Per key: all in-tangents (2), then all values (2), then all out-tangents (2).
    o = b.accessor(np.array([1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12], dtype=float))
    b.animation([(0, "weights", t, o, "CUBICSPLINE")])
    tr = tk.load(b.write(tmp_path / "cw.glb")).animations[0].channels[0].track
    assert tr.in_tangents.tolist() == [[1, 2], [7, 8]]
    assert tr.values.tolist() == [[3, 4], [9, 10]]
    assert tr.out_tangents.tolist() == [[5, 6], [11, 12]]


def _broken(tmp_path, mutate):
    path = rotation_file(tmp_path, "broken.gltf", "external")
    doc = json.loads(path.read_text())
    mutate(doc)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("mutate,pointer,text", [
    (lambda d: d["animations"][0]["samplers"][0].update(output=99), "/animations/0/samplers/0/output",
     "accessor 99 does not exist (2 accessors)"),
    (lambda d: d["animations"][0]["channels"][0].update(sampler=5), "/animations/0/channels/0/sampler",
     "sampler 5 does not exist (1 samplers)"),
    (lambda d: d["accessors"][1].update(count="many"), "/accessors/1/count", "expected an integer"),
    (lambda d: d["accessors"][1].update(count=10 ** 12), "/accessors/1/count", "too large"),
    (lambda d: d["nodes"][0].update(rotation=[0, 0, "x", 1]), "/nodes/0/rotation", "expected 4"),
    (lambda d: d.update(animations={"a": 1}), "/animations", "expected an array"),
    (lambda d: d["animations"][0]["channels"][0]["target"].update(node=7), "/animations/0/channels/0/target/node",
     "does not exist"),
    (lambda d: d["accessors"][1].update(count=40), "/accessors/1", "runs past the end"),
    (lambda d: d["accessors"][1].update(type="VEC3"), "/accessors/1", "invalid output format"),
    (lambda d: d["animations"][0]["samplers"][0].update(interpolation="BEZIER"),
     "/animations/0/samplers/0/interpolation", "unknown interpolation"),
    (lambda d: d["buffers"][0].update(uri="missing.bin"), "/buffers/0/uri", "cannot read"),
    (lambda d: d["asset"].update(version="1.0"), "/asset/version", "not supported"),
    # json.loads keeps huge integers exact; float64 cannot hold them.
    (lambda d: d["nodes"][0].update(translation=[10 ** 400, 0, 0]), "/nodes/0/translation", "too large"),
    (lambda d: d["nodes"][0].update(matrix=[1] * 15 + [10 ** 400]), "/nodes/0/matrix", "too large"),
])
def test_bad_input_names_file_and_pointer(tmp_path, mutate, pointer, text):
    path = _broken(tmp_path, mutate)
    with pytest.raises(InputError) as info:
        tk.load(path)
    err = info.value
    assert err.file == str(path) and err.where == pointer and text in err.message
    assert str(err).startswith(f"{path}: {pointer}: ")


def test_non_increasing_times_are_an_input_error(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0, 0.5, 2.0], minmax=True)
    q = b.accessor(quats_about_y(DEG))
    b.animation([(0, "rotation", t, q, "LINEAR")])
    with pytest.raises(InputError, match=r"/accessors/0: .*increase strictly"):
        tk.load(b.write(tmp_path / "t.glb"))


@pytest.mark.parametrize("content,text", [(b"", "invalid JSON"), (b"{not json", "invalid JSON"),
                                          (b"[1, 2]", "not a JSON object"), (b"glTF\x02\x00\x00\x00", "truncated")])
def test_garbage_files(tmp_path, content, text):
    path = tmp_path / ("x.glb" if content.startswith(b"glTF") else "x.gltf")
    path.write_bytes(content)
    with pytest.raises(InputError, match=text):
        tk.load(path)


def test_mapped_bin_chunk(tmp_path, monkeypatch):
    """A BIN chunk from MAP_MIN_BYTES up is a view of a memory map (POSIX): it reads the same,
    keeps the data it had when another file is renamed over the input (as --in-place does),
    and a range past the end of the file is not mapped (the reader reads, and reports a
    chunk cut short as it always has)."""
    import os

    from tweenkit.io.gltf import document as gltf_document

    monkeypatch.setattr(gltf_document, "MAP_MIN_BYTES", 64)
    path = rotation_file(tmp_path)
    read = tk.load(path).animations[0].channels[0].track.values.copy()
    scene = tk.load(path)
    assert isinstance(scene.document.glb_blob, memoryview) == (os.name == "posix")
    other = tmp_path / "other.glb"
    other.write_bytes(path.read_bytes().replace(b"spinner", b"spunner"))
    os.replace(other, path)
    assert np.array_equal(scene.animations[0].channels[0].track.values, read)
    size = path.stat().st_size
    with path.open("rb") as f:
        assert gltf_document._mapped(f, size - 64, 65) is None
        assert (gltf_document._mapped(f, size - 64, 64) is not None) == (os.name == "posix")


def test_zero_length_rotation_key(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0], minmax=True)
    q = b.accessor(np.array([[0, 0, 0, 1.0], [0, 0, 0, 0]]))
    b.animation([(0, "rotation", t, q, "LINEAR")])
    with pytest.raises(InputError, match="/accessors/1: rotation key 1 is a zero-length quaternion"):
        tk.load(b.write(tmp_path / "z.glb"))


# ---------------------------------------------------------------------------------------------
# The reader's vectorized passes and its one-at-a-time checked path must agree exactly: the
# fast passes handle the common case, and everything unusual falls back to the checked code.

from tweenkit.io.gltf import accessors as A  # noqa: E402
from tweenkit.io.gltf import read as R  # noqa: E402


def _describe(scene) -> list:
    """Everything a Scene holds that the two paths produce, arrays with dtype, shape and bytes."""
    def arr(a):
        return None if a is None else (a.dtype.str, a.shape, np.ascontiguousarray(a).tobytes())

    out = [(n.index, n.name, n.parent, n.children, arr(n.translation), arr(n.rotation), arr(n.scale),
            arr(n.matrix), n.mesh, n.skin, n.morph_targets) for n in scene.nodes]
    tracks = [c.track for a in scene.animations for c in a.channels]
    for a in scene.animations:
        out.append((a.name, a.index, [(p.where, p.target, p.reason) for p in a.passthrough]))
        for c in a.channels:
            t = c.track
            out.append((c.node, c.path, c.where, c.pointer, c.source, arr(t.times), arr(t.values), t.interpolation,
                        t.rotation, arr(t.in_tangents), arr(t.out_tangents), sorted(t.meta.items())))
    first = {}
    out.append([first.setdefault(id(t.times), i) for i, t in enumerate(tracks)])  # shared time arrays
    return out


def _checked_only(monkeypatch):
    """Send the reader down its one-at-a-time path everywhere."""
    monkeypatch.setattr(R, "_nodes_fast", lambda doc: None)
    monkeypatch.setattr(R, "_input_times", lambda doc, order: None)
    monkeypatch.setattr(R, "_output_values", lambda doc, specs, nodes: None)
    monkeypatch.setattr(R.GltfDocument, "_simple", lambda self, index, float32: None)


def _big_scene(tmp_path, mutate=None):
    """More than FEW_NODES nodes and FEW_ACCESSORS accessors, with shared inputs and outputs,
    every interpolation, weights, normalized and strided outputs, single-key and non-unit keys."""
    b = Builder()
    count = R.FEW_NODES + 8
    for i in range(count):
        b.node(name=f"n{i}", translation=[0.0, 0.5, 0.0], **({"children": [i + 1]} if i % 5 and i + 1 < count else {}))
    b.doc["meshes"] = [{"primitives": [{"attributes": {}, "targets": [{}, {}]}]}]
    b.doc["nodes"][3]["mesh"] = 0
    t = b.accessor(TIMES, minmax=True)
    one = b.accessor([0.5])
    channels = []
    for i in range(A.FEW_ACCESSORS + 4):
        n = i % (R.FEW_NODES + 8)
        kind = i % 6
        if kind == 0:
            channels.append((n, "rotation", t, b.accessor(quats_about_y(DEG + i)), "LINEAR"))
        elif kind == 1:
            channels.append((n, "rotation", t, b.accessor(quats_about_y(DEG) * 1.01, dtype="i2", normalized=True),
                             "STEP"))
        elif kind == 2:
            channels.append((n, "translation", b.accessor(TIMES + i, minmax=True),
                             b.accessor(np.arange(12.0).reshape(4, 3), stride=16), "LINEAR"))
        elif kind == 3:
            channels.append((n, "scale", one, b.accessor([[1.0, 2.0, 3.0]]), "LINEAR"))
        elif kind == 4:
            channels.append((3, "weights", t, b.accessor(np.linspace(0, 1, 8)), "LINEAR"))
        else:
            channels.append((n, "rotation", t, b.accessor(np.tile(quats_about_y(DEG), (3, 1)) * 0.5), "CUBICSPLINE"))
    b.animation(channels)
    b.doc["animations"][0]["samplers"].append(dict(b.doc["animations"][0]["samplers"][0]))
    b.doc["animations"][0]["channels"].append({"sampler": 0, "target": {"node": 1, "path": "rotation"}})
    if mutate:
        mutate(b)
    return b.write(tmp_path / "big.glb")


def test_fast_and_checked_paths_give_the_same_scene(tmp_path, monkeypatch):
    path = _big_scene(tmp_path)
    doc = R.load_document(path)
    nodes = R._nodes_fast(doc)
    assert nodes is not None and not doc.few_accessors()  # the file takes the vectorized passes
    specs = R._animations(doc, len(nodes))[1]
    R._check_inputs(doc, specs)
    assert R._output_values(doc, specs, nodes) is not None
    fast = _describe(tk.load(path))
    _checked_only(monkeypatch)
    assert _describe(tk.load(path)) == fast


@pytest.mark.parametrize("mutate", [
    lambda b: b.doc["accessors"][1].update(count=2),                           # output count
    lambda b: b.doc["accessors"][2].update(type="VEC3"),                       # output format
    lambda b: b.doc["nodes"][7].update(children=[2]),                          # two parents
    lambda b: b.doc["nodes"][9].update(children=[9]),                          # a loop
    lambda b: b.doc["nodes"][4].update(translation=[0, 0, float("nan")]),      # rest transform
    lambda b: b.doc["bufferViews"][2].update(byteLength=3),                    # view too short
    lambda b: b.doc["animations"][0]["samplers"][5].update(input=999),         # unresolved input
    lambda b: b.blob.__setitem__(slice(0, 4), np.float32(np.nan).tobytes()),   # NaN time
    lambda b: b.blob.__setitem__(slice(8, 12), np.float32(-1).tobytes()),      # decreasing times
])
def test_fast_and_checked_paths_raise_the_same_error(tmp_path, monkeypatch, mutate):
    path = _big_scene(tmp_path, mutate)
    with pytest.raises(InputError) as fast:
        tk.load(path)
    _checked_only(monkeypatch)
    with pytest.raises(InputError) as checked:
        tk.load(path)
    assert str(fast.value) == str(checked.value) and fast.value.where == checked.value.where


def test_layout_table_and_plain_checks_agree(tmp_path):
    """Layout (numpy, many accessors) and plain (Python, a few) classify every accessor alike."""
    from helpers import corpus_gltf_files

    raws = [R.load_document(p).raw for p in corpus_gltf_files()[:12]]
    raws.append(R.load_document(_big_scene(tmp_path)).raw)
    odd = json.loads(json.dumps(raws[-1]))
    for i, value in enumerate([True, -1, 2 ** 70, 1.0, None, "x", 10 ** 12]):
        odd["accessors"][i]["count" if i % 2 else "byteOffset"] = value
        odd["bufferViews"][i + 8]["byteStride" if i % 2 else "buffer"] = value
    odd["accessors"][9]["sparse"] = None
    odd["accessors"][10] = []
    odd["bufferViews"][11] = "view"
    raws.append(odd)
    for raw in raws:
        lay = A.Layout(raw)
        assert [lay.one(i) for i in range(lay.n)] == [A.plain(raw, i) for i in range(lay.n)]


@pytest.mark.parametrize("edit,pointer", [
    (lambda t: t[:-1] + ', "animations": []}', "/animations"),
    (lambda t: t.replace('"path": "rotation"', '"path": "rotation", "path": "scale"', 1),
     "/animations/0/channels/0/target/path"),
    (lambda t: t.replace('{"version": "2.0"', '{"a/b~": 1, "a/b~": 2, "version": "2.0"', 1), "/asset/a~1b~0"),
])
def test_a_key_twice_in_one_object_is_refused_at_its_pointer(tmp_path, edit, pointer):
    from helpers import rotation_file

    path = rotation_file(tmp_path)
    path.write_text(edit(json.dumps(json.loads(path.read_text()))))
    with pytest.raises(InputError) as info:
        tk.load(path)
    assert info.value.where == pointer and "appears twice" in info.value.message


@pytest.mark.parametrize("second", [0x4E4F534A, 0x004E4942])
def test_a_second_glb_chunk_of_a_kind_is_refused(tmp_path, second):
    import struct

    js = b'{"asset": {"version": "2.0"}}   '
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", 4, 0x004E4942) + b"\0" * 4
    body += struct.pack("<II", 4 if second == 0x004E4942 else len(js), second) + (b"\0" * 4 if second == 0x004E4942 else js)
    path = tmp_path / "two.glb"
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    kind = "JSON" if second == 0x4E4F534A else "BIN"
    with pytest.raises(InputError, match=f"second {kind} chunk"):
        tk.load(path)
