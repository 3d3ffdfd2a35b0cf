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
    # Without the MALLOC_* variables of this process: Dask's distributed, imported by
    # other tests, sets MALLOC_TRIM_THRESHOLD_ for its workers in os.environ.
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True,
                         env={**clean, **env}).stdout.split()
    return out[0], int(out[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc only")
def test_tuned_malloc_reuses_freed_blocks():
    took, tuned = _probe("tune")
    if took != "True":
        pytest.skip("not glibc")
    _, plain = _probe("plain")
    assert plain > 40 * 500           # freed heap is trimmed: each round faults ~4.7 MB back in
    assert tuned < plain / 20


def test_tuning_can_be_turned_off():
    assert _probe("tune", TWEENKIT_MALLOC="0")[0] == "False"


def test_a_users_malloc_variable_wins():
    # The user's trim threshold stands (tune_malloc does not override it), so freed heap is
    # trimmed again: the faults come back.
    assert _probe("tune", MALLOC_TRIM_THRESHOLD_="0")[1] > 40 * 500
