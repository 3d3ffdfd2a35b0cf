"""Expanding command-line inputs: files, folders (recursive) and glob patterns."""
from __future__ import annotations

import glob
from pathlib import Path

from tweenkit.errors import InputError

#: File types tweenkit reads, by extension.
SUFFIXES = (".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz")


def expand(inputs) -> tuple[list[Path], list[InputError]]:
    """Files named by ``inputs`` (sorted by path, no duplicates) and the inputs that named none.

    A folder contributes every readable file below it (recursively); a pattern
    with ``*``, ``?`` or ``[`` is expanded as a recursive glob. A named file
    is taken whatever its extension (reading it will say if it is unknown), and
    as itself even when its name holds ``*``, ``?`` or ``[`` (a file name is data).
    A path that does not exist, or a folder or pattern that matches nothing,
    comes back as an :class:`InputError`, so a batch can report it and go on.
    """
    found: dict[str, Path] = {}
    errors: list[InputError] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            hits = [f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in SUFFIXES]
            if not hits:
                errors.append(InputError(p, "", "folder holds no .gltf, .glb or .usd* files"))
        elif p.exists():
            hits = [p]
        elif any(c in str(item) for c in "*?["):
            hits = [Path(f) for f in glob.glob(str(item), recursive=True) if Path(f).is_file()]
            if not hits:
                errors.append(InputError(item, "", "pattern matches no file"))
        else:
            hits = []
            errors.append(InputError(p, "", "no such file"))
        for f in hits:
            found.setdefault(str(f), f)
    return [found[k] for k in sorted(found)], errors
