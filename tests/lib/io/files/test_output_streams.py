"""Outputs that are streams (a character device, a pipe) are written in place, never renamed over."""
from __future__ import annotations

import os
import stat
import threading
from pathlib import Path

import pytest

from tweenkit.errors import OutputError
from tweenkit.io.files.atomic import transaction, write_atomically
from tweenkit_cli.app import main

CORPUS_BOX = Path(__file__).resolve().parents[4].parent / "shared" / "corpus" / "gltf" / "BoxAnimated" / "BoxAnimated.glb"


def _read_fifo(path: Path, got: list) -> threading.Thread:
    def reader():
        with open(path, "rb") as fh:
            got.append(fh.read())
    th = threading.Thread(target=reader, daemon=True)
    th.start()
    return th


def test_a_fifo_target_receives_the_bytes_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    got: list = []
    th = _read_fifo(fifo, got)
    write_atomically([(fifo, [b"ab", memoryview(b"cd")])])
    th.join(10)
    assert got == [b"abcd"] and stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]   # no temporary left beside it


def test_a_stream_is_written_at_commit_in_its_turn(tmp_path):
    fifo = tmp_path / "report.json"
    os.mkfifo(fifo)
    got: list = []
    with pytest.raises(RuntimeError):
        with transaction():
            write_atomically([(fifo, b"never")])
            raise RuntimeError("the command failed before the end")
    assert got == []                       # nothing was opened, so no reader was needed
    th = _read_fifo(fifo, got)
    with transaction():
        write_atomically([(tmp_path / "a.bin", b"1"), (fifo, b"2")])
    th.join(10)
    assert got == [b"2"] and (tmp_path / "a.bin").read_bytes() == b"1"


def test_dev_null_stays_a_device():
    write_atomically([(Path("/dev/null"), b"x" * 100)])
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_folder_target_is_refused(tmp_path):
    with pytest.raises(OutputError, match="it is a folder"):
        write_atomically([(tmp_path, b"x")])


@pytest.mark.skipif(not CORPUS_BOX.exists(), reason="needs ../shared")
def test_the_cli_writes_a_report_to_dev_null(capsys):
    code = main(["check", str(CORPUS_BOX), "--format", "json", "-o", "/dev/null", "--quiet"])
    assert code in (0, 1) and stat.S_ISCHR(os.stat("/dev/null").st_mode)
