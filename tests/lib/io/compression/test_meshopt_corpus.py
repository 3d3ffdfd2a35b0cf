"""Meshopt-compressed files from real encoders through every command.

The corpus files (shared/corpus/gltf-compressed, gltfpack 1.3 ``-c``/``-cc`` and
glTF-Transform 4.5 ``meshopt``) and files made here by the peers from npm (gltfpack 1.3
``-c``, ``-cz`` (KHR_meshopt_compression, codec version 1), ``-cf`` (a fallback buffer
with data), ``gltf-transform meshopt``): the corpus files go through inspect, check,
gimbal and resample (exit 0 or 1), all of them through load and resample; every resampled output passes the Khronos validator with no
message its input did not have, keeps its compressed mesh views byte for byte, and
every compressed view decodes as meshoptimizer's own decoder decodes it (the oracle;
filters to one unit, as the spec allows). A compressed file's resampled keys equal its
uncompressed twin's within 0.01 degrees.
"""
from __future__ import annotations

import hashlib
import subprocess

import numpy as np
import pytest
from helpers import CORPUS, glb_parts, make_scene, meshopt_oracle, npm_peer, rotation_file, run_cli, run_validator

import tweenkit as tk
from tweenkit.io.compression import meshopt as M
from tweenkit.maths import quat as Q

COMPRESSED = CORPUS / "gltf-compressed"
CORPUS_FILES = ["AnimatedMorphCube.gltfpack-c.glb", "RiggedFigure.gltfpack-c.glb", "robot.gltfpack-c.glb",
                "robot.gltfpack-cc.glb", "robot.gt-meshopt.glb"]
ROBOT = CORPUS / "gltf" / "Robot" / "robot.glb"
#: Files the peers make here: name -> (tool, arguments after the input and output).
MADE = {"robot-cz.glb": ("gltfpack", ["-cz"]), "robot-cf.glb": ("gltfpack", ["-cf"]),
        "rigged-c.glb": ("gltfpack", ["-c"]), "rigged-gt.glb": ("gltf-transform", ["meshopt"])}
SOURCES = {"robot-cz.glb": ROBOT, "robot-cf.glb": ROBOT,
           "rigged-c.glb": CORPUS / "gltf" / "RiggedFigure" / "RiggedFigure.glb",
           "rigged-gt.glb": CORPUS / "gltf" / "RiggedFigure" / "RiggedFigure.glb"}
MAX_TWIN_DEG = 0.01


def _make(tool: str, src, out, args) -> None:
    cmd = [str(npm_peer(tool))]
    cmd += [*args, str(src), str(out)] if tool == "gltf-transform" else ["-i", str(src), "-o", str(out), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and out.exists(), proc.stderr[-2000:]


@pytest.fixture(scope="module")
def files(tmp_path_factory, corpus):
    """Every meshopt input (corpus and made here) -> its resampled output, and the
    validator's report of both."""
    d = tmp_path_factory.mktemp("meshopt")
    inputs = [COMPRESSED / n for n in CORPUS_FILES]
    for name, (tool, args) in MADE.items():
        _make(tool, SOURCES[name], d / name, args)
        inputs.append(d / name)
    outs = {}
    for src in inputs:
        out = d / "out" / src.name
        out.parent.mkdir(exist_ok=True)
        new, _ = tk.resample(tk.load(src), tk.ResampleOptions())
        tk.save(new, out)
        outs[src] = out
    return outs, run_validator([*outs, *outs.values()])


def _compressed_views(path):
    """[(view index, extension object, compressed bytes)] of a .glb whose compressed data is in its BIN chunk."""
    doc, blob = glb_parts(path)
    out = []
    for i, v in enumerate(doc.get("bufferViews", [])):
        found = M.extension(v)
        if found:
            x = found[1]
            assert x["buffer"] == 0
            out.append((i, x, blob[x.get("byteOffset", 0):x.get("byteOffset", 0) + x["byteLength"]]))
    return out


def test_every_command_reads_them(capsys, files, tmp_path):
    outs, _ = files
    # the corpus files through the CLI (the peer-made ones are read and resampled by the fixture)
    for src in [s for s in outs if s.parent == COMPRESSED]:
        for cmd in ("inspect", "check", "gimbal"):
            code, _, err = run_cli(capsys, cmd, src)
            assert code in (0, 1), (src.name, cmd, err)
        out = tmp_path / f"cli-{src.name}"  # never beside the input: the corpus is read-only
        code, _, err = run_cli(capsys, "resample", src, "-o", out)
        assert code in (0, 1) and out.is_file(), (src.name, err)


def test_outputs_add_no_validator_message(files):
    outs, reports = files
    for src, out in outs.items():
        before = {(m["code"], m["severity"]) for m in reports[str(src)]["messages"]}
        after = {(m["code"], m["severity"]) for m in reports[str(out)]["messages"]}
        assert after <= before, (src.name, sorted(after - before))
        assert reports[str(out)]["numErrors"] == 0, src.name


def test_compressed_mesh_views_pass_through_and_animation_leaves_them(files):
    outs, _ = files
    for src, out in outs.items():
        before = {hashlib.sha256(data).digest() for _, _, data in _compressed_views(src)}
        kept = _compressed_views(out)
        assert kept and {hashlib.sha256(data).digest() for _, _, data in kept} <= before, src.name
        doc, _ = glb_parts(out)
        anim = {a for an in doc["animations"] for s in an["samplers"] for a in (s["input"], s["output"])}
        anim_views = {doc["accessors"][a]["bufferView"] for a in anim}
        assert not anim_views & {i for i, _, _ in kept}, "resampled animation data is written uncompressed"
        name = M.extension(doc["bufferViews"][kept[0][0]])[0]
        fallback = [b for b in doc["buffers"] if "uri" not in b and (b.get("extensions") or {}).get(name)]
        if src.name == "robot-cf.glb":  # its fallback data is kept, so the extension stays optional
            assert not fallback and name not in doc.get("extensionsRequired", [])
        else:
            assert fallback == [doc["buffers"][1]] and name in doc["extensionsRequired"]


def test_every_view_decodes_as_meshoptimizer_decodes_it(files):
    outs, _ = files
    jobs, mine = [], []
    for src in outs:
        if src.name == "robot-cf.glb":
            continue  # its compressed data is the same as gltfpack -c's
        for _, x, data in _compressed_views(src):
            args = (x["count"], x["byteStride"], x["mode"], x.get("filter", "NONE"))
            jobs.append({"op": "decode", "data": data, "count": args[0], "stride": args[1], "mode": args[2],
                         "filter": args[3]})
            mine.append((M.decode(data, *args), args))
    assert {a[3] for _, a in mine} >= {"NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL"}
    assert {a[2] for _, a in mine} >= {"ATTRIBUTES", "TRIANGLES"}
    for (out, args), ref in zip(mine, meshopt_oracle(jobs)):
        ref = np.frombuffer(ref["data"], np.uint8)
        if args[3] in ("OCTAHEDRAL", "QUATERNION"):  # the spec allows 1 unit (ULP) either way
            t = "<i1" if args[1] == 4 else "<i2"
            assert np.abs(out.view(t).astype(int) - ref.view(t).astype(int)).max() <= 1, args
        else:
            assert out.tobytes() == ref.tobytes(), args


def test_codec_version_1_and_its_channel_modes_match_the_oracle():
    rng = np.random.default_rng(5)
    data = {
        "bytes": rng.integers(0, 256, (500, 8)).astype(np.uint8),
        "shorts": np.cumsum(rng.integers(-300, 300, (700, 4)), axis=0).astype("<i2"),
        "xor": (np.full((300, 4), 0x3F800000, np.uint32)
                ^ (rng.integers(0, 2, (300, 4)).astype(np.uint32) << rng.integers(0, 31, (300, 4)).astype(np.uint32))),
        "constant": np.tile(np.arange(12, dtype=np.uint8), (100, 1)),
    }
    jobs = [{"op": "encode", "data": a.tobytes(), "count": len(a), "stride": a.nbytes // len(a), "mode": "ATTRIBUTES",
             "version": v, "level": lv} for a in data.values() for v in (0, 1) for lv in (0, 3)]
    encoded = meshopt_oracle(jobs)
    for job, enc in zip(jobs, encoded):
        assert M.decode(enc["data"], job["count"], job["stride"], "ATTRIBUTES").tobytes() == job["data"], job["version"]


def test_color_filter_matches_the_oracle():
    rng = np.random.default_rng(6)
    rgba = rng.uniform(0, 1, (64, 4)).astype(np.float32)
    jobs = [{"op": "filter", "kind": "color", "floats": rgba.ravel().tolist(), "count": 64, "stride": s, "bits": b}
            for s, b in ((4, 8), (8, 12))]
    filtered = meshopt_oracle(jobs)
    enc = meshopt_oracle([{"op": "encode", "data": f["data"], "count": 64, "stride": j["stride"],
                           "mode": "ATTRIBUTES", "version": 1} for j, f in zip(jobs, filtered)])
    ref = meshopt_oracle([{"op": "decode", "data": e["data"], "count": 64, "stride": j["stride"],
                           "mode": "ATTRIBUTES", "filter": "COLOR"} for j, e in zip(jobs, enc)])
    for j, e, r in zip(jobs, enc, ref):
        t = "<u1" if j["stride"] == 4 else "<u2"
        mine = M.decode(e["data"], 64, j["stride"], "ATTRIBUTES", "COLOR").view(t).astype(int)
        assert np.abs(mine - np.frombuffer(r["data"], t).astype(int)).max() <= 1


def _rotation_keys(path) -> dict:
    scene = tk.load(path)
    return {(a.name, ch.node): ch.track for a in scene.animations for ch in a.channels if ch.path == "rotation"}


def _max_angle(a: dict, b: dict) -> float:
    assert a.keys() == b.keys()
    worst = 0.0
    for k in a:
        np.testing.assert_allclose(a[k].times, b[k].times, atol=1e-6)
        worst = max(worst, float(np.degrees(Q.angle(a[k].values, b[k].values)).max()))
    return worst


def test_resampled_keys_equal_the_uncompressed_twins(files, tmp_path):
    outs, _ = files
    twin = tmp_path / "twin.glb"
    new, _ = tk.resample(tk.load(COMPRESSED / "robot.gltfpack.glb"), tk.ResampleOptions())
    tk.save(new, twin)
    out = {s.name: o for s, o in outs.items()}
    assert _max_angle(_rotation_keys(out["robot.gltfpack-c.glb"]), _rotation_keys(twin)) < MAX_TWIN_DEG
    # -cc stores rotations with the QUATERNION filter at gltfpack's default 12 bits: the files
    # themselves differ by 0.054 degrees, so here the twins are made with 16-bit rotations.
    for args, name in ((["-cc", "-ar", "16"], "cc16.glb"), (["-ar", "16"], "plain16.glb")):
        _make("gltfpack", ROBOT, tmp_path / name, args)
    cc, plain = (tk.resample(tk.load(tmp_path / n), tk.ResampleOptions())[0] for n in ("cc16.glb", "plain16.glb"))
    tk.save(cc, tmp_path / "cc16-out.glb")
    tk.save(plain, tmp_path / "plain16-out.glb")
    assert _max_angle(_rotation_keys(tmp_path / "cc16-out.glb"), _rotation_keys(tmp_path / "plain16-out.glb")) \
        < MAX_TWIN_DEG


def test_the_extension_leaves_when_nothing_compressed_is_left(tmp_path, capsys):
    src = rotation_file(tmp_path, "plain.glb", times=np.linspace(0, 1, 40))
    _make("gltf-transform", src, tmp_path / "packed.glb", ["meshopt"])
    doc, _ = glb_parts(tmp_path / "packed.glb")
    assert "EXT_meshopt_compression" in doc["extensionsRequired"] and _compressed_views(tmp_path / "packed.glb")
    # the library's resample writes float32 tracks: nothing compressed is left
    new, _ = tk.resample(tk.load(tmp_path / "packed.glb"), tk.ResampleOptions())
    tk.save(new, tmp_path / "out.glb")
    doc, _ = glb_parts(tmp_path / "out.glb")
    names = set(M.EXTENSIONS)
    assert not names & set(doc.get("extensionsUsed", []) + doc.get("extensionsRequired", []))
    assert len(doc["buffers"]) == 1 and not _compressed_views(tmp_path / "out.glb")
    # the command keeps the input's compression for the new tracks (never a bigger file)
    code, _, err = run_cli(capsys, "resample", tmp_path / "packed.glb", "-o", tmp_path / "cli.glb")
    assert code == 0, err
    assert "written with EXT_meshopt_compression at its precision" in err
    doc, _ = glb_parts(tmp_path / "cli.glb")
    assert "EXT_meshopt_compression" in doc["extensionsRequired"] and _compressed_views(tmp_path / "cli.glb")
    assert run_validator([tmp_path / "cli.glb"])[str(tmp_path / "cli.glb")]["numErrors"] == 0
    reports = run_validator([tmp_path / "out.glb"])
    assert reports[str(tmp_path / "out.glb")]["numErrors"] == 0


@pytest.mark.parametrize("args", [["-c"], ["-cz"]])  # codec version 0; KHR and version 1
def test_a_long_gltfpack_scene_decodes_as_meshoptimizer_decodes_it(tmp_path, args):
    # Many blocks per view (thousands of keys, rotations and translations), the last one
    # partial: the chain of channel blocks and the lockstep gather over all of them.
    src = make_scene(tmp_path, "long.glb", "--nodes", "8", "--keys", "2400", "--duration", "80", "--translations")
    _make("gltfpack", src, tmp_path / "long-c.glb", args)
    views = _compressed_views(tmp_path / "long-c.glb")
    jobs = [{"op": "decode", "data": data, "count": x["count"], "stride": x["byteStride"], "mode": x["mode"],
             "filter": x.get("filter", "NONE")} for _, x, data in views]
    assert max(x["count"] for _, x, _ in views) > 2000 and {data[0] for _, _, data in views} == \
        ({0xA0} if args == ["-c"] else {0xA1})
    for job, ref in zip(jobs, meshopt_oracle(jobs)):
        mine = M.decode(job["data"], job["count"], job["stride"], job["mode"], job["filter"])
        ref = np.frombuffer(ref["data"], np.uint8)
        if job["filter"] in ("OCTAHEDRAL", "QUATERNION"):  # the spec allows 1 unit (ULP) either way
            t = "<i1" if job["stride"] == 4 else "<i2"
            assert np.abs(mine.view(t).astype(int) - ref.view(t).astype(int)).max() <= 1, job["stride"]
        else:
            assert mine.tobytes() == ref.tobytes(), (job["stride"], job["filter"])
