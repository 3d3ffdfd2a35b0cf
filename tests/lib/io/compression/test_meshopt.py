"""The meshopt decoder (tweenkit.io.compression.meshopt) on streams meshoptimizer's encoder made
(meshopt_samples.py), on the spec's own examples, and on hostile streams: every stream
decodes to ``count * byteStride`` bytes or raises StreamError (InputError through a
document), never anything else."""
from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import meshopt_reference
from meshopt_samples import STREAMS, raw_samples

import tweenkit as tk
from tweenkit.errors import InputError
from tweenkit.io.compression import meshopt as M

SAMPLES = raw_samples()


def _stream(name: str) -> bytes:
    return bytes.fromhex(STREAMS[name])


def _same_triangles(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal triangle lists up to a rotation of each triangle (the encoder may rotate them;
    the winding stays)."""
    a, b = a.reshape(-1, 3), b.reshape(-1, 3)
    return all(any((np.roll(x, k) == y).all() for k in range(3)) for x, y in zip(a, b))


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_samples_decode_to_their_data(name):
    raw, count, stride, mode, _, _ = SAMPLES[name]
    out = M.decode(_stream(name), count, stride, mode)
    assert out.dtype == np.uint8 and out.size == count * stride
    if mode == "TRIANGLES":
        assert _same_triangles(out.view("<u4"), np.frombuffer(raw, "<u4"))
    else:
        assert out.tobytes() == raw


def test_the_spec_example_of_4_bit_deltas():
    # Appendix A: these ten bytes hold 16 4-bit deltas, two of them escaped to whole bytes.
    group = bytes.fromhex("175ff0bc77a9210034b5")
    slots = np.zeros((1, 16), np.uint8)
    M._unpack(np.frombuffer(group, np.uint8), {1: ([], []), 2: ([], []), 8: ([], []),
                                              4: (np.array([0]), np.array([0]))}, slots)
    deltas = M._unzigzag(slots[0]).view(np.int8)
    assert deltas.tolist() == [-1, -4, -3, 26, -91, 0, -6, 6, -4, -4, 5, -5, 1, -1, 0, 0]


def test_indices_in_16_bits():
    raw, count, _, _, _, _ = SAMPLES["indices"]
    out = M.decode(_stream("indices"), count, 2, "INDICES").view("<u2")
    assert out.tolist() == (np.frombuffer(raw, "<u4") & 0xFFFF).tolist()


def test_exponential_filter():
    # 2^e * m with e in the top byte: 3 * 2^-2, -5 * 2^3, 1 * 2^0, 0.
    words = np.array([(-2 & 0xFF) << 24 | 3, 3 << 24 | (-5 & 0xFFFFFF), 1, 0], "<u4")
    out = M._exponential(words.view(np.uint8).reshape(1, 16)).view("<f4")
    assert out.reshape(-1).tolist() == [0.75, -40.0, 1.0, 0.0]


def test_quaternion_filter_rebuilds_the_largest_component():
    q = np.array([0.1, -0.2, 0.3, 0.927362], np.float64)
    q /= np.linalg.norm(q)
    # max component w (index 3) dropped; the next three cyclically are x, y, z; K = 16 bits.
    one = 32767
    stored = np.array([round(c * np.sqrt(2) * one) for c in q[:3]] + [(one & ~3) | 3], "<i2")
    out = M._quaternion(stored.view(np.uint8).reshape(1, 8)).view("<i2") / 32767.0
    assert np.abs(out - q).max() < 2 / 32767


def test_octahedral_filter_gives_unit_vectors():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    # octahedral encoding with K = 8 (one = 127), in 8-bit components
    p = v[:, :2] / np.abs(v).sum(axis=1, keepdims=True)
    neg = v[:, 2] < 0
    p[neg] = (1 - np.abs(p[neg][:, ::-1])) * np.where(p[neg] >= 0, 1, -1)
    stored = np.concatenate([np.round(p * 127), np.full((50, 1), 127), np.zeros((50, 1))], axis=1).astype("<i1")
    out = M._octahedral(stored.view(np.uint8).reshape(50, 4)).view("<i1")[:, :3] / 127.0
    cos = (out * v).sum(axis=1) / np.linalg.norm(out, axis=1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 2.0


@pytest.mark.parametrize(("args", "field"), [
    ((10, 6, "ATTRIBUTES", "NONE"), "byteStride"),      # not a multiple of 4
    ((10, 260, "ATTRIBUTES", "NONE"), "byteStride"),    # over 256
    ((10, 4, "ATTRIBUTES", "QUATERNION"), "byteStride"),
    ((10, 4, "TRIANGLES", "NONE"), "count"),            # not whole triangles
    ((9, 8, "INDICES", "NONE"), "byteStride"),
    ((9, 4, "INDICES", "OCTAHEDRAL"), "filter"),
    ((9, 4, "LINES", "NONE"), "mode"),
    ((9, 4, "ATTRIBUTES", "SPLINE"), "filter"),
    ((2 ** 40, 4, "ATTRIBUTES", "NONE"), "count"),      # more than MAX_VIEW_BYTES
])
def test_layouts_the_spec_forbids(args, field):
    with pytest.raises(M.StreamError) as e:
        M.check_layout(*args)
    assert e.value.field == field


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_truncated_and_padded_streams_are_refused(name):
    _, count, stride, mode, _, _ = SAMPLES[name]
    data = _stream(name)
    for bad in (data[:-1], data[:len(data) // 2], data[:1], b"", data + b"\0", data[:-20] + data[-19:]):
        with pytest.raises(M.StreamError):
            M.decode(bad, count, stride, mode)
    with pytest.raises(M.StreamError):
        M.decode(bytes([0x55]) + data[1:], count, stride, mode)  # unknown header


def test_a_count_the_stream_cannot_hold_is_refused_before_allocating():
    # 3 KB that claim 2**29 elements of 4 bytes (2 GiB): refused by the size check alone.
    with pytest.raises(M.StreamError, match="cannot hold"):
        M.decode(_stream("ramp_v1")[:3000], 2 ** 29, 4, "ATTRIBUTES")
    assert M.min_attributes_size(2 ** 29, 4, 1) > 2 ** 21


_FUZZ = sorted(SAMPLES)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(_FUZZ), cut=st.integers(0, 2000), flips=st.lists(
    st.tuples(st.integers(0, 2000), st.integers(0, 255)), max_size=6))
def test_fuzzed_streams_decode_or_raise_stream_error(name, cut, flips):
    _, count, stride, mode, _, _ = SAMPLES[name]
    data = bytearray(_stream(name))
    for pos, value in flips:
        data[pos % len(data)] = value
    if cut % 3 == 0:
        data = data[:cut % (len(data) + 1)]
    try:
        out = M.decode(bytes(data), count, stride, mode, "QUATERNION" if stride == 8 and cut % 5 == 0 else "NONE")
    except M.StreamError:
        return
    assert out.size == count * stride


# Through a document: one compressed animation view in a placeholder buffer.

def _compressed_file(tmp_path, edit=None, stream: bytes | None = None):
    """A .glb: node ``arm`` with 300 LINEAR rotation keys; the times are plain, the SHORT
    normalized VEC4 values (sample ``ramp_v1``; not unit quaternions: data is data) are
    one compressed ATTRIBUTES view in a placeholder fallback buffer. Returns (path, values)."""
    raw = SAMPLES["ramp_v1"][0]  # 300 elements x 8 bytes
    q = np.maximum(np.frombuffer(raw, "<i2").reshape(300, 4) / 32767.0, -1.0)
    times = np.linspace(0, 1, 300).astype("<f4")
    data = stream if stream is not None else _stream("ramp_v1")
    blob = times.tobytes() + data + b"\0" * (-len(data) % 4)
    doc = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["EXT_meshopt_compression"], "extensionsRequired": ["EXT_meshopt_compression"],
        "nodes": [{"name": "arm"}], "scenes": [{"nodes": [0]}], "scene": 0,
        "buffers": [{"byteLength": len(blob)}, {"byteLength": 2400, "extensions": {
            "EXT_meshopt_compression": {"fallback": True}}}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 1200},
            {"buffer": 1, "byteOffset": 0, "byteLength": 2400, "extensions": {"EXT_meshopt_compression": {
                "buffer": 0, "byteOffset": 1200, "byteLength": len(data), "byteStride": 8, "count": 300,
                "mode": "ATTRIBUTES"}}},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 300, "type": "SCALAR", "min": [0.0], "max": [1.0]},
            {"bufferView": 1, "componentType": 5122, "normalized": True, "count": 300, "type": "VEC4"},
        ],
        "animations": [{"name": "wave", "samplers": [{"input": 0, "output": 1}],
                        "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]}],
    }
    if edit is not None:
        edit(doc)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    glb = (struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + 8 + len(blob)) + struct.pack("<II", len(text), 0x4E4F534A)
           + text + struct.pack("<II", len(blob), 0x004E4942) + blob)
    path = tmp_path / "c.glb"
    path.write_bytes(glb)
    return path, q


def test_a_compressed_animation_reads_as_its_data(tmp_path):
    path, q = _compressed_file(tmp_path)
    scene = tk.load(path)
    values = scene.animations[0].channels[0].track.values
    assert values.shape == (300, 4)
    # the reader hands rotations on normalized; the stored rows are these directions
    np.testing.assert_allclose(values, q / np.linalg.norm(q, axis=1, keepdims=True), rtol=0, atol=1e-6)


@pytest.mark.parametrize(("edit", "pointer"), [
    (lambda d: d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"].update(byteStride=4),
     "/bufferViews/1/byteLength"),
    (lambda d: d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"].update(mode="STRIPS"),
     "/bufferViews/1/extensions/EXT_meshopt_compression/mode"),
    (lambda d: d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"].update(byteLength=99),
     "/bufferViews/1/extensions/EXT_meshopt_compression/byteLength"),
    (lambda d: d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"].update(byteOffset=10 ** 9),
     "/bufferViews/1/extensions/EXT_meshopt_compression/byteLength"),
    (lambda d: d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"].update(buffer=1),
     "/buffers/1"),
    (lambda d: d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"].pop("count"),
     "/bufferViews/1/extensions/EXT_meshopt_compression/count"),
    (lambda d: d["bufferViews"][1].update(byteStride=16), "/bufferViews/1/byteStride"),
    (lambda d: d["buffers"][1].update(byteLength=10 ** 12), "/buffers/1/byteLength"),
    (lambda d: d["bufferViews"][0].update(buffer=1), "/bufferViews/0/buffer"),
])
def test_bad_compressed_views_are_input_errors(tmp_path, edit, pointer):
    path, _ = _compressed_file(tmp_path, edit)
    with pytest.raises(InputError) as e:
        tk.load(path)
    assert e.value.where == pointer, str(e.value)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(1, 1229), flips=st.lists(st.tuples(st.integers(0, 1228), st.integers(0, 255)), max_size=4))
def test_fuzzed_compressed_files_load_or_raise_input_error(tmp_path, cut, flips):
    data = bytearray(_stream("ramp_v1")[:cut])
    for pos, value in flips:
        if data:
            data[pos % len(data)] = value
    path, _ = _compressed_file(tmp_path, lambda d: d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"]
                               .update(byteLength=len(data)), stream=bytes(data))
    try:
        tk.load(path)
    except InputError:
        pass  # one line naming the field, never another exception


# The two-pass walk (_chain in Python, _gather in numpy) against the one-step-per-group walk
# it replaced (meshopt_reference.py), on random streams of every version, group width,
# control mode and channel mode, whole and damaged.

def _both(data: bytes, count: int, stride: int):
    """(vectorized, reference): each the decoded bytes or the StreamError's (message, field)."""
    out = []
    for walk in (M._walk, meshopt_reference.walk):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(M, "_walk", walk)
            try:
                out.append(M.decode(data, count, stride, "ATTRIBUTES").tobytes())
            except M.StreamError as e:
                out.append((str(e), e.field))
    return out


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), count=st.integers(1, 700), stride=st.sampled_from([4, 8, 12, 16, 28, 64]),
       version=st.integers(0, 1), sentinels=st.sampled_from([0.0, 0.05, 0.5, 1.0]),
       damage=st.sampled_from(["none", "cut", "flip", "pad"]))
def test_the_vectorized_walk_decodes_as_the_sequential_one(seed, count, stride, version, sentinels, damage):
    rng = np.random.default_rng(seed)
    data = meshopt_reference.synthesize(rng, count, stride, version, sentinels)
    if damage == "none":
        new, ref = _both(data, count, stride)
        assert isinstance(new, bytes) and len(new) == count * stride  # well-formed: it decodes
    else:
        b = bytearray(data)
        if damage == "cut":
            b = b[:int(rng.integers(0, len(b)))]
        elif damage == "flip":
            for i in rng.integers(0, len(b), 4):
                b[i] = int(rng.integers(0, 256))
        else:
            b[-1:-1] = rng.bytes(int(rng.integers(1, 5)))
        new, ref = _both(bytes(b), count, stride)
    assert new == ref
