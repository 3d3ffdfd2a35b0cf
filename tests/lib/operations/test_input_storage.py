"""Never make a compressed input bigger (tweenkit.operations.input_storage): resample and
reduce of meshopt-compressed files write their new animation compressed at the input's
precision (read back from its bytes), keep reduce's bound on the bytes written, and write
the input's animation unchanged when a reduction would store it bigger."""
from __future__ import annotations

import json

import pytest
from helpers import CORPUS, glb_parts, run_cli

import tweenkit as tk
from tweenkit.io.compression.meshopt_precision import animation_bytes, sampler_precisions
from tweenkit.io.gltf.document import load_document
from tweenkit.measurement.metrics import measure

pytestmark = pytest.mark.corpus
COMPRESSED = CORPUS / "gltf-compressed"


def _filters(path) -> set:
    return {(v.get("extensions") or {}).get("EXT_meshopt_compression", {}).get("filter", "NONE")
            for v in glb_parts(path)[0]["bufferViews"] if "extensions" in v}


def test_the_precision_is_read_back_from_the_bytes():
    cc = sampler_precisions(load_document(COMPRESSED / "robot.gltfpack-cc.glb"))
    doc, _ = glb_parts(COMPRESSED / "robot.gltfpack-cc.glb")
    paths = {(ai, ci): ch["target"]["path"] for ai, a in enumerate(doc["animations"])
             for ci, ch in enumerate(a["channels"])}
    assert {b for k, (b, _) in cc.items() if paths[k] == "rotation"} == {12}   # gltfpack's default -ar 12
    assert {b for k, (b, _) in cc.items() if paths[k] == "translation"} <= set(range(14, 17))
    c = sampler_precisions(load_document(COMPRESSED / "robot.gltfpack-c.glb"))
    assert {v for k, v in c.items() if paths.get(k) == "rotation"} == {(16, "snorm")}
    assert sampler_precisions(load_document(CORPUS / "gltf" / "Robot" / "robot.glb")) == {}


def test_resample_keeps_the_inputs_compression(tmp_path, capsys, validate):
    src = COMPRESSED / "robot.gltfpack-cc.glb"
    out = tmp_path / "r.glb"
    code, _, err = run_cli(capsys, "resample", src, "-o", out, "--fps", "24")
    assert code == 0, err
    assert "at its precision (rotation 12-bit" in err
    assert "QUATERNION" in _filters(out) and "EXT_meshopt_compression" in glb_parts(out)[0]["extensionsRequired"]
    assert validate([out])[str(out)]["numErrors"] == 0
    # against the same keys written as float32 (what resample wrote before)
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=24))
    tk.save(new, tmp_path / "float.glb")
    assert animation_bytes(load_document(out)) < 0.5 * animation_bytes(load_document(tmp_path / "float.glb"))


def test_reduce_of_a_compressed_input_keeps_its_bound_and_shrinks(tmp_path, capsys, validate):
    src = COMPRESSED / "robot.gltfpack-c.glb"
    out = tmp_path / "red.glb"
    code, _, err = run_cli(capsys, "reduce", src, "-o", out)
    assert code == 0, err
    assert "bounds checked on the decoded bytes" in err
    assert animation_bytes(load_document(out)) < animation_bytes(load_document(src))
    back = measure(tk.load(src), tk.load(out), skinned=False)
    assert back.summary["max_angle_deg"] <= 0.05
    assert validate([out])[str(out)]["numErrors"] == 0


def test_a_reduction_that_would_grow_the_file_writes_it_unchanged(tmp_path, capsys):
    src = COMPRESSED / "robot.gltfpack-cc.glb"
    out = tmp_path / "red.glb"
    code, _, err = run_cli(capsys, "reduce", src, "-o", out, "--report", tmp_path / "r.json")
    assert code == 0, err
    assert "written unchanged (exact)" in err
    assert animation_bytes(load_document(out)) == animation_bytes(load_document(src))
    report = json.loads((tmp_path / "r.json").read_text())
    assert all(c["action"] == "kept" and c["keys_out"] == c["keys_in"] for c in report["channels"])
    assert measure(tk.load(src), tk.load(out), skinned=False).summary["max_angle_deg"] == 0


def test_a_coarse_input_is_reduced_with_room_for_its_precision(tmp_path, capsys):
    # gltfpack -cc's 12-bit rotations: reduced at the full 0.05 deg bound, the channels its bits
    # do not fit went to 16 bits or float32; reduced at key_share of it, they keep 12 bits
    src = COMPRESSED / "robot.gltfpack-cc.glb"
    out = tmp_path / "rr.glb"
    code, _, err = run_cli(capsys, "resample", src, "-o", out, "--fps", "30", "--reduce", "--report",
                           tmp_path / "rr.json")
    assert code == 0, err
    note = next(ln for ln in err.splitlines() if "at its precision" in ln)
    assert "rotation 12-bit" in note and "rotation float32" not in note and "in 1 measure(s)" in note
    assert measure(tk.load(src), tk.load(out), skinned=False).summary["max_angle_deg"] <= 0.05
    # the --report measures the file as stored: within the user's bound, not the key share's
    report = json.loads((tmp_path / "rr.json").read_text())
    assert 0 < report["summary"]["max_angle_deg"] <= 0.05
