"""The plain form of ``resample`` (tweenkit_cli.plain): parsed without Typer, to exactly the
parameters Typer gives, with the same result; anything else goes through Typer."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_cli
from tweenkit_cli import plain, resample_run
from tweenkit_cli.app import build_app

ROOT = Path(__file__).resolve().parents[2]
TANK = ROOT / "samples" / "tank.gltf"


def typer_params(monkeypatch, args) -> dict:
    """The parameters Typer passes to the body of ``resample`` for ``args``."""
    seen = {}
    monkeypatch.setattr(resample_run, "execute", lambda p: seen.update(p) or 0)
    build_app(["resample"])(args=args, prog_name="tweenkit", standalone_mode=False)
    return seen


@pytest.mark.parametrize("tail", [
    ["-o", "o.glb"],
    ["--output", "o.glb", "--fps", "24"],
    ["--fps=12.5", "--method", "SLERP", "-o", "o.gltf", "--force"],
    ["-q", "--method=euler", "-o", "x/o.usda", "--quiet"],
])
def test_the_plain_form_gives_typers_parameters(monkeypatch, tail):
    args = ["resample", str(TANK), *tail]
    assert plain.parse(args) == typer_params(monkeypatch, args)
    assert set(plain.DEFAULTS) == set(typer_params(monkeypatch, ["resample", str(TANK), "-o", "o.glb"]))


@pytest.mark.parametrize("tail", [
    ["-o", "o.glb", "--report", "r.json"],      # a flag outside the plain form
    ["--fps", "24"],                              # no output
    ["-o", "o.glb", "--fps", "abc"],              # Typer's message for a bad value
    ["-o", "o.glb", "--method", "cubic"],
    ["-o", "o.glb", "--fps", "24", "--fps", "30"],
    ["-o", "o.glb", "--help"],
    ["-o"],
    ["-o", "o.glb", "--force=yes"],
])
def test_anything_else_goes_through_typer(tail):
    assert plain.parse(["resample", str(TANK), *tail]) is None


def test_a_folder_or_a_pattern_or_two_inputs_is_not_plain(tmp_path):
    assert plain.parse(["resample", str(TANK.parent), "-o", "out"]) is None
    assert plain.parse(["resample", str(TANK.parent / "*.gltf"), "-o", "out"]) is None
    assert plain.parse(["resample", str(TANK), str(TANK), "-o", "out"]) is None
    assert plain.parse(["inspect", str(TANK)]) is None


def test_the_plain_form_writes_what_typer_writes(tmp_path, capsys, monkeypatch):
    a, b = tmp_path / "a.glb", tmp_path / "b.glb"
    code_a, out_a, err_a = run_cli(capsys, "resample", TANK, "-o", a, "--fps", "24")
    monkeypatch.setattr(plain, "parse", lambda args: None)
    code_b, out_b, err_b = run_cli(capsys, "resample", TANK, "-o", b, "--fps", "24")
    assert (code_a, out_a, err_a.replace("a.glb", "b.glb")) == (code_b, out_b, err_b)
    assert a.read_bytes() == b.read_bytes() and code_a == 0


def test_a_refusal_reads_the_same(tmp_path, capsys, monkeypatch):
    first = run_cli(capsys, "resample", TANK, "-o", TANK)
    monkeypatch.setattr(plain, "parse", lambda args: None)
    assert run_cli(capsys, "resample", TANK, "-o", TANK) == first and first[0] == 2


def test_the_plain_form_starts_without_typer(tmp_path):
    code = ("import sys; from tweenkit_cli.app import main; "
            f"rc = main(['resample', {str(TANK)!r}, '-o', {str(tmp_path / 'o.glb')!r}, '--fps', '24', '-q']); "
            "print(sorted(m for m in ('typer', 'click', 'rich', 'tweenkit.parallel.batch', "
            "'tweenkit.measurement.metrics', 'tweenkit.operations.reduce', 'matplotlib') if m in sys.modules)); "
            "sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]" and (tmp_path / "o.glb").stat().st_size > 0
