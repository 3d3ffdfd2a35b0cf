"""Compact output (tweenkit.operations.compact, ``reduce --compact``): the bounds hold on the
file as written, read back by tweenkit and decoded by meshoptimizer's own decoder; the bits
chosen are the fewest the key budget allows; the verification repairs a plan that misses;
the written file passes the Khronos validator and is smaller than the float32 reduction."""
from __future__ import annotations


import numpy as np
import pytest
from helpers import CORPUS, glb_parts, make_scene, meshopt_oracle

from tweenkit.io import load, save
from tweenkit.io.gltf.document import load_document
from tweenkit.io.compression import meshopt_precision
from tweenkit.io.compression import meshopt_track as MT
from tweenkit.measurement.metrics import measure
from tweenkit.operations import compact as C
from tweenkit.operations.reduce import ReduceOptions, reduce_scene


def animation_bytes(path) -> int:
    """Bytes of the bufferViews samplers use (compressed length for meshopt views)."""
    return meshopt_precision.animation_bytes(load_document(path))


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compact")
    return make_scene(tmp, "take.glb", "--nodes", "6", "--keys", "240", "--duration", "4", "--flips",
                      "--translations")


def _worst(report, path):
    vals = [c.max_angle_deg if path == "rotation" else c.max_value_error
            for c in report.channels if c.path == path]
    return max(vals) if vals else 0.0


def test_the_bounds_hold_on_the_written_file(tmp_path, take, validate):
    opts = ReduceOptions.bounded(max_angle_deg=0.1, max_translation=1e-3, compact=True)
    scene = load(take)
    new, summary = C.compact_scene(scene, opts)
    out = tmp_path / "c.glb"
    save(new, out)
    d, _ = glb_parts(out)
    assert "EXT_meshopt_compression" in d["extensionsRequired"]
    assert d["buffers"][1]["extensions"]["EXT_meshopt_compression"]["fallback"] is True
    back = measure(scene, load(out), skinned=False)
    assert _worst(back, "rotation") <= 0.1
    assert _worst(back, "translation") <= 1e-3
    assert validate([out])[str(out)]["numErrors"] == 0
    # every channel says how it is stored and what error it reached
    stored = [c for c in summary.channels if c.storage is not None]
    assert stored and all(c.storage.error is not None for c in stored)
    assert {c.storage.filter for c in stored if c.path == "rotation"} <= {"QUATERNION", "NONE"}
    # room for another decoder's one-unit rounding of the QUATERNION filter
    assert all(c.storage.error + C.DECODER_SLACK_DEG <= 0.1 for c in stored if c.storage.filter == "QUATERNION")
    assert summary.max_error("rotation") == pytest.approx(_worst(back, "rotation"), rel=1e-6, abs=1e-9)
    assert summary.stored_bytes == animation_bytes(out)


def test_compact_is_smaller_than_the_float_reduction(tmp_path, take):
    scene = load(take)
    plain, _ = reduce_scene(scene, ReduceOptions.bounded(max_angle_deg=0.1, max_translation=1e-3))
    small, _ = C.compact_scene(scene, ReduceOptions.bounded(max_angle_deg=0.1, max_translation=1e-3, compact=True))
    save(plain, tmp_path / "p.glb")
    save(small, tmp_path / "s.glb")
    assert animation_bytes(tmp_path / "s.glb") < 0.6 * animation_bytes(tmp_path / "p.glb")


def test_each_rotation_takes_the_fewest_bits_its_key_budget_allows(take):
    scene = load(take)
    opts = ReduceOptions.bounded(max_angle_deg=0.2, compact=True)
    reduced, summary = reduce_scene(scene, ReduceOptions.bounded(max_angle_deg=0.2 * C.key_share(0.2)))
    errs = {(c.animation_index, c.node_index, c.path): c.max_error for c in summary.channels}
    plan = C._initial_plan(reduced, errs, opts)
    checked = 0
    for a in reduced.animations:
        for i, c in enumerate(a.channels):
            b = plan.bits.get((a.index, i))
            if c.path != "rotation" or b is None:
                continue
            v = np.asarray(c.track.values, np.float64)
            budget = (0.2 - C.DECODER_SLACK_DEG - errs[(a.index, c.node, c.path)]) * C.KEY_MARGIN
            assert C._key_errors("rotation", v, MT.encode_track("rotation", v, b).decoded).max() <= budget
            if b > C.ROTATION_BITS[0]:
                assert C._key_errors("rotation", v, MT.encode_track("rotation", v, b - 1).decoded).max() > budget
            checked += 1
    assert checked >= 3


def test_the_verification_repairs_a_plan_that_misses(tmp_path, take, monkeypatch):
    # A key budget far too loose: the first plan misses, the measured rounds add bits.
    monkeypatch.setattr(C, "KEY_MARGIN", 4.0)
    scene = load(take)
    new, summary = C.compact_scene(scene, ReduceOptions.bounded(max_angle_deg=0.05, compact=True))
    assert "in 1 measure(s)" not in summary.notes[-1]
    save(new, tmp_path / "r.glb")
    assert _worst(measure(scene, load(tmp_path / "r.glb"), skinned=False), "rotation") <= 0.05


def test_the_world_space_bound_alone_holds(tmp_path, take):
    scene = load(take)
    new, summary = C.compact_scene(scene, ReduceOptions.bounded(max_distance=0.002, compact=True))
    save(new, tmp_path / "w.glb")
    back = measure(scene, load(tmp_path / "w.glb"), skinned=False)
    assert max(c.max_distance for c in back.channels) <= 0.002


@pytest.mark.external
def test_meshoptimizer_decodes_the_written_views_as_tweenkit_does(tmp_path, take):
    scene = load(take)
    new, _ = C.compact_scene(scene, ReduceOptions.bounded(max_angle_deg=0.1, max_translation=1e-3, compact=True))
    out = tmp_path / "c.glb"
    save(new, out)
    d, blob = glb_parts(out)
    jobs, mine = [], []
    doc = load_document(out)
    for i, bv in enumerate(d["bufferViews"]):
        ext = (bv.get("extensions") or {}).get("EXT_meshopt_compression")
        if not ext:
            continue
        data = blob[ext["byteOffset"]:ext["byteOffset"] + ext["byteLength"]]
        jobs.append({"op": "decode", "data": data, "count": ext["count"], "stride": ext["byteStride"],
                     "mode": ext["mode"], "filter": ext.get("filter", "NONE")})
        mine.append(bytes(doc.buffer(bv["buffer"])[bv["byteOffset"]:bv["byteOffset"] + bv["byteLength"]]))
    assert len(jobs) >= 3
    for ref, got, job in zip(meshopt_oracle(jobs), mine, jobs):
        a = np.frombuffer(ref["data"], np.uint8)
        b = np.frombuffer(got, np.uint8)
        if job["filter"] == "QUATERNION":   # float32 maths vs meshoptimizer's SIMD path: 1 in 32767
            assert np.abs(a.view("<i2").astype(int) - b.view("<i2")).max() <= 1
        else:
            assert a.tobytes() == b.tobytes(), job["filter"]


@pytest.mark.corpus
@pytest.mark.parametrize("name", ["Robot/robot.glb", "Wizard/Wizard.glb", "Girl/girl.glb"])
def test_corpus_bakes_stay_within_the_bound_and_validate(tmp_path, name, validate):
    src = CORPUS / "gltf" / name
    scene = load(src)
    new, summary = C.compact_scene(scene, ReduceOptions.bounded(compact=True))
    out = tmp_path / "c.glb"
    save(new, out)
    back = measure(scene, load(out), skinned=False)
    assert _worst(back, "rotation") <= 0.05
    assert _worst(back, "translation") <= 1e-4
    assert validate([out])[str(out)]["numErrors"] == 0
    assert animation_bytes(out) < 0.5 * animation_bytes_float(src, tmp_path)


def animation_bytes_float(src, tmp_path) -> int:
    scene = load(src)
    plain, _ = reduce_scene(scene, ReduceOptions.bounded())
    save(plain, tmp_path / "plain.glb")
    return animation_bytes(tmp_path / "plain.glb")


def test_shared_component_over_segments_equals_each_track_filtered_alone():
    from tweenkit.io.compression import meshopt_filter_encode as F

    rng = np.random.default_rng(3)
    tracks = [rng.normal(scale=s, size=(n, 3)) for s, n in ((0.01, 7), (30.0, 40), (1.0, 1))]
    starts = [0, 7, 47]
    together = F.exponential(np.concatenate(tracks), 11, "shared_component", starts)
    alone = np.concatenate([F.exponential(t, 11, "shared_component").data for t in tracks])
    assert together.data.tobytes() == alone.tobytes()
