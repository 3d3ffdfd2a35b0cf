"""Atomic output, one transaction per command.

Every file goes to a temporary name in its target folder (``.NAME.XXXX.tmp``),
written in full, and is renamed into place only once *all* the files of the
transaction are written. A failure anywhere (a full disk, a report that
cannot be written, an exception, SIGINT, SIGTERM, SIGHUP turned into one by the
CLI) removes every temporary and leaves earlier files as they were: a file
that a commit had already replaced is put back from a hard-link backup.

A target that is a character device or a pipe (``-o /dev/null``,
``--report /dev/stdout``, a FIFO) is a stream, not a file to replace: it is
written in place when the transaction commits, in its turn, with no rename
(renaming over ``/dev/null`` as root would replace the device with a regular
file, for every program on the machine). A block device, a socket or a
folder is refused.

:func:`write_atomically` is what every writer calls. Outside a transaction it
is one on its own; inside :func:`transaction` (the CLI opens one around each
command, the batch runner one per file) it only *stages*: the files land when
the transaction ends without an error.

**The one guard over every output path.** Every target passes :meth:`Transaction.stage`,
which refuses, before anything is written:

- a target that is a file this command reads: the readers register each file they open
  (:func:`note_read`, called by ``resources.open_regular`` for every file tweenkit opens
  itself and by the USD reader for every layer pxr opened), by device and inode, so a
  symlink or hard link to an input is the same file. A writer that may replace its own
  source (``--in-place``) names those files as ``sources`` and passes ``replace=True``;
  nothing else (a report, a plot, another command's input) can ever replace an input;
- a target that another output of the same command already names (``-o o.glb --report
  o.glb``), by resolved path, or by inode where the file exists.

Reads and targets are recorded in every open transaction, so a batch's per-file
transaction is checked against what the whole command read and wrote so far.

**Durability is opt-in** (:func:`durable`, ``TWEENKIT_FSYNC=1``). The rename is what
keeps a reader from ever seeing half a file, crash or not, and it needs no fsync: a
process killed at any point leaves the old file or the new one, whole. What fsync adds
is survival of a *power loss or kernel crash* in the seconds after the command ends:
without it the kernel may not yet have put the new bytes on disk, and after such a
crash the target can hold the old file or, on some filesystems, an empty one. Build
tools leave that to the OS (gltfpack and glTF-Transform never fsync; neither do
compilers or ``cp``); a batch paid ~1-3 ms a file for it (16% of the writer in issue
#29). With ``TWEENKIT_FSYNC=1`` each file is fsync'd before its rename and each
target folder after the renames, so a command that exits 0 has its outputs on disk.
"""
from __future__ import annotations

import contextvars
import errno
import os
import shutil
import stat
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from tweenkit.errors import OutputError, UsageError

#: The environment variable that turns durable writes on (:func:`durable`).
FSYNC_ENV = "TWEENKIT_FSYNC"


def durable() -> bool:
    """Whether writes are fsync'd (``TWEENKIT_FSYNC`` set to anything but ``""``/``0``; read
    at each write, so a test or a caller can set it at any time): see the module docstring."""
    return os.environ.get(FSYNC_ENV, "").strip() not in ("", "0")


@dataclass
class WriteResult:
    """What a writer wrote (in the order it was written) and its notes, one line each."""
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def same_file(a: Path, b: Path) -> bool:
    """True when both paths exist and name the same file."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


_current: contextvars.ContextVar = contextvars.ContextVar("tweenkit_transaction", default=None)


def _identity(path) -> tuple[int, int] | None:
    """(device, inode) of the file ``path`` names (symlinks followed), or None when absent."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def note_read(path, fd: int | None = None) -> None:
    """Record that the current command reads the file ``path`` (``fd``, when given, is
    an open descriptor of it: its identity is taken from there, so a file swapped after
    the open is not mistaken for it). Outside a transaction there is nothing to guard."""
    tx = _current.get()
    if tx is None:
        return
    if fd is not None:
        st = os.fstat(fd)
        ident = (st.st_dev, st.st_ino)
    else:
        ident = _identity(path)
    if ident is None:
        return
    while tx is not None:
        tx._reads.setdefault(ident, Path(path))
        tx = tx._parent


def _twice(target: Path, other: Path) -> UsageError:
    """The refusal of an output that another output of the same command already names."""
    return UsageError(f"{target}: two outputs of this command name the same file"
                      + ("" if str(other) == str(target) else f" ({other})"))


class Transaction:
    """Files staged under temporary names, renamed into place together by :meth:`commit`."""

    def __init__(self, parent: "Transaction | None" = None):
        self._staged: list[tuple[Path | _Stream, Path]] = []   # (temporary, target), in rename order
        self._created: list[Path] = []                # folders this transaction made
        self._parent = parent                         # the enclosing transaction, if any
        self._reads: dict[tuple[int, int], Path] = {}  # (dev, inode) -> path: what the command reads
        self._named: dict[str, Path] = {}              # resolved path -> target, staged or landed
        self._named_ids: dict[tuple[int, int], Path] = {}  # (dev, inode) of a target that existed -> target

    @property
    def targets(self) -> list[Path]:
        return [target for _, target in self._staged]

    def _chain(self):
        tx = self
        while tx is not None:
            yield tx
            tx = tx._parent

    def _guard(self, target: Path, sources: dict, replace: set, hint: bool) -> None:
        """Refuse ``target`` when it is a file the command reads or another output's file
        (the module docstring). ``sources``: the identities of the files of the document
        being written, to their paths (its own file first); ``replace``: the identities of
        those it may replace; ``hint``: whether the writer honours ``overwrite_inputs``."""
        key = os.path.realpath(target)
        ident = _identity(target)
        for tx in self._chain():
            other = tx._named.get(key) or (tx._named_ids.get(ident) if ident is not None else None)
            if other is not None:
                raise _twice(target, other)
        if ident is None or ident in replace:
            return
        if ident in sources:
            first = ident == next(iter(sources))
            raise UsageError(f"{target}: refusing to overwrite an input file ({sources[ident]})"
                             + ("; use `overwrite_inputs` to replace the input" if first and hint else ""))
        for tx in self._chain():
            if ident in tx._reads:
                raise UsageError(f"{target}: refusing to overwrite an input file ({tx._reads[ident]}), "
                                 "which this command reads")

    def guard(self, targets, sources=(), replace=None) -> None:
        """:meth:`_guard` on each of ``targets`` (files, not streams: a device or a pipe is
        no file to replace, and never an input), and no two of them the same file.
        ``sources`` are the files of the document being written (its own file first), of
        which those in ``replace`` may be replaced (None: the writer never replaces an input,
        so the message offers no ``overwrite_inputs``); each is looked up once per call."""
        own: dict = {}
        for src in sources or ():
            own.setdefault(_identity(src), Path(src))
        own.pop(None, None)
        allowed = {_identity(r) for r in replace or ()} - {None}
        seen: dict[object, Path] = {}
        for target in targets:
            self._guard(target, own, allowed, replace is not None)
            for key in (os.path.realpath(target), _identity(target)):
                if key is not None and key in seen:
                    raise _twice(target, seen[key])
                if key is not None:
                    seen[key] = target

    def stage(self, files, root: Path | None = None, *, sources=(), replace=None) -> list[Path]:
        """Write ``(target, content)`` pairs to temporary files now (content: bytes, a list of
        bytes-like pieces written in order, or a Path to copy). Missing folders are made
        below ``root`` only. Every target passes the guard first (:meth:`_guard`: never a
        file the command reads or one of ``sources``, unless it is in ``replace``; never
        another output's file), so a refusal writes nothing. Raises :class:`OutputError`
        naming the target, or :class:`UsageError` for a guarded one."""
        files = [(Path(target), content) for target, content in files]
        streams = [_is_stream(target) for target, _ in files]
        self.guard([t for (t, _), stream in zip(files, streams) if not stream], sources, replace)
        out = []
        sync = durable()
        for (target, content), stream in zip(files, streams):
            folder = target.parent if str(target.parent) else Path(".")
            if stream:
                self._staged.append((_Stream(content), target))
                out.append(target)
                continue
            try:
                self._make_folder(folder, root)
                if not folder.is_dir():
                    raise OutputError(f"{target}: cannot write: folder {folder} does not exist")
                fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
                try:
                    with os.fdopen(fd, "wb") as fh:
                        _write_content(fh, content)
                        fh.flush()
                        if sync:
                            os.fsync(fh.fileno())
                    os.chmod(tmp, 0o666 & ~_umask())
                except BaseException:  # a half-written file is never staged, whatever stopped it
                    _quietly(os.unlink, tmp)
                    raise
                self._staged.append((Path(tmp), target))
                ident = _identity(target)
                for tx in self._chain():
                    tx._named[os.path.realpath(target)] = target
                    if ident is not None:
                        tx._named_ids[ident] = target
            except OSError as exc:
                raise OutputError(f"{target}: cannot write: {exc.strerror or exc}") from None
            out.append(target)
        return out

    def _make_folder(self, folder: Path, root: Path | None) -> None:
        """Make ``folder`` and its missing parents below ``root``; a ``root`` that is None or
        missing itself stands for its nearest existing ancestor (``-o new/sub/x.glb`` makes
        ``new/sub``, as a batch makes its output tree). Made folders go if the write fails."""
        if folder.is_dir():
            return
        root = Path(folder if root is None else root)
        root = next((p for p in [root, *root.parents] if p.is_dir()), Path("."))
        if root.resolve() not in folder.resolve().parents:
            return
        for d in reversed([folder, *folder.parents]):
            if not d.exists():
                d.mkdir()
                self._created.append(d)

    def commit(self) -> list[Path]:
        """Rename every staged file into place, in staging order. A failure puts back
        what was already replaced (from hard-link backups), removes what was new, and
        raises :class:`OutputError` naming the file."""
        done: list[tuple[Path, bool, Path | None]] = []   # (target, existed, backup of what it replaced)
        current, backup = None, None
        try:
            for tmp, current in self._staged:
                if isinstance(tmp, _Stream):
                    tmp.write_to(current)
                    done.append((current, True, None))   # nothing to put back: it is a stream
                    continue
                existed = os.path.lexists(current)
                backup = _backup(current) if existed else None
                os.replace(tmp, current)
                done.append((current, existed, backup))
                backup = None
        except BaseException as exc:
            if backup:
                _quietly(os.unlink, backup)
            for target, existed, old in reversed(done):
                if old:
                    _quietly(os.replace, old, target)
                elif not existed:
                    _quietly(os.unlink, target)
            self.abort()
            if isinstance(exc, OSError):
                raise OutputError(f"{current}: cannot write: {exc.strerror or exc}") from None
            raise
        for _, _, old in done:
            if old:
                _quietly(os.unlink, old)
        targets = self.targets
        self._staged, self._created = [], []
        if durable():
            _sync_folders(t for t, _, _ in done if os.path.isfile(t))   # files, not streams
        return targets

    def abort(self) -> None:
        """Remove every temporary file and every folder this transaction made."""
        for tmp, _ in self._staged:
            if not isinstance(tmp, _Stream):
                _quietly(os.unlink, tmp)
        for d in reversed(self._created):
            _quietly(os.rmdir, d)
        self._staged, self._created = [], []


@contextmanager
def transaction():
    """A :class:`Transaction` that :func:`write_atomically` stages into while it is open;
    committed when the block ends normally, aborted on any exception (KeyboardInterrupt
    and SystemExit included). Transactions nest independently: an inner one commits at
    its own end (a batch commits file by file inside a command's transaction)."""
    tx = Transaction(_current.get())
    token = _current.set(tx)
    try:
        yield tx
    except BaseException:
        tx.abort()
        raise
    else:
        tx.commit()
    finally:
        _current.reset(token)


def guard_targets(targets, *, sources=(), replace=None) -> None:
    """The output guard of :meth:`Transaction.stage` on the ``targets`` of one command (None
    entries are skipped) now, before the work that makes them, so a refused output costs no
    work and no output is announced that will not land; nothing is staged."""
    tx = _current.get() or Transaction()
    tx.guard([t for t in map(Path, filter(None, targets)) if not _is_stream(t)], sources, replace)


def write_atomically(files: list[tuple[Path, bytes | Path]], root: Path | None = None, *,
                     sources=(), replace=None) -> list[Path]:
    """Write ``(target, content)`` pairs; content is bytes, a list of bytes-like pieces
    (written in order, never joined), or a Path to copy.

    No target may be a file the command reads or another output of it (the guard of
    :meth:`Transaction.stage`); ``sources`` are the files of the document being written
    back (its own file first), of which only those in ``replace`` may be replaced
    (``overwrite_inputs``).

    Targets are renamed into place in the order given (put the main file last, so it
    never refers to a resource not yet there). Missing folders are created only below
    ``root`` (e.g. for a texture subfolder next to a .gltf; default, and for a ``root`` that
    does not exist, its nearest existing ancestor: ``-o new/sub/x.glb`` makes ``new/sub``). Inside
    a :func:`transaction` the files are staged and land when it ends; otherwise at once.
    Raises :class:`OutputError` naming the file and removes every temporary file and
    created folder on failure.
    """
    tx = _current.get()
    if tx is not None:
        return tx.stage(files, root, sources=sources, replace=replace)
    with transaction() as tx:
        tx.stage(files, root, sources=sources, replace=replace)
    return [Path(t) for t, _ in files]


def _is_stream(target: Path) -> bool:
    """Whether ``target`` (symlinks followed) is a character device or a pipe, written in
    place; :class:`OutputError` for an existing target that is neither that nor a
    regular file (a block device, a socket, a folder)."""
    try:
        mode = os.stat(target).st_mode
    except OSError:
        return False   # absent (or unreachable: staging says why)
    if stat.S_ISREG(mode):
        return False
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return True
    kind = "a folder" if stat.S_ISDIR(mode) else "a block device" if stat.S_ISBLK(mode) else \
        "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
    raise OutputError(f"{target}: cannot write: it is {kind}")


class _Stream:
    """Content staged for a stream target (:func:`_is_stream`), written at commit."""

    def __init__(self, content):
        self.content = content

    def write_to(self, target: Path) -> None:
        with open(target, "wb") as fh:
            _write_content(fh, self.content)


def _write_content(fh, content) -> None:
    """``content`` (bytes, a list of bytes-like pieces, or a Path to copy) into ``fh``."""
    if isinstance(content, (bytes, bytearray, memoryview)):
        fh.write(content)
    elif isinstance(content, (list, tuple)):
        _write_pieces(fh, content)
    else:
        with open(content, "rb") as src:
            shutil.copyfileobj(src, fh)


def _sync_folders(targets) -> None:
    """fsync the folder of each target once, so its rename survives a crash (durable writes
    only). A filesystem that cannot sync a folder (EINVAL) has nothing more to give; any other
    failure is an :class:`OutputError` naming the folder: the files are in place, not durable."""
    for folder in dict.fromkeys(os.path.dirname(os.path.abspath(t)) for t in targets):
        try:
            fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError:
            continue   # no folder to open for reading (Windows): nothing to sync
        try:
            os.fsync(fd)
        except OSError as exc:
            if exc.errno != errno.EINVAL:
                raise OutputError(f"{folder}: cannot make the written files durable: "
                                  f"{exc.strerror or exc}") from None
        finally:
            os.close(fd)


def _backup(target: Path) -> Path | None:
    """A hard link to the file ``target`` names now (to put back on rollback), or None
    when there is none or links are not possible there (the replace then cannot be undone)."""
    if not os.path.isfile(target) or os.path.islink(target):
        return None
    for n in range(100):
        name = target.with_name(f".{target.name}.{os.getpid()}.{n}.bak")
        try:
            os.link(target, name)
            return name
        except FileExistsError:
            continue
        except OSError:
            return None
    return None


def _quietly(fn, *args) -> None:
    try:
        fn(*args)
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
