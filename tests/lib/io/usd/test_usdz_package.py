"""io/usd/package: the one checked way to name where a .usdz member is unpacked."""
from __future__ import annotations

import stat
import struct
import zipfile

import pytest

from helpers import require_module

pxr = require_module("pxr")

from tweenkit.errors import InputError  # noqa: E402
from tweenkit.io.usd.stage import pxr_modules  # noqa: E402
from tweenkit.io.usd.package import members, name_problem, unpack  # noqa: E402


def _zip(path, entries):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("root.usda", "#usda 1.0\n")
        for info, data in entries:
            z.writestr(info, data)
    return path


@pytest.mark.parametrize("name, why", [
    ("/etc/passwd", "absolute"), ("../x", "'..'"), ("a/../../x", "'..'"), ("a\\..\\x", "backslash"),
    ("C:x", "drive"), ("d/", "folder"), ("a//b", "empty"), ("./a", "'.'"), ("", "not a file name"),
])
def test_bad_names(name, why):
    assert why in name_problem(name)


@pytest.mark.parametrize("name", ["a.png", "tex/a b.png", "x..y/z.usda", "..a"])
def test_good_names(name):
    assert name_problem(name) is None


def test_members_land_inside_the_folder(tmp_path):
    pkg = _zip(tmp_path / "p.usdz", [("tex/a.png", b"png"), ("b.usdc", b"c")])
    out = tmp_path / "out"
    out.mkdir()
    got = unpack(pxr_modules(), pkg, out)
    assert [m.name for m in got] == ["root.usda", "tex/a.png", "b.usdc"]
    assert (out / "tex/a.png").read_bytes() == b"png"
    assert not (out / "root.usda").exists()  # the caller exports the new root layer there


@pytest.mark.parametrize("entries, says", [
    ([("../../escaped", b"x")], "'..' part"),
    ([("/tmp/escaped", b"x")], "absolute path"),
    ([("a.png", b"1"), ("A.png", b"2")], "same file"),
    ([("a", b"1"), ("a/b", b"2")], "folder of another"),
])
def test_refused_before_anything_is_written(tmp_path, entries, says):
    pkg = _zip(tmp_path / "p.usdz", [("ok.png", b"fine")] + entries)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(InputError) as e:
        unpack(pxr_modules(), pkg, out)
    assert says in str(e.value) and str(pkg) in str(e.value) and "entry '" in str(e.value)
    assert not list(out.iterdir())
    assert not (tmp_path.parent / "escaped").exists()


def test_symlink_entry(tmp_path):
    info = zipfile.ZipInfo("link")
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    pkg = _zip(tmp_path / "p.usdz", [(info, "/etc/passwd")])
    with pytest.raises(InputError, match="symlink entry"):
        members(pxr_modules(), pkg, tmp_path)


def test_size_past_the_end(tmp_path):
    """A central directory and local header claiming more bytes than the package holds (the
    overlapping-entries zip bomb claims the same: more data than the file has)."""
    pkg = _zip(tmp_path / "p.usdz", [("big.bin", b"x" * 64)])
    data = bytearray(pkg.read_bytes())
    for sig, at in ((b"PK\x03\x04", 18), (b"PK\x01\x02", 20)):  # compressed, uncompressed size fields
        pos = data.rfind(sig)
        struct.pack_into("<II", data, pos + at, 1 << 30, 1 << 30)
    pkg.write_bytes(bytes(data))
    with pytest.raises(InputError) as e:
        members(pxr_modules(), pkg, tmp_path)
    assert str(pkg) in str(e.value)


def test_not_a_zip(tmp_path):
    p = tmp_path / "p.usdz"
    p.write_bytes(b"not a zip at all" * 10)
    with pytest.raises(InputError):
        members(pxr_modules(), p, tmp_path)
