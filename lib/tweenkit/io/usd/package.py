"""The members of a ``.usdz`` package, read as hostile input.

A ``.usdz`` is a zip archive, and an entry's name is whatever the file says:
``/tmp/pwned``, ``../../x``, ``C:\\x``, a symlink entry, the same name twice,
or a directory that claims far more bytes than the package holds (entries that
overlap one another: a zip bomb). Repackaging a ``.usdz`` (``resample`` /
``reduce`` to ``.usdz``) unpacks its members into a private folder, and this
module is the one place that names where each member goes:

* **Names.** A name must be relative and in zip form: no leading ``/``, no
  backslash, no drive letter (``C:``), no empty, ``.`` or ``..`` part, no NUL,
  no folder entry (a trailing ``/``). Two names may not land on the same file
  (exact or case-insensitive duplicates) nor one be the folder of another.
* **Kinds.** Symlink entries (Unix mode bits in the central directory) and
  encrypted or compressed entries (the USDZ specification stores files
  uncompressed) are refused.
* **Agreement.** pxr (``Sdf.ZipFile``, which is what reads the package for USD)
  and Python's :mod:`zipfile` (the central directory) must list the same names
  in the same order with the same sizes, so what is checked is what is copied.
* **Bounds by the package's size.** At most one entry per
  :data:`MIN_ENTRY_BYTES` bytes of package, and the members' sizes add up to at
  most the package's size (stored data cannot honestly take more room than the
  file holds).
* **Containment.** Each destination is resolved in the private folder with
  the rule glTF URIs follow (:func:`tweenkit.io.files.resources.contained`) and must
  stay inside it; files are created exclusively, never through a symlink.

Every refusal is one :class:`~tweenkit.errors.InputError` naming the package
and the entry, raised before anything is written.
"""
from __future__ import annotations

import os
import re
import stat
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from tweenkit.errors import InputError
from tweenkit.io.files.resources import contained

#: The smallest room one zip entry takes: a 30-byte local header and a 46-byte central
#: directory record (names and data come on top).
MIN_ENTRY_BYTES = 30 + 46

#: ``C:`` at the start of a name: a Windows drive.
_DRIVE = re.compile(r"^[A-Za-z]:")


@dataclass(frozen=True)
class Member:
    """One checked entry: its name in the package and its file in the private folder."""
    name: str
    dest: Path


def _show(name: str) -> str:
    """``name`` quoted for a message (control characters escaped), cut to 120 characters."""
    return repr(name if len(name) <= 120 else name[:117] + "...")


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name a file inside the package's folder (None when it can)."""
    if not name or "\0" in name:
        return "is not a file name"
    if name.startswith("/"):
        return "is an absolute path"
    if "\\" in name:
        return "holds a backslash (a Windows path)"
    if _DRIVE.match(name):
        return "starts with a drive letter"
    if name.endswith("/"):
        return "is a folder entry"
    parts = name.split("/")
    if ".." in parts:
        return "has a '..' part"
    if any(p in ("", ".") for p in parts):
        return "has an empty or '.' part"
    return None


def _refuse(package: Path, name: str | None, message: str) -> InputError:
    return InputError(package, f"entry {_show(name)}" if name is not None else "", message)


def members(pxr, package: Path, folder: Path) -> list[Member]:
    """The entries of ``package`` in package order (the first is the root layer), each with its
    destination inside ``folder`` (which exists); nothing is written. Raises
    :class:`InputError` naming the package and the entry on any rule in the module docstring."""
    try:
        size = os.stat(package).st_size
        zf = pxr.Sdf.ZipFile.Open(str(package))
    except (OSError, pxr.Tf.ErrorException) as exc:
        raise _refuse(package, None, f"cannot read the package: {getattr(exc, 'strerror', None) or exc}") from None
    if not zf:
        raise _refuse(package, None, "not a readable zip package")
    names = list(zf.GetFileNames())
    if not names:
        raise _refuse(package, None, "the package holds no files")
    if len(names) > size // MIN_ENTRY_BYTES:
        raise _refuse(package, None, f"lists {len(names)} entries, more than a {size}-byte package can hold "
                                     f"(one per {MIN_ENTRY_BYTES} bytes)")
    try:
        with zipfile.ZipFile(package) as z:
            infos = z.infolist()
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise _refuse(package, None, f"its zip directory does not read: {exc}") from None
    listed = [i.filename for i in infos]
    if listed != names:  # e.g. directory records that overlap one member: a zip bomb for unzip tools
        k = next((k for k, (a, b) in enumerate(zip(names, listed)) if a != b), min(len(names), len(listed)))
        raise _refuse(package, listed[k] if k < len(listed) else names[k],
                      f"the zip directory lists {len(listed)} entries and the local headers {len(names)}, "
                      "not the same ones")
    root = Path(os.path.realpath(folder))
    out, seen, total = [], {}, 0
    for name, info in zip(names, infos):
        why = name_problem(name)
        if why is not None:
            raise _refuse(package, name, why + "; a .usdz member must be a relative path inside the package")
        if stat.S_ISLNK(info.external_attr >> 16):
            raise _refuse(package, name, "is a symlink entry")
        fi = zf.GetFileInfo(name)
        if fi.encrypted or fi.compressionMethod != 0:
            raise _refuse(package, name, f"is {'encrypted' if fi.encrypted else 'compressed'}; a .usdz stores "
                                         "its files uncompressed")
        if fi.uncompressedSize != info.file_size or fi.dataOffset + fi.size > size:
            raise _refuse(package, name, "its size or place disagrees with the zip directory or lies past the "
                                         "end of the package")
        total += fi.uncompressedSize
        if total > size:
            raise _refuse(package, name, f"the entries so far hold {total} bytes, more than the package's {size} "
                                         "(entries that overlap: a zip bomb)")
        key = name.casefold()
        if key in seen:
            raise _refuse(package, name, f"names the same file as entry {_show(seen[key])}")
        seen[key] = name
        dest = contained(root, root / PurePosixPath(name))
        if dest is None or dest == root:
            raise _refuse(package, name, "leads outside the package's folder")
        out.append(Member(name, dest))
    folders = {p.casefold() for m in out for p in map(str, PurePosixPath(m.name).parents)}
    clash = next((m.name for m in out if m.name.casefold() in folders), None)
    if clash is not None:
        raise _refuse(package, clash, "is a file and also the folder of another entry")
    return out


def unpack(pxr, package: Path, folder: Path) -> list[Member]:
    """:func:`members` of ``package``, then each one's bytes written to its destination in
    ``folder`` (created exclusively, never through a symlink). The root layer (first member)
    is not written: the caller exports the new one there. OSError propagates."""
    checked = members(pxr, package, folder)
    zf = pxr.Sdf.ZipFile.Open(str(package))
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
    for m in checked:
        m.dest.parent.mkdir(parents=True, exist_ok=True)
        if m is checked[0]:
            continue
        fd = os.open(m.dest, flags, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(bytes(zf.GetFile(m.name)))
    return checked
