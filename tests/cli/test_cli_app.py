"""The tweenkit command: exit codes, one-line messages, safety of files. Calls main() directly."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import tweenkit as tk
from helpers import assert_clean_refusal, rotation_file, run_cli as run

ROOT = Path(__file__).resolve().parents[2]
TANK = ROOT / "samples" / "tank.gltf"


def test_resample_writes_a_valid_file(tmp_path, capsys, validate):
    out = tmp_path / "tank_30.glb"
    code, stdout, err = run(capsys, "resample", TANK, "-o", out, "--fps", "30")
    assert code == 0 and stdout == ""
    assert "6 channel(s) at 30 fps" in err and "366 keys out" in err
    assert validate([out])[str(out)]["numErrors"] == 0
    assert tk.load(out).animations[0].channels[0].track.keys == 61


def test_end_a_float32_step_past_a_frame_is_that_frame(tmp_path, capsys, validate):
    # Issue #20: a clip ending one float32 step after 100/30 s (as float32-accumulating
    # exporters and gltfpack write it) has 101 frames at 30 fps, not frame 100 and the end.
    import numpy as np

    end = np.nextafter(np.float32(100 / 30), np.float32(np.inf))
    src = rotation_file(tmp_path, "late.gltf", times=(0.0, 1.5, float(end)))
    out = tmp_path / "late_30.glb"
    code, _, err = run(capsys, "resample", src, "-o", out, "--fps", "30")
    assert code == 0, err
    assert validate([out])[str(out)]["numErrors"] == 0
    t = tk.load(out).animations[0].channels[0].track.times
    assert len(t) == 101
    assert np.float32(t[-1]) == end and np.float32(t[-2]) == np.float32(99 / 30)
    assert np.all(np.diff(t) > 0.9 / 30)


@pytest.mark.parametrize("method", ["auto", "slerp", "lerp", "euler"])
def test_every_method(tmp_path, capsys, method):
    out = tmp_path / f"t_{method}.gltf"
    code, _, err = run(capsys, "resample", TANK, "-o", out, "--method", method, "--euler-order", "ZXY")
    assert code == 0, err
    assert out.exists() and out.with_suffix(".bin").exists()


def test_animation_selection(tmp_path, capsys):
    code, _, err = run(capsys, "resample", TANK, "-o", tmp_path / "a.glb", "--animation", "nope")
    assert code == 2 and "no animation named or numbered 'nope'" in err and "0: 'aim'" in err
    assert not (tmp_path / "a.glb").exists()
    code, _, err = run(capsys, "resample", TANK, "-o", tmp_path / "a.glb", "--animation", "aim")
    assert code == 0


@pytest.mark.parametrize("args,text", [
    (["resample", "missing.glb", "-o", "{tmp}/x.glb"], "missing.glb: no such file"),
    (["resample", str(TANK)], "give -o OUTPUT, or --in-place"),
    (["resample", str(TANK), "-o", "{tmp}/x.glb", "--fps", "0"], "--fps must be a positive number"),
    (["resample", str(TANK), "-o", "{tmp}/x.glb", "--fps", "nan"], "--fps must be a positive number"),
    (["resample", str(TANK), "-o", "{tmp}/x.glb", "--method", "cubic"], "Invalid value for '--method'"),
    (["resample", str(TANK), "-o", "{tmp}/x.obj"], "unknown output type '.obj'; expected .glb, .gltf, .usd"),
    (["resample", str(TANK), "-o", "{tmp}/afile/x.glb"], "cannot write"),
    (["resample", str(TANK), "-o", str(TANK)], "refusing to overwrite the input"),
    (["inspect", "{tmp}/notes.txt"], "unknown file type"),
    (["frobnicate"], "No such command"),
])
def test_usage_and_input_errors_exit_2_with_one_line(tmp_path, capsys, args, text):
    (tmp_path / "notes.txt").write_text("hello")
    (tmp_path / "afile").write_text("a file where a folder would be made")
    assert_clean_refusal(capsys, tmp_path, args, text, TANK)


def test_bad_gltf_names_pointer(tmp_path, capsys):
    doc = json.loads(TANK.read_text())
    doc["animations"][0]["samplers"][0]["output"] = 500
    bad = tmp_path / "bad.gltf"
    bad.write_text(json.dumps(doc))
    (tmp_path / "tank.bin").write_bytes((TANK.parent / "tank.bin").read_bytes())
    code, _, err = run(capsys, "resample", bad, "-o", tmp_path / "o.glb")
    assert code == 2
    # The reader's pointer and message, then the code check gives the same file.
    assert err.strip() == (f"tweenkit: error: {bad}: /animations/0/samplers/0/output: accessor 500 does not exist "
                           "(17 accessors) (UNRESOLVED_REFERENCE)")


def test_in_place(tmp_path, capsys):
    for name in ("tank.gltf", "tank.bin"):
        (tmp_path / name).write_bytes((TANK.parent / name).read_bytes())
    target = tmp_path / "tank.gltf"
    code, _, err = run(capsys, "resample", target, "--in-place", "--fps", "10")
    assert code == 0, err
    assert tk.load(target).animations[0].channels[0].track.keys == 21
    code, _, err = run(capsys, "resample", target, "--in-place", "-o", tmp_path / "other.glb")
    assert code == 2 and "--in-place and -o" in err


def test_inspect_text_and_json(tmp_path, capsys):
    code, out, _ = run(capsys, "inspect", TANK)
    assert code == 0
    assert "aim" in out and "turret" in out and "barrel" in out and "LINEAR" in out
    code, out, _ = run(capsys, "inspect", TANK, "--format", "json")
    info = json.loads(out)
    (anim,) = info["animations"]
    assert anim["channels_by_path"] == {"rotation": 6}
    assert anim["duration"] == 2.0 and anim["uniform_keys"] is False
    assert info["nodes"][:2] == ["tank", "hull"]
    target = tmp_path / "report.json"
    code, out, _ = run(capsys, "inspect", TANK, "--format", "json", "-o", target)
    assert code == 0 and out == "" and json.loads(target.read_text()) == info


def test_help_is_fast_and_light():
    # The start-up path must not import numpy, pygltflib, pxr, trimesh, scipy or matplotlib.
    code = ("import sys; from tweenkit_cli.app import main; rc = main(['--help']); "
            "heavy = [m for m in ('numpy', 'pygltflib', 'pxr', 'trimesh', 'scipy', 'matplotlib') if m in sys.modules]; "
            "print(heavy); sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    assert "resample" in proc.stdout and "inspect" in proc.stdout


def test_one_command_builds_only_itself():
    # A run of one command imports no other command's module; its help is the whole app's.
    code = ("import sys; from tweenkit_cli.app import main; rc = main(['resample', '--help']); "
            "print(sorted(m for m in sys.modules if m.endswith('_cmd'))); sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "COLUMNS": "100"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "['tweenkit_cli.resample_cmd']"  # resample's own module
    from typer.testing import CliRunner

    from tweenkit_cli.app import COMMANDS, app, build_app

    assert [c.name for c in app.registered_commands][:len(COMMANDS)] == list(COMMANDS)
    runner = CliRunner()
    for name in COMMANDS:
        whole = runner.invoke(app, [name, "--help"], prog_name="tweenkit", terminal_width=100)
        alone = runner.invoke(build_app([name]), [name, "--help"], prog_name="tweenkit", terminal_width=100)
        assert whole.exit_code == alone.exit_code == 0 and whole.output == alone.output


def test_console_script_no_traceback(tmp_path):
    exe = Path(sys.executable).parent / "tweenkit"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "tweenkit_cli"]
    proc = subprocess.run(cmd + ["resample", str(tmp_path / "none.glb"), "-o", str(tmp_path / "o.glb")],
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith("none.glb: no such file") and "Traceback" not in proc.stderr


def test_exit_codes_are_defined_once():
    """0 success, 1 findings, 2 usage or bad input (CONTRIBUTING.md); a batch takes the worst."""
    from tweenkit_cli import exits

    assert (exits.OK, exits.FINDINGS, exits.USAGE) == (0, 1, 2)
    assert exits.worst([]) == 0 and exits.worst(["passed", "failed"]) == 1
    assert exits.worst(["failed", "error", "passed"]) == 2
    for path in (ROOT / "cli" / "tweenkit_cli").glob("*.py"):
        text = path.read_text()
        assert "EXIT_" not in text and "= 0, 1, 2" not in text or path.name == "exits.py", path


def test_library_messages_name_fields_and_the_cli_shows_flags(tmp_path, capsys):
    """ResampleOptions(fps=0) names its field; the same mistake at the CLI names the flag."""
    import pytest as _pytest

    import tweenkit
    from tweenkit_cli.flags import FLAGS, as_flags

    with _pytest.raises(tweenkit.UsageError, match=r"^`fps` must be a positive number, got 0$"):
        tweenkit.ResampleOptions(fps=0).validated()
    code, _, err = run(capsys, "resample", TANK, "-o", tmp_path / "o.glb", "--fps", "0")
    assert code == 2 and "--fps must be a positive number, got 0" in err and "`" not in err
    assert as_flags("use a lower `fps` or `tweenkit check`") == "use a lower --fps or `tweenkit check`"
    lib = ROOT / "lib" / "tweenkit"
    for name in FLAGS:  # every mapped field is one the library names somewhere
        assert any(f"`{name}`" in p.read_text() for p in lib.rglob("*.py")), name


def test_no_test_changes_the_global_app():
    """app.py registers every command; a test that registers one on the shared app would hide a
    missing registration and leak into every later test."""
    offenders = [p for p in (ROOT / "tests").rglob("*.py")
                 if "app.command(" in p.read_text() and p.name != "test_cli_app.py"]
    assert offenders == []


def test_friction_a_new_user_met(capsys, tmp_path):
    """Output folders are made; an unknown animation lists what there is; thresholds are checked."""
    out = tmp_path / "new" / "sub" / "x.glb"
    code, _, err = run(capsys, "resample", TANK, "-o", out)
    assert code == 0 and out.is_file(), err
    code, _, err = run(capsys, "resample", TANK, "-o", tmp_path / "y.glb", "--animation", "7")
    assert code == 2 and "by index: 0: 'aim'" in err and not (tmp_path / "y.glb").exists()
    for cmd in (("check", TANK, "--fps", "30"), ("compare", TANK, TANK)):
        for flag, value in (("--max-angle", "-1"), ("--max-angle", "180.5"), ("--max-distance", "nan")):
            code, out_text, err = run(capsys, *cmd, flag, value)
            assert code == 2 and err.startswith(f"tweenkit: error: {flag} must be") and out_text == "", (cmd, err)
        # a limit of 180° is "never fail on the angle", a fair thing to write
        code, out_text, err = run(capsys, *cmd, "--max-angle", "180")
        assert code == 0 and out_text, (cmd, err)


def test_the_cli_reaches_no_layer_below_the_pipelines():
    """The commands make requests of the pipelines (tweenkit.pipelines.request) with the public
    options classes (tweenkit) and render with tweenkit.report: they import nothing from the
    layers that compute (measurement, operations, rules, model, maths, parallel)."""
    import ast

    below = ("tweenkit.measurement", "tweenkit.operations", "tweenkit.rules", "tweenkit.model",
             "tweenkit.maths", "tweenkit.parallel")
    found = []
    for path in sorted((ROOT / "cli" / "tweenkit_cli").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            found += [f"{path.name}: {n}" for n in names if n.startswith(below)]
    assert found == []
    assert any("tweenkit.pipelines.request" in p.read_text() for p in (ROOT / "cli" / "tweenkit_cli").glob("*.py"))
