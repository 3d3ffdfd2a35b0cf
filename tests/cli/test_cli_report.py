"""compare, resample --report and check: formats, exit codes, JUnit, pyproject defaults."""
from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from helpers import morph_file
from helpers import run_cli as run

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples"
TANK = SAMPLES / "tank.gltf"


@pytest.fixture
def tank5(tmp_path, capsys):
    out = tmp_path / "tank5.glb"
    report = tmp_path / "r.json"
    code, _, err = run(capsys, "resample", TANK, "-o", out, "--fps", "5", "--report", report)
    assert code == 0, err
    return out, json.loads(report.read_text())


def test_resample_report_and_compare_agree(tank5, capsys):
    out, report = tank5
    assert report["fps"] == 5.0 and report["method"] == "auto"
    assert report["reference"] == str(TANK) and report["candidate"] == str(out)
    keys = {"animation", "node", "node_index", "path", "keys_in", "keys_out", "max_angle_deg",
            "mean_angle_deg", "rms_angle_deg", "worst_time", "max_distance"}
    assert all(keys <= set(c) for c in report["channels"])
    s = report["summary"]
    assert s["channels"] == 6 and s["max_angle_deg"] > 1 and s["worst"]["animation"] == "aim"
    code, stdout, _ = run(capsys, "compare", TANK, out, "--format", "json")
    assert code == 0
    cmp = json.loads(stdout)
    assert [c["max_angle_deg"] for c in cmp["channels"]] == pytest.approx(
        [c["max_angle_deg"] for c in report["channels"]], rel=1e-6)


def test_compare_formats_and_threshold(tank5, capsys):
    out, report = tank5
    code, text, _ = run(capsys, "compare", TANK, out)
    assert code == 0 and "max angle" in text
    rows = [l.split("│") for l in text.splitlines() if "rotation" in l]
    worst = [float(r[4]) for r in rows]
    assert len(rows) == 6 and worst == sorted(worst, reverse=True)  # worst channels first
    code, text, _ = run(capsys, "compare", TANK, out, "--format", "csv")
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 6 and float(rows[0]["max_angle_deg"]) > 0
    code, text, _ = run(capsys, "compare", TANK, out, "--format", "markdown")
    assert text.startswith("# tweenkit error report") and "| animation | node |" in text
    code, _, _ = run(capsys, "compare", TANK, out, "--max-angle", "0.01")
    assert code == 1
    code, _, _ = run(capsys, "compare", TANK, out, "--max-angle", "90")
    assert code == 0
    code, _, err = run(capsys, "compare", TANK, "missing.glb")
    assert code == 2 and "missing.glb: no such file" in err


def test_check_exit_codes_and_json(tmp_path, capsys):
    code, out, _ = run(capsys, "check", TANK, "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["files"][0]["status"] == "passed" and data["summary"]["passed"] == 1
    code, out, _ = run(capsys, "check", TANK, "--fps", "3", "--max-angle", "0.5", "--format", "json")
    data = json.loads(out)
    assert code == 1 and data["files"][0]["status"] == "failed"
    f = data["files"][0]["findings"][0]
    assert f["code"] == "TWEENKIT_MAX_ANGLE_EXCEEDED" and f["severity"] == "error" and "exceeds --max-angle 0.5" in f["message"]
    assert set(f) >= {"code", "severity", "message", "pointer", "animation", "node", "time"}
    # A bad file is an error (exit 2) and does not stop the others.
    bad = tmp_path / "bad.gltf"
    bad.write_text("{")
    code, out, _ = run(capsys, "check", TANK, bad, SAMPLES / "flip_demo.gltf", "--format", "json")
    data = json.loads(out)
    assert code == 2
    assert [r["file"] for r in data["files"]] == sorted(r["file"] for r in data["files"])  # sorted by path
    status = {Path(r["file"]).name: r["status"] for r in data["files"]}
    assert status == {"bad.gltf": "error", "tank.gltf": "passed", "flip_demo.gltf": "passed"}
    assert "invalid JSON" in next(r["error"] for r in data["files"] if r["file"] == str(bad))
    assert data["summary"] == {**data["summary"], "files": 3, "passed": 2, "errors": 1}


def test_check_strict_fails_on_warnings(capsys):
    flip = SAMPLES / "flip_demo.gltf"
    code, _, _ = run(capsys, "check", flip)
    assert code == 0
    code, out, _ = run(capsys, "check", flip, "--strict")
    assert code == 1 and "TWEENKIT_ROTATION_HEMISPHERE_FLIP" in out


def test_check_junit_is_well_formed(tmp_path, capsys):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00\x10")
    target = tmp_path / "junit.xml"
    code, out, _ = run(capsys, "check", TANK, bad, "--fps", "3", "--max-angle", "0.5",
                       "--format", "junit", "-o", target)
    assert code == 2 and out == ""
    root = ET.parse(target).getroot()
    assert root.tag == "testsuite" and root.get("errors") == "1" and root.get("failures") == "1"
    cases = root.findall("testcase")
    assert {(c.get("classname"), c.get("name")) for c in cases} == {(str(TANK), "aim"), (str(bad), "(file)")}
    failure = next(c for c in cases if c.get("name") == "aim").find("failure")
    assert "exceeds --max-angle 0.5°" in failure.get("message") and "rotation" in failure.get("message")


def test_check_reads_pyproject_defaults(tmp_path, capsys, monkeypatch):
    (tmp_path / "pyproject.toml").write_text('[tool.tweenkit]\nfps = 3\nmax-angle = 0.5\n')
    sub = tmp_path / "deep" / "er"
    sub.mkdir(parents=True)
    monkeypatch.chdir(sub)
    code, out, _ = run(capsys, "check", TANK, "--format", "json")
    assert code == 1  # 3 fps with a 0.5 degree limit fails the tank
    code, out, _ = run(capsys, "check", TANK, "--format", "json", "--max-angle", "45")
    assert code == 0  # the command line wins
    (tmp_path / "pyproject.toml").write_text('[tool.tweenkit]\nfps = "fast"\n')
    code, _, err = run(capsys, "check", TANK)
    assert code == 2 and "[tool.tweenkit] fps: must be a positive number, got 'fast'" in err


def test_check_folder_and_glob(tmp_path, capsys):
    code, out, _ = run(capsys, "check", SAMPLES, "--format", "json")
    assert code == 0 and len(json.loads(out)["files"]) == 3
    code, out, _ = run(capsys, "check", str(SAMPLES / "*_demo.gltf"), "--format", "json")
    assert [Path(f["file"]).name for f in json.loads(out)["files"]] == ["flip_demo.gltf", "gimbal_demo.gltf"]
    code, out, _ = run(capsys, "check", str(tmp_path / "*.glb"), "--format", "json")
    assert code == 2 and "pattern matches no file" in json.loads(out)["files"][0]["error"]


def test_records_json_is_the_same_document_one_record_per_line():
    import json

    from tweenkit_cli.render import records_json

    doc = {"files": [{"file": "a.glb", "channels": [{"node": "n", "max": 0.1 + 0.2, "t": None}] * 3,
                      "findings": [], "n": {1: True}}],
           "summary": {"files": 1, "weird \"key\"": [1, 2.5e-300, "é"]}}
    for depth in range(6):
        assert json.loads(records_json(doc, depth)) == json.loads(json.dumps(doc))
    lines = records_json(doc, 4).splitlines()
    assert sum(line.strip().startswith('{"node"') for line in lines) == 3   # each record on its own line
    assert records_json(doc, 10) == json.dumps(doc, indent=2)               # deep enough: json's own layout


# morph-target weights ----------------------------------------------------------------------


@pytest.fixture
def morph1(tmp_path, capsys):
    """A weights channel whose target 1 spikes to 1 at 0.5 s, resampled at 1 fps (the spike is lost)."""
    src = morph_file(tmp_path)
    out = tmp_path / "m1.gltf"
    report = tmp_path / "r.json"
    code, _, err = run(capsys, "resample", src, "-o", out, "--fps", "1", "--report", report)
    assert code == 0, err
    return src, out, json.loads(report.read_text())


def test_weights_in_every_compare_format(morph1, capsys):
    src, out, report = morph1
    (ch,) = report["channels"]
    assert ch["path"] == "weights" and ch["worst_target"] == 1 and ch["worst_time"] == 0.5
    assert abs(ch["max_weight_error"] - 1.0) < 1e-6 and 0 < ch["mean_weight_error"] < ch["rms_weight_error"] < 1
    s = report["summary"]
    assert s["max_angle_deg"] is None and s["worst"] is None          # no rotation channel: not 0
    assert abs(s["max_weight_error"] - 1.0) < 1e-6
    assert s["worst_weight"] == {"animation": "morph", "node": "blob", "node_index": 0, "target": 1, "time": 0.5}
    code, text, _ = run(capsys, "compare", src, out)
    assert code == 0
    assert f"{out} against {src}:" in text and "max angle -;" in text
    assert "max weight error 1 (morph / blob target 1 at 0.5 s)" in text
    row = next(l for l in text.splitlines()[text.splitlines().index(
        "morph-target weights (absolute), worst first"):] if l.startswith("morph "))
    assert [c.strip() for c in row.split("│")][3:7] == ["1", f"{ch['mean_weight_error']:.4g}",
                                                       f"{ch['rms_weight_error']:.4g}", "1"]
    code, text, _ = run(capsys, "compare", src, out, "--format", "csv")
    (row,) = csv.DictReader(io.StringIO(text))
    assert abs(float(row["max_weight_error"]) - 1.0) < 1e-6 and row["worst_target"] == "1"
    assert row["max_angle_deg"] == "" and float(row["rms_weight_error"]) == pytest.approx(ch["rms_weight_error"])
    code, text, _ = run(capsys, "compare", src, out, "--format", "markdown")
    assert "max weight error 1 (morph / blob target 1 at 0.5 s)" in text
    assert "| max weight | mean weight | rms weight | worst target |" in text
    assert text.splitlines()[-1] == (f"| morph | blob | weights | 5 | 3 | - | - | - | 0.5 | 0 | 1 | "
                                     f"{ch['mean_weight_error']:.4g} | {ch['rms_weight_error']:.4g} | 1 |")


def test_compare_max_weight_exits_1_when_exceeded(morph1, capsys):
    src, out, _ = morph1
    assert run(capsys, "compare", src, out, "--max-weight", "0.9")[0] == 1
    assert run(capsys, "compare", src, out, "--max-weight", "1.5")[0] == 0
    # angle and distance limits judge nothing here: weights are not angles
    assert run(capsys, "compare", src, out, "--max-angle", "0.001", "--max-distance", "1e-9")[0] == 0
    code, _, err = run(capsys, "compare", src, out, "--max-weight", "-1")
    assert code == 2 and "--max-weight must be a non-negative number" in err


def test_check_max_weight_threshold_finding(morph1, tmp_path, capsys, monkeypatch):
    src, _, _ = morph1
    code, out, _ = run(capsys, "check", src, "--fps", "1", "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["summary"]["max_angle_deg"] is None
    assert abs(data["summary"]["max_weight_error"] - 1.0) < 1e-6
    assert data["files"][0]["channels"][0]["worst_target"] == 1
    code, out, _ = run(capsys, "check", src, "--fps", "1", "--max-weight", "0.5", "--format", "json")
    (f,) = [f for f in json.loads(out)["files"][0]["findings"] if f["severity"] == "error"]
    assert code == 1 and f["code"] == "TWEENKIT_MAX_WEIGHT_EXCEEDED"
    assert f["message"].endswith("morph / blob weights: 1 (morph target 1) at 0.5 s exceeds --max-weight 0.5 (resampled to 1 fps, slerp)")
    assert (f["animation"], f["node"], f["time"]) == ("morph", "blob", 0.5)
    code, text, _ = run(capsys, "check", src, "--fps", "1", "--max-weight", "0.5")
    # No --max-distance: check measures no shell distance (README: check).
    assert code == 1 and "max angle -, max distance -, max weight error 1," in text
    code, text, _ = run(capsys, "check", src, "--fps", "1", "--max-weight", "0.5", "--format", "junit")
    failure = ET.fromstring(text.split("\n", 1)[1]).find("testcase/failure")
    assert failure.get("type") == "TWEENKIT_MAX_WEIGHT_EXCEEDED" and "--max-weight 0.5" in failure.get("message")
    assert run(capsys, "check", src, "--fps", "1", "--max-weight", "1.5")[0] == 0
    # [tool.tweenkit] max_weight, and the command line wins
    (tmp_path / "pyproject.toml").write_text("[tool.tweenkit]\nfps = 1\nmax-weight = 0.5\n")
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "check", src)[0] == 1
    assert run(capsys, "check", src, "--max-weight", "2")[0] == 0
    (tmp_path / "pyproject.toml").write_text('[tool.tweenkit]\nmax_weight = "low"\n')
    code, _, err = run(capsys, "check", src)
    assert code == 2 and "[tool.tweenkit] max_weight: must be a non-negative number, got 'low'" in err


def test_junit_failure_names_the_worst_channel(capsys):
    """At 5 fps the tank's turret (node 6) strays 9°, the wheels (nodes 2-5) 6°: the failure message
    names the turret, not the first failing channel by node order."""
    code, out, _ = run(capsys, "check", TANK, "--fps", "5", "--max-angle", "0.1", "--format", "json")
    channels = json.loads(out)["files"][0]["channels"]
    first_failing = min((c for c in channels if c["max_angle_deg"] > 0.1), key=lambda c: c["node_index"])
    worst = max(channels, key=lambda c: c["max_angle_deg"])
    assert (first_failing["node"], worst["node"]) == ("wheel_FL", "turret")   # the test means something
    code, out, _ = run(capsys, "check", TANK, "--fps", "5", "--max-angle", "0.1", "--format", "junit")
    failure = ET.fromstring(out.split("\n", 1)[1]).find("testcase/failure")
    assert code == 1 and "aim / turret rotation: 9° at 0.5 s exceeds --max-angle 0.1°" in failure.get("message")
    lines = failure.text.splitlines()
    assert "turret" in lines[0] and "barrel" in lines[-1]           # every failing channel, worst first
