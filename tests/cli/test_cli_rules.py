"""`tweenkit rules`, and the rule options of `check` and `resample --force` through main().

The lead registers the commands and options in app.py / check_cmd.py; until then
the tests of unregistered options are skipped (the library side is tested in
tests/lib/test_check.py).
"""
from __future__ import annotations

import json

import pytest
from gltf_builder import quats_about_y
from helpers import rotation_file
from helpers import run_cli as run

from tweenkit.rules import CODES, RULES_BY_CODE
from tweenkit_cli.app import app


def _options(command: str) -> set[str]:
    for c in app.registered_commands:
        if (c.name or c.callback.__name__) == command:
            import inspect

            opts = set()
            for p in inspect.signature(c.callback).parameters.values():
                default = p.default
                opts.update(getattr(default, "param_decls", ()) or ())
            return opts
    return set()


wired_check = pytest.mark.skipif("--ignore" not in _options("check"),
                                 reason="check --ignore/--only/--severity not registered yet (see the report)")


def non_unit(tmp_path, name="n.gltf"):
    q = quats_about_y([0, 45, 90])
    q[1] *= 1.2
    return rotation_file(tmp_path, name, quats=q)


def test_rules_lists_every_rule(capsys):
    code, out, err = run(capsys, "rules")
    assert code == 0 and err == ""
    for c in CODES:
        assert c in out
    assert "[warning; scene; tweenkit]" in out.split("TWEENKIT_ROTATION_HEMISPHERE_FLIP", 1)[1].splitlines()[0]
    assert RULES_BY_CODE["ACCESSOR_ANIMATION_INPUT_NEGATIVE"].description in out


def test_rules_json_is_stable(capsys, tmp_path):
    code, out, _ = run(capsys, "rules", "--format", "json")
    data = json.loads(out)
    assert code == 0 and [r["code"] for r in data["rules"]] == list(CODES)
    assert set(data["rules"][0]) == {"code", "severity", "effective", "scope", "validator", "description"}
    target = tmp_path / "rules.json"
    code, out, _ = run(capsys, "rules", "--format", "json", "-o", target)
    assert code == 0 and out == "" and json.loads(target.read_text()) == data


def test_rules_shows_the_configured_severity(capsys, tmp_path, monkeypatch):
    (tmp_path / "pyproject.toml").write_text(
        '[tool.tweenkit]\nignore = ["TWEENKIT_LONG_KEY_GAP"]\n'
        'severity = { TWEENKIT_ROTATION_HEMISPHERE_FLIP = "error" }\n')
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "rules", "--format", "json")
    rows = {r["code"]: r for r in json.loads(out)["rules"]}
    assert rows["TWEENKIT_LONG_KEY_GAP"]["effective"] == "off"
    assert rows["TWEENKIT_ROTATION_HEMISPHERE_FLIP"]["effective"] == "error"
    code, out, _ = run(capsys, "rules")
    assert "error (default warning)" in out
    (tmp_path / "pyproject.toml").write_text('[tool.tweenkit]\nignore = ["NOPE"]\n')
    code, _, err = run(capsys, "rules")
    assert code == 2 and "pyproject.toml: [tool.tweenkit] ignore: unknown rule code 'NOPE'" in err and "Traceback" not in err


def test_check_spec_error_is_exit_1_and_unreadable_is_exit_2(capsys, tmp_path):
    p = rotation_file(tmp_path, times=(0.0, 1.0, 1.0))
    code, out, _ = run(capsys, "check", p, "--format", "json")
    f = json.loads(out)["files"][0]
    assert code == 1 and f["status"] == "failed" and f["error"] is None
    assert f["findings"][0]["code"] == "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"
    assert f["findings"][0]["pointer"] == "/animations/0/samplers/0/input" and f["findings"][0]["key"] == 2
    bin_file = p.with_suffix(".bin")
    bin_file.unlink()
    code, out, _ = run(capsys, "check", p, "--format", "json")
    f = json.loads(out)["files"][0]
    assert code == 2 and f["status"] == "error" and "/buffers/0/uri" in f["error"]


def test_check_text_lists_findings_with_codes(capsys, tmp_path):
    code, out, _ = run(capsys, "check", non_unit(tmp_path))
    assert code == 1 and "error: ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION" in out


@wired_check
def test_check_ignore_only_severity_options(capsys, tmp_path):
    p = non_unit(tmp_path)
    c = "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
    assert run(capsys, "check", p)[0] == 1
    assert run(capsys, "check", p, "--ignore", c)[0] == 0
    assert run(capsys, "check", p, "--only", "TWEENKIT_*")[0] == 0
    assert run(capsys, "check", p, "--severity", f"{c}=warning")[0] == 0
    assert run(capsys, "check", p, "--severity", f"{c}=warning", "--strict")[0] == 1
    code, _, err = run(capsys, "check", p, "--ignore", "NOPE")
    assert code == 2 and "unknown rule code 'NOPE'" in err


@wired_check
def test_check_reads_rule_settings_from_pyproject(capsys, tmp_path, monkeypatch):
    p = non_unit(tmp_path)
    (tmp_path / "pyproject.toml").write_text(
        '[tool.tweenkit]\nseverity = { ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION = "info" }\n')
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "check", p)[0] == 0
    assert run(capsys, "check", p, "--severity",
               "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION=error")[0] == 1


def test_resample_repairs_what_has_one_repair_and_says_so_in_one_line(capsys, tmp_path):
    p = non_unit(tmp_path)
    out = tmp_path / "out.glb"
    before = p.read_bytes()
    code, _, err = run(capsys, "resample", p, "-o", out)
    assert code == 0 and out.exists() and p.read_bytes() == before
    notes = [line for line in err.splitlines() if line.startswith("note:")]
    assert notes == ["note: repaired 1 non-unit rotation keys in 1 channel(s) (divided by their length)"]
    code, _, err = run(capsys, "resample", p, "-o", tmp_path / "q.glb", "--quiet")
    assert code == 0 and "note:" not in err
    bad = rotation_file(tmp_path, "b.gltf", times=(0.0, 1.0, 0.5))
    for extra in ((), ("--force",)):
        code, _, err = run(capsys, "resample", bad, "-o", tmp_path / "b.glb", *extra)
        assert code == 2 and not (tmp_path / "b.glb").exists() and "ACCESSOR_ANIMATION_INPUT_NON_INCREASING" in err
