"""``tweenkit convert INPUT OUTPUT [--fps F]``: glTF <-> USD, one line over
:func:`tweenkit.pipelines.convert.run`. Registered by the app as
``app.command("convert")(convert)``."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .options import force_option, max_samples_option, quiet_option, request, run, uri_root_option
from .render import messages


def convert(
    input: Path = typer.Argument(..., metavar="INPUT", show_default=False,
                                 help="Input .gltf/.glb, or .usd/.usda/.usdc/.usdz."),
    output: Path = typer.Argument(..., metavar="OUTPUT", show_default=False,
                                  help="Output in the other format: .usda/.usdc/.usd, or .glb/.gltf (+ .bin)."),
    fps: Optional[float] = typer.Option(None, "--fps",
                                        help="Resample to this rate first (also the USD timeCodesPerSecond); "
                                             "default: keep every key as it is."),
    force: bool = force_option(),
    quiet: bool = quiet_option(),
    uri_root: Optional[Path] = uri_root_option(),
    max_samples: Optional[int] = max_samples_option(),
):
    """Convert between glTF and USD: nodes, meshes, skins (UsdSkel) and animations, keys unchanged."""
    from tweenkit import ConvertOptions

    result, _ = run(request([input], ConvertOptions(fps=fps), force=force, uri_root=uri_root,
                            max_samples=max_samples, output=output), quiet)
    messages([f"note: {note}" for note in result.notes] + [f"{input} -> {', '.join(str(f) for f in result.files)}"])
