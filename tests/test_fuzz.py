"""Bad input never crashes tweenkit, never hangs it, never costs a file.

Two parts:

* **Named bad inputs** (the issue's list): each gives exit 2 (``check``: 1 with
  findings when only the animation data breaks the spec) and a one-line
  message naming the file and the JSON pointer; no traceback, nothing
  written, the input bytes unchanged. Cases the reader does not handle yet
  are ``xfail(strict=True)`` with the proposed fix in the reason: applying
  the fix turns them into XPASS, and the marker can go.
* **A deterministic fuzz**: corpus files mutated at the JSON level (values of
  the wrong type, out-of-range indices, absurd counts, deleted keys, required
  extensions) and at the byte level (bit flips, NaN/inf floats, truncation,
  GLB header fields), run through ``tweenkit_cli.app.main``. Every call must
  return 0, 1 or 2, print no traceback or "internal error", finish within
  :data:`CALL_TIMEOUT` seconds, leave every input file's bytes unchanged, and
  leave no output (or temporary file) behind when it fails.

The harness (:func:`make_case`, :func:`run_case`) is shared with the long run,
``tests/bench/fuzz_long.py`` (10,000+ cases, not collected).
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import random
import re
import shutil
import signal
import struct
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from gltf_builder import Builder, quats_about_y
from helpers import CORPUS, ROOT, require_module

#: Every case here mutates a corpus file.
pytestmark = pytest.mark.corpus

# ---------------------------------------------------------------------------------------------
# the harness

#: Small, varied seeds: external .bin, data URIs, GLB, CUBICSPLINE, STEP, skins, morph weights,
#: images, KHR_animation_pointer, shared samplers.
SEEDS = (
    ROOT / "samples" / "flip_demo.gltf",
    CORPUS / "gltf" / "AnimatedTriangle" / "AnimatedTriangle.gltf",
    CORPUS / "gltf" / "AssetGenerator_Animation_Node" / "Animation_Node_05.gltf",
    CORPUS / "gltf" / "AssetGenerator_Animation_Node" / "Animation_Node_03.gltf",
    CORPUS / "gltf" / "AnimatedMorphCube" / "AnimatedMorphCube.glb",
    CORPUS / "gltf" / "SimpleSkin" / "SimpleSkin.gltf",
    CORPUS / "gltf" / "BoxAnimated" / "BoxAnimated.glb",
    CORPUS / "invalid" / "magnum-GltfImporter-animation" / "animation-splines-sharing.gltf",
    CORPUS / "invalid" / "gltf-validator-KHR_animation_pointer" / "data" / "animation" / "channel" / "target"
    / "valid.gltf",
)

#: Values a mutation puts anywhere in the JSON. No mid-size counts (2**24 … 2**30) on purpose:
#: the reader may allocate those for data-less accessors (see test_count_without_data_is_bounded).
EVIL = (None, True, False, 0, -1, 1, 2, 3, 4, 7, 16, 255, 65535, 2 ** 31, 2 ** 32 + 1, 10 ** 12, -10 ** 12,
        1.5, -0.0, 1e308, -1e308, float("nan"), float("inf"), "", "x", "SCALAR", "VEC2", "VEC3", "VEC4", "MAT4",
        "LINEAR", "STEP", "CUBICSPLINE", "QUADRATIC", "rotation", "translation", "scale", "weights", "pointer",
        "/nodes/0/rotation", "/nodes/99/scale", "data:application/octet-stream;base64,AAAA", "../x.bin",
        [], [0], [0, 1, 2], [[]], {}, {"a": 1}, {"bufferView": 0}, 5120, 5121, 5122, 5123, 5125, 5126)
#: Extensions a mutation may make required.
EXTENSIONS = ("EXT_meshopt_compression", "KHR_draco_mesh_compression", "KHR_mesh_quantization",
              "KHR_animation_pointer", "EXT_unknown")
#: Top-level arrays a JSON mutation aims at (what the reader and the rules walk).
HOT = ("animations", "accessors", "bufferViews", "buffers", "nodes", "skins", "meshes", "asset",
       "extensionsRequired", "scenes", "images")
#: Seconds one command may take on a small fuzzed file.
CALL_TIMEOUT = 20.0

GLB_MAGIC, CHUNK_JSON, CHUNK_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942


@dataclass
class Seed:
    name: str                     # main file name
    files: dict[str, bytes]       # relative path -> bytes (main file and what it references)


@dataclass
class Case:
    seed: str
    index: int
    files: dict[str, bytes]
    main: str
    mutations: list[str] = field(default_factory=list)

    def describe(self) -> str:
        return f"case {self.index} on {self.seed}: " + "; ".join(self.mutations)


def load_seed(path: Path) -> Seed:
    """The main file and the relative resources it names (buffers, images)."""
    path = Path(path)
    files = {path.name: path.read_bytes()}
    doc = _doc_of(files[path.name])
    for key in ("buffers", "images"):
        for item in (doc or {}).get(key) or []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:") and (path.parent / uri).is_file():
                files[uri] = (path.parent / uri).read_bytes()
    return Seed(path.name, files)


def _glb_parts(data: bytes):
    """(json bytes, bin bytes or None) of a well-formed GLB, else None."""
    if len(data) < 20 or struct.unpack_from("<I", data, 0)[0] != GLB_MAGIC:
        return None
    jl, jt = struct.unpack_from("<II", data, 12)
    if jt != CHUNK_JSON:
        return None
    js = data[20:20 + jl]
    rest = data[20 + jl:]
    blob = None
    if len(rest) >= 8:
        bl, bt = struct.unpack_from("<II", rest, 0)
        if bt == CHUNK_BIN:
            blob = rest[8:8 + bl]
    return js, blob


def _glb(js: bytes, blob: bytes | None) -> bytes:
    js = js + b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), CHUNK_JSON) + js
    if blob is not None:
        blob = blob + b"\0" * (-len(blob) % 4)
        body += struct.pack("<II", len(blob), CHUNK_BIN) + blob
    return struct.pack("<III", GLB_MAGIC, 2, 12 + len(body)) + body


def _doc_of(data: bytes):
    parts = _glb_parts(data)
    try:
        return json.loads((parts[0] if parts else data).decode("utf-8"))
    except (ValueError, UnicodeDecodeError):
        return None


def _with_doc(data: bytes, doc) -> bytes:
    text = json.dumps(doc).encode()  # NaN and Infinity are written as such (invalid JSON for strict parsers)
    parts = _glb_parts(data)
    return _glb(text, parts[1]) if parts else text


def _sites(doc, rng: random.Random):
    """(container, key) pairs of the JSON tree, mostly under the arrays the reader walks."""
    out = []

    def walk(obj, depth, hot):
        if depth > 6:
            return
        items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else ()
        for k, v in items:
            if isinstance(obj, list) and len(obj) > 12 and rng.random() < 0.8:
                continue  # long arrays: visit a sample
            out.append((obj, k, hot))
            walk(v, depth + 1, hot)

    for k, v in doc.items():
        hot = k in HOT
        out.append((doc, k, hot))
        walk(v, 1, hot)
    hot = [s for s in out if s[2]]
    return hot if hot and rng.random() < 0.85 else out


def _json_mutation(doc, rng: random.Random) -> str:
    op = rng.choice(("set", "set", "set", "tweak", "delete", "dup", "ext", "swap"))
    if op == "ext":
        ext = rng.choice(EXTENSIONS)
        doc.setdefault("extensionsUsed", []) if isinstance(doc.get("extensionsUsed"), list) else None
        doc["extensionsRequired"] = [ext] if rng.random() < 0.9 else ext
        if isinstance(doc.get("extensionsUsed"), list):
            doc["extensionsUsed"].append(ext)
        return f"extensionsRequired = {doc['extensionsRequired']!r}"
    sites = _sites(doc, rng)
    if not sites:
        doc["animations"] = rng.choice(EVIL)
        return "animations = evil"
    obj, key, _ = rng.choice(sites)
    if op == "delete":
        del obj[key]
        return f"delete [{key!r}]"
    if op == "dup" and isinstance(obj, list):
        obj.insert(key, json.loads(json.dumps(obj[key])))
        return f"duplicate [{key}]"
    if op == "swap" and isinstance(obj, list) and len(obj) > 1:
        j = rng.randrange(len(obj))
        obj[key], obj[j] = obj[j], obj[key]
        return f"swap [{key}] [{j}]"
    value = obj[key]
    if op == "tweak" and isinstance(value, (int, float)) and not isinstance(value, bool):
        new = rng.choice((value + 1, value - 1, value * 2, -value, 0, value * 1000 + 7))
        obj[key] = new
        return f"[{key!r}] {value!r} -> {new!r}"
    new = rng.choice(EVIL)
    obj[key] = json.loads(json.dumps(new)) if isinstance(new, (list, dict)) else new
    return f"[{key!r}] = {new!r}"


_SPECIAL_F32 = (float("nan"), float("inf"), float("-inf"), 0.0, -0.0, 1e30, -1e30, 1e-40)


def _byte_mutation(data: bytes, rng: random.Random, glb: bool) -> tuple[bytes, str]:
    b = bytearray(data)
    ops = ["flip", "float", "float", "int", "truncate", "extend", "zero"] + (["header"] * 3 if glb else [])
    op = rng.choice(ops)
    if not b:
        return bytes(rng.randbytes(rng.randrange(1, 64))), "random bytes"
    if op == "flip":
        for _ in range(rng.randrange(1, 9)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b), "flip bits"
    if op in ("float", "int") and len(b) >= 4:
        i = rng.randrange(0, len(b) - 3) & ~3
        if op == "float":
            b[i:i + 4] = struct.pack("<f", rng.choice(_SPECIAL_F32))
        else:
            b[i:i + 4] = struct.pack("<I", rng.choice((0, 1, 0x7FFFFFFF, 0xFFFFFFFF, 0x80000000, 12, 0x4E4F534A)))
        return bytes(b), f"{op} at byte {i}"
    if op == "truncate":
        n = rng.randrange(len(b))
        return bytes(b[:n]), f"truncate to {n} bytes"
    if op == "extend":
        return bytes(b) + rng.randbytes(rng.randrange(1, 64)), "append garbage"
    if op == "zero":
        i = rng.randrange(len(b))
        n = rng.randrange(1, 65)
        b[i:i + n] = bytes(len(b[i:i + n]))
        return bytes(b), f"zero {n} bytes at {i}"
    # GLB header fields: total length, version, chunk lengths and types
    field_at = rng.choice((4, 8, 12, 16))
    value = rng.choice((0, 1, 3, 8, 12, 20, len(b), len(b) + 1, 0xFFFFFFFF, CHUNK_BIN, CHUNK_JSON))
    if len(b) >= field_at + 4:
        b[field_at:field_at + 4] = struct.pack("<I", value)
    return bytes(b), f"GLB header u32 at {field_at} = {value}"


def make_case(seed: Seed, index: int, rng: random.Random) -> Case:
    """One to three mutations of ``seed``: JSON-level (about 2/3) or byte-level."""
    case = Case(seed.name, index, dict(seed.files), seed.name)
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        main = case.files[case.main]
        doc = _doc_of(main)
        if doc is not None and isinstance(doc, dict) and rng.random() < 0.67:
            case.mutations.append("json " + _json_mutation(doc, rng))
            case.files[case.main] = _with_doc(main, doc)
            continue
        resources = [k for k in case.files if k != case.main]
        target = case.main if not resources or rng.random() < 0.5 else rng.choice(resources)
        data, what = _byte_mutation(case.files[target], rng, target.endswith(".glb"))
        case.files[target] = data
        case.mutations.append(f"bytes of {target}: {what}")
    return case


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


#: The commands a case runs: check always, then one of the others (rotating).
COMMANDS = ("inspect", "resample", "gimbal", "compare", "resample-gltf")


def _commands(case: Case, folder: Path) -> list[list[str]]:
    main = str(folder / case.main)
    extra = COMMANDS[case.index % len(COMMANDS)]
    cmd = {"inspect": ["inspect", main, "--format", "json"],
           "resample": ["resample", main, "-o", str(folder / "out" / "r.glb"), "--fps", "24"],
           "resample-gltf": ["resample", main, "-o", str(folder / "out" / "r.gltf")],
           "gimbal": ["gimbal", main, "--format", "json"],
           "compare": ["compare", main, main, "--format", "json"]}[extra]
    return [["check", main, "--format", "json"], cmd]


def run_case(case: Case, folder: Path, timeout: float = CALL_TIMEOUT) -> list[str]:
    """Write the case into ``folder``, run its commands through main(), return the problems found."""
    from tweenkit_cli.app import main

    if folder.exists():
        shutil.rmtree(folder)
    for rel, data in case.files.items():
        p = folder / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    (folder / "out").mkdir()
    before = _digests(folder)
    problems = []
    for cmd in _commands(case, folder):
        out, err = io.StringIO(), io.StringIO()
        timer = hasattr(signal, "setitimer")  # POSIX; elsewhere only the duration check below
        if timer:
            old = signal.signal(signal.SIGALRM, _alarm)
            signal.setitimer(signal.ITIMER_REAL, timeout)
        start = time.monotonic()
        code = None
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(cmd)
        except Hang:
            problems.append(f"{cmd[0]}: no answer within {timeout:g} s (hang)")
        except BaseException as exc:  # noqa: BLE001 - anything escaping main() is the bug we look for
            problems.append(f"{cmd[0]}: {type(exc).__name__} escaped main() at {_where(exc)}: "
                            f"{' '.join(str(exc).split())[:200]}")
        finally:
            if timer:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, old)
        text = out.getvalue() + err.getvalue()
        if code is not None and code not in (0, 1, 2):
            problems.append(f"{cmd[0]}: exit code {code!r}")
        if "Traceback (most recent call last)" in text:
            problems.append(f"{cmd[0]}: printed a traceback")
        m = re.search(r"internal error: ([^\"\n]*)", text)
        if m:
            problems.append(f"{cmd[0]}: internal error: {m.group(1)[:200]}")
            if cmd[0] == "check":
                problems += _locate_check_crash(folder / case.main)
            else:
                problems += _locate_with_debug(cmd)
        if code == 2 and cmd[0] != "check":
            lines = [l for l in err.getvalue().splitlines() if "error:" in l]
            if not lines:
                problems.append(f"{cmd[0]}: exit 2 without an error line")
        if cmd[0] == "resample" and code != 0:
            left = [p.name for p in (folder / "out").iterdir()]
            if left:
                problems.append(f"resample failed (exit {code}) but left {left}")
        if cmd[0] == "resample":
            for p in (folder / "out").iterdir():
                shutil.rmtree(p) if p.is_dir() else p.unlink()
        if time.monotonic() - start > timeout:
            problems.append(f"{cmd[0]}: took {time.monotonic() - start:.1f} s")
    after = _digests(folder)
    changed = [k for k in before if before[k] != after.get(k)]
    stray = [k for k in after if k not in before]
    if changed:
        problems.append(f"input file(s) changed: {changed}")
    if stray:
        problems.append(f"temporary file(s) left: {stray}")
    return problems


def _where(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    lib = [f for f in tb if "tweenkit" in f.filename] or tb
    return f"{Path(lib[-1].filename).name}:{lib[-1].lineno} in {lib[-1].name}"


def _locate_check_crash(path: Path) -> list[str]:
    """check's batch runner turns a crash into an "internal error" result; find where it was."""
    from tweenkit.pipelines.check import check_file

    try:
        check_file(path)
    except Exception as exc:  # noqa: BLE001
        return [f"check: {type(exc).__name__} escaped check_file() at {_where(exc)}: "
                f"{' '.join(str(exc).split())[:200]}"]
    return []


_FRAME = re.compile(r'File "([^"]+)", line (\d+), in (\S+)')


def _locate_with_debug(cmd: list[str]) -> list[str]:
    """A command that reported an "internal error": run it again with TWEENKIT_DEBUG=1 (main()
    then prints the traceback) and say where the exception escaped."""
    import os

    from tweenkit_cli.app import main

    err = io.StringIO()
    os.environ["TWEENKIT_DEBUG"] = "1"
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            main(cmd)
    except BaseException as exc:  # noqa: BLE001
        return [f"{cmd[0]}: {type(exc).__name__} escaped main() at {_where(exc)}: {' '.join(str(exc).split())[:200]}"]
    finally:
        os.environ.pop("TWEENKIT_DEBUG", None)
    frames = [f for f in _FRAME.findall(err.getvalue()) if "tweenkit" in f[0]]
    last = [l for l in err.getvalue().splitlines() if re.match(r"^\w+(Error|Exception)\b", l)]
    if not frames or not last:
        return []
    exc = last[-1].split(":", 1)[0]
    file, line, func = frames[-1]
    return [f"{cmd[0]}: {exc} escaped main() at {Path(file).name}:{line} in {func}: {last[-1][len(exc) + 2:][:200]}"]


def cases(n: int, seed: int = 0):
    """``n`` deterministic cases, spread over the seeds."""
    seeds = [load_seed(p) for p in SEEDS]
    for i in range(n):
        rng = random.Random(f"{seed}:{i}")
        yield make_case(seeds[i % len(seeds)], i, rng)


#: Crash signatures, matched on where the exception escaped: (file, function), "" for any
#: function. A fuzz run that finds only these is an expected failure (xfail); anything else
#: fails. None are open: add one only together with an issue that tracks its fix.
KNOWN: tuple[tuple[str, str], ...] = ()


def known(problem: str) -> bool:
    """A crash with a KNOWN signature."""
    m = re.search(r"(\w+) escaped \w+\(\) at ([\w.]+):\d+ in (\S+?):", problem)
    if m is None:
        return False
    _, file, func = m.groups()
    return any(file == f and (not fn or fn == func) for f, fn in KNOWN)


def only_known(problems: list[str]) -> bool:
    """Every problem of a case is a known crash, or the "internal error" line of one."""
    crashes = [p for p in problems if "internal error" not in p]
    return bool(crashes) and all(known(p) for p in crashes)


# ---------------------------------------------------------------------------------------------
# the CI fuzz


FUZZ_CASES = 500


def test_fuzz(tmp_path, monkeypatch):
    """FUZZ_CASES mutated corpus files through main(): no crash, hang, odd exit code or lost file."""
    monkeypatch.chdir(tmp_path)  # no pyproject.toml above: defaults only
    start = time.monotonic()
    found: dict[str, list[str]] = {}
    for case in cases(FUZZ_CASES):
        problems = run_case(case, tmp_path / "case")
        if problems:
            found[case.describe()] = problems
    elapsed = time.monotonic() - start
    report = "\n".join(f"{k}\n    " + "\n    ".join(v) for k, v in found.items())
    unknown = {k: v for k, v in found.items() if not only_known(v)}
    assert not unknown, f"{len(unknown)} of {FUZZ_CASES} cases broke a rule ({elapsed:.0f} s):\n" + report
    assert elapsed < 120, f"the fuzz took {elapsed:.0f} s"
    if found:
        pytest.xfail(f"{len(found)} of {FUZZ_CASES} cases hit known reader/writer crashes (fixes proposed in "
                     f"the issue-6 report):\n{report}")


def test_harness_is_deterministic():
    a = [c.describe() for c in cases(40)]
    b = [c.describe() for c in cases(40)]
    assert a == b and len(set(a)) > 30


# ---------------------------------------------------------------------------------------------
# named bad inputs


def _good(tmp_path: Path, name="good.gltf", mode="external") -> Path:
    b = Builder()
    b.node(name="arm")
    t = b.accessor(np.array([0.0, 0.5, 1.0]), minmax=True)
    o = b.accessor(quats_about_y([0, 45, 90]))
    b.animation([(0, "rotation", t, o, "LINEAR")], name="wave")
    return b.write(tmp_path / name, mode)


def _edit(path: Path, fn) -> Path:
    parts = _glb_parts(path.read_bytes())
    doc = json.loads(parts[0] if parts else path.read_text())
    fn(doc)
    path.write_bytes(_with_doc(path.read_bytes(), doc))
    return path


def _run(capsys, *args):
    from tweenkit_cli.app import main

    try:
        code = main([str(a) for a in args])
    except BaseException as exc:  # noqa: BLE001
        out, err = capsys.readouterr()
        pytest.fail(f"{type(exc).__name__} escaped main(): {exc}")
    out, err = capsys.readouterr()
    return code, out, err


def _glb_bytes(tmp_path):
    return _good(tmp_path, "g.glb", "glb").read_bytes()


def _set(*path_value):
    *path, value = path_value

    def fn(doc):
        cur = doc
        for k in path[:-1]:
            cur = cur[k]
        cur[path[-1]] = value
    return fn


BAD_JSON = {
    # name: (edit, pointer the message must name)
    "glTF 1.0": (_set("asset", "version", "1.0"), "/asset/version"),
    "version missing": (lambda d: d["asset"].pop("version"), "/asset/version"),
    "missing buffer file": (_set("buffers", 0, "uri", "gone.bin"), "/buffers/0/uri"),
    "buffer shorter than byteLength": (_set("buffers", 0, "byteLength", 10 ** 6), "/buffers/0/byteLength"),
    "view past the buffer": (_set("bufferViews", 1, "byteLength", 10 ** 6), "/bufferViews/1"),
    "accessor past its view": (_set("accessors", 1, "byteOffset", 4096), "/accessors/1"),
    "count of 10^12": (_set("accessors", 0, "count", 10 ** 12), "/accessors/0/count"),
    "count of 10^12 without data": (lambda d: (d["accessors"][0].pop("bufferView"),
                                               d["accessors"][0].update(count=10 ** 12)), "/accessors/0/count"),
    "sparse count of 10^12": (_set("accessors", 1, "sparse", {"count": 10 ** 12, "indices": {"bufferView": 0,
                              "componentType": 5125}, "values": {"bufferView": 1}}), "/accessors/1/sparse/count"),
    "wrong type: count": (_set("accessors", 0, "count", "3"), "/accessors/0/count"),
    "wrong type: byteOffset": (_set("bufferViews", 0, "byteOffset", 1.5), "/bufferViews/0/byteOffset"),
    "wrong type: uri": (_set("buffers", 0, "uri", 7), "/buffers/0/uri"),
    "wrong type: node translation": (_set("nodes", 0, "translation", "up"), "/nodes/0/translation"),
    "wrong type: animation name": (_set("animations", 0, "name", 5), "/animations/0/name"),
    "wrong type: channel target": (_set("animations", 0, "channels", 0, "target", "x"),
                                   "/animations/0/channels/0/target"),
    "unresolved sampler": (_set("animations", 0, "channels", 0, "sampler", 9), "/animations/0/channels/0/sampler"),
    "unresolved accessor": (_set("animations", 0, "samplers", 0, "output", 9), "/animations/0/samplers/0/output"),
    "wrong type: asset": (_set("asset", "2.0"), "/asset"),
    "wrong type: accessors": (_set("accessors", {}), "/accessors"),
    "wrong type: componentType": (_set("accessors", 1, "componentType", [5126]), "/accessors/1/componentType"),
    "wrong type: accessor type": (_set("accessors", 1, "type", ["VEC4"]), "/accessors/1/type"),
    "wrong type: sampler input": (_set("animations", 0, "samplers", 0, "input", [0]), "/animations/0/samplers/0/input"),
    "wrong type: bufferView.buffer": (_set("bufferViews", 1, "buffer", [0]), "/bufferViews/1/buffer"),
    "wrong type: mesh primitives": (lambda d: (d.update(meshes=[{"primitives": 5}]), d["nodes"][0].update(mesh=0)),
                                    "/meshes/0/primitives"),
    "node loop": (lambda d: (d["nodes"].append({"children": [0]}), d["nodes"][0].update(children=[1])), "/nodes/0"),
}


def _check_refused(capsys, tmp_path, path: Path, pointer: str, commands=("inspect", "resample", "gimbal")):
    files = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    out_file = tmp_path / "out" / "o.glb"
    out_file.parent.mkdir(exist_ok=True)
    for cmd in commands:
        args = [cmd, path] + (["-o", out_file] if cmd == "resample" else [])
        code, out, err = _run(capsys, *args)
        assert code == 2, (cmd, code, err)
        lines = [l for l in err.splitlines() if l.strip()]
        assert len(lines) == 1 and lines[0].startswith("tweenkit: error: "), (cmd, err)
        assert str(path) in lines[0] and pointer in lines[0], (cmd, lines[0])
        assert "Traceback" not in err + out
        assert not any((tmp_path / "out").iterdir()), "a failed resample left output"
    code, out, err = _run(capsys, "check", path, "--format", "json")
    assert code in (1, 2) and "Traceback" not in out + err and "internal error" not in out
    f = json.loads(out)["files"][0]
    assert (f["status"] == "error" and str(path) in f["error"]) or (f["status"] == "failed" and f["findings"])
    assert {p: p.read_bytes() for p in files} == files, "an input changed"


@pytest.mark.parametrize("name", list(BAD_JSON))
def test_named_bad_json(capsys, tmp_path, name):
    edit, pointer = BAD_JSON[name]
    path = _edit(_good(tmp_path), edit)
    _check_refused(capsys, tmp_path, path, pointer)


@pytest.mark.parametrize("name, make, words", [
    ("bad magic", lambda g: b"glTX" + g[4:], "invalid JSON"),
    ("truncated header", lambda g: g[:10], "truncated GLB header"),
    ("truncated body", lambda g: g[:len(g) // 2], "GLB header says"),
    ("length field too small", lambda g: g[:8] + struct.pack("<I", 20) + g[12:], "/buffers/0"),
    ("chunk length past the end", lambda g: g[:12] + struct.pack("<I", 2 ** 31) + g[16:], "truncated"),
    ("no JSON chunk", lambda g: g[:16] + b"XXXX" + g[20:], "no JSON chunk"),
    ("missing BIN chunk", lambda g: _glb(_glb_parts(g)[0], None), "no GLB binary chunk"),
    ("GLB version 1", lambda g: g[:4] + struct.pack("<I", 1) + g[8:], "GLB version 1"),
    ("JSON not UTF-8", lambda g: _glb(b"\xff\xfe" + _glb_parts(g)[0][2:], _glb_parts(g)[1]), "invalid JSON"),
    ("empty file", lambda g: b"", "invalid JSON"),
])
def test_named_bad_glb(capsys, tmp_path, name, make, words):
    data = make(_glb_bytes(tmp_path))
    for p in list(tmp_path.iterdir()):
        p.unlink()
    path = tmp_path / "bad.glb"
    path.write_bytes(data)
    _check_refused(capsys, tmp_path, path, words)


@pytest.mark.parametrize("text, words", [
    ("{", "invalid JSON"),
    ("[1, 2]", "not a JSON object"),
    ('{"asset": {"version": "3.0"}}', "/asset/version"),
])
def test_named_bad_text(capsys, tmp_path, text, words):
    path = tmp_path / "bad.gltf"
    path.write_text(text)
    _check_refused(capsys, tmp_path, path, words)


def test_deeply_nested_json(capsys, tmp_path):
    path = tmp_path / "deep.gltf"
    path.write_text('{"asset": {"version": "2.0"}, "extras": ' + "[" * 100000 + "]" * 100000 + "}")
    _check_refused(capsys, tmp_path, path, "invalid JSON")


@pytest.mark.parametrize("what", ["nan", "zero", "non-unit"])
def test_bad_quaternions(capsys, tmp_path, what):
    """NaN and zero-length keys are refused with the accessor's pointer; non-unit keys are a
    spec error ``check`` reports (resample refuses them once ``--force`` is wired; today the
    reader normalizes them)."""
    b = Builder()
    b.node(name="arm")
    t = b.accessor(np.array([0.0, 0.5, 1.0]), minmax=True)
    q = quats_about_y([0, 45, 90])
    q[1] = {"nan": [np.nan, 0, 0, 1], "zero": [0, 0, 0, 0], "non-unit": q[1] * 1.5}[what]
    o = b.accessor(q)
    b.animation([(0, "rotation", t, o, "LINEAR")], name="wave")
    path = b.write(tmp_path / "q.gltf")
    if what == "non-unit":
        code, out, _ = _run(capsys, "check", path, "--format", "json")
        f = json.loads(out)["files"][0]
        assert code == 1 and f["findings"][0]["code"] == "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
        return
    _check_refused(capsys, tmp_path, path, "/accessors/1")


def test_count_without_data_is_bounded(tmp_path):
    """A data-less accessor of 3·10^8 elements: the reader should refuse it before allocating
    (it is all zeros), not allocate gigabytes. Run in a child with a 2 GiB address-space limit."""
    import subprocess
    import sys

    path = _edit(_good(tmp_path), lambda d: (d["accessors"][0].pop("bufferView"),
                                             d["accessors"][0].update(count=3 * 10 ** 8)))
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30));"
            "from tweenkit_cli.app import main; sys.exit(main(['inspect', sys.argv[1]]))")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    if "/accessors/0" not in proc.stderr:
        pytest.xfail("accessors.decode allocates data-less accessors up to MAX_DECODED_BYTES (8 GiB): "
                     f"cap them lower (see the issue-6 report); got {proc.stderr.strip()!r}")


def test_usd_syntax_error_and_missing_layer(capsys, tmp_path):
    require_module("pxr")
    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef Xform "A" {\n    double3 xformOp:rotateXYZ.timeSamples = { 0: (0, 0, }\n')
    missing = tmp_path / "missing.usda"
    missing.write_text('#usda 1.0\n(\n    subLayers = [@./nope.usda@]\n)\ndef Xform "A" {}\n')
    for path in (bad, missing):
        code, out, err = _run(capsys, "inspect", path)
        lines = [l for l in err.splitlines() if l.startswith("tweenkit")]
        assert code == 2 and len(lines) == 1 and str(path) in lines[0] and "Traceback" not in err
        code, out, err = _run(capsys, "check", path, "--format", "json")
        assert code == 2 and json.loads(out)["files"][0]["status"] == "error"


def test_a_batch_goes_on_past_bad_files(capsys, tmp_path):
    good = _good(tmp_path)
    bad = tmp_path / "bad.gltf"
    bad.write_text("{")
    spec = _edit(_good(tmp_path, "spec.gltf"), _set("animations", 0, "samplers", 0, "output", 9))
    code, out, _ = _run(capsys, "check", good, bad, spec, "--format", "json")
    status = {Path(f["file"]).name: f["status"] for f in json.loads(out)["files"]}
    assert code == 2 and status == {"bad.gltf": "error", "good.gltf": "passed", "spec.gltf": "failed"}

