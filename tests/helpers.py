"""Test helpers: the corpus location, the Khronos glTF-Validator and the bench scene generator.

The validator is the npm package gltf-validator, installed by `.ci/run` into
tests/validator/node_modules and driven by tests/validator/validate.js (one
node process for many files).
"""
from __future__ import annotations

import importlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

#: In CI (``CI=true``, as .ci/run runs) a missing tool fails its tests; elsewhere they skip, saying why.
IN_CI = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def require(ok: bool, reason: str) -> None:
    """Skip the calling test with ``reason`` unless ``ok``; in CI fail instead (CI must run everything).
    At module level it skips (or fails) the whole module."""
    if ok:
        return
    if IN_CI:
        pytest.fail(reason + " (CI=true: every test must run)", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


def require_module(name: str, reason: str = ""):
    """The module ``name``, imported; else :func:`require`'s skip (a failure in CI). The one
    replacement for ``pytest.importorskip``, which skips in CI too."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        require(False, reason or f"{name} cannot be imported ({exc}); pip install -e '.[test]'")


ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("TWEENKIT_SHARED", ROOT.parent / "shared"))
CORPUS = SHARED / "corpus"
VALIDATOR_DIR = ROOT / "tests" / "validator"


def corpus_gltf_files() -> list[Path]:
    """Every glTF document under corpus/gltf, sorted."""
    return sorted(p for p in (CORPUS / "gltf").rglob("*") if p.suffix.lower() in (".gltf", ".glb"))


def glb_parts(path) -> tuple[dict, bytes]:
    """(JSON document, BIN chunk data) of a .glb whose BIN chunk directly follows its JSON."""
    import json
    import struct

    b = Path(path).read_bytes()
    n, = struct.unpack_from("<I", b, 12)
    return json.loads(b[20:20 + n]), b[28 + n:]


def run_validator(paths) -> dict[str, dict]:
    """Validate files in one node process; returns {str(path): summary}."""
    node = shutil.which("node")
    require(node is not None and (VALIDATOR_DIR / "node_modules" / "gltf-validator").is_dir(),
            "the Khronos validator is missing: needs Node.js and `npm install --prefix tests/validator` "
            "(bash .ci/run does this)")
    paths = [str(p) for p in paths]
    out = {}
    for i in range(0, len(paths), 200):
        proc = subprocess.run([node, str(VALIDATOR_DIR / "validate.js"), *paths[i:i + 200]],
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        out.update(json.loads(proc.stdout))
    return out


#: Where npm puts the peers' commands (gltfpack, gltf-transform), from tests/validator/package.json.
NPM_BIN = VALIDATOR_DIR / "node_modules" / ".bin"


def npm_peer(name: str) -> Path:
    """The command ``name`` installed by ``npm install --prefix tests/validator``."""
    path = NPM_BIN / name
    require(shutil.which("node") is not None and path.exists(),
            f"{name} is missing: needs Node.js and `npm install --prefix tests/validator` (bash .ci/run does this)")
    return path


def meshopt_oracle(jobs: list[dict]) -> list[dict]:
    """Run jobs through meshoptimizer's own decoder and encoder (tests/validator/meshopt.mjs,
    one node process): ``data`` fields are bytes both ways."""
    import base64

    npm_peer("gltfpack")  # the same npm install brings meshoptimizer
    wire = [{k: base64.b64encode(v).decode() if isinstance(v, (bytes, bytearray)) else v for k, v in j.items()}
            for j in jobs]
    proc = subprocess.run([shutil.which("node"), str(VALIDATOR_DIR / "meshopt.mjs")], input=json.dumps(wire),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return [{k: base64.b64decode(v) if k == "data" else v for k, v in r.items()} for r in json.loads(proc.stdout)]


def make_scene(tmp_path: Path, name: str, *args: str) -> Path:
    """Run shared/bench/make_scene.py with ``args``; returns the .glb path."""
    import sys

    out = tmp_path / name
    require((SHARED / "bench" / "make_scene.py").is_file(),
            f"the scene generator is not at {SHARED / 'bench'} (set TWEENKIT_SHARED to the shared/ folder)")
    subprocess.run([sys.executable, str(SHARED / "bench" / "make_scene.py"), str(out), *args],
                   check=True, timeout=300)
    return out


def sample_tree(tmp_path: Path) -> Path:
    """``assets/``: the three samples two levels deep (vehicles/tracked/tank, demos/gimbal_demo,
    demos/flip_demo) and a broken demos/broken.gltf, for batch tests to add to."""
    import shutil

    samples = ROOT / "samples"
    d = tmp_path / "assets"
    (d / "vehicles" / "tracked").mkdir(parents=True)
    (d / "demos").mkdir()
    for name, sub in (("tank", "vehicles/tracked"), ("gimbal_demo", "demos"), ("flip_demo", "demos")):
        for suffix in (".gltf", ".bin"):
            shutil.copy(samples / (name + suffix), d / sub / (name + suffix))
    (d / "demos" / "broken.gltf").write_text("{not json")
    return d


def rotation_file(tmp_path: Path, name: str = "f.gltf", quats=None, times=(0.0, 0.5, 1.0), edit=None) -> Path:
    """One node ``arm``, one LINEAR rotation channel (animation ``wave``; default 0 -> 90
    degrees about Y), written as ``.gltf`` + ``.bin`` or ``.glb`` by the suffix;
    ``edit(doc)`` changes the JSON after writing."""
    import numpy as np

    from gltf_builder import Builder, quats_about_y

    b = Builder()
    b.node(name="arm")
    q = quats_about_y(np.linspace(0, 90, len(times))) if quats is None else quats
    t = b.accessor(np.asarray(times, dtype=np.float64), minmax=True)
    o = b.accessor(q)
    b.animation([(0, "rotation", t, o, "LINEAR")], name="wave")
    path = b.write(Path(tmp_path) / name)
    if edit is not None:
        doc = json.loads(path.read_text())
        edit(doc)
        path.write_text(json.dumps(doc))
    return path


def morph_file(tmp_path: Path, name: str = "m.gltf", times=(0.0, 0.5, 1.0, 1.5, 2.0), weights=None,
               interpolation: str = "LINEAR") -> Path:
    """One node ``blob`` with a triangle mesh of two morph targets and one weights channel
    (animation ``morph``); default weights: target 1 spikes to 1 at 0.5 s and back (a 1 fps
    resample misses it by 1, target 0 stays low). Written as ``.gltf`` + ``.bin`` or ``.glb``."""
    import numpy as np

    from gltf_builder import Builder

    b = Builder()
    pos = b.accessor(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), minmax=True)
    deltas = [b.accessor(np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, k + 1.0]]), minmax=True) for k in range(2)]
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos},
                                        "targets": [{"POSITION": d} for d in deltas]}], "weights": [0.0, 0.0]}]
    b.node(name="blob", mesh=0)
    w = (np.array([[0.0, 0.0], [0.1, 1.0], [0.2, 0.0], [0.1, 0.0], [0.0, 0.0]]) if weights is None
         else np.asarray(weights, dtype=np.float64))
    t = b.accessor(np.asarray(times, dtype=np.float64), minmax=True)
    o = b.accessor(w.reshape(-1, 1))
    b.animation([(0, "weights", t, o, interpolation)], name="morph")
    return b.write(Path(tmp_path) / name)


#: The OASIS SARIF 2.1.0 schema (tests/lib/report/README.md says where it comes from).
SARIF_SCHEMA = ROOT / "tests" / "lib" / "report" / "sarif-schema-2.1.0.json"


def sarif_errors(log: dict) -> list[str]:
    """What is wrong with a SARIF log by the OASIS schema (jsonschema, draft 4), worst-placed first."""
    import jsonschema  # the test extra; only the SARIF tests need it

    schema = json.loads(SARIF_SCHEMA.read_text(encoding="utf-8"))
    validator = jsonschema.Draft4Validator(schema, format_checker=jsonschema.Draft4Validator.FORMAT_CHECKER)
    errors = sorted(validator.iter_errors(log), key=lambda e: list(e.absolute_path))
    return [f"{list(e.absolute_path)}: {e.message}" for e in errors]


def run_cli(capsys, *args) -> tuple[int, str, str]:
    """``tweenkit ARGS`` through ``main()`` (no subprocess): exit code, stdout, stderr."""
    from tweenkit_cli.app import main

    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def assert_clean_refusal(capsys, tmp_path: Path, args, text: str, untouched: Path) -> None:
    """``tweenkit ARGS`` (``{tmp}`` in an argument is ``tmp_path``) exits 2 with one line on
    stderr holding ``text``, no traceback and nothing on stdout; ``untouched`` keeps its
    bytes, and no output ``x.*`` or temporary file is left in ``tmp_path``."""
    before = untouched.read_bytes()
    code, out, err = run_cli(capsys, *[str(a).format(tmp=tmp_path) for a in args])
    assert code == 2
    assert text in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert out == ""
    assert untouched.read_bytes() == before
    assert not list(tmp_path.glob("x.*")) and not list(tmp_path.glob(".*.tmp"))
