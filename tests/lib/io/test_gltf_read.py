"""glTF reading: containers, buffers, accessor layouts and channel targets."""
from __future__ import annotations

import json

import numpy as np
import pytest

import tweenkit as tk
from gltf_builder import NORM, Builder, quats_about_y
from tweenkit import quat as Q
from tweenkit.errors import InputError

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
    from tweenkit.io import accessors as A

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
    t = b.accessor([0.0, 1.0, 1.0, 2.0], minmax=True)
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


def test_zero_length_rotation_key(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0], minmax=True)
    q = b.accessor(np.array([[0, 0, 0, 1.0], [0, 0, 0, 0]]))
    b.animation([(0, "rotation", t, q, "LINEAR")])
    with pytest.raises(InputError, match="/accessors/1: rotation key 1 is a zero-length quaternion"):
        tk.load(b.write(tmp_path / "z.glb"))
