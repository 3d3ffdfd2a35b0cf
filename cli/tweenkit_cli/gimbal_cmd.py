"""``tweenkit gimbal INPUT...``: gimbal-lock findings for a batch of files.

A plain function with Typer-annotated parameters; ``app.py`` registers it
with ``app.command("gimbal")(gimbal)``. Heavy modules (numpy, matplotlib,
the library) are imported inside the function, so ``tweenkit --help`` stays
fast. The exit code is returned: 2 when any input is unreadable, else 1 when
any channel is flagged, else 0. A bad file is reported and the batch goes on.

The work is :func:`tweenkit.pipelines.gimbal.gimbal_files`; the command
parses, names and writes the plots, and renders the report.
"""
from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer

from . import exits
from .flags import as_flags
from .options import force_option, max_samples_option, sample_budget, uri_root_option
from .render import error
from .report_cmds import (
    _finished_line,
    batch_inputs,
    check_html_target,
    check_plot_top,
    dask_option,
    html_option,
    jobs_option,
    plot_top_option,
    progress_bars,
    quiet_option,
)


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
    jobs: Optional[int] = jobs_option(),
    quiet: bool = quiet_option(),
    dask_scheduler: Optional[str] = dask_option(),
    html: Optional[Path] = html_option(),
    plot_top: int = plot_top_option(),
    force: bool = force_option(),
    uri_root: Optional[Path] = uri_root_option(),
    max_samples: Optional[int] = max_samples_option(),
) -> int:
    """Report how close each rotation channel comes to gimbal lock, and the Euler order to re-key in."""
    from tweenkit.errors import UsageError
    from tweenkit.measurement.gimbal import check_margin, check_orders
    from tweenkit.pipelines.inputs import expand

    orders = check_orders(order)
    threshold = check_margin(margin)
    if plot is not None and plot.exists() and not plot.is_dir():
        raise UsageError(f"--plot {plot}: not a folder")

    plot_top = check_plot_top(plot_top)
    check_html_target(html)
    if plot is not None:
        from tweenkit.extras import require

        require("plots", "--plot")  # the workers draw; say it here, once

    from tweenkit.parallel.batch import Runner
    from tweenkit.pipelines.gimbal import gimbal_files

    from . import render_gimbal as R

    runner = Runner(jobs, dask_scheduler)
    files, missing = expand(batch_inputs(inputs, dask_scheduler))
    plots = []

    def write_plots(r):
        nonlocal plots
        if plot is not None and r.error is None:
            plots += R.write_pngs(r.path, [f for f in r.findings if f.flagged], r.pngs, plot,
                                  taken={p.name for p in plots})
        r.pngs = []  # keep a large batch's memory flat

    with sample_budget(max_samples), runner, progress_bars(quiet, items=len(files)) as bars:
        done = gimbal_files(files, missing, runner=runner, orders=orders, threshold=threshold,
                            plot=plot is not None, force=force, progress=bars.task("gimbal"), each=write_plots)
        results = [(r.path, r.findings, as_flags(r.error)) for r in done]   # files by path, then missing inputs
        errors = [e for _, _, e in results if e is not None]
        page = None
        if html is not None:
            from tweenkit.report.html import gimbal_html_page

            page = gimbal_html_page(results, threshold, runner, plot_top=plot_top, progress=bars.task("plots"))

    for message in errors:
        error(message)
    if format is GimbalFormat.json:
        report = R.gimbal_json(results)
    elif format is GimbalFormat.csv:
        report = R.gimbal_csv(results)
    else:
        report = R.gimbal_text(results, threshold)
    if page is not None:
        from tweenkit.report.html import write_page

        write_page(page, html)
    R.emit(report, output)
    if plots and not quiet:
        print(f"gimbal: wrote {len(plots)} plot(s) to {plot}", file=sys.stderr)
    if page is not None and not quiet:
        print(f"gimbal: wrote {html}", file=sys.stderr)
    _finished_line("gimbal", len(files), runner.stats, bars.enabled)
    if errors:
        return exits.USAGE
    flagged = any(f.flagged for _, fs, _ in results if fs for f in fs)
    return exits.FINDINGS if flagged else exits.OK
