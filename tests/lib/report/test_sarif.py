"""tweenkit.report.sarif: check results as SARIF 2.1.0, valid against the OASIS schema kept here
(sarif-schema-2.1.0.json; README.md says where it comes from)."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from helpers import rotation_file, sarif_errors
from tweenkit.pipelines.check import CheckOptions, FileResult, check_file
from tweenkit.report.sarif import SRCROOT, logical_kind, rule_name, sarif_log
from tweenkit.rules import CODES, Finding, describe_rules, make_config

RULES = describe_rules()


def assert_valid(log: dict) -> None:
    errors = sarif_errors(log)
    assert not errors, "; ".join(errors[:5])


def _non_increasing(tmp_path, name="bad.gltf"):
    """A .gltf (pretty-printed) whose only sampler's input goes back in time: a spec error the reader refuses."""
    path = rotation_file(tmp_path, name, times=(0.0, 0.5, 0.4))
    path.write_text(json.dumps(json.loads(path.read_text()), indent=2))
    return path


@pytest.fixture
def checked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = _non_increasing(tmp_path)
    broken = tmp_path / "broken.gltf"
    broken.write_text("{")
    good = rotation_file(tmp_path, "good.glb")
    results = [check_file(p) for p in (Path("bad.gltf"), Path("broken.gltf"), good)]
    return tmp_path, bad, results


def test_the_schema_rejects_what_it_should():
    """The validator is live: a wrong level, a missing message and a bad version are refused."""
    good = {"version": "2.1.0", "runs": [{"tool": {"driver": {"name": "t"}},
                                          "results": [{"ruleId": "X", "level": "error", "message": {"text": "m"}}]}]}
    assert_valid(good)
    for change in (lambda d: d["runs"][0]["results"][0].update(level="fatal"),
                   lambda d: d["runs"][0]["results"][0].pop("message"),
                   lambda d: d.update(version="2.0.0"),
                   lambda d: d["runs"][0]["tool"]["driver"].update(rules=[{"name": "no id"}])):
        bad = copy.deepcopy(good)
        change(bad)
        assert sarif_errors(bad), bad


def test_a_failed_a_broken_and_a_good_file(checked):
    base, bad, results = checked
    assert [r.status for r in results] == ["failed", "error", "passed"]
    log = sarif_log(results, RULES, base)
    assert_valid(log)
    assert log["version"] == "2.1.0" and log["$schema"].endswith("sarif-schema-2.1.0.json")
    run = log["runs"][0]
    assert run["originalUriBaseIds"][SRCROOT]["uri"] == base.as_uri() + "/"
    results_ = run["results"]
    assert len(results_) == sum(len(r.findings) for r in results)
    first = results_[0]
    assert first["ruleId"] == "ACCESSOR_ANIMATION_INPUT_NON_INCREASING" and first["level"] == "error"
    assert run["tool"]["driver"]["rules"][first["ruleIndex"]]["id"] == first["ruleId"]
    assert "key 2 at 0.4 s is not after key 1" in first["message"]["text"]
    loc = first["locations"][0]
    assert loc["physicalLocation"]["artifactLocation"] == {"uri": "bad.gltf", "uriBaseId": SRCROOT}
    assert loc["logicalLocations"] == [{"name": "input", "fullyQualifiedName": "/animations/0/samplers/0/input",
                                        "kind": "property"}]
    line = loc["physicalLocation"]["region"]["startLine"]
    assert bad.read_text().splitlines()[line - 1].strip() == '"input": 0,'
    note = next(r for r in results_ if r["ruleId"] == "TWEENKIT_NOT_MEASURED")
    assert note["level"] == "note"
    assert note["locations"][0]["logicalLocations"][0]["kind"] == "value"            # /accessors/0
    inv = run["invocations"][0]
    assert inv["executionSuccessful"] is False
    (n,) = inv["toolExecutionNotifications"]
    assert n["level"] == "error" and "invalid JSON" in n["message"]["text"]
    assert n["locations"][0]["physicalLocation"]["artifactLocation"]["uri"] == "broken.gltf"
    assert "ruleConfigurationOverrides" not in inv


def test_the_rules_are_the_catalogue_with_their_help(checked):
    base, _, results = checked
    driver = sarif_log(results, RULES, base)["runs"][0]["tool"]["driver"]
    assert driver["name"] == "tweenkit" and driver["version"]
    rules = driver["rules"]
    assert [r["id"] for r in rules] == list(CODES)
    by_id = {r["id"]: r for r in rules}
    neg = by_id["ACCESSOR_ANIMATION_INPUT_NEGATIVE"]
    assert neg["name"] == "AccessorAnimationInputNegative"
    assert neg["shortDescription"]["text"] == "animation key times must not be negative"
    assert "glTF-Validator's own" in neg["fullDescription"]["text"] and "raw glTF JSON" in neg["help"]["text"]
    assert neg["defaultConfiguration"] == {"level": "error"}
    assert by_id["TWEENKIT_NOT_MEASURED"]["defaultConfiguration"] == {"level": "note"}
    assert {r["defaultConfiguration"]["level"] for r in rules} <= {"error", "warning", "note"}


def test_configured_severities_are_overrides(tmp_path):
    config = make_config(None, None, [("TWEENKIT_ROTATION_HEMISPHERE_FLIP", "error"),
                                      ("TWEENKIT_LONG_KEY_GAP", "off")])
    rules = describe_rules(config)
    result = check_file(_non_increasing(tmp_path), CheckOptions(), config)
    log = sarif_log([result], rules, tmp_path)
    assert_valid(log)
    overrides = {o["descriptor"]["id"]: o for o in log["runs"][0]["invocations"][0]["ruleConfigurationOverrides"]}
    assert overrides["TWEENKIT_ROTATION_HEMISPHERE_FLIP"]["configuration"] == {"level": "error"}
    assert overrides["TWEENKIT_LONG_KEY_GAP"]["configuration"] == {"enabled": False}
    assert overrides["TWEENKIT_LONG_KEY_GAP"]["descriptor"]["index"] == list(CODES).index("TWEENKIT_LONG_KEY_GAP")
    assert len(overrides) == 2
    assert log["runs"][0]["invocations"][0]["executionSuccessful"] is True


def test_files_outside_the_base_and_usd_paths(tmp_path):
    base = tmp_path / "work"
    base.mkdir()
    usd = tmp_path / "rig 1.usda"
    findings = [Finding("TWEENKIT_USD_EULER_JUMP", "warning", "jump", pointer="/Root/Arm.xformOp:rotateXYZ"),
                Finding("TWEENKIT_USD_TCPS_NOT_AUTHORED", "info", "tcps", pointer="/Root"),
                Finding("TWEENKIT_MAX_ANGLE_EXCEEDED", "error", "over", animation="a", node="n")]
    log = sarif_log([FileResult(str(usd), "failed", findings=findings)], RULES, base)
    assert_valid(log)
    jump, tcps, over = log["runs"][0]["results"]
    assert jump["locations"][0]["physicalLocation"]["artifactLocation"] == {"uri": usd.as_uri()}
    assert "%20" in usd.as_uri() and "region" not in jump["locations"][0]["physicalLocation"]
    assert jump["locations"][0]["logicalLocations"][0]["kind"] == "property"
    assert tcps["locations"][0]["logicalLocations"][0] == {"name": "Root", "fullyQualifiedName": "/Root",
                                                          "kind": "object"}
    assert "logicalLocations" not in over["locations"][0]                # a threshold names no pointer
    assert [r["level"] for r in (jump, tcps, over)] == ["warning", "note", "error"]


def test_names_and_kinds():
    assert rule_name("TWEENKIT_MAX_ANGLE_EXCEEDED") == "TweenkitMaxAngleExceeded"
    assert logical_kind("/animations/0", "a.gltf") == "value"
    assert logical_kind("/animations/0/samplers", "a.glb") == "property"
    assert logical_kind("/World/Arm", "a.usdz") == "object"
    assert logical_kind("/World/Arm.xformOp:orient", "a.USD") == "property"
