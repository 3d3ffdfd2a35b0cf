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
