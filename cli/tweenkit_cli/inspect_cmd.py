"""``tweenkit inspect INPUT``: what a file animates, as text or JSON. Registered in ``app.py``."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from . import exits
from .options import Format, quiet_option, uri_root_option


def inspect(
    input: Path = typer.Argument(..., help="Input .gltf, .glb or .usd* file.", show_default=False),
    format: Format = typer.Option(Format.text, "--format", case_sensitive=False, help="Report format."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the report here instead of stdout."),
    quiet: bool = quiet_option(),
    uri_root: Optional[Path] = uri_root_option(),
):
    """List animations, channels per path, interpolations, key counts, durations and source fps."""
    from tweenkit import Loading, describe, load

    from .render import emit, inspect_json, inspect_text

    with Loading(uri_root=None if uri_root is None else str(uri_root)).validated().applied():
        info = describe(load(input))
    emit(inspect_json(info) if format is Format.json else inspect_text(info), output)
    return exits.OK
