"""Where the files a ``.gltf`` output copies (its images) land, so that none overwrites
anything: the input, its buffers or images, the output's own ``.gltf`` and ``.bin``,
another copied image, or any file already in the output folder.

The rules, in order, for an image the source names by a relative URI:

1. The same relative path below the output folder, when it stays inside that folder
   (no ``..``, no absolute path, no symlinked subfolder leading out).
   Otherwise the image's bare file name directly in the output folder.
2. If that path *is* the source image (the output sits beside the input), the URI
   is kept and nothing is copied.
3. If it holds a regular file with the same bytes (a second run of the same
   command), it is reused and nothing is written.
4. Otherwise, if it is taken (by an existing file, a symlink, the output's own
   files or another image of this write), the name gets ``-1``, ``-2``, … before
   its extension until it is free.

Two URIs that resolve to the same source file share one copy.
"""
from __future__ import annotations

import os
import urllib.parse
from pathlib import Path, PurePosixPath

from tweenkit.io.files.atomic import same_file


class ImagePlacer:
    """Names for the images one ``.gltf`` output copies into ``folder``.

    ``reserved``: the paths this write produces itself (the ``.gltf``, its ``.bin``).
    """

    def __init__(self, folder: Path, reserved=()):
        self.folder = Path(folder) if str(folder) else Path(".")
        self._real = Path(os.path.realpath(self.folder))
        self._taken = {self._key(p) for p in reserved}
        self._by_source: dict[str, str] = {}

    def place(self, uri: str, source: Path, data: bytes) -> tuple[str, Path | None]:
        """``(uri for the output, path to write data to or None)`` for the image whose
        real path is ``source`` and whose URI in the input is ``uri``."""
        key = os.path.realpath(source)
        if key in self._by_source:
            return self._by_source[key], None
        rel = _relative(uri)
        dest = self.folder / rel if rel is not None and self._inside(self.folder / rel) else self.folder / source.name
        if rel is not None and dest == self.folder / rel and same_file(dest, source):
            self._claim(key, dest)
            return uri, None  # the output is beside the input: the image is already there
        for candidate in _variants(dest):
            if self._key(candidate) in self._taken:
                continue
            if os.path.lexists(candidate):
                if _same_bytes(candidate, data):
                    return self._claim(key, candidate), None
                continue
            return self._claim(key, candidate), candidate
        raise AssertionError("unreachable: _variants is endless")

    def _claim(self, key: str, dest: Path) -> str:
        self._taken.add(self._key(dest))
        uri = urllib.parse.quote(PurePosixPath(*dest.relative_to(self.folder).parts).as_posix())
        self._by_source[key] = uri
        return uri

    def _inside(self, path: Path) -> bool:
        """Whether ``path``'s folder, with its symlinks resolved, lies inside the output folder."""
        real = Path(os.path.realpath(path.parent))
        return real == self._real or self._real in real.parents

    def _key(self, path) -> str:
        return os.path.normcase(os.path.abspath(path))


def _relative(uri: str) -> Path | None:
    """The URI as a relative path with no ``..``, or None."""
    rel = urllib.parse.unquote(uri)
    parts = PurePosixPath(rel).parts
    if not parts or os.path.isabs(rel) or rel.startswith(("/", "\\")) or ":" in parts[0] \
            or any(p in ("..", ".") for p in parts) or "\0" in rel:
        return None
    return Path(*parts)


def _variants(path: Path):
    yield path
    n = 1
    while True:
        yield path.with_name(f"{path.stem}-{n}{path.suffix}")
        n += 1


def _same_bytes(path: Path, data: bytes) -> bool:
    """Whether ``path`` is a regular file (not a symlink) holding exactly ``data``."""
    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size != len(data):
            return False
        return path.read_bytes() == data
    except OSError:
        return False
