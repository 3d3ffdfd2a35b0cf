"""The options of ``tweenkit`` itself (``--version``, ``--debug``), registered by
:func:`tweenkit_cli.app.build_app` as the app's callback."""
from __future__ import annotations

import typer

from . import exits


def version_flag(value: bool):
    if value:
        from importlib.metadata import version

        typer.echo(f"tweenkit {version('tweenkit')}")
        raise typer.Exit(exits.OK)


def root(
    version: bool = typer.Option(False, "--version", callback=version_flag, is_eager=True,
                                 help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug",
                               help="Also print the traceback of an error (or set TWEENKIT_DEBUG=1)."),
):
    """Resample glTF rotation animations exactly, and report what it cost."""
