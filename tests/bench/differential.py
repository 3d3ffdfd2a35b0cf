#!/usr/bin/env python3
"""Differential run: every command over the corpus and the samples, outputs compared byte for byte.

    python tests/bench/differential.py --base REV [--work DIR] [-k TEXT] [--jobs 2]
    python tests/bench/differential.py --record DIR [--code CHECKOUT] [-k TEXT]

``--base REV`` checks REV out into a ``git worktree`` under the work folder, records both it
and this checkout, and prints each command whose exit code, stdout, stderr or output files
differ (the first differing lines for text), then a count. A refactoring that claims
"outputs unchanged" shows ``0 differ``. ``--record DIR`` only records one checkout.

Each side runs in one process of its own (``DIR/lib`` and ``DIR/cli`` first on the path), every
command through ``tweenkit_cli.app.main`` in a fresh, empty working folder of the same name on
both sides, so relative paths in reports agree. The commands: inspect (json, text), check
(json, text, junit, sarif), gimbal (json, csv), rules, resample to 30 fps with --report, reduce
with --report, compare against that resample (json, markdown), convert (glTF -> .usda, USD ->
.glb), over every corpus glTF/USD file, the compressed twins and the samples. Not collected
by pytest.
"""
from __future__ import annotations

import argparse
import contextlib
import difflib
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]


#: Inputs (a part of their path) whose HTML pages and plots are recorded too: drawing costs ~0.1 s
#: a plot, so a few that between them plot rotations, morph weights, skins, flagged gimbal
#: channels and a USD file.
HTML_INPUTS = ("samples/tank.gltf", "samples/gimbal_demo.gltf", "samples/flip_demo.gltf", "RiggedFigure/RiggedFigure.glb",
               "BoxAnimated.glb", "HIK_Export.usda")

#: The page's run time (``<dt>run</dt><dd>0.4 s in this process</dd>``): blanked before hashing.
_RUN_TIME = re.compile(rb"(<dt>run</dt><dd>)[0-9.]+ s ")


def inputs(shared: Path, k: str) -> list[Path]:
    corpus = shared / "corpus"
    files = sorted(p for d in ("gltf", "gltf-compressed", "usd") for p in (corpus / d).rglob("*")
                   if p.suffix.lower() in (".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz"))
    files += sorted(p for p in (ROOT / "samples").glob("*.gltf"))
    return [p for p in files if k in str(p)]


def commands(src: Path) -> list[tuple[str, list[str]]]:
    usd = src.suffix.lower().startswith(".usd")
    s = str(src)
    out = "out.usda" if usd else "out.glb"
    cmds = [
        ("inspect-json", ["inspect", s, "--format", "json"]),
        ("inspect-text", ["inspect", s]),
        ("check-json", ["check", s, "--format", "json"]),
        ("check-text", ["check", s, "--verbose"]),
        ("check-junit", ["check", s, "--format", "junit"]),
        ("check-sarif", ["check", s, "--format", "sarif"]),
        ("gimbal-json", ["gimbal", s, "--format", "json", "--order", "all"]),
        ("gimbal-csv", ["gimbal", s, "--format", "csv"]),
        ("resample", ["resample", s, "-o", out, "--fps", "30", "--report", "r.json"]),
        ("compare-json", ["compare", s, out, "--format", "json"]),
        ("compare-md", ["compare", s, out, "--format", "markdown"]),
        ("convert", ["convert", s, "conv.glb" if usd else "conv.usda", "--fps", "24"]),
    ]
    if not usd:
        cmds.append(("reduce", ["reduce", s, "-o", "red.glb", "--report", "red.json"]))
    if any(h in src.as_posix() for h in HTML_INPUTS):
        cmds += [
            ("check-html", ["check", s, "--html", "check.html"]),
            ("check-html-jobs", ["check", s, "--html", "check.html", "--jobs", "2"]),
            ("compare-html", ["compare", s, out, "--html", "compare.html"]),
            ("gimbal-html", ["gimbal", s, "--html", "gimbal.html", "--order", "all"]),
            ("gimbal-plot", ["gimbal", s, "--plot", "plots", "--order", "all"]),
        ]
    return cmds


def _recorded(p: Path) -> bytes:
    """A file's bytes as compared: an HTML page without its run time."""
    data = p.read_bytes()
    return _RUN_TIME.sub(rb"\1# s ", data) if p.suffix == ".html" else data


def record(dest: Path, shared: Path, k: str) -> None:
    """Run every command in this process (the checkout on sys.path) and store what it did."""
    from tweenkit_cli.app import main

    dest.mkdir(parents=True, exist_ok=True)
    # The same path on both sides (reports name it), and one per --work folder, so that two runs
    # at once (other checkouts) do not clear each other's cases.
    work = dest.parent / "tk-diff-work"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    results = {}
    for i, src in enumerate(inputs(shared, k)):
        case = work / f"case{i}"
        case.mkdir()
        os.chdir(case)   # every command of one input shares the folder: compare reads the resample
        for name, argv in commands(src):
            key = f"{src.relative_to(src.parents[1])}::{name}"
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = main(argv)
                except SystemExit as exc:  # noqa: PERF203
                    code = exc.code
            files = {}
            for p in sorted(case.rglob("*")):
                if p.is_file():
                    data = _recorded(p)
                    files[p.relative_to(case).as_posix()] = hashlib.sha256(data).hexdigest()
                    (dest / "files").mkdir(exist_ok=True)
                    blob = dest / "files" / files[p.relative_to(case).as_posix()]
                    if not blob.exists() and len(data) < (8 << 20):
                        blob.write_bytes(data)
            results[key] = {"argv": argv, "exit": code, "stdout": out.getvalue(), "stderr": err.getvalue(),
                            "files": files}
            for p in case.iterdir():   # keep what the next command reads
                if p.name not in ("out.glb", "out.usda"):
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
        os.chdir(work)
        shutil.rmtree(case)
    (dest / "results.json").write_text(json.dumps(results, indent=1, sort_keys=True))
    shutil.rmtree(work, ignore_errors=True)


def record_in(code: Path, dest: Path, shared: Path, k: str) -> None:
    env = dict(os.environ, NO_COLOR="1", COLUMNS="120", TWEENKIT_SHARED=str(shared),
               PYTHONPATH=os.pathsep.join([str(code / "lib"), str(code / "cli")]))
    subprocess.run([sys.executable, str(HERE), "--record", str(dest), "--shared", str(shared), "-k", k],
                   env=env, check=True)


def compare(a: Path, b: Path) -> int:
    ra = json.loads((a / "results.json").read_text())
    rb = json.loads((b / "results.json").read_text())
    differ = 0
    for key in sorted(set(ra) | set(rb)):
        x, y = ra.get(key), rb.get(key)
        if x is None or y is None:
            print(f"{key}: only in {'the change' if x is None else 'the base'}")
            differ += 1
            continue
        lines = []
        if x["exit"] != y["exit"]:
            lines.append(f"  exit {x['exit']} -> {y['exit']}")
        for stream in ("stdout", "stderr"):
            if x[stream] != y[stream]:
                d = list(difflib.unified_diff(x[stream].splitlines(), y[stream].splitlines(), lineterm="", n=0))
                lines.append(f"  {stream}:")
                lines += ["    " + line[:200] for line in d[2:12]]
        if x["files"] != y["files"]:
            for name in sorted(set(x["files"]) | set(y["files"])):
                if x["files"].get(name) != y["files"].get(name):
                    lines.append(f"  file {name}: {x['files'].get(name, 'absent')[:12]} -> "
                                 f"{y['files'].get(name, 'absent')[:12]}")
        if lines:
            differ += 1
            print(f"{key} ({' '.join(x['argv'])})")
            print("\n".join(lines))
    print(f"{len(set(ra) | set(rb))} commands, {differ} differ")
    return 1 if differ else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", help="the revision to compare this checkout against")
    ap.add_argument("--record", type=Path, help="record this process's checkout into DIR")
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "tweenkit-differential")
    ap.add_argument("--shared", type=Path, default=Path(os.environ.get("TWEENKIT_SHARED", ROOT.parent / "shared")))
    ap.add_argument("-k", default="", help="only inputs whose path holds this text")
    a = ap.parse_args(argv)
    if a.record:
        record(a.record, a.shared.resolve(), a.k)
        return 0
    if not a.base:
        ap.error("give --base REV (or --record DIR)")
    a.work.mkdir(parents=True, exist_ok=True)
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", a.base], capture_output=True, text=True,
                         check=True).stdout.strip()
    base = a.work / f"base-{rev[:12]}"
    if not base.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), rev], check=True,
                       capture_output=True)
    shared = a.shared.resolve()
    rec_a, rec_b = a.work / f"rec-{rev[:12]}", a.work / "rec-change"
    for d in (rec_a, rec_b):
        shutil.rmtree(d, ignore_errors=True)
    record_in(base, rec_a, shared, a.k)
    record_in(ROOT, rec_b, shared, a.k)
    return compare(rec_a, rec_b)


if __name__ == "__main__":
    sys.exit(main())
