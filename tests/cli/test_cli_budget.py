"""Every sampling command refuses a two-key clip spanning 1e7 s with one line, in little memory;
``--max-samples`` and ``TWEENKIT_MAX_SAMPLES`` raise the limit."""
from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT, rotation_file, run_cli, require_module

#: Address space a refusal runs in: far below the GBs the clip would take.
CAP = 3 * 2 ** 30


def _capped():
    resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))


def tweenkit(*args, env=None, cwd=None):
    environ = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "lib"), str(ROOT / "cli")]),
               **(env or {})}
    environ.pop("TWEENKIT_MAX_SAMPLES", None) if env is None or "TWEENKIT_MAX_SAMPLES" not in env else None
    return subprocess.run([sys.executable, "-m", "tweenkit_cli", *map(str, args)], capture_output=True, text=True,
                          env=environ, cwd=cwd, preexec_fn=_capped, timeout=300)


@pytest.fixture(scope="module")
def long_clip(tmp_path_factory) -> Path:
    return rotation_file(tmp_path_factory.mktemp("long"), "long.gltf", times=(0.0, 1e7))


COMMANDS = {
    "resample --report": ["resample", "{f}", "-o", "{d}/x.gltf", "--report", "{d}/r.json"],
    "resample --report, coarse": ["resample", "{f}", "-o", "{d}/x.gltf", "--report", "{d}/r.json", "--fps", "0.001"],
    "resample --reduce": ["resample", "{f}", "-o", "{d}/x.gltf", "--reduce", "--fps", "0.001"],
    "compare": ["compare", "{f}", "{f}"],
    "gimbal": ["gimbal", "{f}"],
    "gimbal --plot": ["gimbal", "{f}", "--plot", "{d}/plots"],
    "reduce": ["reduce", "{f}", "-o", "{d}/x.gltf"],
    "convert --fps": ["convert", "{f}", "{d}/x.usda", "--fps", "30"],
}


@pytest.mark.parametrize("name", list(COMMANDS))
def test_the_long_clip_is_refused_with_one_line(name, long_clip, tmp_path):
    args = [a.format(f=long_clip, d=tmp_path) for a in COMMANDS[name]]
    p = tweenkit(*args)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
    assert str(long_clip) in p.stderr and "over the limit" in p.stderr and "--max-samples" in p.stderr
    assert "out of memory" not in p.stderr and "internal error" not in p.stderr
    assert not (tmp_path / "x.gltf").exists() and not (tmp_path / "x.usda").exists()


def test_check_reports_the_refusal_as_the_file_s_error(long_clip):
    """``check`` reports a bad file in its report (stdout) and on stderr, as for any unreadable input."""
    p = tweenkit("check", long_clip, "--fps", "30")
    assert p.returncode == 2 and p.stderr.startswith("tweenkit: error: ") and p.stderr.count("\n") == 1
    lines = [line for line in p.stdout.splitlines() if line.startswith("ERROR")]
    assert len(lines) == 1 and str(long_clip) in lines[0] and "over the limit" in lines[0]


def test_convert_without_fps_writes_the_two_keys(long_clip, tmp_path):
    """Without --fps, convert writes the keys as they are: two time samples, nothing to refuse."""
    require_module("pxr")
    p = tweenkit("convert", long_clip, tmp_path / "x.usda")
    assert p.returncode == 0, p.stderr


@pytest.mark.parametrize("bad", ["0", "-5", "many"])
def test_max_samples_is_validated(capsys, long_clip, bad):
    code, out, err = run_cli(capsys, "compare", long_clip, long_clip, "--max-samples", bad)
    assert code == 2 and err.count("\n") == 1 and "--max-samples" in err


def test_raising_the_limit_lets_a_long_clip_through(capsys, tmp_path, monkeypatch):
    """Two hours: 1.7 M dense samples, over a limit of 1 M, through at 50 M (flag or env);
    ten minutes in gimbal: 144 k samples x 7 decompositions, held (limit / 4)."""
    f = rotation_file(tmp_path, "two_hours.gltf", times=(0.0, 7200.0))
    g = rotation_file(tmp_path, "ten_minutes.gltf", times=(0.0, 600.0))
    monkeypatch.setenv("TWEENKIT_MAX_SAMPLES", "1000000")
    code, _, err = run_cli(capsys, "compare", f, f)
    assert code == 2 and "over the limit of 1,000,000" in err
    code, _, err = run_cli(capsys, "gimbal", g)
    assert code == 2 and "over the limit for work held in memory, 250,000" in err
    code, out, err = run_cli(capsys, "compare", f, f, "--max-samples", "50000000")
    assert code == 0, err
    monkeypatch.setenv("TWEENKIT_MAX_SAMPLES", "20000000")
    code, out, err = run_cli(capsys, "gimbal", g)
    assert code == 1 and err.startswith("tweenkit gimbal: 1 file(s)") and "flagged" in out  # 0 -> 90 degrees about Y: XYZ locks
    code, out, err = run_cli(capsys, "check", g, "--fps", "1")
    assert code == 0, out


def test_the_limit_reaches_worker_processes(capsys, tmp_path):
    a = rotation_file(tmp_path, "a.gltf", times=(0.0, 600.0))
    b = rotation_file(tmp_path, "b.gltf", times=(0.0, 1.0))
    code, out, err = run_cli(capsys, "gimbal", a, b, "--jobs", "2", "--max-samples", "1000000")
    assert code == 2 and err.count("over the limit") == 1 and str(a) in err
    code, out, err = run_cli(capsys, "gimbal", a, b, "--jobs", "2", "--max-samples", "20000000")
    assert code == 1 and err.startswith("tweenkit gimbal: 2 file(s)")  # analysed (and flagged: 0 -> 90 degrees about Y locks XYZ)
