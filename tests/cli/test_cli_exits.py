"""What a bare ``check`` judges, and why every exit 1 says why (issue #28).

An exit of 1 leaves one line on stderr, ``tweenkit COMMAND: …``, whatever ``-o``, ``--format``
or ``--quiet`` say; an exit of 2 its error line. ``check`` measures the resampling error only
at a rate the user gave.
"""
from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET

import pytest
from helpers import CORPUS, ROOT, run_cli

DEMO = ROOT / "samples" / "gimbal_demo.gltf"   # max distance 0.003131 at 30 fps, slerp


@pytest.fixture
def demo(tmp_path):
    for suffix in (".gltf", ".bin"):
        shutil.copy(DEMO.with_suffix(suffix), tmp_path)
    return tmp_path / DEMO.name


def _reason(err: str, command: str) -> str:
    """The last stderr line, checked to be the command's reason line."""
    last = err.splitlines()[-1]
    assert last.startswith(f"tweenkit {command}: "), err
    return last


# defaults ------------------------------------------------------------------------------------


def test_bare_check_applies_the_rules_and_measures_no_resample(capsys, demo):
    code, out, err = run_cli(capsys, "check", demo, "--max-distance", "0.002", "--fps", "30")
    assert code == 1  # the same file fails a limit at a rate the user chose ...
    code, out, err = run_cli(capsys, "check", demo)
    assert code == 0 and err == ""  # ... and a bare check judges its data only
    assert "not measured" in out and "TWEENKIT_MAX_ANGLE" not in out


@pytest.mark.parametrize("flag", ["--max-angle", "--max-distance", "--max-weight", "--shell-distance"])
def test_a_threshold_without_a_rate_is_a_usage_error(capsys, demo, flag):
    code, out, err = run_cli(capsys, "check", demo, flag, "1")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith(f"tweenkit: error: {flag}: a threshold on the resampling error needs a target rate; "
                          "give --fps too")


def test_a_threshold_failure_names_the_rate_and_method(capsys, demo):
    code, out, err = run_cli(capsys, "check", demo, "--fps", "24", "--method", "slerp", "--max-angle", "0.01")
    assert code == 1
    assert "exceeds --max-angle 0.01° (resampled to 24 fps, slerp)" in out


def test_only_beside_thresholds_keeps_them(capsys, demo, tmp_path, monkeypatch):
    # The documented [tool.tweenkit] example (cli/README.md): its `only` must not silence its limits.
    (tmp_path / "pyproject.toml").write_text(
        '[tool.tweenkit]\nfps = 30\nmax-distance = 0.002\nonly = ["ACCESSOR_ANIMATION_*", "ANIMATION_*"]\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, "check", demo.name)
    assert code == 1 and "TWEENKIT_MAX_DISTANCE_EXCEEDED" in out
    assert "exceeds --max-distance 0.002 (resampled to 30 fps, slerp)" in out
    assert _reason(err, "check").endswith(f"{DEMO.name} (TWEENKIT_MAX_DISTANCE_EXCEEDED)")
    # ignore names the rule: that still turns it off
    code, out, _ = run_cli(capsys, "check", demo.name, "--ignore", "TWEENKIT_MAX_*")
    assert code == 0 and "TWEENKIT_MAX_DISTANCE_EXCEEDED" not in out


# every exit code explained -------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["text", "json", "junit", "sarif", "github"])
def test_check_exit_1_says_why_in_every_format_and_with_o(capsys, demo, tmp_path, fmt):
    target = tmp_path / f"check.{fmt}"
    code, out, err = run_cli(capsys, "check", demo, "--fps", "30", "--max-distance", "0.002", "--format", fmt,
                             "-o", target, "--quiet")
    assert code == 1 and out == "" and err.count("\n") == 1
    assert _reason(err, "check") == f"tweenkit check: 1 of 1 file(s) failed: {demo} (TWEENKIT_MAX_DISTANCE_EXCEEDED)"


def test_compare_exit_1_names_the_limit(capsys, demo, tmp_path):
    coarse = tmp_path / "coarse.glb"
    assert run_cli(capsys, "resample", demo, "-o", coarse, "--fps", "2")[0] == 0
    code, out, err = run_cli(capsys, "compare", demo, coarse, "--max-angle", "1", "-o", tmp_path / "r.txt")
    assert code == 1 and out == ""
    why = _reason(err, "compare")
    assert f"{coarse} against {demo}: max angle " in why and "exceeds --max-angle 1°" in why
    assert run_cli(capsys, "compare", demo, coarse, "--max-angle", "180")[0] == 0


@pytest.mark.parametrize("command", ["resample --reduce", "reduce"])
def test_a_missed_reduce_bound_says_why_under_quiet(capsys, demo, tmp_path, command):
    name, *extra = command.split()
    args = [demo, "-o", tmp_path / "o.glb", *extra]
    if name == "resample":  # against the source curve: a tiny bound cannot be met at 30 fps
        args += ["--max-angle", "1e-7"]
    code, out, err = run_cli(capsys, name, *args, "--quiet")
    if name == "reduce":  # reduce keeps every key it needs: the bound is always met
        assert code == 0 and err == ""
        return
    assert code == 1 and out == "" and err.count("\n") == 1
    assert "1 channel(s) could not meet the bound even keeping every key there" in _reason(err, name)


# findings of a file that fails to load -------------------------------------------------------


@pytest.mark.corpus
def test_text_and_junit_list_the_findings_of_an_unreadable_file(capsys, tmp_path):
    src = CORPUS / "invalid" / "gltf-validator-animation" / "sampler_bufferview_bytestride.gltf"
    copy = tmp_path / src.name
    shutil.copy(src, copy)
    code, out, err = run_cli(capsys, "check", copy)
    assert code == 2 and err.count("\n") == 1 and err.startswith(f"tweenkit: error: {copy}: /buffers/0: ")
    assert out.count("error: ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE") == 2
    code, out, _ = run_cli(capsys, "check", copy, "--format", "junit")
    (error,) = ET.fromstring(out.split("\n", 1)[1]).iter("error")
    assert error.text.count("ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE") == 2
    code, out, _ = run_cli(capsys, "check", copy, "--format", "json")
    assert out.count('"ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"') == 2  # the same findings
