"""File types by extension (lower case, with the dot).

A leaf module: any layer (the readers in :mod:`tweenkit.io`, the pipelines,
the reports) can tell a glTF from a USD file by its name without importing
the readers.
"""
from __future__ import annotations

GLTF_SUFFIXES = (".gltf", ".glb")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
