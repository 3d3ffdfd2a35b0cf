"""The CLI's allocator settings: freed blocks are reused instead of refaulted."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

# 40 rounds of fifty 96 KB arrays made and freed (the shape of measure's per-chunk
# temporaries); print the minor page faults they took.
PROBE = """
import resource, sys
import numpy as np
from tweenkit_cli.malloc_tuning import tune_malloc
took = tune_malloc() if sys.argv[1] == "tune" else False
def round_():
    arrays = [np.ones(12_000) for _ in range(50)]
    return sum(a[0] for a in arrays)
round_()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    round_()
print(took, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _probe(mode: str, **env) -> tuple[str, int]:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True,
                         env={**os.environ, **env}).stdout.split()
    return out[0], int(out[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc only")
def test_tuned_malloc_reuses_freed_blocks():
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    took, tuned = _probe("tune", **clean)
    if took != "True":
        pytest.skip("not glibc")
    _, plain = _probe("plain", **clean)
    assert plain > 40 * 500           # freed heap is trimmed: each round faults ~4.7 MB back in
    assert tuned < plain / 20


def test_tuning_can_be_turned_off():
    assert _probe("tune", TWEENKIT_MALLOC="0")[0] == "False"
