"""A SIGKILLed ``resample in -o out --jobs 2`` takes its worker processes and multiprocessing's resource
tracker with it within a couple of seconds (PR_SET_PDEATHSIG, the getppid watchdog, the pipe's EOF)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import ROOT
from hostile.batch_cases import rotation_gltf

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")


def _children(pid: int) -> list[int]:
    """Live processes whose parent is ``pid`` (from /proc/*/stat; zombies count as gone)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        state, ppid = text.rsplit(")", 1)[1].split()[:2]
        if int(ppid) == pid and state != "Z":
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_workers_and_the_resource_tracker_die_with_a_killed_parent(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    for n in range(12):   # ~1.5 MB each, so --jobs 2 starts two workers; ~0.3 s of work each
        rotation_gltf(src / f"f{n:02}.gltf", 30_000.0 + n, 3 << 19)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "lib"), str(ROOT / "cli"),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "tweenkit_cli", "resample", "in", "-o", "out", "--jobs", "2"],
                            cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        kids: list[int] = []
        while time.monotonic() < deadline and proc.poll() is None:
            kids = _children(proc.pid)
            if len(kids) >= 3:   # two workers and the resource tracker
                break
            time.sleep(0.05)
        assert proc.poll() is None and len(kids) >= 3, ("the batch ended before its workers were seen",
                                                        kids, proc.stderr.read() if proc.poll() is not None else "")
        time.sleep(0.5)   # the workers are busy with files, not idle on their pipes
        kids = sorted(set(kids) | set(_children(proc.pid)))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        gone_by = time.monotonic() + 3.0
        while time.monotonic() < gone_by and any(_alive(k) for k in kids):
            time.sleep(0.05)
        assert not [k for k in kids if _alive(k)], "processes outlived their SIGKILLed parent by 3 s"
    finally:
        for k in _children(proc.pid) if proc.poll() is None else []:
            os.kill(k, signal.SIGKILL)
        try:
            os.killpg(proc.pid, signal.SIGKILL)   # its own session: only what this test started
        except ProcessLookupError:
            pass
