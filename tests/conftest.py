"""Shared fixtures and the test tiers; the helpers themselves live in helpers.py.

Tiers (markers, set here from what each test uses):

* ``corpus``: needs ``../shared`` (the corpus or the scene generator);
* ``external``: needs a tool beyond Python: Node.js and the Khronos validator,
  headless Chromium, a Dask cluster, the peers (gltfpack), or a subprocess run.

``pytest -m "not corpus and not external"`` is the fast unit tier. Outside CI a
missing tool skips its tests with the reason; in CI (``CI=true``) it fails them.
"""
from __future__ import annotations

import inspect

import pytest

from helpers import CORPUS, SHARED, require, run_validator

#: Names in a test's source that mean it reads ../shared.
_CORPUS_NAMES = ("CORPUS", "corpus_gltf_files", "make_scene", "SHARED", "sample_tree_corpus")
#: Names in a test's source (or its fixtures') that mean it runs something outside this Python
#: process: the validator, Chromium, a Dask cluster, the peers, a subprocess, worker processes,
#: a mount.
_EXTERNAL_NAMES = ("run_validator", "validate(", "_chromium", "CHROMIUM", "gltfpack", "subprocess", "tweenkit(",
                   "npm_peer", "meshopt_oracle",
                   "_check_in_browser", "cluster", "LocalCluster", "jobs=2", '"--jobs"', "'--jobs'", "jobs=N",
                   "Runner(2", "ProcessPool", "_in_workers", "mount", "tiny_disk", "capfd")


def _source(fn, cache={}) -> str:  # noqa: B006 - a per-run cache
    if fn not in cache:
        try:
            cache[fn] = inspect.getsource(fn)
        except (OSError, TypeError):
            cache[fn] = ""
    return cache[fn]


def _fixture_sources(item) -> str:
    """The source of the fixtures a test uses (a fixture may load the corpus or start a process)."""
    info = getattr(item, "_fixtureinfo", None)
    defs = getattr(info, "name2fixturedefs", {}) or {}
    return "\n".join(_source(d.func) for ds in defs.values() for d in ds
                     if getattr(d, "baseid", "") != "" and getattr(d, "func", None) is not None)


def _holds_shared(value, shared: str, depth: int = 0) -> bool:
    if isinstance(value, (str, bytes)) or hasattr(value, "__fspath__"):
        return shared in str(value)
    if depth < 3 and isinstance(value, dict):
        return any(_holds_shared(v, shared, depth + 1) for v in value.values())
    if depth < 3 and isinstance(value, (list, tuple, set, frozenset)):
        return any(_holds_shared(v, shared, depth + 1) for v in value)
    return False


def _corpus_globals(module, shared: str, cache={}) -> tuple[str, ...]:  # noqa: B006 - a per-run cache
    """The module-level names of a test module whose values name files under ../shared."""
    if module not in cache:
        cache[module] = tuple(k for k, v in vars(module).items()
                              if not k.startswith("__") and _holds_shared(v, shared))
    return cache[module]


def pytest_collection_modifyitems(config, items):
    shared = str(SHARED)
    for item in items:
        fn = getattr(item, "function", None)
        src = (_source(fn) if fn is not None else "") + _fixture_sources(item)
        names = set(getattr(item, "fixturenames", ()))
        params = getattr(getattr(item, "callspec", None), "params", {})
        module = getattr(item, "module", None)
        held = _corpus_globals(module, shared) if module is not None else ()
        if "corpus" in names or any(n in src for n in _CORPUS_NAMES + held) \
                or any(shared in str(v) for v in params.values()):
            item.add_marker(pytest.mark.corpus)
        if names & {"validate", "cluster"} or any(n in src for n in _EXTERNAL_NAMES):
            item.add_marker(pytest.mark.external)


@pytest.fixture(scope="session")
def validate():
    return run_validator


@pytest.fixture(scope="session")
def corpus():
    require((CORPUS / "gltf").is_dir(), f"corpus not found at {CORPUS} (set TWEENKIT_SHARED to the shared/ folder)")
    return CORPUS


@pytest.fixture(scope="module")
def cluster():
    """The address of a real Dask cluster on loopback (2 worker processes), per test module."""
    try:
        from distributed import LocalCluster
    except ImportError:
        require(False, "Dask's distributed is not installed (pip install -e '.[test]')")

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                     dashboard_address=None, silence_logs=40)
    try:
        yield c.scheduler_address
    finally:
        c.close(timeout=30)


def _shared_state() -> dict:
    """Every file under ``../shared`` with its size and modification time."""
    if not SHARED.is_dir():
        return {}
    return {str(p): (s.st_size, s.st_mtime_ns) for p in SHARED.rglob("*") if p.is_file() for s in [p.stat()]}


def pytest_sessionstart(session):
    if not hasattr(session.config, "workerinput"):  # the controller checks, once (sessionfinish)
        session.config._shared_before = _shared_state()


def pytest_sessionfinish(session, exitstatus):
    """``../shared`` is read-only input: a run that added, changed or removed a file there fails
    (root ignores the folder's permissions, so a stray ``-o`` beside an input would land)."""
    if hasattr(session.config, "workerinput"):  # xdist workers: the controller checks once
        return
    before = getattr(session.config, "_shared_before", None)
    if before is None:
        return
    after = _shared_state()
    changed = sorted(set(before) ^ set(after) | {p for p in before if p in after and before[p] != after[p]})
    if changed:
        session.config.get_terminal_writer().line(
            f"tests changed ../shared ({len(changed)} file(s), first {changed[0]}); it is read-only input", red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
