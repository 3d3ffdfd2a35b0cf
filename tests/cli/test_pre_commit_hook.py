"""The pre-commit hook (.pre-commit-hooks.yaml): `pre-commit try-repo` installs this repository
into a hook environment of its own (pip, from the local clone) and runs `tweenkit-check` over
a temporary git repository with a good and a bad glTF file.

pre-commit and git run as subprocesses; the hook environment's pip takes tweenkit's
dependencies from its cache or the package index. PRE_COMMIT_HOME is a temporary folder,
so the user's pre-commit cache is left alone.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from helpers import require, rotation_file

ROOT = Path(__file__).resolve().parents[2]
HOOK = "tweenkit-check"


def _git(cwd, *args):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def hook_run(tmp_path_factory):
    """``run(*files)``: ``pre-commit try-repo ROOT tweenkit-check --files FILES`` in a temporary
    repository holding good.gltf, bad.gltf and notes.txt; returns (exit code, output)."""
    require(shutil.which("git") is not None, "git is not installed")
    require((ROOT / ".git").exists(), f"{ROOT} is not a git checkout (try-repo clones it)")
    try:
        import pre_commit  # noqa: F401
    except ImportError:
        require(False, "pre-commit is not installed (pip install -e '.[test]')")
    work = tmp_path_factory.mktemp("precommit")
    repo = work / "assets"
    repo.mkdir()
    rotation_file(repo, "good.gltf")
    rotation_file(repo, "bad.gltf", times=(0.0, 0.5, 0.5))
    (repo / "notes.txt").write_text("not an asset\n")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    # The hook runs the tweenkit installed in its own environment: nothing of this one leaks in.
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("GIT_", "PRE_COMMIT")) and k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(PRE_COMMIT_HOME=str(work / "cache"), PIP_DISABLE_PIP_VERSION_CHECK="1", NO_COLOR="1")

    def run(*files):
        done = subprocess.run([sys.executable, "-m", "pre_commit", "try-repo", str(ROOT), HOOK, "--color", "never",
                               "--verbose", "--files", *files], cwd=repo, env=env, capture_output=True, text=True,
                              timeout=600)
        return done.returncode, done.stdout + done.stderr

    return run


def test_the_manifest_declares_the_hook():
    (hook,) = yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())
    assert hook["id"] == HOOK and hook["language"] == "python" and hook["entry"] == "tweenkit check"
    assert hook["pass_filenames"] is True
    import re

    pattern = re.compile(hook["files"])
    assert all(pattern.search(f"a/b{s}") for s in (".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz", ".GLB"))
    assert not any(pattern.search(f) for f in ("a.bin", "a.gltf.txt", "usd", "a.png"))


def test_try_repo_fails_the_bad_file_and_passes_the_good_one(hook_run):
    code, out = hook_run("good.gltf", "bad.gltf", "notes.txt")
    assert code == 1, out
    assert "tweenkit check" in out and "Failed" in out
    assert "FAIL  bad.gltf" in out and "ACCESSOR_ANIMATION_INPUT_NON_INCREASING" in out
    assert "PASS  good.gltf" in out and "notes.txt" not in out.split("tweenkit check", 1)[1]
    code, out = hook_run("good.gltf", "notes.txt")
    assert code == 0, out
    assert "Passed" in out and "PASS  good.gltf" in out
