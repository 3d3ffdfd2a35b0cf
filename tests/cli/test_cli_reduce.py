"""``tweenkit reduce``: messages, the JSON report, exit codes and the safety of files.

The command lives in ``tweenkit_cli/reduce_cmd.py``; it is registered here
when ``app.py`` does not (yet) register it. Tests call ``main()`` directly.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_clean_refusal, make_scene
from helpers import run_cli as run

import tweenkit as tk
from tweenkit.measurement.metrics import measure
from tweenkit_cli.app import main

ROOT = Path(__file__).resolve().parents[2]
TANK = ROOT / "samples" / "tank.gltf"


@pytest.fixture(scope="module")
def flips(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli_reduce")
    return make_scene(d, "f.glb", "--nodes", "10", "--keys", "300", "--duration", "10", "--flips")


def test_reduce_writes_a_valid_file_and_a_report(tmp_path, capsys, validate, flips):
    out, rep = tmp_path / "r.glb", tmp_path / "r.json"
    code, stdout, err = run(capsys, "reduce", flips, "-o", out, "--max-angle", "0.1", "--report", rep)
    assert code == 0, err
    assert stdout == "" and len(err.rstrip().splitlines()) == 1  # the overall line
    code, stdout, err = run(capsys, "reduce", flips, "-o", out, "--max-angle", "0.1", "--report", rep, "--verbose")
    assert code == 0 and stdout == "", err
    lines = err.rstrip().splitlines()
    assert len(lines) == 11  # one per channel, then the overall line
    assert lines[0].startswith("  bench / joint_0000 rotation (LINEAR -> LINEAR): 300 -> ")
    assert "(reduced), max " in lines[0] and lines[0].endswith("°")
    assert lines[-1].startswith(f"{flips} -> {out}: 1 animation(s), 10 channel(s), 3000 keys in, ")
    assert "max error rotation " in lines[-1] and "(bounds: --max-angle 0.1°" in lines[-1]
    assert validate([out])[str(out)]["numErrors"] == 0

    data = json.loads(rep.read_text())
    assert data["input"] == str(flips) and data["output"] == str(out)
    assert data["options"]["max_angle_deg"] == 0.1 and data["options"]["max_distance"] is None
    s = data["summary"]
    assert s["channels"] == 10 and s["keys_in"] == 3000 and s["bound_met"] is True
    assert s["keys_out"] == sum(c["keys_out"] for c in data["channels"]) < 3000
    assert set(data["channels"][0]) == {
        "animation", "animation_index", "node", "node_index", "path", "where", "interpolation_in",
        "interpolation_out", "action", "keys_in", "keys_out", "bound", "unit", "max_error", "error_time",
        "within_bound", "max_distance", "storage"}
    # The report's achieved error is the error report's, measured on the written file.
    measured = measure(tk.load(flips), tk.load(out), skinned=False)
    assert measured.summary["max_angle_deg"] <= 0.1
    assert s["max_angle_deg"] == pytest.approx(measured.summary["max_angle_deg"], rel=1e-6, abs=1e-9)
    back = tk.load(out).animations[0].channels
    assert [c.track.keys for c in back] == [c["keys_out"] for c in data["channels"]]


def test_default_bounds_and_gltf_output(tmp_path, capsys):
    out = tmp_path / "t.gltf"
    code, _, err = run(capsys, "reduce", TANK, "-o", out)
    assert code == 0, err
    assert out.exists() and out.with_suffix(".bin").exists()
    assert "42 keys in, 30 keys out" in err  # the wheels keep a key inside each 180° turn (MIN_CHORD_COS)
    assert "(bounds: --max-angle 0.05°, --max-translation 0.0001, --max-scale 0.0001)" in err


def test_max_distance_alone_replaces_the_other_bounds(tmp_path, capsys, flips):
    out, rep = tmp_path / "d.glb", tmp_path / "d.json"
    code, _, err = run(capsys, "reduce", flips, "-o", out, "--max-distance", "0.005", "--report", rep)
    assert code == 0, err
    assert "(bounds: --max-distance 0.005)" in err and ", shell " in err
    data = json.loads(rep.read_text())
    assert data["options"]["max_angle_deg"] is None and data["options"]["max_translation"] is None
    measured = measure(tk.load(flips), tk.load(out), skinned=False)
    assert max(c.max_distance for c in measured.channels) <= 0.005
    assert data["summary"]["max_distance"] <= 0.005


def test_keep_constant(tmp_path, capsys, corpus):
    src = corpus / "gltf" / "RiggedFigure" / "RiggedFigure.glb"
    for flag, action in (([], "dropped"), (["--keep-constant"], None)):
        rep = tmp_path / "k.json"
        code, _, err = run(capsys, "reduce", src, "-o", tmp_path / "k.glb", "--report", rep, *flag)
        assert code == 0, err
        actions = {c["action"] for c in json.loads(rep.read_text())["channels"]}
        assert ("dropped" in actions) == (action == "dropped")


def test_bound_below_float32_keeps_channels_unchanged(tmp_path, capsys):
    # float32 storage alone costs ~1e-6 degrees: below that, only the source itself is
    # within the bound, so channels are written unchanged.
    out, rep = tmp_path / "t.glb", tmp_path / "t.json"
    code, stdout, err = run(capsys, "reduce", TANK, "-o", out, "--max-angle", "1e-9", "--report", rep)
    assert code == 0 and stdout == "", err
    data = json.loads(rep.read_text())
    assert {c["action"] for c in data["channels"]} == {"kept"}
    assert data["summary"]["keys_out"] == data["summary"]["keys_in"] == 42
    assert data["summary"]["max_angle_deg"] == 0.0


def test_unmet_bounds_are_reported(capsys):
    # Only a reduction against another curve (resample --reduce) can miss: say so.
    from tweenkit.operations.reduce import ReduceOptions, reduce_scene
    from tweenkit_cli.reduce_cmd import missed, summary_lines

    src = tk.load(TANK)
    coarse, _ = tk.resample(src, tk.ResampleOptions(fps=3))
    _, summary = reduce_scene(coarse, ReduceOptions(max_angle_deg=0.05), reference=src)
    assert not summary.bound_met
    lines = summary_lines(TANK, Path("x.glb"), summary, [], verbose=True)
    assert any(line.endswith("[bound not met]") for line in lines)
    short = summary_lines(TANK, Path("x.glb"), summary, [])
    assert len(short) == 1 and short[0] == lines[-1]  # the overall line; the reason is the exit's own line
    why = missed(TANK, Path("x.glb"), summary)
    assert "could not meet the bound" in why and "worst first: " in why
    assert why.endswith(" more (--verbose lists every channel)")
    assert why.count(" at ") == 3  # MISSED_SHOWN channels named


@pytest.mark.parametrize("args,text", [
    (["reduce", "missing.glb", "-o", "{tmp}/x.glb"], "missing.glb: no such file"),
    (["reduce", str(TANK)], "give -o OUTPUT, or --in-place"),
    (["reduce", str(TANK), "-o", "{tmp}/x.glb", "--max-angle", "-1"], "--max-angle must be a non-negative number"),
    (["reduce", str(TANK), "-o", "{tmp}/x.glb", "--max-angle", "nan"], "--max-angle must be a non-negative number"),
    (["reduce", str(TANK), "-o", "{tmp}/x.glb", "--max-angle", "180.5"], "--max-angle must be at most 180 degrees"),
    (["reduce", str(TANK), "-o", "{tmp}/x.glb", "--max-scale", "inf"], "--max-scale must be a non-negative number"),
    (["reduce", str(TANK), "-o", "{tmp}/x.glb", "--max-distance", "1", "--shell-distance", "0"],
     "--shell-distance must be a positive number"),
    (["reduce", str(TANK), "-o", "{tmp}/x.obj"], "unknown output type '.obj'"),
    (["reduce", str(TANK), "-o", str(TANK)], "refusing to overwrite the input"),
    (["reduce", str(TANK), "-o", "{tmp}/x.glb", "--report", str(TANK)], "refusing to overwrite an input file"),
    (["reduce", str(TANK), "--in-place", "-o", "{tmp}/x.glb"], "--in-place and -o"),
    (["reduce", str(TANK), "-o", "{tmp}/x.glb", "--max-angle", "abc"], "Invalid value for '--max-angle'"),
])
def test_usage_and_input_errors_exit_2_with_one_line(tmp_path, capsys, args, text):
    assert_clean_refusal(capsys, tmp_path, args, text, TANK)


def test_max_angle_180_never_fails_a_rotation(tmp_path, capsys):
    """180° is the largest angle between two rotations: a limit that never fails, and allowed."""
    out, rep = tmp_path / "x.glb", tmp_path / "x.json"
    code, _, err = run(capsys, "reduce", TANK, "-o", out, "--max-angle", "180", "--report", rep)
    data = json.loads(rep.read_text())
    assert code == 0 and data["options"]["max_angle_deg"] == 180.0 and data["summary"]["bound_met"], err
    rotations = [c for c in data["channels"] if c["path"] == "rotation"]
    assert rotations and all(c["keys_out"] <= c["keys_in"] and c["within_bound"] for c in rotations)


def test_in_place(tmp_path, capsys):
    for name in ("tank.gltf", "tank.bin"):
        (tmp_path / name).write_bytes((TANK.parent / name).read_bytes())
    target = tmp_path / "tank.gltf"
    code, _, err = run(capsys, "reduce", target, "--in-place")
    assert code == 0, err
    assert sum(c.track.keys for c in tk.load(target).animations[0].channels) == 30
    # Reducing again changes nothing more.
    code, _, err = run(capsys, "reduce", target, "--in-place")
    assert code == 0 and "30 keys in, 30 keys out" in err


def test_module_is_light_to_import():
    code = ("import sys; import tweenkit_cli.reduce_cmd; "
            "print([m for m in ('numpy', 'pygltflib', 'scipy') if m in sys.modules])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_resample_then_reduce_against_the_source(tmp_path, capsys):
    import tweenkit as tk
    from tweenkit.measurement.metrics import measure

    tank = Path(__file__).resolve().parents[2] / "samples" / "tank.gltf"
    out = tmp_path / "t.glb"
    code = main(["resample", str(tank), "-o", str(out), "--fps", "60", "--reduce", "--max-angle", "0.01"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "726 keys in, 30 keys out" in err
    report = measure(tk.load(tank), tk.load(out))
    assert report.summary["max_angle_deg"] <= 0.01
    code = main(["resample", str(tank), "-o", str(out), "--max-angle", "0.01"])
    assert code == 2 and "--max-angle applies to --reduce" in capsys.readouterr().err


# --max-weight, verified by an independent dense evaluation -------------------------------------


def _raw_weights(path: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """The first weights channel of a .gltf (+ .bin) or .glb, read here from the bytes (float32,
    tightly packed accessors, as the corpus file and tweenkit's writer have them): key times (K,),
    values (K, targets) and the interpolation."""
    import struct

    data = path.read_bytes()
    if data[:4] == b"glTF":
        n = struct.unpack_from("<I", data, 12)[0]
        doc = json.loads(data[20:20 + n])
        blob = data[20 + n + 8:]
    else:
        doc = json.loads(data)
        blob = (path.parent / doc["buffers"][0]["uri"]).read_bytes()
    anim = doc["animations"][0]
    ch = next(c for c in anim["channels"] if c["target"].get("path") == "weights")
    sampler = anim["samplers"][ch["sampler"]]

    def read(i):
        acc = doc["accessors"][i]
        view = doc["bufferViews"][acc["bufferView"]]
        assert acc["componentType"] == 5126 and "byteStride" not in view
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        return np.frombuffer(blob, dtype="<f4", count=acc["count"], offset=start).astype(np.float64)

    times, values = read(sampler["input"]), read(sampler["output"])
    return times, values.reshape(len(times), -1), sampler.get("interpolation", "LINEAR")


def _dense_weight_error(src: Path, out: Path, samples: int = 200001) -> float:
    """max |Δw| over every target between the two LINEAR weight curves, np.interp at ``samples`` times
    plus every key of either side (where a piecewise-linear difference peaks)."""
    ts, ws, interp_s = _raw_weights(src)
    to, wo, interp_o = _raw_weights(out)
    assert interp_s == interp_o == "LINEAR" and ws.shape[1] == wo.shape[1]
    t = np.union1d(np.linspace(ts[0], ts[-1], samples), np.union1d(ts, to))
    a = np.stack([np.interp(t, ts, ws[:, i]) for i in range(ws.shape[1])], axis=1)
    b = np.stack([np.interp(t, to, wo[:, i]) for i in range(wo.shape[1])], axis=1)
    return float(np.abs(a - b).max())


def test_reduce_max_weight_keeps_its_bound(tmp_path, capsys):
    from helpers import morph_file

    t = np.linspace(0, 4, 241)
    w = np.stack([0.5 + 0.5 * np.sin(3 * t), np.clip(np.sin(1.3 * t) ** 2, 0, 1)], axis=1)
    src = morph_file(tmp_path, "smooth.gltf", times=t, weights=w)
    for bound in (0.05, 0.005):
        out, rep = tmp_path / f"r{bound}.gltf", tmp_path / f"r{bound}.json"
        code, _, err = run(capsys, "reduce", src, "-o", out, "--max-weight", bound, "--report", rep)
        assert code == 0, err
        assert f"--max-weight {bound:g}" in err
        (c,) = json.loads(rep.read_text())["channels"]
        assert c["path"] == "weights" and c["action"] == "reduced" and c["keys_out"] < 241 / 4
        dense = _dense_weight_error(src, out)
        assert dense <= bound + 1e-7                 # the bound, in absolute weight units
        assert dense > bound / 4                     # and it was used, not kept at every key
        assert abs(c["max_error"] - dense) < 1e-3
    # without --max-weight the weights are written unchanged
    out = tmp_path / "kept.gltf"
    assert run(capsys, "reduce", src, "-o", out)[0] == 0
    assert _dense_weight_error(src, out) == 0.0
    code, _, err = run(capsys, "reduce", src, "-o", out, "--max-weight", "-0.1")
    assert code == 2 and "--max-weight must be a non-negative number" in err


@pytest.mark.corpus
@pytest.mark.parametrize("bound", [0.01, 0.001])
def test_reduce_max_weight_on_animated_morph_cube(tmp_path, capsys, bound):
    from helpers import CORPUS

    src = CORPUS / "gltf" / "AnimatedMorphCube" / "AnimatedMorphCube.glb"
    out = tmp_path / "cube.glb"
    code, _, err = run(capsys, "reduce", src, "-o", out, "--max-weight", bound)
    assert code == 0, err
    assert _raw_weights(out)[0].size < 127
    assert _dense_weight_error(src, out) <= bound + 1e-7
    assert run(capsys, "compare", src, out, "--max-weight", bound)[0] == 0


def test_compact_writes_meshopt_and_says_how_each_channel_is_stored(capsys, tmp_path, flips, validate):
    out, rep = tmp_path / "c.glb", tmp_path / "c.json"
    code, stdout, err = run(capsys, "reduce", flips, "-o", out, "--compact", "--max-angle", "0.1", "--verbose",
                            "--report", rep)
    assert code == 0 and stdout == "", err
    lines = err.rstrip().splitlines()
    assert sum("; stored QUATERNION " in ln or "; stored NONE float32" in ln for ln in lines) == 10
    assert any(ln.startswith("note: compact: 10 channel(s) stored through EXT_meshopt_compression") for ln in lines)
    data = json.loads(rep.read_text())
    assert data["options"]["compact"] is True and data["summary"]["stored_bytes"] > 0
    assert {"filter", "bits", "mode", "error"} <= set(data["channels"][0]["storage"])
    assert measure(tk.load(flips), tk.load(out), skinned=False).summary["max_angle_deg"] <= 0.1
    assert validate([out])[str(out)]["numErrors"] == 0
    code, _, err = run(capsys, "compare", flips, out, "--max-angle", "0.1")
    assert code == 0, err


def test_compact_to_usd_is_refused_before_anything_is_read(capsys, tmp_path, flips):
    assert_clean_refusal(capsys, tmp_path, ["reduce", flips, "-o", tmp_path / "c.usda", "--compact"],
                         "compact output is glTF (.glb or .gltf)", flips)
