#!/usr/bin/env python3
"""The READMEs' shown sessions, generated from real runs.

    python tests/docs/sessions.py           # rewrite every session's output from a real run
    python tests/docs/sessions.py --check   # exit 1 when one is out of date

A *session* is a fenced code block whose first line starts with ``$ ``. Each
``$ `` line is a command; the lines after it, up to the next ``$ `` line, are
what it prints: its stdout, then its stderr. A command is ``tweenkit ARGS``
(run through ``main()`` in this process, ``NO_COLOR=1``) or ``cat FILE``.
The commands of one block run in order in one scratch folder that holds a copy
of ``samples/`` and the hostile files of :data:`FIXTURES`, so paths in the
output are the relative ones a reader types. tests/test_docs.py fails when a
committed session differs from this output.

:data:`ILLUSTRATIONS` lists the sessions that show inputs nobody has (a tree of
assets); they are not run. Everything else a README shows after ``$ `` is.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shlex
import shutil
import struct
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
READMES = [ROOT / "README.md", ROOT / "cli" / "README.md", ROOT / "lib" / "README.md",
           ROOT / "tests" / "bench" / "README.md"]
UPDATE_HINT = "python tests/docs/sessions.py"

#: The first line of the sessions that are not run: they show a tree of assets the reader does not have.
ILLUSTRATIONS = ("$ tweenkit resample assets -o assets_30fps ",)

_FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.M | re.S)


def _tank() -> tuple[dict, bytes]:
    return (json.loads((ROOT / "samples" / "tank.gltf").read_text(encoding="utf-8")),
            (ROOT / "samples" / "tank.bin").read_bytes())


def _bad(folder: Path) -> None:
    """bad.gltf: the tank with its first sampler's output pointing at an accessor that does not exist."""
    doc, data = _tank()
    doc["animations"][0]["samplers"][0]["output"] = 500
    (folder / "bad.gltf").write_text(json.dumps(doc), encoding="utf-8")
    (folder / "tank.bin").write_bytes(data)


def _negative(folder: Path) -> None:
    """negative.gltf: the tank with the first key time of its first sampler at -0.1 s (a spec error
    with no single right repair)."""
    doc, data = _tank()
    acc = doc["accessors"][doc["animations"][0]["samplers"][0]["input"]]
    view = doc["bufferViews"][acc["bufferView"]]
    at = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    data = data[:at] + struct.pack("<f", -0.1) + data[at + 4:]
    acc["min"] = [-0.1]
    doc["buffers"][0]["uri"] = "negative.bin"
    (folder / "negative.gltf").write_text(json.dumps(doc), encoding="utf-8")
    (folder / "negative.bin").write_bytes(data)


#: The hostile files a session may name, each made from samples/tank.gltf in the scratch folder.
FIXTURES = (_bad, _negative)


def sessions(text: str) -> list[tuple[int, int, str]]:
    """``(start, end, body)`` of each session block of ``text`` that is run (body offsets)."""
    return [(m.start(2), m.end(2), m.group(2)) for m in _FENCE.finditer(text)
            if m.group(2).startswith("$ ") and not m.group(2).startswith(ILLUSTRATIONS)]


def _commands(body: str) -> list[str]:
    return [line[2:] for line in body.splitlines() if line.startswith("$ ")]


def _run(command: str, folder: Path) -> str:
    """What ``command`` prints in ``folder``: stdout, then stderr."""
    argv = shlex.split(command)
    if argv[0] == "cat":
        return "".join((folder / a).read_text(encoding="utf-8") for a in argv[1:])
    if argv[0] != "tweenkit":
        raise ValueError(f"a session runs tweenkit or cat, not {argv[0]!r}: {command}")
    from tweenkit_cli.app import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        main(argv[1:])
    return out.getvalue() + err.getvalue()


def session_output(body: str) -> str:
    """``body`` with each command's output replaced by what a real run prints."""
    old = {k: os.environ.get(k) for k in ("NO_COLOR", "TWEENKIT_DEBUG")}
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shutil.copytree(ROOT / "samples", folder / "samples")
        for make in FIXTURES:
            make(folder)
        os.environ["NO_COLOR"] = "1"
        os.environ.pop("TWEENKIT_DEBUG", None)
        os.chdir(folder)
        try:
            parts = []
            for command in _commands(body):
                printed = _run(command, folder)
                parts.append(f"$ {command}\n" + printed + ("" if printed.endswith("\n") or not printed else "\n"))
            return "".join(parts)
        finally:
            os.chdir(here)
            for k, v in old.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


def stale(page: Path) -> list[tuple[str, str]]:
    """``(committed, generated)`` of each session of ``page`` that differs from a real run."""
    out = []
    for _, _, body in sessions(page.read_text(encoding="utf-8")):
        made = session_output(body)
        if made != body:
            out.append((body, made))
    return out


def update(page: Path) -> bool:
    """Rewrite the sessions of ``page`` from real runs; whether anything changed."""
    text = page.read_text(encoding="utf-8")
    new, last = [], 0
    for start, end, body in sessions(text):
        new += [text[last:start], session_output(body)]
        last = end
    new.append(text[last:])
    made = "".join(new)
    if made != text:
        page.write_text(made, encoding="utf-8")
    return made != text


def main(argv: list[str]) -> int:
    sys.path[:0] = [str(ROOT / "lib"), str(ROOT / "cli")]
    if "--check" in argv:
        bad = [str(p.relative_to(ROOT)) for p in READMES if stale(p)]
        for name in bad:
            print(f"{name}: a session differs from the tool's output; run {UPDATE_HINT}", file=sys.stderr)
        return 1 if bad else 0
    for page in READMES:
        if update(page):
            print(f"updated {page.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
