"""`tweenkit convert INPUT OUTPUT [--fps F]`: calls main() directly."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")

import tweenkit as tk  # noqa: E402
from helpers import CORPUS, require, rotation_file, run_cli as run  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TANK = ROOT / "samples" / "tank.gltf"



def test_convert_gltf_to_usd_and_back(tmp_path, capsys, validate):
    usd, back = tmp_path / "tank.usda", tmp_path / "tank.gltf"
    code, out, err = run(capsys, "convert", TANK, usd)
    assert code == 0 and out == ""
    assert "note: 4 materials not converted" in err and str(usd) in err
    code, out, err = run(capsys, "convert", usd, back)
    assert code == 0 and out == ""
    assert (tmp_path / "tank.bin").exists()
    assert validate([back])[str(back)]["numErrors"] == 0
    keys = lambda path: sorted(c.track.keys for c in tk.load(path).animations[0].channels)  # noqa: E731
    assert keys(back) == keys(TANK)  # no resampling


def test_convert_fps(tmp_path, capsys):
    usd = tmp_path / "tank.usdc"
    code, _, _ = run(capsys, "convert", TANK, usd, "--fps", "30")
    assert code == 0
    from pxr import Usd

    assert Usd.Stage.Open(str(usd)).GetTimeCodesPerSecond() == 30.0


def test_convert_fps_end_a_float32_step_past_a_frame(tmp_path, capsys):
    # Issue #20: the end replaces frame 100, so the codes are 0, 1, ..., 99 (snapped), then the
    # end's own code, not ..., 99.9999976, 100.0000048 (two codes a rounding apart stopped the
    # snapping). Issue #27: the end is a float32 step past frame 100; code 100 would read back
    # as frame 100's float32, a step off the key, so it keeps its own code.
    import numpy as np
    from pxr import Usd

    end = np.nextafter(np.float32(100 / 30), np.float32(np.inf))
    src = rotation_file(tmp_path, "late.gltf", times=(0.0, 1.5, float(end)))
    usd = tmp_path / "late.usda"
    code, _, err = run(capsys, "convert", src, usd, "--fps", "30")
    assert code == 0, err
    stage = Usd.Stage.Open(str(usd))
    sampled = [a.GetTimeSamples() for prim in stage.Traverse()
               for a in prim.GetAttributes() if a.GetNumTimeSamples() > 1]
    assert sampled and all(codes[:100] == [float(k) for k in range(100)] for codes in sampled)
    assert all(np.float32(codes[100] / 30) == end and codes[100] != 100.0 for codes in sampled)


@pytest.mark.parametrize("args, message", [
    (["convert", TANK, "x.glb"], "between glTF and USD"),
    (["convert", TANK, "x.usda", "--fps", "0"], "--fps must be a positive number"),
    (["convert", "missing.glb", "x.usda"], "no such file"),
    (["convert", TANK, "x.txt"], "unknown output type"),
])
def test_convert_usage_errors_exit_2(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *args)
    assert code == 2 and out == "" and message in err
    assert not list(tmp_path.iterdir())


def test_convert_refusal_names_the_place(tmp_path, capsys):
    src = CORPUS / "gltf" / "AssetGenerator_Animation_Node" / "Animation_Node_03.gltf"
    require(src.exists(), f"corpus not found at {CORPUS} (set TWEENKIT_SHARED to the shared/ folder)")
    code, _, err = run(capsys, "convert", src, tmp_path / "m.usda")
    assert code == 2 and "/animations/0/channels/0: STEP interpolation" in err
