"""File formats: read a path into a :class:`~tweenkit.model.scene.Scene`, write one back.

An input's format is chosen by extension, and for any other extension by its
content (:func:`input_format`: a glTF named ``.vrma`` or anything else is read as
glTF); an output's by extension only (:func:`output_format`). USD support is imported lazily (pxr is heavy).
In memory, ``pygltflib.GLTF2`` is the interchange type: :func:`from_gltf2` (or
:func:`load` given a GLTF2) reads one, :func:`as_gltf2` hands a scene back as one.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from tweenkit.errors import InputError, UsageError, reading
from tweenkit.formats import GLTF_SUFFIXES, USD_SUFFIXES  # noqa: F401  (the readers' names for them)


def _is_gltf2(obj) -> bool:
    """Whether ``obj`` is a ``pygltflib.GLTF2`` (without importing pygltflib for a path)."""
    mod = sys.modules.get("pygltflib")
    return mod is not None and isinstance(obj, mod.GLTF2)


def load(path, *, uri_root=None, base_dir=None):
    """Read a glTF or USD file, or a ``pygltflib.GLTF2``, into a Scene.

    ``uri_root``: the folder a glTF's buffer and image URIs may resolve into, for a
    trusted tree; by default only the glTF's own folder (:mod:`tweenkit.io.files.resources`).
    ``base_dir``: for a GLTF2 only, the folder its file URIs are read from (see
    :func:`from_gltf2`).
    """
    if _is_gltf2(path):
        return from_gltf2(path, base_dir=base_dir, uri_root=uri_root)
    if not isinstance(path, (str, os.PathLike)):
        raise UsageError(f"Expected a path or a pygltflib.GLTF2, got {type(path).__name__}.")
    if base_dir is not None:
        raise UsageError(f"{path}: base_dir is for a GLTF2; a file's URIs resolve beside it (see uri_root)")
    p = Path(path)
    reading(p)  # an out-of-memory anywhere in the work names it
    if p.suffix.lower() in GLTF_SUFFIXES + USD_SUFFIXES and not p.exists():
        raise InputError(p, "", "no such file")
    if p.is_dir():
        raise InputError(p, "", "is a folder, not a file")
    if input_format(p) == "gltf":
        from tweenkit.io.gltf.read import read

        return read(p, uri_root=uri_root)
    from tweenkit.io.usd.read import (
        read as read_usd,  # pxr is heavy: only when a USD file is read
    )

    return read_usd(p)


#: Leading bytes of a GLB (glTF 2.0 §4.4.2) and of the JSON of a ``.gltf`` (whitespace and a
#: UTF-8 byte order mark skipped): what makes a file of any other extension a glTF.
GLB_MAGIC = b"glTF"
_JSON_SKIP = b" \t\r\n\xef\xbb\xbf"


def input_format(path) -> str:
    """The format of input ``path`` ("gltf" or "usd"): by a known extension, else by its
    first bytes (a GLB's ``glTF`` magic, or JSON's ``{``), so ``.vrma`` (VRM Animation) and
    any other name of a glTF read as glTF. USD is known by extension only (its library opens
    layers by extension). Anything else is a UsageError; a missing file an InputError."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in GLTF_SUFFIXES:
        return "gltf"
    if suffix in USD_SUFFIXES:
        return "usd"
    from tweenkit.io.files.resources import check_input, open_input

    check_input(p)   # missing, a FIFO, a device: refused without blocking
    with open_input(p) as f:
        head = f.read(64)
    if head.startswith(GLB_MAGIC) or head.lstrip(_JSON_SKIP).startswith(b"{"):
        return "gltf"
    raise UsageError(f"{p}: unknown file type {suffix or '(none)'!r} and not a glTF by its content; "
                     "expected .gltf, .glb, .usd* or a glTF (GLB or JSON) under any name")


def is_gltf(path) -> bool:
    """Whether input ``path`` is a glTF by :func:`input_format` (False when it cannot say)."""
    try:
        return input_format(path) == "gltf"
    except (InputError, UsageError):
        return False


def output_format(path) -> str:
    """The format an output path asks for ("gltf" or "usd"), or UsageError; call it before heavy work."""
    p = Path(path)
    if p.suffix.lower() in GLTF_SUFFIXES:
        return "gltf"
    if p.suffix.lower() in USD_SUFFIXES:
        return "usd"
    raise UsageError(f"{p}: unknown output type {p.suffix or '(none)'!r}; "
                     "expected .glb, .gltf, .usd, .usda, .usdc or .usdz")


def save(scene, path, *, overwrite_inputs: bool = False, **options):
    """Write a Scene to ``.glb``/``.gltf`` or ``.usd*``; returns a WriteResult."""
    if output_format(path) == "usd":
        from tweenkit.io.usd.write import write as write_usd

        return write_usd(scene, Path(path), overwrite_inputs=overwrite_inputs, **options)
    from tweenkit.io.gltf.write import write

    return write(scene, Path(path), overwrite_inputs=overwrite_inputs)


def from_gltf2(gltf, *, base_dir=None, uri_root=None):
    """A Scene from a ``pygltflib.GLTF2`` (read, not changed): its JSON, its binary blob and
    its data-URI buffers. Buffers and images that name files are read from ``base_dir``
    (inside it, or inside ``uri_root``: the rules of :mod:`tweenkit.io.files.resources`), and
    refused with an :class:`InputError` when ``base_dir`` is None. The scene resamples
    and measures like one read from a file, and writes with :func:`save` or :func:`as_gltf2`."""
    if not _is_gltf2(gltf):
        raise UsageError(f"Expected a pygltflib.GLTF2, got {type(gltf).__name__}.")
    from tweenkit.io.gltf.read import read_gltf2

    return read_gltf2(gltf, base_dir=base_dir, uri_root=uri_root)


def as_gltf2(scene):
    """A glTF scene as a ``pygltflib.GLTF2``: the very ``.glb`` :func:`save` would write
    (same JSON, same binary chunk as its ``binary_blob()``), in memory."""
    from tweenkit.io.gltf.write import as_gltf2 as build_gltf2

    return build_gltf2(scene)
