"""``tweenkit gimbal INPUT...``: gimbal-lock findings for a batch of files.

A plain function with Typer-annotated parameters; ``app.py`` registers it
with ``app.command("gimbal")(gimbal)``. Heavy modules (numpy, matplotlib,
the library) are imported inside the function, so ``tweenkit --help`` stays
fast. The exit code is returned: 2 when any input is unreadable, else 1 when
any channel is flagged, else 0. A bad file is reported and the batch goes on.
"""
from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer

EXIT_OK, EXIT_FINDINGS, EXIT_USAGE = 0, 1, 2


class GimbalFormat(str, Enum):
    text = "text"
    json = "json"
    csv = "csv"


def gimbal(
    inputs: List[str] = typer.Argument(..., metavar="INPUT", show_default=False,
                                       help="glTF files, folders (searched recursively) or glob patterns."),
    order: Optional[str] = typer.Option(None, "--order", metavar="XYZ|XZY|YXZ|YZX|ZXY|ZYX|all",
                                        help="Euler order to analyse (XYZ: X first, fixed axes), or all six. "
                                             "Default: a channel's authored order (USD rotate ops), else XYZ."),
    margin: float = typer.Option(10.0, "--margin", metavar="DEG",
                                 help="Flag channels that come closer than this to gimbal lock (degrees)."),
    format: GimbalFormat = typer.Option(GimbalFormat.text, "--format", case_sensitive=False,
                                        help="Report format."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the report here instead of stdout."),
    plot: Optional[Path] = typer.Option(None, "--plot", metavar="DIR",
                                        help="Write one PNG per flagged channel into DIR (created if missing)."),
) -> int:
    """Report how close each rotation channel comes to gimbal lock, and the Euler order to re-key in."""
    from tweenkit.errors import TweenkitError, UsageError
    from tweenkit.gimbal import check_margin, check_orders
    from tweenkit.inputs import expand

    orders = check_orders(order)
    threshold = check_margin(margin)
    if plot is not None and plot.exists() and not plot.is_dir():
        raise UsageError(f"--plot {plot}: not a folder")

    from tweenkit import load
    from tweenkit.gimbal import analyze

    from . import render_gimbal as R

    files, missing = expand(inputs)
    results = []      # (path, findings or None, error message or None): files by path, then missing inputs
    errors = []
    plots = []
    for path in files:
        try:
            findings = analyze(load(path), orders, threshold, keep_samples=plot is not None)
        except TweenkitError as exc:  # unreadable or invalid: report it and go on
            results.append((path, None, str(exc)))
            errors.append(str(exc))
            continue
        if plot is not None:
            plots += R.write_plots(path, [f for f in findings if f.flagged], plot, taken={p.name for p in plots})
            for f in findings:
                f.samples = None  # keep a large batch's memory flat
        results.append((path, findings, None))
    for e in missing:
        results.append((Path(e.file), None, str(e)))
        errors.append(str(e))

    for message in errors:
        print(f"tweenkit: error: {R.one_line(message)}", file=sys.stderr)
    if format is GimbalFormat.json:
        report = R.gimbal_json(results)
    elif format is GimbalFormat.csv:
        report = R.gimbal_csv(results)
    else:
        report = R.gimbal_text(results, threshold)
    R.emit(report, output)
    if plots:
        print(f"gimbal: wrote {len(plots)} plot(s) to {plot}", file=sys.stderr)
    if errors:
        return EXIT_USAGE
    flagged = any(f.flagged for _, fs, _ in results if fs for f in fs)
    return EXIT_FINDINGS if flagged else EXIT_OK
