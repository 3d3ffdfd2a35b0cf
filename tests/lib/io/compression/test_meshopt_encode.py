"""The meshopt encoder (io/compression/meshopt_encode, meshopt_filter_encode, meshopt_track):
its streams round-trip through tweenkit's decoder (hypothesis, every stride and bit depth),
equal meshoptimizer's own encoder byte for byte (npm, tests/validator/meshopt.mjs), decode
with meshoptimizer's decoder to the values the encoder reports, and a glTF written with
them passes the Khronos validator and reads back through tweenkit."""
from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import meshopt_oracle, run_validator
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tweenkit.errors import UsageError
from tweenkit.io.compression import meshopt as M
from tweenkit.io.compression import meshopt_filter_encode as F
from tweenkit.io.compression import meshopt_track as T
from tweenkit.io.compression.meshopt_encode import encode_attributes
from tweenkit.io.gltf.document import load_document

STRIDES = list(range(4, 257, 4))


def _elements(rng, count: int, stride: int, kind: int) -> np.ndarray:
    """Bytes of three characters: random (8-bit groups), slowly varying (2- and 4-bit
    groups with escapes, ties between them) and constant runs (all-zero groups)."""
    if kind == 0:
        return rng.integers(0, 256, (count, stride), dtype=np.uint8)
    if kind == 1:
        return (np.cumsum(rng.integers(-6, 7, (count, stride)), axis=0) % 256).astype(np.uint8)
    return np.repeat(rng.integers(0, 256, ((count + 39) // 40, stride), dtype=np.uint8), 40, axis=0)[:count]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(count=st.integers(1, 700), stride=st.sampled_from(STRIDES), kind=st.integers(0, 2),
       seed=st.integers(0, 2**32 - 1))
def test_attributes_round_trip(count, stride, kind, seed):
    data = _elements(np.random.default_rng(seed), count, stride, kind)
    stream = encode_attributes(data)
    assert stream[0] == 0xA0 and len(stream) >= M.min_attributes_size(count, stride, 0)
    assert M.decode(stream, count, stride, "ATTRIBUTES").reshape(count, stride).tolist() == data.tolist()


def test_smooth_data_is_smaller_than_raw():
    t = (np.arange(1200) / 30).astype(np.float32).reshape(-1, 1)  # 30 fps, 40 s: a uniform time track
    assert len(encode_attributes(t.view(np.uint8).reshape(-1, 4))) < 0.7 * t.nbytes
    steps = np.repeat(np.arange(30, dtype=np.float32), 40).reshape(-1, 1)  # held keys: runs of zero deltas
    assert len(encode_attributes(steps.view(np.uint8).reshape(-1, 4))) < 0.2 * steps.nbytes


def _unit(rng, n):
    q = rng.normal(size=(n, 4))
    return (q / np.linalg.norm(q, axis=1)[:, None]).astype(np.float32)


@settings(max_examples=60, deadline=None)
@given(bits=st.integers(4, 16), seed=st.integers(0, 2**32 - 1))
def test_quaternion_filter_error_is_bounded_by_its_bits(bits, seed):
    q = _unit(np.random.default_rng(seed), 64)
    f = F.quaternion(q, bits)
    assert f.filter == "QUATERNION" and f.data.shape == (64, 8)
    stored = M.decode(encode_attributes(f.data), 64, 8, "ATTRIBUTES", "QUATERNION").view("<i2").reshape(64, 4)
    assert np.allclose(stored / 32767, f.decoded, atol=1e-7)
    # Each stored component is within half a step of (2^(bits-1) - 1) over sqrt(2) of the truth;
    # the rebuilt largest one (and the 16-bit output rounding) adds a little.
    err = np.minimum(np.abs(f.decoded - q).max(axis=1), np.abs(f.decoded + q).max(axis=1))
    step = np.sqrt(0.5) / ((1 << (bits - 1)) - 1)
    assert err.max() <= 2 * step + 2 / 32767


@settings(max_examples=80, deadline=None)
@given(bits=st.integers(1, 24), mode=st.sampled_from(F.EXP_MODES), width=st.integers(1, 5),
       seed=st.integers(0, 2**32 - 1))
def test_exponential_filter_error_is_half_a_mantissa_step(bits, mode, width, seed):
    rng = np.random.default_rng(seed)
    v = (rng.normal(size=(40, width)) * np.exp2(rng.integers(-30, 30, (40, 1)))).astype(np.float32)
    v[::7] = 0
    f = F.exponential(v, bits, mode)
    stored_exp = f.data.view("<i4") >> 24
    assert (np.abs(f.decoded.astype(np.float64) - v) <= np.exp2(stored_exp.astype(np.float64) - 1)).all()
    if mode == "shared_vector":
        assert (stored_exp == stored_exp[:, :1]).all()
    if mode == "shared_component":
        assert (stored_exp == stored_exp[:1]).all()
    # and the mantissa takes no more than its bits (sign included)
    assert (np.abs(f.decoded) <= np.exp2(stored_exp.astype(np.float64) + bits - 1)).all()


@pytest.mark.parametrize("stride", [4, 8])
def test_octahedral_filter_gives_the_direction_back(stride):
    rng = np.random.default_rng(5)
    n = rng.normal(size=(100, 4)).astype(np.float32)
    n[:, :3] /= np.linalg.norm(n[:, :3], axis=1)[:, None]
    n[:, 3] = np.sign(n[:, 3])
    bits = 8 if stride == 4 else 14
    f = F.octahedral(n, bits, stride)
    assert np.abs(f.decoded[:, :3] - n[:, :3]).max() < 4 / (1 << (bits - 1))
    assert f.decoded[:, 3].tolist() == n[:, 3].tolist()


@pytest.mark.parametrize("call, text", [
    (lambda: F.quaternion(np.zeros((2, 4)), 12), "length 0"),
    (lambda: F.quaternion(np.eye(4), 3), "bits must be an integer from 4 to 16"),
    (lambda: F.quaternion(np.eye(4), 17), "bits must be an integer from 4 to 16"),
    (lambda: F.exponential(np.array([[1.0, np.nan]]), 8), "finite"),
    (lambda: F.exponential(np.ones((2, 2)), 25), "from 1 to 24"),
    (lambda: F.exponential(np.ones((2, 2)), 8, "shared"), "mode must be one of"),
    (lambda: F.octahedral(np.ones((2, 4)), 9, 4), "from 2 to 8"),
    (lambda: encode_attributes(np.zeros((3, 6), np.uint8)), "multiple of 4"),
    (lambda: encode_attributes(np.zeros((0, 4), np.uint8)), "count >= 1"),
    (lambda: T.encode_track("position", np.ones((2, 3)), 8), "no meshopt encoding"),
])
def test_bad_arguments_are_usage_errors(call, text):
    with pytest.raises(UsageError, match=text):
        call()


# --- against meshoptimizer (npm) ---------------------------------------------------------------

@pytest.mark.external
def test_streams_equal_meshoptimizers():
    rng = np.random.default_rng(7)
    jobs, mine = [], []
    shapes = [(count, stride) for count in (1, 17, 300) for stride in STRIDES]  # every stride
    shapes += [(count, stride) for count in (15, 16, 255, 256, 257, 1000, 3000) for stride in (4, 8, 12, 16, 36, 100)]
    for count, stride in shapes:
        data = _elements(rng, count, stride, (count + stride // 4) % 3)
        jobs.append({"op": "encode", "data": data.tobytes(), "count": count, "stride": stride,
                     "mode": "ATTRIBUTES", "version": 0})
        mine.append(encode_attributes(data))
    for (job, ref), stream in zip(zip(jobs, meshopt_oracle(jobs)), mine):
        assert ref["data"] == stream, (job["count"], job["stride"])


@pytest.mark.external
def test_filters_equal_meshoptimizers():
    rng = np.random.default_rng(8)
    q = _unit(rng, 3000)
    v = (rng.normal(size=(300, 3)) * np.exp(rng.normal(size=(300, 1)) * 5)).astype(np.float32)
    v[::5, 1] = 0  # a zero shares its exponent without raising it
    v[::11, 2] = -0.0
    v[::13] = 0
    v[::17, 0] = 1e-40  # a denormal
    n = rng.normal(size=(300, 4)).astype(np.float32)
    n[:, :3] /= np.linalg.norm(n[:, :3], axis=1)[:, None]
    jobs, mine = [], []
    for bits in range(4, 17):
        jobs.append({"op": "filter", "kind": "quat", "floats": q.ravel().tolist(), "count": len(q), "stride": 8,
                     "bits": bits})
        mine.append(F.quaternion(q, bits))
    npm_modes = {"separate": "Separate", "shared_vector": "SharedVector", "shared_component": "SharedComponent",
                 "clamped": "Clamped"}
    for bits in range(1, 25):
        for mode in F.EXP_MODES:
            jobs.append({"op": "filter", "kind": "exp", "floats": v.ravel().tolist(), "count": len(v), "stride": 12,
                         "bits": bits, "mode": npm_modes[mode]})
            mine.append(F.exponential(v, bits, mode))
    for stride, top in ((4, 8), (8, 16)):
        for bits in range(2, top + 1):
            jobs.append({"op": "filter", "kind": "oct", "floats": n.ravel().tolist(), "count": len(n),
                         "stride": stride, "bits": bits})
            mine.append(F.octahedral(n, bits, stride))
    for (job, ref), f in zip(zip(jobs, meshopt_oracle(jobs)), mine):
        assert ref["data"] == f.data.tobytes(), (job["kind"], job["bits"], job["stride"], job.get("mode"))


@pytest.mark.external
def test_meshoptimizer_decodes_tracks_to_the_reported_values():
    rng = np.random.default_rng(9)
    t = np.arange(0, 300) / 30.0
    views = [T.encode_times(t), T.encode_times(t, 23), T.encode_track("translation", rng.normal(size=(300, 3)), 14),
             T.encode_track("scale", 1 + rng.random((300, 3)), 10), T.encode_track("weights", rng.random(600), 12)]
    views += [T.encode_track("rotation", _unit(rng, 300), bits) for bits in (4, 8, 12, 16)]
    jobs = [{"op": "decode", "data": v.stream, "count": v.count, "stride": v.stride, "mode": "ATTRIBUTES",
             "filter": v.filtered.filter} for v in views]
    for v, ref in zip(views, meshopt_oracle(jobs)):
        out = np.frombuffer(ref["data"], np.uint8).reshape(v.count, v.stride)
        values = (np.maximum(out.view("<i2") / 32767, -1) if v.normalized else out.view("<f4"))
        # the QUATERNION filter's float32 maths may differ from meshoptimizer's SIMD path by 1 in 32767
        assert np.abs(values - v.decoded).max() <= (1.01 / 32767 if v.normalized else 0), v.filtered.filter


def _animated_gltf(tmp_path, fallback_data=False, bits=12):
    """A .gltf + .bin: node ``arm`` with rotation, translation and scale channels sharing one
    time track, every sampler's data compressed, parents in a placeholder fallback buffer
    or (``fallback_data``) in a second .bin holding the decoded data."""
    rng = np.random.default_rng(11)
    keys = 90
    t = np.arange(keys) / 30.0
    angle = np.linspace(0, np.pi, keys)
    rot = np.stack([np.zeros(keys), np.sin(angle / 2), np.zeros(keys), np.cos(angle / 2)], axis=1)
    views = [T.encode_times(t), T.encode_track("rotation", rot, bits),
             T.encode_track("translation", np.cumsum(rng.normal(size=(keys, 3)), axis=0), 16),
             T.encode_track("scale", 1 + 0.1 * np.sin(angle)[:, None].repeat(3, 1), 12)]
    data, plain = bytearray(), bytearray() if fallback_data else None
    layout = T.Layout(data, fallback_data=plain)
    doc = {"asset": {"version": "2.0"}, "extensionsUsed": [T.EXTENSION],
           "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"name": "arm"}],
           "bufferViews": [layout.add(v) for v in views],
           "accessors": [v.accessor(i) for i, v in enumerate(views)],
           "animations": [{"name": "wave",
                           "samplers": [{"input": 0, "output": i, "interpolation": "LINEAR"} for i in (1, 2, 3)],
                           "channels": [{"sampler": k, "target": {"node": 0, "path": p}}
                                        for k, p in enumerate(("rotation", "translation", "scale"))]}]}
    doc["buffers"] = [{"uri": "f.bin", "byteLength": len(data)}, layout.fallback_buffer()]
    (tmp_path / "f.bin").write_bytes(bytes(data))
    if fallback_data:
        doc["buffers"][1]["uri"] = "plain.bin"
        (tmp_path / "plain.bin").write_bytes(bytes(plain))
    else:
        doc["extensionsRequired"] = [T.EXTENSION]
    path = tmp_path / "f.gltf"
    path.write_text(json.dumps(doc))
    return path, views


@pytest.mark.parametrize("fallback_data", [False, True])
def test_a_written_file_reads_back_through_tweenkit(tmp_path, fallback_data):
    path, views = _animated_gltf(tmp_path, fallback_data)
    doc = load_document(path)
    for i, v in enumerate(views):
        got = doc.accessor(i, float32=True)
        # tweenkit divides normalized shorts in float64, the encoder reports float32
        assert np.abs(np.asarray(got).reshape(v.decoded.shape) - v.decoded).max() <= 1e-7
    if fallback_data:  # the plain copy is the same bytes the compressed views decode to
        plain = (tmp_path / "plain.bin").read_bytes()
        for view, v in zip(json.loads(path.read_text())["bufferViews"], views):
            assert plain[view["byteOffset"]:view["byteOffset"] + view["byteLength"]] == v.filtered.output.tobytes()


@pytest.mark.external
@pytest.mark.parametrize("fallback_data", [False, True])
def test_a_written_file_passes_the_khronos_validator(tmp_path, fallback_data):
    # The validator does not know the extension (an info): with a placeholder it checks the
    # JSON; with the decoded data in the fallback buffer it checks the data too (increasing
    # times, min/max, unit quaternions).
    path, views = _animated_gltf(tmp_path, fallback_data)
    report = run_validator([path])[str(path)]
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]
    doc = json.loads(path.read_text())
    blob = (tmp_path / "f.bin").read_bytes()
    jobs = []
    for view in doc["bufferViews"]:
        x = view["extensions"][T.EXTENSION]
        jobs.append({"op": "decode", "data": blob[x["byteOffset"]:x["byteOffset"] + x["byteLength"]],
                     "count": x["count"], "stride": x["byteStride"], "mode": x["mode"],
                     "filter": x.get("filter", "NONE")})
    for v, ref in zip(views, meshopt_oracle(jobs)):
        out = np.frombuffer(ref["data"], np.uint8).reshape(v.count, v.stride)
        values = np.maximum(out.view("<i2") / 32767, -1) if v.normalized else out.view("<f4")
        assert np.abs(values - v.decoded).max() <= (1.01 / 32767 if v.normalized else 0)
