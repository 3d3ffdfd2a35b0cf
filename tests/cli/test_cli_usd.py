"""The tweenkit command on USD: resample, inspect, check, compare, gimbal, bad files (exit 2 with the
prim path), and the USD flags (ResampleJob's write_orient, flatten). Calls main() directly (tcps 0 runs in a subprocess:
usd-core 26.11 hangs on it if it is ever queried)."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")
from pxr import Usd, UsdGeom  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib" / "io" / "usd"))
from test_usd_read import euler_stage, skel_stage, spin_stage  # noqa: E402

import tweenkit as tk  # noqa: E402
from helpers import run_cli as run  # noqa: E402
from tweenkit.errors import UsageError  # noqa: E402
from tweenkit.pipelines.resample import ResampleJob  # noqa: E402


def test_resample_usd(tmp_path, capsys):
    src = tmp_path / "spin.usda"
    spin_stage(src)
    out = tmp_path / "spin_30.usdc"
    code, stdout, err = run(capsys, "resample", src, "-o", out, "--fps", "30")
    assert code == 0 and stdout == ""
    assert "1 channel(s) at 30 fps" in err and "31 keys out" in err
    stage = Usd.Stage.Open(str(out))
    assert len(stage.GetAttributeAtPath("/Root/Wheel.xformOp:rotateZ:spin").GetTimeSamples()) == 31


def test_resample_usd_notes_the_slerp_deviation(tmp_path, capsys):
    src = tmp_path / "spin.usda"
    spin_stage(src)
    code, _, err = run(capsys, "resample", src, "-o", tmp_path / "o.usda", "--method", "slerp")
    assert code == 0 and "note:" in err and "differs from USD's own curve" in err


def test_resample_usd_with_report(tmp_path, capsys):
    src = tmp_path / "skel.usda"
    skel_stage(src)
    report = tmp_path / "r.json"
    code, _, err = run(capsys, "resample", src, "-o", tmp_path / "o.usda", "--report", report)
    assert code == 0
    data = json.loads(report.read_text())
    assert data["channels"] and data["skins"] and data["summary"]["max_angle_deg"] < 90


def test_inspect_usd_json(tmp_path, capsys):
    src = tmp_path / "e.usda"
    euler_stage(src, "ZXY")
    code, stdout, _ = run(capsys, "inspect", src, "--format", "json")
    assert code == 0
    info = json.loads(stdout)
    assert info["format"] == "usd" and info["animations"][0]["animation"] == "xformOps"
    ch = info["animations"][0]["channels"][0]
    assert ch["where"] == "/Root/Arm.xformOp:rotateZXY" and ch["keys"] == 5 and ch["end"] == pytest.approx(40 / 24)


def test_inspect_text_tells_same_named_prims_apart(tmp_path, capsys):
    """Two prims named Arm under different parents: the text table shows each one's prim path."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "twins.usda"))
    for parent in ("Left", "Right"):
        op = UsdGeom.Xform.Define(stage, f"/Root/{parent}/Arm").AddRotateZOp()
        op.Set(0.0, 0)
        op.Set(90.0, 24)
    stage.GetRootLayer().Save()
    code, stdout, _ = run(capsys, "inspect", tmp_path / "twins.usda")
    assert code == 0 and "where" in stdout.splitlines()[3]
    rows = [ln for ln in stdout.splitlines() if ln.startswith("Arm ")]
    assert len(rows) == 2 and rows[0].rstrip().endswith("/Root/Left/Arm.xformOp:rotateZ")
    assert rows[1].rstrip().endswith("/Root/Right/Arm.xformOp:rotateZ")


def test_check_and_compare_usd(tmp_path, capsys):
    src = tmp_path / "spin.usda"
    spin_stage(src)
    # slerp cannot represent a 360° step between two samples: the check says so (exit 1).
    code, stdout, _ = run(capsys, "check", src, "--fps", "30", "--method", "slerp", "--format", "json")
    assert code == 1
    finding = json.loads(stdout)["files"][0]["findings"]
    assert any(f["code"] == "TWEENKIT_MAX_ANGLE_EXCEEDED" for f in finding)
    code, stdout, _ = run(capsys, "check", src, "--fps", "30", "--method", "auto", "--format", "json")
    assert code == 0, stdout
    out = tmp_path / "o.usda"
    assert run(capsys, "resample", src, "-o", out)[0] == 0
    code, stdout, _ = run(capsys, "compare", src, out, "--format", "json", "--max-angle", "0.01")
    assert code == 0 and json.loads(stdout)["summary"]["max_angle_deg"] < 0.01


def test_gimbal_on_usd_uses_the_authored_order(tmp_path, capsys):
    src = tmp_path / "e.usda"
    euler_stage(src, "YZX")
    code, stdout, _ = run(capsys, "gimbal", src, "--format", "json")
    assert code in (0, 1)
    channel = json.loads(stdout)["files"][0]["channels"][0]
    assert channel["order"] == "YZX" and channel["node"] == "Arm"  # analysed in the op's own order


@pytest.mark.parametrize("body,where", [
    ('def Xform "A"\n{\n    float xformOp:rotateZ.timeSamples = {\n        0: 0,\n\n}\n', "/A"),  # syntax error
    ('def Xform "A"\n{\n    string xformOp:rotateZ.timeSamples = { 0: "a", 10: "b" }\n'
     '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n', "/A.xformOp:rotateZ"),
    ('def Xform "A" ( references = @./gone.usda@ )\n{\n}\n', "/A"),
])
def test_bad_usd_exits_2_naming_the_prim(tmp_path, capsys, body, where):
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\n" + body)
    code, stdout, err = run(capsys, "resample", bad, "-o", tmp_path / "o.usda")
    assert code == 2 and stdout == ""
    assert err.startswith("tweenkit: error: ") and f"{bad}: {where}: " in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.usda").exists()
    assert run(capsys, "inspect", bad)[0] == 2


def test_tcps_zero_exits_2(tmp_path):
    bad = tmp_path / "zero.usda"
    bad.write_text('#usda 1.0\n(\n    timeCodesPerSecond = 0\n)\ndef Xform "A"\n{\n'
                   '    float xformOp:rotateZ.timeSamples = { 0: 0, 10: 90 }\n'
                   '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n')
    code = "import sys; from tweenkit_cli.app import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run([sys.executable, "-c", code, "inspect", str(bad)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "timeCodesPerSecond is 0" in proc.stderr


def test_usd_save_options(tmp_path):
    assert ResampleJob().save_options(tmp_path / "a.usda") == {}
    assert ResampleJob(write_orient=True).save_options(tmp_path / "a.usdz") == {"write_orient": True, "flatten": False}
    with pytest.raises(UsageError, match="only apply to USD output"):
        ResampleJob(flatten=True).save_options(tmp_path / "a.glb")


def test_usd_options_reach_the_writer(tmp_path):
    src = tmp_path / "e.usda"
    euler_stage(src, "XYZ")
    scene = tk.load(src)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
    out = tmp_path / "o.usda"
    result = tk.save(new, out, **ResampleJob(write_orient=True).save_options(out))
    stage = Usd.Stage.Open(str(out))
    order = list(stage.GetPrimAtPath("/Root/Arm").GetAttribute("xformOpOrder").Get())
    assert order == ["xformOp:translate", "xformOp:orient"] and result.notes


def test_help_texts_say_usd_where_they_name_glTF():
    """The app's description and every input argument that names glTF also name USD: every
    command reads both (they once said "glTF files", ".gltf/.glb", "Input .gltf or .glb file")."""
    import typer.main

    from tweenkit_cli.app import app

    group = typer.main.get_command(app)
    assert "USD" in group.help
    bad = [f"{name} {p.name}: {p.help}" for name, cmd in group.commands.items() for p in cmd.params
           if getattr(p, "help", None) and p.param_type_name == "argument"
           and re.search(r"glTF|\.gltf|\.glb", p.help) and not re.search(r"USD|\.usd", p.help)]
    assert not bad
