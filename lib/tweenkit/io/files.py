"""Atomic output: every file goes to a temporary name in its target folder and is
renamed into place only once all of them are written, so a failure leaves
nothing behind (and never a half-written file under the real name).
"""
from __future__ import annotations

import errno
import os
import shutil
import tempfile
from pathlib import Path

from ..errors import OutputError


def same_file(a: Path, b: Path) -> bool:
    """True when both paths exist and name the same file."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def write_atomically(files: list[tuple[Path, bytes | Path]], root: Path | None = None) -> list[Path]:
    """Write ``(target, content)`` pairs; content is bytes, a list of bytes-like pieces
    (written in order, never joined), or a Path to copy.

    Targets are renamed into place in the order given (put the main file
    last, so it never refers to a resource not yet there). Missing folders
    are created only below ``root`` (an existing folder, e.g. for a texture
    subfolder next to a .gltf). Raises :class:`OutputError` and removes every
    temporary file and created folder on failure.
    """
    temps: list[tuple[Path, Path]] = []
    created: list[Path] = []
    fresh: list[Path] = []
    ok = False
    try:
        for target, content in files:
            target = Path(target)
            folder = target.parent if str(target.parent) else Path(".")
            if not folder.is_dir() and root is not None and Path(root).is_dir() \
                    and Path(root).resolve() in folder.resolve().parents:
                missing = [folder] + [p for p in folder.parents if not p.exists()]
                for d in reversed(missing):
                    if not d.exists():
                        d.mkdir()
                        created.append(d)
            if not folder.is_dir():
                raise OutputError(f"{target}: cannot write: folder {folder} does not exist")
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
            temps.append((Path(tmp), target))
            with os.fdopen(fd, "wb") as fh:
                if isinstance(content, (bytes, bytearray, memoryview)):
                    fh.write(content)
                elif isinstance(content, (list, tuple)):
                    _write_pieces(fh, content)
                else:
                    with open(content, "rb") as src:
                        shutil.copyfileobj(src, fh)
                fh.flush()
                os.fsync(fh.fileno())
            mode = 0o666 & ~_umask()
            os.chmod(tmp, mode)
        done = []
        fresh = []
        for tmp, target in temps:
            existed = target.exists()
            os.replace(tmp, target)
            done.append(target)
            if not existed:
                fresh.append(target)
        ok = True
        return done
    except OSError as exc:
        raise OutputError(f"{exc.filename or ''}: cannot write: {exc.strerror or exc}") from None
    finally:
        for tmp, _ in temps:
            if tmp.exists():
                try:
                    tmp.unlink()
                except OSError:
                    pass
        if not ok:
            # Files this call created are removed again; a rename cannot be undone
            # for files it replaced, which is why the main file goes last.
            for target in fresh:
                try:
                    target.unlink()
                except OSError:
                    pass
            for d in reversed(created):
                try:
                    d.rmdir()
                except OSError:
                    pass


def _write_pieces(fh, pieces) -> None:
    """Write bytes-like pieces (bytes, memoryviews, C-contiguous arrays) in order.

    A glTF with 10,000 channels hands over 10,000 small arrays: they are gathered by
    ``os.writev``, one system call per :data:`IOV_BATCH` pieces, instead of a call and
    a copy through the file buffer each. A short write (a signal, a full disk) goes on
    from the first byte not written. Without ``writev`` (Windows) each piece is written.
    """
    if not hasattr(os, "writev"):
        for piece in pieces:
            fh.write(piece)
        return
    fh.flush()
    fd = fh.fileno()
    pending = list(pieces)
    start = 0
    while start < len(pending):
        batch = pending[start:start + IOV_BATCH]
        done = os.writev(fd, batch)
        if not done and any(memoryview(piece).nbytes for piece in batch):
            raise OSError(errno.EIO, "the write made no progress", str(fh.name))
        for piece in batch:  # advance past what was written
            size = memoryview(piece).nbytes
            if done < size:
                pending[start] = memoryview(piece).cast("B")[done:]
                break
            done -= size
            start += 1


#: Pieces per ``writev`` call: Linux and macOS take up to 1024 (IOV_MAX).
IOV_BATCH = 1024


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
