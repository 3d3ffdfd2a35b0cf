"""check --format sarif and --format github: the CI formats, their exit codes, escaping and lines."""
from __future__ import annotations

import json
from pathlib import Path

from helpers import rotation_file, sarif_errors
from helpers import run_cli as run
from tweenkit.pipelines.check import FileResult
from tweenkit.rules import Finding
from tweenkit_cli.render_report import check_github

ROOT = Path(__file__).resolve().parents[2]
TANK = ROOT / "samples" / "tank.gltf"


def _bad(tmp_path) -> Path:
    """bad.gltf, pretty-printed, with a key time that goes back (ACCESSOR_ANIMATION_INPUT_NON_INCREASING)."""
    path = rotation_file(tmp_path, "bad.gltf", times=(0.0, 0.5, 0.4))
    path.write_text(json.dumps(json.loads(path.read_text()), indent=2))
    return path


def _line_of(path: Path, text: str) -> int:
    (n,) = [i for i, line in enumerate(path.read_text().splitlines(), 1) if line.strip() == text]
    return n


def test_sarif_is_valid_and_names_rule_pointer_and_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = _bad(tmp_path)
    target = tmp_path / "check.sarif"
    code, out, _ = run(capsys, "check", "bad.gltf", TANK, "--format", "sarif", "-o", target)
    assert code == 1 and out == ""
    log = json.loads(target.read_text())
    assert not sarif_errors(log)
    run_ = log["runs"][0]
    errors = [r for r in run_["results"] if r["level"] == "error"]
    assert [r["ruleId"] for r in errors] == ["ACCESSOR_ANIMATION_INPUT_NON_INCREASING"]
    loc = errors[0]["locations"][0]
    assert loc["logicalLocations"][0]["fullyQualifiedName"] == "/animations/0/samplers/0/input"
    assert loc["physicalLocation"]["artifactLocation"] == {"uri": "bad.gltf", "uriBaseId": "%SRCROOT%"}
    assert loc["physicalLocation"]["region"] == {"startLine": _line_of(bad, '"input": 0,')}
    assert len(run_["tool"]["driver"]["rules"]) == len(json.loads(run(capsys, "rules", "--format", "json")[1])["rules"])


def test_sarif_of_a_passing_run_and_of_a_configured_one(capsys):
    code, out, _ = run(capsys, "check", TANK, "--format", "sarif", "--severity", "TWEENKIT_CONSTANT_TRACK=off")
    log = json.loads(out)
    assert code == 0 and not sarif_errors(log) and log["runs"][0]["results"] == []
    (o,) = log["runs"][0]["invocations"][0]["ruleConfigurationOverrides"]
    assert o["descriptor"]["id"] == "TWEENKIT_CONSTANT_TRACK" and o["configuration"] == {"enabled": False}


def test_github_commands_one_per_finding_with_the_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = _bad(tmp_path)
    (tmp_path / "broken.gltf").write_text("{")
    code, out, err = run(capsys, "check", "bad.gltf", "broken.gltf", "--format", "github")
    assert code == 2, err
    lines = out.splitlines()
    assert len(lines) == 2  # infos are shown only with --verbose
    line = _line_of(bad, '"input": 0,')
    assert lines[0].startswith(f"::error file=bad.gltf,line={line},title=ACCESSOR_ANIMATION_INPUT_NON_INCREASING::"
                               "bad.gltf: /animations/0/samplers/0/input: ")
    assert lines[1].startswith("::error file=broken.gltf,title=unreadable input::broken.gltf: not a glTF file")
    code, out, err = run(capsys, "check", "bad.gltf", "broken.gltf", "--format", "github", "--verbose")
    lines = out.splitlines()
    assert code == 2 and len(lines) == 3, err
    assert lines[1].startswith("::notice file=bad.gltf,line=") and "title=TWEENKIT_NOT_MEASURED::" in lines[1]


def test_github_strict_warnings_and_a_clean_run(capsys):
    flip = ROOT / "samples" / "flip_demo.gltf"
    code, out, _ = run(capsys, "check", flip, "--format", "github")
    assert code == 0 and out.startswith("::warning file=") and "title=TWEENKIT_ROTATION_HEMISPHERE_FLIP::" in out
    code, out, _ = run(capsys, "check", TANK, "--format", "github")
    assert code == 0 and out.strip() == ""


def test_github_escaping(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    odd = tmp_path / "a:b,c%.glb"
    f = Finding("CODE", "warning", "100% wrong\r\nnext: line, two", pointer="/x")
    out = check_github([FileResult(str(odd), "failed", findings=[f])], {})
    assert out == "::warning file=a%3Ab%2Cc%25.glb,title=CODE::100%25 wrong%0D%0Anext: line, two\n"
