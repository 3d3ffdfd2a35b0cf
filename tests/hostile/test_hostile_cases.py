"""Every hostile case (``tests/hostile/*_cases.py``) through the real command, in its own process."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from helpers import ROOT
from hostile.cases import all_cases

CASES = all_cases()
#: Raw C0 control bytes other than newline and tab, DEL and the C1 range: a terminal acts on them.
CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f\x80-\x9f]")


def run_case(case, folder):
    args = [str(a) for a in case.build(folder)]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "lib"), str(ROOT / "cli"), env.get("PYTHONPATH", "")])
    env.pop("FORCE_COLOR", None)
    env["NO_COLOR"] = "1"
    env.update(case.env or {})
    return subprocess.run([sys.executable, "-m", "tweenkit_cli", *args], capture_output=True,
                          timeout=case.timeout, env=env, cwd=folder,
                          input=case.stdin if case.stdin is not None else b"")


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_case(case, tmp_path):
    folder = tmp_path / "case"
    folder.mkdir()
    proc = run_case(case, folder)
    out = proc.stdout.decode("utf-8", "replace")
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == case.exit_code, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and "internal error" not in err, err[-2000:]
    assert not CONTROL.search(out) and not CONTROL.search(err), (out[-500:], err[-500:])
    if proc.returncode == 2:
        assert err.count("\n") == 1, err
    if case.says:
        assert case.says in err.splitlines()[0], err
    leftover = [p for p in folder.rglob("*") if p.name.endswith((".tmp", ".bak")) and p.name.startswith(".")]
    assert not leftover, leftover
    if case.check:
        case.check(folder, proc)
