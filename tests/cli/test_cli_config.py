"""Every command that reads [tool.tweenkit] (check, rules) refuses a bad pyproject.toml in one
line at the file, table and key, through main(); a flag's message still names the flag."""
from __future__ import annotations

import pytest

from helpers import run_cli
from hostile.config_cases import PYPROJECTS, TANK


@pytest.mark.parametrize("command", [["check", TANK], ["rules"]], ids=["check", "rules"])
@pytest.mark.parametrize("name, text, says", PYPROJECTS, ids=[p[0] for p in PYPROJECTS])
def test_bad_pyproject_is_one_line_at_its_place(capsys, tmp_path, monkeypatch, command, name, text, says):
    (tmp_path / "pyproject.toml").write_bytes(text if isinstance(text, bytes) else text.encode())
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, *command)
    assert code == 2 and out == ""
    assert err.startswith(f"tweenkit: error: pyproject.toml: {says}") and err.count("\n") == 1, err
    assert "--" not in err and "Traceback" not in err  # no flag that was never given


def test_flags_keep_their_names_and_win(capsys, tmp_path, monkeypatch):
    (tmp_path / "pyproject.toml").write_text("[tool.tweenkit]\nfps = 30\n")
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "check", TANK, "--fps", "nan")
    assert code == 2 and err == "tweenkit: error: --fps must be a positive number, got nan\n"
    code, _, err = run_cli(capsys, "check", TANK, "--max-angle", "200")
    assert code == 2 and err == "tweenkit: error: --max-angle must be at most 180 degrees, got 200.0\n"
    code, _, err = run_cli(capsys, "check", TANK, "--severity", "TWEENKIT_LONG_KEY_GAP=loud")
    assert code == 2 and "--severity TWEENKIT_LONG_KEY_GAP must be one of error, warning, info, off" in err
