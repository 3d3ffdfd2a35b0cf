"""USD inputs that cost what their size does not say: crafted crate files (a changed byte made
usd-core allocate gigabytes, or crash) and text layers with very many time samples."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from hostile.cases import Case


def small_crate(path: Path) -> bytes:
    """A few prims with animated rotateXYZ and orient ops, saved as a crate; its bytes."""
    from pxr import Gf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    UsdGeom.Xform.Define(stage, "/Root")
    for i in range(3):
        x = UsdGeom.Xform.Define(stage, f"/Root/P{i}")
        op = x.AddRotateXYZOp()
        for t in range(4):
            op.Set(Gf.Vec3f(t * 10.0, i, 0), t)
        orient = x.AddOrientOp()
        orient.Set(Gf.Quatf(1, 0, 0, 0), 0)
        orient.Set(Gf.Quatf(0.7071, 0.7071, 0, 0), 3)
    stage.GetRootLayer().Save()
    del stage
    return path.read_bytes()


def toc(data: bytes) -> tuple[int, dict]:
    """The crate's table-of-contents offset and ``{section name: (start, size, entry offset)}``."""
    (at,) = struct.unpack_from("<q", data, 16)
    (count,) = struct.unpack_from("<Q", data, at)
    out = {}
    for k in range(count):
        name, start, size = struct.unpack_from("<16sqq", data, at + 8 + 32 * k)
        out[name.rstrip(b"\0").decode()] = (start, size, at + 8 + 32 * k)
    return at, out


def mutated(folder: Path, name: str, change) -> Path:
    """``folder/name``: the small crate with ``change(bytearray)`` applied."""
    path = folder / name
    data = bytearray(small_crate(path))
    change(data)
    path.write_bytes(bytes(data))
    return path


def _toc_moved(data: bytearray):
    """The TOC offset moved onto other bytes (usd-core: a 503 MB allocation for 1264 bytes)."""
    at, _ = toc(bytes(data))
    struct.pack_into("<q", data, 16, at - 40)


def _section_huge(data: bytearray):
    """The SPECS section claims a terabyte (usd-core uses the size only for madvise)."""
    _, sections = toc(bytes(data))
    entry = sections["SPECS"][2]
    struct.pack_into("<q", data, entry + 24, 1 << 40)


def _section_outside(data: bytearray):
    """The SPECS section starts a terabyte into a 1264-byte file."""
    _, sections = toc(bytes(data))
    entry = sections["SPECS"][2]
    struct.pack_into("<q", data, entry + 16, 1 << 40)


def _spec_count(data: bytearray):
    """The SPECS section's spec count raised by 0x30 << 16 (3 million specs in 76 bytes): the
    table of contents still fits, and usd-core allocates past 512 MB for a 1264-byte file."""
    _, sections = toc(bytes(data))
    start = sections["SPECS"][0]
    (count,) = struct.unpack_from("<Q", data, start)
    struct.pack_into("<Q", data, start, count | (0x30 << 16))


def _value_byte(data: bytearray):
    """The first byte of value data (right after the 88-byte bootstrap) set to 0x30: usd-core
    dies of SIGSEGV / SIGABRT reading the values."""
    data[88] = 0x30


def unchanged(*names):
    """A check: the named inputs are as the case built them (tweenkit never writes them)."""
    def check(folder: Path, proc):
        for n in names:
            assert (folder / n).exists(), n
        assert not (folder / "out.usda").exists()
    return check


def build_toc(folder):
    mutated(folder, "bad.usdc", _toc_moved)
    return ["inspect", "bad.usdc"]


def build_section(folder):
    mutated(folder, "bad.usdc", _section_outside)
    return ["resample", "bad.usdc", "-o", "out.usda", "--fps", "24"]


def build_section_size(folder):
    mutated(folder, "big.usdc", _section_huge)
    return ["resample", "big.usdc", "-o", "out.usda", "--fps", "24"]


def build_spec_count(folder):
    mutated(folder, "bad.usdc", _spec_count)
    return ["gimbal", "bad.usdc"]


def build_crash(folder):
    mutated(folder, "bad.usdc", _value_byte)
    return ["resample", "bad.usdc", "-o", "out.usda", "--fps", "24"]


def build_crash_sublayer(folder):
    mutated(folder, "bad.usdc", _value_byte)
    (folder / "root.usda").write_text('#usda 1.0\n(\n    subLayers = [@./bad.usdc@]\n)\n')
    return ["resample", "root.usda", "-o", "out.usda", "--fps", "24"]


def build_crash_reference(folder):
    mutated(folder, "bad.usdc", _toc_moved)
    (folder / "root.usda").write_text('#usda 1.0\n\ndef Xform "A" (\n    references = @./bad.usdc@</Root>\n)\n{\n}\n')
    return ["check", "root.usda"]


def build_crash_usdz(folder):
    from pxr import Sdf

    crate = mutated(folder, "inner.usdc", _value_byte)
    with Sdf.ZipFileWriter.CreateNew(str(folder / "bad.usdz")) as z:
        z.AddFile(str(crate), "inner.usdc")
    crate.unlink()
    return ["inspect", "bad.usdz"]


def build_good_crate(folder):
    small_crate(folder / "good.usdc")
    return ["resample", "good.usdc", "-o", "out.usda", "--fps", "30"]


def samples_usda(path: Path, count: int, prims: int = 1):
    """A .usda with ``count`` rotateXYZ time samples spread over ``prims`` prims (a random walk
    of angles), written with numpy in well under a second per million samples."""
    per = count // prims
    rng = np.random.default_rng(7)
    codes = np.arange(per).astype(str)
    parts = [f'#usda 1.0\n(\n    timeCodesPerSecond = 24\n    startTimeCode = 0\n    endTimeCode = {per - 1}\n)\n\n'
             'def Xform "Root"\n{\n']
    for p in range(prims):
        v = np.char.mod("%.4f", np.cumsum(rng.normal(0, 1, (per, 3)), axis=0))
        lines = np.char.add(np.char.add(np.char.add(np.char.add(np.char.add(np.char.add(
            codes, ": ("), v[:, 0]), ", "), v[:, 1]), ", "), v[:, 2])
        parts.append(f'    def Xform "P{p}"\n    {{\n        float3 xformOp:rotateXYZ.timeSamples = {{\n')
        parts.append("),\n".join(lines.tolist()) + ")\n")
        parts.append('        }\n        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]\n    }\n')
    parts.append("}\n")
    path.write_text("".join(parts))


def build_many_resample(folder):
    samples_usda(folder / "many.usda", 200_000, prims=20)
    return ["resample", "many.usda", "-o", "out.usda", "--fps", "24"]


def build_many_reduce(folder):
    samples_usda(folder / "many.usda", 100_000, prims=1)
    return ["reduce", "many.usda", "-o", "out.usda"]


def wrote(name):
    def check(folder: Path, proc):
        assert (folder / name).stat().st_size > 0
    return check


CASES = [
    Case("usdc_toc_moved", build_toc, 2, check=unchanged("bad.usdc"), says="table of contents"),
    Case("usdc_section_outside", build_section, 2, check=unchanged("bad.usdc"), says="'SPECS' starts at"),
    Case("usdc_section_size_terabyte_reads", build_section_size, 0, check=wrote("out.usda")),
    Case("usdc_spec_count_gigabytes", build_spec_count, 2, check=unchanged("bad.usdc"), says="of memory"),
    Case("usdc_reader_crash", build_crash, 2, check=unchanged("bad.usdc"), says="bad.usdc: USD cannot read it"),
    Case("usdc_crash_as_sublayer", build_crash_sublayer, 2, check=unchanged("bad.usdc", "root.usda"),
         says="root.usda: USD cannot read layer"),
    Case("usdc_crash_as_reference", build_crash_reference, 2, check=unchanged("bad.usdc", "root.usda"),
         says="root.usda: layer"),
    Case("usdz_crate_member_crash", build_crash_usdz, 2, check=unchanged("bad.usdz"), says="bad.usdz: USD cannot read it"),
    Case("usdc_intact_still_reads", build_good_crate, 0, check=wrote("out.usda")),
    Case("usda_200k_samples_resample", build_many_resample, 0, check=wrote("out.usda"), timeout=90),
    Case("usda_100k_samples_reduce", build_many_reduce, 0, check=wrote("out.usda"), timeout=90),
]
