"""The files a glTF names by URI, read as hostile input.

A glTF's buffers and images are URIs, and a downloaded or uploaded file can
point them anywhere: ``/etc/passwd``, ``../../secrets``, a symlink that leads
out of its folder, a FIFO that never delivers, ``/dev/zero``. This module is
the one place that turns such a URI into bytes, and it reads only what
belongs to the input:

* **Containment.** A URI is percent-decoded (RFC 3986), joined to the folder
  of the glTF as the user named it, and resolved (``..`` and every symlink).
  The result must lie inside the *root*: that folder, or the wider trusted
  tree the caller names (``uri_root``; by default the environment variable
  :data:`URI_ROOT_ENV`, which the CLI's ``--uri-root`` sets, so that local
  worker processes inherit it; set it on Dask workers yourself). Absolute
  paths and ``file:`` URIs are accepted only when they resolve inside a
  ``uri_root`` given on purpose; other schemes (``http:``…) are never fetched.
* **Regular files only.** FIFOs, devices, sockets and folders are refused
  before they are opened for reading, and the opened file is checked again
  (``fstat``), so a read never blocks and never runs forever.
* **Bounded reads.** A buffer's file must hold at least ``byteLength`` bytes
  and no byte past ``byteLength`` is read; any other resource is read up to
  :data:`MAX_RESOURCE_BYTES`.

Every refusal is an :class:`~tweenkit.errors.InputError` naming the glTF,
the JSON pointer of the URI and the URI itself.
"""
from __future__ import annotations

import os
import re
import stat
import urllib.parse
from pathlib import Path

from tweenkit.errors import InputError
from tweenkit.io.files.atomic import note_read

#: The environment variable naming a trusted tree when no ``uri_root`` is passed.
URI_ROOT_ENV = "TWEENKIT_URI_ROOT"

#: The largest resource read without a byteLength to bound it (an image): 1 GiB.
MAX_RESOURCE_BYTES = 1 << 30

#: ``scheme:`` at the start of a URI (RFC 3986 section 3.1).
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")

_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))


def kind_of(mode: int) -> str:
    """``"a regular file"``, ``"a FIFO"``, … for an ``st_mode``, for messages."""
    if stat.S_ISREG(mode):
        return "a regular file"
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def is_data_uri(uri: str) -> bool:
    return uri[:5].lower() == "data:"


def resolve(file: Path, uri: str, where: str, uri_root: str | os.PathLike | None = None) -> Path:
    """The real path (no symlinks, no ``..``) of ``uri``, a URI of the glTF ``file`` found at
    JSON pointer ``where``; raises :class:`InputError` when it leads outside the root.

    The root is ``file``'s folder (as named, then resolved), or ``uri_root`` when given,
    else ``$TWEENKIT_URI_ROOT`` when set. Nothing is opened here: see :func:`read`.
    """
    file = Path(file)
    if uri_root is None:
        uri_root = os.environ.get(URI_ROOT_ENV) or None
    folder = file.parent if str(file.parent) else Path(".")
    root = Path(os.path.realpath(uri_root if uri_root is not None else folder))
    scheme = _SCHEME.match(uri)
    rel = uri
    if scheme:
        if scheme.group(0).lower() != "file:":
            raise InputError(file, where, f"{_show(uri)} is not a relative file URI; tweenkit reads only files "
                                          "beside the glTF, never fetches a URI")
        parsed = urllib.parse.urlsplit(uri)
        if parsed.netloc not in ("", "localhost"):
            raise InputError(file, where, f"{_show(uri)} names another host")
        rel = parsed.path
    try:
        rel = urllib.parse.unquote(rel, errors="strict")
    except UnicodeDecodeError:
        raise InputError(file, where, f"{_show(uri)} does not decode as UTF-8") from None
    if "\0" in rel or not rel:
        raise InputError(file, where, f"{_show(uri)} is not a file name")
    outside = f"{_show(uri)} leads outside {root}{os.sep}"
    hint = (" (a wider `uri_root` trusts a larger tree)" if uri_root is not None
            else " (`uri_root` DIR trusts a larger tree)")
    if (scheme or os.path.isabs(rel)) and uri_root is None:
        raise InputError(file, where, f"{_show(uri)} is an absolute path; only files beside the glTF are read"
                         + hint)
    target = contained(root, folder / rel)
    if target is None:
        raise InputError(file, where, outside + hint)
    return target


def contained(root: Path, path: str | os.PathLike) -> Path | None:
    """``path`` resolved (``..`` and every symlink) when it is ``root`` or lies inside it, else
    None. ``root`` must be resolved already (``os.path.realpath``). The one containment rule of
    glTF URIs and of ``.usdz`` members (:mod:`tweenkit.io.usd.package`)."""
    target = Path(os.path.realpath(path))
    return target if target == root or root in target.parents else None


def read(file: Path, uri: str, where: str, *, length: int | None = None,
         uri_root: str | os.PathLike | None = None) -> bytes:
    """The bytes of the resource ``uri`` of glTF ``file`` (JSON pointer ``where``).

    ``length`` (a buffer's byteLength): the file must hold at least that many bytes,
    and exactly that many are returned. Without it, the whole file, at most
    :data:`MAX_RESOURCE_BYTES`.
    """
    path = resolve(file, uri, where, uri_root)
    limit = MAX_RESOURCE_BYTES if length is None else length
    try:
        fd = open_regular(path)
    except _NotRegular as exc:
        raise InputError(file, where, f"{_show(uri)} is {exc}, not a regular file") from None
    except OSError as exc:
        raise InputError(file, where, f"cannot read {_show(uri)}: {exc.strerror or exc}") from None
    try:
        size = os.fstat(fd).st_size
        if length is not None and size < length:
            raise InputError(file, where.rsplit("/", 1)[0] + "/byteLength",
                             f"{_show(uri)} holds {size} bytes, byteLength says {length}")
        if length is None and size > limit:
            raise InputError(file, where, f"{_show(uri)} is {size} bytes, more than the "
                                          f"{limit >> 20} MiB tweenkit reads for one resource")
        data = _read_exactly(fd, min(size, limit))
    except OSError as exc:
        raise InputError(file, where, f"cannot read {_show(uri)}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if length is not None and len(data) < length:  # it shrank while being read
        raise InputError(file, where, f"{_show(uri)} holds {len(data)} bytes, byteLength says {length}")
    return data


class _NotRegular(Exception):
    """open_regular found a FIFO, device, socket or folder (the text says which)."""


def open_regular(path: str | os.PathLike) -> int:
    """A read-only file descriptor for ``path``, which must be a regular file (a symlink
    to one is followed). FIFOs, devices, sockets and folders raise :class:`_NotRegular`
    before any read; opening never blocks (``O_NONBLOCK``, then checked by ``fstat``)."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        raise _NotRegular(kind_of(st.st_mode))
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):  # swapped between the stat and the open
            raise _NotRegular(kind_of(mode))
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        note_read(path, fd)  # no output of this command may replace it
    except BaseException:
        os.close(fd)
        raise
    return fd


def open_input(path: Path):
    """``path`` (an input the user named) opened for binary reading, or an
    :class:`InputError` when it is not a regular file or cannot be opened."""
    try:
        fd = open_regular(path)
    except _NotRegular as exc:
        raise InputError(path, "", f"is {exc}, not a regular file") from None
    except OSError as exc:
        raise InputError(path, "", f"cannot read file: {exc.strerror or exc}") from None
    return os.fdopen(fd, "rb")


def check_input(path: Path) -> None:
    """Raise :class:`InputError` unless ``path`` is a regular, readable file (or a symlink to
    one); for readers that open the file themselves (pxr). Never blocks."""
    try:
        os.close(open_regular(path))
    except _NotRegular as exc:
        raise InputError(path, "", f"is {exc}, not a regular file") from None
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
    except OSError as exc:
        raise InputError(path, "", f"cannot read file: {exc.strerror or exc}") from None


def _read_exactly(fd: int, n: int) -> bytes | memoryview:
    """``n`` bytes from ``fd`` (fewer only at end of file). From :data:`MAP_MIN_BYTES` on,
    a read-only view of a memory map of exactly those bytes (POSIX): the page cache is
    shared, not copied, as for a GLB's binary chunk."""
    if n >= MAP_MIN_BYTES and os.name == "posix":
        import mmap

        try:
            return memoryview(mmap.mmap(fd, n, access=mmap.ACCESS_READ))
        except (OSError, ValueError):
            pass  # no mmap here: read instead
    parts, got = [], 0
    while got < n:
        chunk = os.read(fd, min(n - got, 1 << 24))
        if not chunk:
            break
        parts.append(chunk)
        got += len(chunk)
    return parts[0] if len(parts) == 1 else b"".join(parts)


#: Resources at least this large are mapped (read-only, POSIX), not read into a copy.
MAP_MIN_BYTES = 1 << 20


def _show(uri: str) -> str:
    """``uri`` quoted for a message, cut to 120 characters."""
    return repr(uri if len(uri) <= 120 else uri[:117] + "...")
