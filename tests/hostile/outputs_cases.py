"""No output of a command replaces a file it reads, and no two outputs of one command are one file.

The guard is ``tweenkit.io.files.atomic.Transaction.stage``: every output path of every command
(``-o``, ``--report``, ``--html``, ``--plot``, the ``.bin`` beside a ``.gltf``) passes it, and
every file a command opens is registered as read (``resources.open_regular``, the USD
reader's layers). Each case checks that the inputs keep their bytes and that no output
was written.
"""
from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

from helpers import ROOT, rotation_file
from hostile.cases import Case

SAMPLES = ROOT / "samples"


def _digest(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and not p.is_symlink()}


class _Unchanged:
    """build() that remembers the folder's files; check() that they kept their bytes and
    that nothing new appeared (the refused command wrote nothing at all)."""

    def __init__(self, make):
        self.make = make
        self.before: dict[str, dict] = {}

    def build(self, folder: Path):
        args = self.make(folder)
        self.before[str(folder)] = _digest(folder)
        return args

    def check(self, folder: Path, proc) -> None:
        assert _digest(folder) == self.before[str(folder)], "a refused command changed or added a file"


def _gltf(folder: Path) -> Path:
    return rotation_file(folder, "x.gltf")   # x.gltf + x.bin


def _usda(folder: Path) -> Path:
    shutil.copy(SAMPLES / "tank.gltf", folder / "tank.gltf")
    shutil.copy(SAMPLES / "tank.bin", folder / "tank.bin")
    return folder / "tank.gltf"


def _sublayered_usd(folder: Path) -> Path:
    """``root.usda`` whose animation lives in the sublayer ``anim.usda``."""
    (folder / "anim.usda").write_text('#usda 1.0\n(\n    timeCodesPerSecond = 24\n)\n'
                                      'def Xform "arm"\n{\n    float3 xformOp:rotateXYZ.timeSamples = '
                                      '{ 0: (0, 0, 0), 24: (0, 90, 0) }\n'
                                      '    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]\n}\n')
    (folder / "root.usda").write_text('#usda 1.0\n(\n    subLayers = [@./anim.usda@]\n'
                                      '    timeCodesPerSecond = 24\n)\n')
    return folder / "root.usda"


def _link(kind):
    def make(folder: Path):
        _gltf(folder)
        if kind == "hard":
            os.link(folder / "x.gltf", folder / "report.json")
        else:
            os.symlink("x.gltf", folder / "report.json")
        return ["resample", "x.gltf", "-o", "o.glb", "--fps", "10", "--report", "report.json"]
    return make


def _case(name, make, says="refusing to overwrite an input file"):
    guard = _Unchanged(make)
    return Case(name, guard.build, 2, check=guard.check, says=says)


def _twice(name, make):
    return _case(name, make, says="two outputs of this command name the same file")


CASES = [
    _case("report over the input: resample --report INPUT",
          lambda f: [*["resample", _gltf(f).name, "-o", "o.glb", "--fps", "10"], "--report", "x.gltf"]),
    _case("report over the input's .bin: resample --report INPUT.bin",
          lambda f: ["resample", _gltf(f).name, "-o", "o.glb", "--fps", "10", "--report", "x.bin"]),
    _case("report over the input with --in-place",  # the output and the report are one file too
          lambda f: ["resample", _gltf(f).name, "--in-place", "--fps", "10", "--report", "x.gltf"], says="x.gltf"),
    _case("report through a hard link to the input", _link("hard")),
    _case("report through a symlink to the input", _link("soft")),
    _case("check -o INPUT", lambda f: ["check", _gltf(f).name, "--format", "json", "-o", "x.gltf"]),
    _case("check --html INPUT.bin", lambda f: ["check", _gltf(f).name, "--html", "x.bin"]),
    _case("check of a folder -o one of its inputs",
          lambda f: [_gltf(f) and "check", ".", "--format", "junit", "-o", "x.gltf"]),
    _case("check of a folder on two workers -o one of its inputs",
          lambda f: [_gltf(f) and "check", ".", "--jobs", "2", "--format", "junit", "-o", "x.gltf"]),
    _case("gimbal of a folder on two workers --html one of its inputs",
          lambda f: [_gltf(f) and "gimbal", ".", "--jobs", "2", "--html", "x.gltf"]),
    _case("inspect -o INPUT", lambda f: ["inspect", _gltf(f).name, "-o", "x.gltf"]),
    _case("inspect -o INPUT.bin", lambda f: ["inspect", _gltf(f).name, "-o", "x.bin"]),
    _case("gimbal -o INPUT", lambda f: ["gimbal", _gltf(f).name, "-o", "x.gltf"]),
    _case("gimbal --html INPUT", lambda f: ["gimbal", _gltf(f).name, "--html", "x.gltf"]),
    _case("compare -o the candidate",
          lambda f: ["compare", _gltf(f).name, shutil.copy(SAMPLES / "tank.gltf", f / "tank.gltf") and "x.gltf",
                     "-o", "x.bin"]),
    _case("compare --html the reference", lambda f: ["compare", _gltf(f).name, "x.gltf", "--html", "x.gltf"]),
    _case("reduce --report INPUT", lambda f: ["reduce", _gltf(f).name, "-o", "o.glb", "--report", "x.gltf"],
          says="x.gltf"),
    _case("resample -o the input by another spelling (sub/../x.gltf)",
          lambda f: ["resample", _gltf(f).name, "-o", (f / "sub").mkdir() or "sub/../x.gltf", "--fps", "10"],
          says="refusing to overwrite the input"),
    _case("resample -o a .gltf whose .bin is the input's .bin",
          lambda f: ["resample", shutil.copy(_gltf(f), f / "y.gltf") and "y.gltf", "-o", "x.gltf", "--fps", "10"]),
    _case("USD resample --report INPUT", lambda f: ["resample", _sublayered_usd(f).name, "-o", "o.usda",
                                                    "--fps", "10", "--report", "root.usda"]),
    _case("USD resample -o a sublayer of the input",
          lambda f: ["resample", _sublayered_usd(f).name, "-o", "anim.usda", "--fps", "10"]),
    _case("USD resample --report a sublayer of the input",
          lambda f: ["resample", _sublayered_usd(f).name, "-o", "o.usda", "--fps", "10", "--report", "anim.usda"]),
    _case("convert a glTF to a USD layer it reads (a symlink to the input)",
          lambda f: [_gltf(f) and os.symlink("x.gltf", f / "x.usda") or "convert", "x.gltf", "x.usda"]),
    _twice("two outputs one file: resample -o o.glb --report o.glb",
           lambda f: ["resample", _gltf(f).name, "-o", "o.glb", "--fps", "10", "--report", "o.glb"]),
    _twice("two outputs one file: check -o r.json --html r.json",
           lambda f: ["check", _gltf(f).name, "--format", "json", "-o", "r.json", "--html", "r.json"]),
    _twice("two outputs one file: compare -o r --html r",
           lambda f: ["compare", _gltf(f).name, "x.gltf", "-o", "r.html", "--html", "r.html"]),
    _twice("two outputs one file: gimbal -o r.json --html ./r.json",
           lambda f: ["gimbal", _gltf(f).name, "--format", "json", "-o", "r.json", "--html", "./r.json"]),
    _case("two outputs one file: reduce -o o.glb --report o.glb",
          lambda f: ["reduce", _gltf(f).name, "-o", "o.glb", "--report", "o.glb"], says="o.glb"),
]
