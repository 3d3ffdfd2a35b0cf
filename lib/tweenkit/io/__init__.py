"""File formats: read a path into a :class:`~tweenkit.scene.Scene`, write one back.

The format is chosen by extension. USD support is imported lazily (pxr is heavy).
"""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError, UsageError

GLTF_SUFFIXES = (".gltf", ".glb")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def load(path):
    """Read a glTF file into a Scene."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in GLTF_SUFFIXES:
        if not p.exists():
            raise InputError(p, "", "no such file")
        if p.is_dir():
            raise InputError(p, "", "is a folder, not a file")
        from .gltf_read import read

        return read(p)
    if suffix in USD_SUFFIXES:
        raise UsageError(f"{p}: USD input is not supported yet")
    raise UsageError(f"{p}: unknown file type {suffix or '(none)'!r}; expected .gltf or .glb")


def output_format(path) -> str:
    """The format an output path asks for ("gltf"), or UsageError; call it before heavy work."""
    p = Path(path)
    if p.suffix.lower() in GLTF_SUFFIXES:
        return "gltf"
    raise UsageError(f"{p}: unknown output type {p.suffix or '(none)'!r}; expected .glb or .gltf")


def save(scene, path, *, overwrite_inputs: bool = False):
    """Write a Scene (read from glTF) to ``.glb`` or ``.gltf``; returns a WriteResult."""
    output_format(path)
    from .gltf_write import write

    return write(scene, Path(path), overwrite_inputs=overwrite_inputs)
