"""``tweenkit gimbal INPUT...``: gimbal-lock findings for a batch of files.

A plain function with Typer-annotated parameters; ``app.py`` registers it
with ``app.command("gimbal")(gimbal)``. Heavy modules (numpy, matplotlib,
the library) are imported inside the function, so ``tweenkit --help`` stays
fast. The exit code is returned: 2 when any input is unreadable, else 1 when
any channel is flagged, else 0. A bad file is reported and the batch goes on.

The work (findings, plots, the HTML page) is
:func:`tweenkit.pipelines.gimbal.run`; the command makes its request and renders.
"""
from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer

from . import exits
from .batch_options import dask_option, html_option, jobs_option, plot_top_option
from .flags import as_flags, given
from .options import force_option, max_samples_option, quiet_option, request, run, uri_root_option, verbose_option
from .progress import finished_line
from .render import error, messages


class GimbalFormat(str, Enum):
    text = "text"
    json = "json"
    csv = "csv"


def gimbal(
    inputs: List[str] = typer.Argument(..., metavar="INPUT", show_default=False,
                                       help="glTF or USD files, folders (searched recursively) or glob patterns."),
    order: Optional[str] = typer.Option(None, "--order", metavar="XYZ|XZY|YXZ|YZX|ZXY|ZYX|all",
                                        help="Euler order to analyse (XYZ: X first, fixed axes), or all six. "
                                             "Default: a channel's authored order (USD rotate ops), else XYZ."),
    margin: Optional[float] = typer.Option(None, "--margin", metavar="DEG", show_default=False,
                                           help="Flag channels that come closer than this to gimbal lock "
                                                "(degrees, default 10)."),
    format: GimbalFormat = typer.Option(GimbalFormat.text, "--format", case_sensitive=False,
                                        help="Report format."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the report here instead of stdout."),
    plot: Optional[Path] = typer.Option(None, "--plot", metavar="DIR",
                                        help="Write one PNG per flagged channel into DIR (created if missing)."),
    jobs: Optional[int] = jobs_option(),
    quiet: bool = quiet_option(),
    dask_scheduler: Optional[str] = dask_option(),
    html: Optional[Path] = html_option(),
    plot_top: int = plot_top_option(),
    force: bool = force_option(),
    uri_root: Optional[Path] = uri_root_option(),
    max_samples: Optional[int] = max_samples_option(),
    verbose: bool = verbose_option("every channel in the text report (by default 20 flagged and 20 others)"),
) -> int:
    """Report how close each rotation channel comes to gimbal lock, and the Euler order to re-key in."""
    from tweenkit import GimbalOptions

    from . import render_gimbal as R

    options = given(GimbalOptions, orders=order, margin_deg=margin).validated()
    done, bars = run(request(inputs, options, force=force, uri_root=uri_root, max_samples=max_samples, report=output,
                             plot_dir=plot, html=html, plot_top=plot_top, jobs=jobs, scheduler=dask_scheduler), quiet)
    # files by path, then missing inputs; the library's messages with the CLI's flags
    results = [(r.path, r.findings, as_flags(r.error)) for r in done.results]
    for message in done.errors:
        error(message)
    messages([f"note: {r.path}: {n}" for r in done.results for n in r.notes])
    renderers = {GimbalFormat.json: R.gimbal_json, GimbalFormat.csv: R.gimbal_csv}
    R.emit(renderers[format](results) if format in renderers else R.gimbal_text(results, options.margin_deg, verbose),
           output)
    if done.plots:
        messages([f"gimbal: wrote {len(done.plots)} plot(s) to {plot}"])
    if done.page is not None:
        messages([f"gimbal: wrote {html}"])
    finished_line("gimbal", done.files, done.stats, bars.enabled)
    if done.errors:
        return exits.USAGE  # each error line above says why
    flagged = [r.path for r in done.results if any(f.flagged for f in r.findings or [])]
    if flagged:
        return exits.failed(f"{len(flagged)} file(s) have channels within --margin {options.margin_deg:g}° of "
                            f"gimbal lock: {exits.listed(flagged)}")
    return exits.OK
