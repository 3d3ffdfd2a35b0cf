"""Command-line interface of tweenkit (Typer). The library lives in ``tweenkit``."""
