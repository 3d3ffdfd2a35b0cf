"""File formats: read a path into a :class:`~tweenkit.model.scene.Scene`, write one back.

The format is chosen by extension. USD support is imported lazily (pxr is heavy).
"""
from __future__ import annotations

from pathlib import Path

from tweenkit.errors import InputError, UsageError

GLTF_SUFFIXES = (".gltf", ".glb")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def load(path, *, uri_root=None):
    """Read a glTF or USD file into a Scene.

    ``uri_root``: the folder a glTF's buffer and image URIs may resolve into, for a
    trusted tree; by default only the glTF's own folder (:mod:`tweenkit.io.resources`).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in GLTF_SUFFIXES:
        if not p.exists():
            raise InputError(p, "", "no such file")
        if p.is_dir():
            raise InputError(p, "", "is a folder, not a file")
        from tweenkit.io.gltf_read import read

        return read(p, uri_root=uri_root)
    if suffix in USD_SUFFIXES:
        if not p.exists():
            raise InputError(p, "", "no such file")
        from tweenkit.io.usd_read import (
            read as read_usd,  # pxr is heavy: only when a USD file is read
        )

        return read_usd(p)
    raise UsageError(f"{p}: unknown file type {suffix or '(none)'!r}; expected .gltf, .glb or .usd*")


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
        from tweenkit.io.usd_write import write as write_usd

        return write_usd(scene, Path(path), overwrite_inputs=overwrite_inputs, **options)
    from tweenkit.io.gltf_write import write

    return write(scene, Path(path), overwrite_inputs=overwrite_inputs)
