"""The fsync policy of the atomic writer (io/files/atomic.py, issue #29): no fsync unless
``TWEENKIT_FSYNC=1``; then every file before its rename and every target folder after the
renames. The rename keeps every guarantee a reader sees either way: the same bytes land,
and a failed write leaves nothing behind."""
from __future__ import annotations

import errno
import os
import stat

import pytest

from helpers import rotation_file, run_cli
from tweenkit.io.files import atomic


@pytest.fixture
def fsyncs(monkeypatch):
    """Every fsync the process makes, as ``"file"`` or ``"folder"`` (then done for real)."""
    calls: list[str] = []
    real = os.fsync

    def counted(fd):
        calls.append("folder" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        return real(fd)

    monkeypatch.setattr(os, "fsync", counted)
    return calls


def _batch(tmp_path, n=3):
    """A folder of ``n`` small rotation files (.glb and .gltf + .bin: several files per output)."""
    src = tmp_path / "in"
    src.mkdir()
    for i in range(n):
        rotation_file(src, f"f{i}.{'glb' if i % 2 else 'gltf'}")
    return src


def _tree(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_default_writes_without_fsync_and_the_same_bytes(tmp_path, capsys, monkeypatch, fsyncs):
    src = _batch(tmp_path)
    monkeypatch.delenv(atomic.FSYNC_ENV, raising=False)
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "fast", "--fps", "30", "--quiet")
    assert code == 0, err
    assert fsyncs == []
    monkeypatch.setenv(atomic.FSYNC_ENV, "1")
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "durable", "--fps", "30", "--quiet")
    assert code == 0, err
    fast, durable = _tree(tmp_path / "fast"), _tree(tmp_path / "durable")
    assert fast == durable and len(fast) == 5   # 2 .gltf + 2 .bin + 1 .glb
    # each file before its rename; each output folder once per file's transaction after it
    assert fsyncs.count("file") == 5 and fsyncs.count("folder") == 3


@pytest.mark.parametrize("value, on", [("", False), ("0", False), (" 0 ", False), ("1", True), ("yes", True)])
def test_the_switch(monkeypatch, value, on):
    monkeypatch.setenv(atomic.FSYNC_ENV, value)
    assert atomic.durable() is on


def test_a_full_disk_without_fsync_still_names_the_file_and_cleans_up(tmp_path, capsys, monkeypatch, fsyncs):
    """With no fsync, a full disk shows at the write itself: the same one line, nothing left."""
    monkeypatch.delenv(atomic.FSYNC_ENV, raising=False)
    src = rotation_file(tmp_path, "a.gltf")

    def full(*args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "writev", full)
    code, out, err = run_cli(capsys, "resample", src, "-o", tmp_path / "x.glb")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert f"{tmp_path / 'x.glb'}: cannot write: No space left on device" in err
    assert not list(tmp_path.glob("x.*")) and not list(tmp_path.glob(".*.tmp"))


def test_a_folder_that_cannot_be_synced_is_one_error_naming_it(tmp_path, monkeypatch):
    """Durable, and the folder's fsync fails (EIO): the file is in place, the error says it is
    not durable. EINVAL (a filesystem that cannot sync a folder) is no error."""
    monkeypatch.setenv(atomic.FSYNC_ENV, "1")
    real = os.fsync

    def failing(code):
        def sync(fd):
            if stat.S_ISDIR(os.fstat(fd).st_mode):
                raise OSError(code, os.strerror(code))
            return real(fd)
        return sync

    monkeypatch.setattr(os, "fsync", failing(errno.EINVAL))
    atomic.write_atomically([(tmp_path / "a.bin", b"a")])
    assert (tmp_path / "a.bin").read_bytes() == b"a"
    monkeypatch.setattr(os, "fsync", failing(errno.EIO))
    with pytest.raises(atomic.OutputError) as exc:
        atomic.write_atomically([(tmp_path / "b.bin", b"b")])
    assert str(exc.value) == f"{tmp_path}: cannot make the written files durable: {os.strerror(errno.EIO)}"
    assert (tmp_path / "b.bin").read_bytes() == b"b"
