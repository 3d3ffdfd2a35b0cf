"""Hostile ``.usdz`` packages: members whose names lead out of the package (zip slip), symlink
and duplicate entries, sizes past the end, met by every command that writes a ``.usdz``
(``resample``, ``reduce``). The one place: ``io/usdz_package.py``."""
from __future__ import annotations

import stat
import zipfile

from hostile.cases import Case

ROOT_LAYER = """#usda 1.0
(
    defaultPrim = "Root"
)
def Xform "Root"
{
    float3 xformOp:rotateXYZ.timeSamples = { 0: (0, 0, 0), 10: (0, 90, 0) }
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
"""


def _package(path, entries) -> None:
    """A stored (uncompressed) zip: the root layer, then ``entries`` of (ZipInfo or name, bytes)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("root.usda", ROOT_LAYER)
        for info, data in entries:
            z.writestr(info, data)


def _escape(folder):
    """A path under the case folder's parent: where a zip slip would land."""
    return folder.parent / "escaped-by-usdz"


def _symlink_entry(folder):
    info = zipfile.ZipInfo("link.png")
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    info.create_system = 3
    return info, str(_escape(folder))


def _build(entries, command):
    def build(folder):
        pkg = folder / "in.usdz"
        _package(pkg, entries(folder))
        (folder / "sub").mkdir()
        if command == "reduce":
            return ["reduce", "in.usdz", "-o", "sub/out.usdz"]
        return ["resample", "in.usdz", "-o", "sub/out.usdz", "--fps", "5"]
    return build


def _nothing_written(folder, proc) -> None:
    assert not _escape(folder).exists(), "a member was written outside the case folder"
    assert not (folder / "sub" / "out.usdz").exists()
    assert not list((folder / "sub").iterdir())
    assert sorted(p.name for p in folder.iterdir()) == ["in.usdz", "sub"]


def _rel_escape(folder):
    return [(f"../../../../../../../../../..{_escape(folder)}", b"pwned\n")]


_KINDS = {
    "absolute": (lambda f: [(str(_escape(f)), b"pwned\n")], "is an absolute path"),
    "dotdot": (_rel_escape, "has a '..' part"),
    "symlink": (lambda f: [_symlink_entry(f)], "is a symlink entry"),
    "duplicate": (lambda f: [("tex/a.png", b"one"), ("tex/A.PNG", b"two")], "names the same file"),
    "backslash": (lambda f: [("..\\..\\escaped-by-usdz", b"pwned\n")], "backslash"),
}

CASES = [
    Case(f"usdz-{kind}-{command}", _build(entries, command), 2, check=_nothing_written, says=says, timeout=60)
    for kind, (entries, says) in _KINDS.items()
    for command in (("resample", "reduce") if kind in ("absolute", "dotdot") else ("resample",))
]
