"""Hostile batches (issue #25, "Batches" and "Dask"): a file that runs its worker out of memory, a
scheduler that accepts connections and never speaks, a scheduler port that is closed.

The out-of-memory file is real: two rotation keys 500 000 s apart, which ``check`` resamples
at 30 fps into 15 M frames (229 MiB for one array, well inside the sample budget). Each
worker's address space is limited with ``TWEENKIT_WORKER_MEMORY`` (1 GiB), so that file
raises a real MemoryError in its worker; without the limit it would take ~1.3 GB.
Every file carries padding bytes (an unused buffer view) so that ``--jobs 2`` really starts
two workers (one per 8 MB of input).
"""
from __future__ import annotations

import socket
import threading
from pathlib import Path

import numpy as np

from gltf_builder import Builder, quats_about_y
from hostile.cases import Case

#: Seconds a silent or absent scheduler may cost the whole command: the README promises 10 s
#: (a 6 s connect deadline, ~8 s in all); the margin is for a loaded test machine. The connect's
#: own bound is tested exactly in tests/lib/parallel/test_cluster.py.
DASK_BOUND = 20.0


def rotation_gltf(path: Path, seconds: float, pad: int = 0) -> Path:
    """One node turning 170° about Y over ``seconds``; ``pad`` unused bytes in its .bin."""
    b = Builder()
    b.node(name="n")
    t = b.accessor(np.array([0.0, seconds]), minmax=True)
    q = b.accessor(quats_about_y([0, 170]))
    b.animation([(0, "rotation", t, q, "LINEAR")])
    if pad:
        b.view(bytes(pad))
    return b.write(path)


def _oom_batch(folder: Path) -> list:
    src = folder / "in"
    src.mkdir()
    rotation_gltf(src / "a_huge.gltf", 500_000.0, 9 << 20)   # largest: started first
    for name in "bcde":
        rotation_gltf(src / f"{name}_ok.gltf", 2.0, 2 << 20)
    return ["check", "in", "--fps", "30", "--jobs", "2", "--format", "json"]


def _oom_checked(folder: Path, proc) -> None:
    import json

    files = {Path(f["file"]).name: f["status"] for f in json.loads(proc.stdout)["files"]}
    assert files == {"a_huge.gltf": "error", "b_ok.gltf": "passed", "c_ok.gltf": "passed",
                     "d_ok.gltf": "passed", "e_ok.gltf": "passed"}, files


class SilentScheduler:
    """A loopback TCP server that accepts every connection and never sends a byte."""

    def __init__(self):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.held: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.held.append(conn)

    def close(self):
        for c in self.held:
            c.close()
        self.sock.close()


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _silent_scheduler(folder: Path) -> list:
    rotation_gltf(folder / "a.gltf", 2.0)
    rotation_gltf(folder / "b.gltf", 3.0)
    server = SilentScheduler()
    _SERVERS.append(server)   # lives as long as the test process
    return ["check", "a.gltf", "b.gltf", "--dask-scheduler", f"tcp://127.0.0.1:{server.port}"]


def _closed_scheduler(folder: Path) -> list:
    rotation_gltf(folder / "a.gltf", 2.0)
    rotation_gltf(folder / "b.gltf", 3.0)
    return ["check", "a.gltf", "b.gltf", "--dask-scheduler", f"tcp://127.0.0.1:{closed_port()}"]


_SERVERS: list[SilentScheduler] = []


def _needs_distributed(build):
    def wrapped(folder):
        from helpers import require_module

        require_module("distributed", "needs the dask extra (distributed)")
        return build(folder)
    return wrapped


CASES = [
    Case("batch-worker-out-of-memory", _oom_batch, 2, check=_oom_checked, timeout=60,
         env={"TWEENKIT_WORKER_MEMORY": "1G"},
         says="a_huge.gltf: out of memory while working on it"),
    Case("dask-silent-scheduler", _needs_distributed(_silent_scheduler), 2, timeout=DASK_BOUND,
         says="did not answer within"),
    Case("dask-closed-port", _needs_distributed(_closed_scheduler), 2, timeout=DASK_BOUND,
         says="did not answer within"),
]
