"""``tweenkit gimbal INPUT...``: gimbal-lock findings for a batch of files.

A plain function with Typer-annotated parameters; ``app.py`` registers it
with ``app.command("gimbal")(gimbal)``. Heavy modules (numpy, matplotlib,
the library) are imported inside the function, so ``tweenkit --help`` stays
fast. The exit code is returned: 2 when any input is unreadable, else 1 when
any channel is flagged, else 0. A bad file is reported and the batch goes on.

The per-file work is :func:`gimbal_file` (module level, so that
:mod:`tweenkit.parallel.batch` can run it in worker processes or on a Dask cluster);
the command collects its results in path order, names and writes the plots
here, and renders the report.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from enum import Enum
from functools import partial
from pathlib import Path
from typing import List, Optional

import typer

from .options import force_option, max_samples_option, sample_budget, uri_root_option
from .report_cmds import (
    _finished_line,
    _internal_error,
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

    from . import render_gimbal as R

    runner = Runner(jobs, dask_scheduler)
    files, missing = expand(batch_inputs(inputs, dask_scheduler))
    results = []      # (path, findings or None, error message or None): files by path, then missing inputs
    errors = []
    plots = []
    work = partial(gimbal_file, orders=orders, threshold=threshold, plot=plot is not None, force=force)

    def crashed(path, exc):
        return GimbalFileResult(path, None, _internal_error(path, exc))

    with sample_budget(max_samples), runner, progress_bars(quiet, items=len(files)) as bars:
        for r in runner.imap(work, files, progress=bars.task("gimbal"), on_error=crashed):
            if r.error is not None:  # unreadable or invalid: report it and go on
                results.append((r.path, None, r.error))
                errors.append(r.error)
                continue
            if plot is not None:
                plots += R.write_pngs(r.path, [f for f in r.findings if f.flagged], r.pngs, plot,
                                      taken={p.name for p in plots})
                r.pngs = []  # keep a large batch's memory flat
            results.append((r.path, r.findings, None))
        for e in missing:
            results.append((Path(e.file), None, str(e)))
            errors.append(str(e))
        page = gimbal_html(runner, results, threshold, plot_top, bars.task("plots")) if html is not None else None

    for message in errors:
        print(f"tweenkit: error: {R.one_line(message)}", file=sys.stderr)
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
        return EXIT_USAGE
    flagged = any(f.flagged for _, fs, _ in results if fs for f in fs)
    return EXIT_FINDINGS if flagged else EXIT_OK


@dataclass
class GimbalFileResult:
    """What :func:`gimbal_file` found in one file: the findings (without their samples) and the PNG
    of each flagged finding, in order; or the one-line error of an unreadable file."""

    path: Path
    findings: list | None
    error: str | None = None
    pngs: list = field(default_factory=list)


def gimbal_file(path, orders=None, threshold: float = 10.0, plot: bool = False,
                force: bool = False) -> GimbalFileResult:
    """The gimbal findings of one file, and with ``plot`` the PNG of each flagged one (drawn here, in the
    worker). Never raises for a bad input: it comes back as ``error``. The file is read as every
    command reads it (:func:`tweenkit.operations.repair.load_checked`)."""
    from tweenkit.errors import TweenkitError
    from tweenkit.measurement.gimbal import analyze
    from tweenkit.operations.repair import load_checked

    try:
        findings = analyze(load_checked(path, force=force)[0], orders, threshold, keep_samples=plot)
    except TweenkitError as exc:
        return GimbalFileResult(path, None, str(exc))
    pngs = []
    if plot:
        from .render_gimbal import _figure_png

        pngs = [_figure_png(path, f) for f in findings if f.flagged]
    for f in findings:
        f.samples = None  # the dense samples stay in the worker
    return GimbalFileResult(path, findings, None, pngs)


def gimbal_html(runner, results, threshold: float, plot_top: int, progress=None) -> str:
    """The --html page of a gimbal batch; the plots are drawn on the runner's workers."""
    from functools import partial

    from tweenkit.report import html as H

    keys = H.plot_keys_gimbal(H.gimbal_ranking(results), plot_top)
    jobs = H.plot_jobs(keys, H.plots_per_job(runner.backend, len(keys), max(runner.jobs, runner.stats.workers)))
    done = runner.map(partial(H.gimbal_figures, lock_margin=threshold), jobs, progress=progress,
                      on_error=lambda job, exc: {})
    figures = {(f, *k): frag for (f, _), figs in zip(jobs, done) for k, frag in figs.items()}  # jobs may split a file
    return H.gimbal_page(results, threshold, figures, plot_top=plot_top, stats=runner.stats)
