"""Hostile USD files and faults (issue #14, USD part): USD's own messages never reach stderr,
rates that break time are refused, only regular files are opened, and a failed write is one
line naming the output with nothing left behind.

C++ output bypasses pytest's capsys, so stderr is checked at the file-descriptor level: with
``capfd`` in-process, or through a ``python -m tweenkit_cli`` subprocess.
"""
from __future__ import annotations

import errno
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")

from helpers import CORPUS, ROOT, require  # noqa: E402

import tweenkit as tk  # noqa: E402
from tweenkit.errors import InputError, OutputError  # noqa: E402
from tweenkit.io.files import atomic as files_mod  # noqa: E402
from tweenkit.io.usd import diagnostics as ud  # noqa: E402
from tweenkit.pipelines.convert import convert  # noqa: E402

CRATE = CORPUS / "usd" / "tinyusdz-timesamples" / "usdc" / "timesamples-002.usdc"
GLB = CORPUS / "gltf" / "Robot" / "robot.glb"
USD_OUTPUTS = (".usda", ".usdc", ".usd", ".usdz")
CPP_MARKS = ("Warning:", "Error in", "posix_madvise", "pxrInternal", "Traceback", "internal error")


def cli(*args, env: dict | None = None, timeout: float = 60) -> tuple[int, str]:
    """``python -m tweenkit_cli ARGS`` in a subprocess: exit code and the raw stderr (fd 2)."""
    e = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "lib"), str(ROOT / "cli")]))
    e.pop("TWEENKIT_DEBUG", None)
    e.update(env or {})
    proc = subprocess.run([sys.executable, "-m", "tweenkit_cli", *map(str, args)], capture_output=True,
                          timeout=timeout, env=e)
    return proc.returncode, proc.stderr.decode("utf-8", "replace")


def assert_one_line(code: int, err: str, name) -> None:
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("tweenkit: error: "), err
    assert str(name) in err, err
    assert not any(m in err for m in CPP_MARKS), err


def usda(path: Path, body: str, meta: str = "") -> Path:
    path.write_text(f"#usda 1.0\n(\n{meta}\n)\n{body}")
    return path


SPIN = '''def Xform "A"
{
    float xformOp:rotateZ.timeSamples = { 0: 0, 1: 45, 2: 90 }
    uniform token[] xformOpOrder = ["xformOp:rotateZ"]
}
'''


def long_spin(path: Path) -> Path:
    """A rotateZ over 40000 time codes: its resample at 30 fps is far more than 64 KiB."""
    return usda(path, SPIN.replace("{ 0: 0, 1: 45, 2: 90 }", "{ 0: 0, 40000: 7200 }"), "    timeCodesPerSecond = 24")


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def patched_crate(tmp_path: Path, name: str, pos: int | None = None, value: int = 0x7F,
                  size: int | None = None, toc: int | None = None) -> Path:
    """The 888-byte corpus crate with one byte changed, cut to ``size`` bytes, or its table of
    contents moved to ``toc``."""
    data = bytearray(CRATE.read_bytes())
    if pos is not None:
        data[pos] = value
    if toc is not None:
        data[16:24] = toc.to_bytes(8, "little")
    if size is not None:
        data = data[:size]
    out = tmp_path / name
    out.write_bytes(bytes(data))
    return out


# ---------------------------------------------------------------------------------------------
# The capture itself


def test_capture_is_bounded_and_restores_fd2(capfd):
    with ud.captured() as diag:
        os.write(2, b"flood line\n" * 100_000)
    assert len(diag.output) == ud.KEEP and diag.output[0] == "flood line"
    assert diag.more == 100_000 - ud.KEEP
    notes = diag.notes("testing")
    assert len(notes) == 1 and "100000 message(s)" in notes[0]
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"


def test_nested_captures_report_once(capfd):
    with ud.captured() as outer:
        os.write(2, b"outer before\n")
        with ud.captured() as inner:
            os.write(2, b"inner\n")
        os.write(2, b"outer after\n")
    assert inner.output == ["inner"]
    assert outer.output == ["outer before", "outer after"]
    assert capfd.readouterr().err == ""


def test_tf_warnings_are_captured_not_printed(tmp_path, capfd):
    from pxr import Usd

    src = usda(tmp_path / "m.usda", SPIN, "    subLayers = [@./nope.usda@]")
    with ud.captured() as diag:
        Usd.Stage.Open(str(src))
    assert diag.warnings and "nope.usda" in diag.warnings[0] and "0x" not in diag.warnings[0]
    assert capfd.readouterr().err == ""


# ---------------------------------------------------------------------------------------------
# Reading


def test_missing_reference_is_one_error_without_usd_lines(tmp_path, capfd):
    body = SPIN.replace('def Xform "A"', 'def Xform "A" (\n    references = @./nope_ref.usda@</B>\n)')
    src = usda(tmp_path / "ref.usda", body, "    subLayers = [@./nope_sub.usda@]")
    with pytest.raises(InputError) as exc:
        tk.load(src)
    assert exc.value.file == str(src) and "nope_" in exc.value.message
    assert capfd.readouterr().err == ""
    code, err = cli("inspect", src)
    assert_one_line(code, err, src)


@pytest.mark.parametrize("how", [{"size": 800}, {"pos": 810}, {"toc": 500}, {"size": 8}])
def test_garbled_crate_is_one_error_without_usd_lines(tmp_path, capfd, how):
    src = patched_crate(tmp_path, "garbled.usdc", **how)
    with pytest.raises(InputError) as exc:
        tk.load(src)
    assert str(src) in str(exc.value)
    assert capfd.readouterr().err == ""
    code, err = cli("inspect", src)
    assert_one_line(code, err, src)


def test_posix_madvise_of_a_crate_that_reads_is_a_note(tmp_path, capfd):
    # A corrupt section size: ArchMemAdvise fprintf()s "failed call to posix_madvise" to fd 2,
    # bypassing Tf; the layer still reads.
    src = patched_crate(tmp_path, "madvise.usdc", pos=850)
    scene = tk.load(src)
    assert capfd.readouterr().err == ""
    notes = [n for n in scene.notes if n.startswith("USD reported")]
    assert len(notes) == 1 and "posix_madvise" in notes[0]
    assert scene.document.diagnostics == notes
    code, err = cli("resample", src, "-o", tmp_path / "out.usda")
    assert code == 0 and "posix_madvise" in err
    assert all(line.startswith(("note: ", str(src))) for line in err.splitlines()), err


@pytest.mark.parametrize("value", ["1e300", "0", "-1", "nan", "inf", "1e-300"])
def test_unusable_time_codes_per_second_is_refused(tmp_path, value):
    src = usda(tmp_path / "rate.usda", SPIN, f"    timeCodesPerSecond = {value}")
    with pytest.raises(InputError) as exc:
        tk.load(src)
    assert exc.value.file == str(src) and exc.value.where == "/"
    assert "timeCodesPerSecond" in exc.value.message and f"{float(value):g}" in exc.value.message
    code, err = cli("resample", src, "-o", tmp_path / "out.usda", timeout=30)
    assert_one_line(code, err, src)
    assert not (tmp_path / "out.usda").exists()


def test_frames_per_second_used_for_time_is_checked_too(tmp_path):
    src = usda(tmp_path / "fps.usda", SPIN, "    framesPerSecond = 1e300")
    with pytest.raises(InputError, match="framesPerSecond = 1e\\+300.*to one time"):
        tk.load(src)


def test_a_rate_that_keeps_samples_apart_is_read_as_before(tmp_path):
    src = usda(tmp_path / "fast.usda", SPIN, "    timeCodesPerSecond = 1e6")
    times = tk.load(src).animations[0].channels[0].track.times
    assert list(times) == [0.0, 1e-6, 2e-6]


def test_a_sublayer_rate_that_merges_samples_is_refused(tmp_path):
    usda(tmp_path / "anim.usda", SPIN, "    timeCodesPerSecond = 1e300")
    src = usda(tmp_path / "root.usda", "", "    subLayers = [@./anim.usda@]\n    timeCodesPerSecond = 24")
    with pytest.raises(InputError, match="to one time in seconds") as exc:
        tk.load(src)
    assert exc.value.where == "/"


@pytest.fixture
def fifo(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    path = tmp_path / "pipe.usda"
    os.mkfifo(path)
    return path


def test_fifo_input_is_refused_without_blocking(fifo):
    with pytest.raises(InputError, match="is a FIFO"):
        tk.load(fifo)
    code, err = cli("inspect", fifo, timeout=20)
    assert_one_line(code, err, fifo)
    assert "FIFO" in err


def test_symlink_to_a_device_is_refused(tmp_path):
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    link = tmp_path / "zero.usdc"
    link.symlink_to("/dev/zero")
    code, err = cli("resample", link, "-o", tmp_path / "o.usda", timeout=20)
    assert_one_line(code, err, link)
    assert "character device" in err


def test_sublayer_fifo_and_reference_to_a_device_are_refused(tmp_path, fifo):
    src = usda(tmp_path / "sub.usda", SPIN, f"    subLayers = [@./{fifo.name}@]")
    code, err = cli("inspect", src, timeout=20)
    assert_one_line(code, err, src)
    assert "FIFO" in err and fifo.name in err
    if os.path.exists("/dev/zero"):
        (tmp_path / "zero.usda").symlink_to("/dev/zero")
        body = SPIN.replace('def Xform "A"', 'def Xform "A" (\n    references = @./zero.usda@</B>\n)')
        ref = usda(tmp_path / "ref.usda", body)
        code, err = cli("inspect", ref, timeout=20)
        assert_one_line(code, err, ref)
        assert "character device" in err


def test_a_folder_named_like_usd_is_refused(tmp_path):
    d = tmp_path / "dir.usda"
    d.mkdir()
    with pytest.raises(InputError, match="is a folder"):
        tk.load(d)


# ---------------------------------------------------------------------------------------------
# Writing


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """tempfile's folder for this test, to see that pxr's private export folder is removed."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # as a full disk's write: no file name


@pytest.mark.parametrize("suffix", USD_OUTPUTS)
def test_simulated_enospc_is_one_output_error_naming_the_file(tmp_path, private_tmp, monkeypatch, suffix):
    src = long_spin(tmp_path / "spin.usda")
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    target = out_dir / f"x{suffix}"
    monkeypatch.setenv("TWEENKIT_FSYNC", "1")  # the simulated ENOSPC is at a durable write's fsync
    monkeypatch.setattr(files_mod.os, "fsync", _no_space)
    with pytest.raises(OutputError) as exc:
        tk.save(new, target)
    assert str(exc.value) == f"{target}: cannot write: No space left on device"
    assert leftovers(out_dir) == [] and leftovers(private_tmp) == []


@pytest.mark.parametrize("suffix", (".usda", ".usdc", ".usd"))
def test_simulated_enospc_in_convert_through_the_cli(tmp_path, private_tmp, monkeypatch, capfd, corpus, suffix):
    from tweenkit_cli.app import main

    out_dir = tmp_path / "out"
    out_dir.mkdir()
    target = out_dir / f"robot{suffix}"
    monkeypatch.setenv("TWEENKIT_FSYNC", "1")  # the simulated ENOSPC is at a durable write's fsync
    monkeypatch.setattr(files_mod.os, "fsync", _no_space)
    code = main(["convert", str(GLB), str(target)])
    err = capfd.readouterr().err
    assert_one_line(code, err, target)
    assert "No space left on device" in err
    assert leftovers(out_dir) == [] and leftovers(private_tmp) == []


def test_convert_writes_valid_usd_as_before(tmp_path, corpus):
    for suffix in (".usda", ".usdc"):
        result = convert(GLB, tmp_path / f"robot{suffix}")
        assert result.files == [tmp_path / f"robot{suffix}"]
    assert (tmp_path / "robot.usda").read_bytes().startswith(b"#usda 1.0")
    assert (tmp_path / "robot.usdc").read_bytes().startswith(b"PXR-USDC")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.usda", "robot.usdc"]


def _mount_tmpfs(folder: Path, options: str):
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                          text=True)
    require(proc.returncode == 0, f"cannot mount a tmpfs ({options}) here: {proc.stderr.strip() or proc.returncode} "
                                  "(needs root); the simulated ENOSPC tests cover the same path")


@pytest.fixture
def full_disk(tmp_path):
    """A real 64 KiB filesystem (tmpfs; mounting needs root, else skipped)."""
    d = tmp_path / "full"
    d.mkdir()
    _mount_tmpfs(d, "size=64k")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], capture_output=True)


@pytest.mark.parametrize("suffix", USD_OUTPUTS)
def test_real_full_disk_resample(tmp_path, full_disk, suffix):
    src = long_spin(tmp_path / "spin.usda")
    target = full_disk / f"out{suffix}"
    code, err = cli("resample", src, "-o", target, timeout=120)
    assert_one_line(code, err, target)
    assert "No space left on device" in err
    assert leftovers(full_disk) == []


@pytest.mark.parametrize("suffix", (".usdc", ".usdz"))
def test_real_full_disk_under_usd_s_own_export(tmp_path, full_disk, suffix):
    # The temporary folder is full too: pxr's export itself fails (a flood of Tf errors).
    src = long_spin(tmp_path / "spin.usda")
    target = full_disk / f"out{suffix}"
    code, err = cli("resample", src, "-o", target, env={"TMPDIR": str(full_disk)}, timeout=120)
    assert_one_line(code, err, target)
    assert "No space left on device" in err and len(err) < 400
    assert leftovers(full_disk) == []


@pytest.mark.parametrize("suffix", (".usda", ".usdc"))
def test_real_full_disk_convert(tmp_path, full_disk, corpus, suffix):
    target = full_disk / f"robot{suffix}"
    for env in ({}, {"TMPDIR": str(full_disk)}):
        code, err = cli("convert", GLB, target, env=env, timeout=120)
        assert_one_line(code, err, target)
        assert "No space left on device" in err and len(err) < 400
        assert leftovers(full_disk) == []


@pytest.fixture
def read_only_dir(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    if not os.access(d, os.W_OK):
        yield d
        d.chmod(0o755)
        return
    d.chmod(0o755)  # root writes anyway: a read-only filesystem instead
    _mount_tmpfs(d, "ro,size=64k")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], capture_output=True)


@pytest.mark.parametrize("suffix", USD_OUTPUTS)
def test_read_only_output_folder(tmp_path, read_only_dir, suffix):
    src = long_spin(tmp_path / "spin.usda")
    target = read_only_dir / f"out{suffix}"
    code, err = cli("resample", src, "-o", target)
    assert_one_line(code, err, target)
    assert leftovers(read_only_dir) == []


def test_read_only_output_folder_convert(read_only_dir, corpus):
    target = read_only_dir / "robot.usdc"
    code, err = cli("convert", GLB, target)
    assert_one_line(code, err, target)
    assert leftovers(read_only_dir) == []
