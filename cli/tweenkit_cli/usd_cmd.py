"""USD options of ``tweenkit resample``, as plain pieces the lead wires into app.py.

Nothing here registers itself: app.py stays the one place that defines
commands. What to add to ``resample`` in app.py (three edits):

1. two parameters, after ``shell_distance``::

       write_orient: bool = usd_cmd.WRITE_ORIENT,
       flatten: bool = usd_cmd.FLATTEN,

   (with ``from . import usd_cmd`` at the top of app.py; this module imports
   only typer, so ``tweenkit --help`` stays fast);

2. before ``scene = load(input)`` (so a bad combination fails before any work)::

       save_options = usd_cmd.save_options(target, write_orient=write_orient, flatten=flatten)

3. the save call becomes::

       written = save(new, target, overwrite_inputs=in_place, **save_options)

``inspect``, ``check`` and ``compare`` need no change: they read USD through
``tweenkit.load``. ``tweenkit convert`` (glTF <-> USD) is not implemented.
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
