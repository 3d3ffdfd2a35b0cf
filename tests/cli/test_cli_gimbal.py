"""`tweenkit gimbal`: formats, batches, exit codes and plots. Calls main() directly.

The command lives in tweenkit_cli/gimbal_cmd.py; app.py registers it. This
module registers it too when app.py does not (yet), guarded against doing so
twice.
"""
from __future__ import annotations

import csv
import io
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import CORPUS, run_cli

from tweenkit_cli.render_gimbal import CSV_COLUMNS

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples"
DEMO = SAMPLES / "gimbal_demo.gltf"
TANK = SAMPLES / "tank.gltf"
ANIM_NODE = CORPUS / "gltf" / "AssetGenerator_Animation_Node"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
KEYS = ["animation", "animation_index", "node", "node_index", "order", "min_margin_deg", "worst_time", "flagged",
        "intervals", "euler_flips", "euler_vs_slerp_deg", "recommended_order", "recommended_margin_deg"]


def run(capsys, *args):
    return run_cli(capsys, "gimbal", *args)


def run_json(capsys, *args):
    code, out, err = run(capsys, *args, "--format", "json")
    return code, json.loads(out), err


@pytest.fixture
def folder(tmp_path):
    """samples/ copied into a tree, with a subfolder, an unrelated file and no bad glTF."""
    d = tmp_path / "assets"
    (d / "sub").mkdir(parents=True)
    for name in ("gimbal_demo", "flip_demo"):
        for suffix in (".gltf", ".bin"):
            shutil.copy(SAMPLES / (name + suffix), d / (name + suffix))
    for suffix in (".gltf", ".bin"):
        shutil.copy(SAMPLES / ("tank" + suffix), d / "sub" / ("tank" + suffix))
    (d / "notes.txt").write_text("not an asset")
    return d


def test_gimbal_demo_json(capsys):
    code, rep, err = run_json(capsys, DEMO)
    assert code == 1 and err.startswith("tweenkit gimbal: 1 file(s) have channels within --margin 10° of gimbal lock: ")
    assert err.count("\n") == 1  # the reason of exit 1, even with --format json
    (entry,) = rep["files"]
    assert list(entry) == ["file", "channels"] and entry["file"] == str(DEMO)
    (ch,) = entry["channels"]
    assert list(ch) == KEYS
    assert ch["animation"] == "gimbal_sweep" and ch["animation_index"] == 0
    assert ch["node"] == "gimbal" and ch["node_index"] == 0 and ch["order"] == "XYZ"
    assert ch["flagged"] is True and ch["min_margin_deg"] < 1.0 and 0 < ch["worst_time"] < 2
    assert len(ch["intervals"]) == 2 and all(len(iv) == 2 and iv[0] <= iv[1] for iv in ch["intervals"])
    assert len(ch["euler_flips"]) == 2
    assert ch["recommended_order"] != "XYZ" and ch["recommended_margin_deg"] > 10.0
    assert ch["euler_vs_slerp_deg"] > 0.0


def test_order_all_lists_every_channel_and_order(capsys):
    code, rep, _ = run_json(capsys, TANK, "--order", "all")
    chans = rep["files"][0]["channels"]
    assert len(chans) == 6 * 6  # six rotation channels, flagged or not
    assert {c["order"] for c in chans} == {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"}
    turret = {c["order"]: c for c in chans if c["node"] == "turret"}
    assert turret["XYZ"]["flagged"] and turret["ZYX"]["flagged"] and not turret["YXZ"]["flagged"]
    assert code == 1
    code, rep, _ = run_json(capsys, TANK, "--order", "zxy")  # case-insensitive
    assert {c["order"] for c in rep["files"][0]["channels"]} == {"ZXY"}


def test_exit_0_when_nothing_is_flagged(capsys):
    code, rep, _ = run_json(capsys, ANIM_NODE / "Animation_Node_01.gltf", "--order", "XZY")
    assert code == 0 and not rep["files"][0]["channels"][0]["flagged"]
    # The margin decides: gimbal_demo's worst XYZ margin is 0.13 degrees.
    assert run(capsys, DEMO, "--margin", "0.1")[0] == 0
    assert run(capsys, DEMO, "--margin", "0.2")[0] == 1


def test_batch_over_a_folder_recurses(capsys, folder):
    code, rep, _ = run_json(capsys, folder)
    files = [Path(f["file"]) for f in rep["files"]]
    assert files == sorted([folder / "flip_demo.gltf", folder / "gimbal_demo.gltf", folder / "sub" / "tank.gltf"])
    assert code == 1
    assert sum(len(f["channels"]) for f in rep["files"]) == 1 + 1 + 6


def test_bad_file_in_a_batch_exits_2_and_the_others_are_reported(capsys, folder):
    (folder / "broken.gltf").write_text("{not json")
    code, rep, err = run_json(capsys, folder, folder / "missing.glb")
    assert code == 2
    by_name = {Path(f["file"]).name: f for f in rep["files"]}
    assert set(by_name) == {"broken.gltf", "flip_demo.gltf", "gimbal_demo.gltf", "tank.gltf", "missing.glb"}
    assert "invalid JSON" in by_name["broken.gltf"]["error"] and by_name["broken.gltf"]["channels"] == []
    assert by_name["missing.glb"]["error"].endswith("missing.glb: no such file")
    assert by_name["gimbal_demo.gltf"]["channels"][0]["flagged"]
    lines = err.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("tweenkit: error: ") for line in lines)
    assert "broken.gltf" in lines[0] and "missing.glb" in lines[1] and "Traceback" not in err
    # Text: the report still lists the readable files; the errors are one line each on stderr.
    code, out, err = run(capsys, folder)
    assert code == 2 and "gimbal_demo.gltf" in out and "1 unreadable input(s)" in out
    assert err.count("\n") == 1 and "broken.gltf" in err


def test_csv_parses_with_the_issue_columns(capsys, folder):
    code, out, _ = run(capsys, folder, "--format", "csv", "--order", "all")
    rows = list(csv.DictReader(io.StringIO(out)))
    assert tuple(csv.reader(io.StringIO(out)).__next__()) == CSV_COLUMNS
    assert CSV_COLUMNS == ("file", "animation", "node", "order", "min_margin_deg", "worst_time", "flagged",
                           "recommended_order", "recommended_margin_deg", "euler_vs_slerp_deg")
    assert len(rows) == (1 + 1 + 6) * 6 and code == 1
    _, rep, _ = run_json(capsys, folder, "--order", "all")
    chans = [(f["file"], c) for f in rep["files"] for c in f["channels"]]
    for row, (file, c) in zip(rows, chans):
        assert row["file"] == file and row["node"] == c["node"] and row["order"] == c["order"]
        assert row["flagged"] == ("true" if c["flagged"] else "false")
        for key in ("min_margin_deg", "worst_time", "recommended_margin_deg", "euler_vs_slerp_deg"):
            assert float(row[key]) == pytest.approx(c[key])
        assert row["recommended_order"] == c["recommended_order"]


def test_text_lists_flagged_first_worst_first_with_a_suggestion(capsys, folder):
    code, out, err = run(capsys, folder)
    assert code == 1 and err.startswith("tweenkit gimbal: 3 file(s) have") and err.count("\n") == 1
    flagged, _, rest = out.partition("not flagged")
    assert "flagged, worst first" in flagged
    # Worst first: the turret reaches lock exactly (0.00), flip_demo too between two samples (the
    # closed form of its slerp arcs; 0.15 degrees on the 240 Hz samples), gimbal_demo 0.12 degrees.
    pos = [flagged.index(f"· {node} · XYZ: min margin") for node in ("turret", "flipper", "gimbal")]
    assert pos == sorted(pos)
    assert "→ re-key in YXZ (margin 79°) or keep quaternions" in flagged
    assert "Euler flips: 2" in flagged
    assert "wheel_FL" in rest and "wheel_FL" not in flagged


def test_output_file(tmp_path, capsys):
    target = tmp_path / "report.json"
    code, out, err = run(capsys, DEMO, "--format", "json", "-o", target)
    assert code == 1 and out == "" and err.startswith("tweenkit gimbal: ") and err.count("\n") == 1
    assert json.loads(target.read_text())["files"][0]["channels"][0]["flagged"]


def test_plot_writes_one_png_per_flagged_channel(tmp_path, capsys, folder):
    plots = tmp_path / "plots" / "deeper"
    # One order keeps it to a few plots (~0.5 s each); --order all is the same code per order.
    code, rep, err = run_json(capsys, folder, "--order", "XYZ", "--plot", plots)
    flagged = [(Path(f["file"]).stem, c) for f in rep["files"] for c in f["channels"] if c["flagged"]]
    pngs = sorted(plots.glob("*.png"))
    assert len(pngs) == len(flagged) >= 3 and f"wrote {len(pngs)} plot(s)" in err
    assert {p.name for p in pngs} == {f"{stem}__{c['animation']}__{c['node']}__{c['order']}.png"
                                      for stem, c in flagged}
    import matplotlib.image

    from tweenkit.report.figure import FIGURE_DPI, FIGURE_SIZE

    for p in pngs:  # the one lock-zone figure, the same the --html pages show
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE
        assert matplotlib.image.imread(p).shape[:2] == (round(FIGURE_SIZE[1] * FIGURE_DPI),
                                                        round(FIGURE_SIZE[0] * FIGURE_DPI))
    assert not list(plots.glob(".*"))  # no temporary files left behind


def test_plot_names_are_safe_and_never_collide(tmp_path, capsys):
    doc = json.loads(DEMO.read_text())
    doc["animations"][0]["name"] = "a/b: c?"
    doc["nodes"][0]["name"] = "../x y"
    for sub in ("one", "two"):  # the same stem twice
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "g.gltf").write_text(json.dumps(doc))
        shutil.copy(SAMPLES / "gimbal_demo.bin", tmp_path / sub / "gimbal_demo.bin")
    code, _, _ = run(capsys, tmp_path / "one", tmp_path / "two", "--plot", tmp_path / "p")
    assert code == 1
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == ["g__a_b_c__x_y__XYZ.png",
                                                                  "g__a_b_c__x_y__XYZ__2.png"]


def test_glob_inputs(capsys, folder):
    code, rep, _ = run_json(capsys, str(folder / "**" / "*.gltf"))
    assert len(rep["files"]) == 3 and code == 1


@pytest.mark.parametrize("args,text", [
    (["{demo}", "--order", "ABC"], "--order must be one of XYZ, XZY, YXZ, YZX, ZXY, ZYX or all, got 'ABC'"),
    (["{demo}", "--margin", "100"], "--margin must be at most 90 degrees, got 100.0"),
    (["{demo}", "--margin", "nan"], "--margin must be a non-negative number, got nan"),
    (["{demo}", "--margin", "-1"], "--margin must be a non-negative number, got -1.0"),
    (["{demo}", "--plot-top", "-1"], "--plot-top must be 0 or more, got -1"),
    (["{demo}", "--format", "xml"], "Invalid value for '--format'"),
    (["{demo}", "--plot", "{tmp}/afile"], "not a folder"),
    ([], "Missing argument"),
])
def test_usage_errors_exit_2_with_one_line(tmp_path, capsys, args, text):
    (tmp_path / "afile").write_text("x")
    code, out, err = run(capsys, *[a.format(demo=DEMO, tmp=tmp_path) for a in args])
    assert code == 2 and text in err and out == ""
    assert err.count("\n") == 1 and "Traceback" not in err


def test_gimbal_help_stays_light():
    code = ("import sys; from tweenkit_cli.app import main; "
            "rc = main(['gimbal', '--help']); "
            "heavy = [m for m in ('numpy', 'pygltflib', 'scipy', 'matplotlib', 'tweenkit.measurement.gimbal') "
            "if m in sys.modules]; "
            "print(heavy); sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    assert "--order" in proc.stdout and "--plot" in proc.stdout


def test_text_caps_each_list_and_verbose_shows_every_channel(capsys, folder, monkeypatch):
    """The text report lists at most TEXT_ROWS_MAX flagged channels and as many others, and counts
    the rest (--order all on a large rig is thousands of rows); --verbose lists them all."""
    from tweenkit_cli import render_gimbal

    monkeypatch.setattr(render_gimbal, "TEXT_ROWS_MAX", 3)
    _, rep, _ = run_json(capsys, folder, "--order", "all")
    chans = [c for f in rep["files"] for c in f["channels"]]
    n_flagged = sum(c["flagged"] for c in chans)
    assert n_flagged > 3 and len(chans) - n_flagged > 3
    code, out, _ = run(capsys, folder, "--order", "all")
    assert code == 1
    flagged, _, others = out.partition("not flagged")
    assert len(re.findall(r"^ +\d+\. ", flagged, re.M)) == 3
    assert f"… {n_flagged - 3} more flagged channel(s) not shown (--verbose shows them" in flagged
    assert len([ln for ln in others.splitlines() if " │ " in ln]) == 3
    assert f"… {len(chans) - n_flagged - 3} more other channel(s) not shown" in others
    code, out, _ = run(capsys, folder, "--order", "all", "--verbose")
    flagged, _, others = out.partition("not flagged")
    assert code == 1 and "channel(s) not shown" not in out
    assert len(re.findall(r"^ +\d+\. ", flagged, re.M)) == n_flagged
    assert len([ln for ln in others.splitlines() if " │ " in ln]) == len(chans) - n_flagged
