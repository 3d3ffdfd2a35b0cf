"""Shared fixtures; the helpers themselves live in helpers.py."""
from __future__ import annotations

import pytest

from helpers import CORPUS, run_validator


@pytest.fixture(scope="session")
def validate():
    return run_validator


@pytest.fixture(scope="session")
def corpus():
    if not (CORPUS / "gltf").is_dir():
        pytest.fail(f"corpus not found at {CORPUS} (set TWEENKIT_SHARED to the shared/ folder)")
    return CORPUS


@pytest.fixture(scope="module")
def cluster():
    """The address of a real Dask cluster on loopback (2 worker processes), per test module."""
    from distributed import LocalCluster

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                     dashboard_address=None, silence_logs=40)
    try:
        yield c.scheduler_address
    finally:
        c.close(timeout=30)
