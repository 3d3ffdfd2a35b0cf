"""Hostile ``.usdz`` packages: members whose names lead out of the package (zip slip), symlink
and duplicate entries, sizes past the end, met by every command that writes a ``.usdz``
(``resample``, ``reduce``). The one place: ``io/usd/package.py``."""
from __future__ import annotations

import io
import stat
import struct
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


def _overlapping(path, copies: int = 200) -> None:
    """A package whose zip directory lists ``copies`` entries that all point at one 100 KB member
    (the overlapping-entries zip bomb: 20 MB claimed by a 110 KB file)."""
    buf = io.BytesIO()
    _package(buf, [("big.bin", b"\0" * 100_000)])
    data = buf.getvalue()
    root, big = zipfile.ZipFile(io.BytesIO(data)).infolist()
    body = data[:data.find(b"PK\x01\x02")]

    def record(info, name):
        n = name.encode()
        return struct.pack("<4s6H3I5H2I", b"PK\x01\x02", 20, 20, 0, 0, 0, 0, info.CRC, info.compress_size,
                           info.file_size, len(n), 0, 0, 0, 0, 0, info.header_offset) + n

    records = [record(root, root.filename)] + [record(big, f"big{k}.bin" if k else "big.bin")
                                                for k in range(copies)]
    directory = b"".join(records)
    end = struct.pack("<4s4H2IH", b"PK\x05\x06", 0, 0, len(records), len(records), len(directory), len(body), 0)
    path.write_bytes(body + directory + end)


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
        if entries is None:
            _overlapping(pkg)
        else:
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
    "overlap": (None, "the zip directory lists 201 entries and the local headers 2"),
}

CASES = [
    Case(f"usdz-{kind}-{command}", _build(entries, command), 2, check=_nothing_written, says=says, timeout=60)
    for kind, (entries, says) in _KINDS.items()
    for command in (("resample", "reduce") if kind in ("absolute", "dotdot") else ("resample",))
]
