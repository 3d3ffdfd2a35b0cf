"""The USD output options of ``tweenkit resample`` (``--write-orient``, ``--flatten``)
and their check against the output's suffix.

app.py declares them on ``resample`` and calls :func:`save_options` before any
work, so a USD flag given for a glTF output fails at once. This module imports
only typer, so ``tweenkit --help`` stays fast; reading USD needs no option:
every command reads it through ``tweenkit.load``.
"""
from __future__ import annotations

from pathlib import Path

import typer

WRITE_ORIENT = typer.Option(
    False, "--write-orient",
    help="USD output: write each prim's animated Euler rotate ops as one xformOp:orient (quaternion) "
         "instead of unwrapped angles in their own order.")
FLATTEN = typer.Option(
    False, "--flatten",
    help="USD output: flatten the composed stage (sublayers, references, payloads) into one layer; "
         "by default the new samples are authored in the root layer and everything else is kept as it is.")

USD_OUTPUT_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def save_options(output: Path, *, write_orient: bool = False, flatten: bool = False) -> dict:
    """Keyword options for ``tweenkit.save`` from the USD flags; UsageError for a non-USD output."""
    from tweenkit.errors import UsageError

    given = [name for name, on in (("--write-orient", write_orient), ("--flatten", flatten)) if on]
    if not given:
        return {}
    if Path(output).suffix.lower() not in USD_OUTPUT_SUFFIXES:
        raise UsageError(f"{' and '.join(given)} only apply to USD output (.usd, .usda, .usdc, .usdz), "
                         f"not {Path(output).name}")
    return {"write_orient": bool(write_orient), "flatten": bool(flatten)}
