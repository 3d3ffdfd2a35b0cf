"""``tweenkit check INPUT...``: the CI verdict over files, folders and glob patterns.

A plain function with Typer-annotated parameters, registered in ``app.py``: one request of
the check pipeline (:func:`tweenkit.pipelines.check.run`), then the results in the chosen
format (the library's messages shown with the CLI's flags, :func:`worded`) and the exit code.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import List, Optional

import typer

from . import exits
from .batch_options import dask_option, html_option, jobs_option, plot_top_option
from .flags import as_flags, flagged_rules
from .options import CheckFormat, Method, max_samples_option, quiet_option
from .options import request, run, uri_root_option, verbose_option
from .progress import finished_line
from .render import error, messages


def check(
    inputs: List[Path] = typer.Argument(..., help="Files, folders (recursive) or glob patterns.", show_default=False),
    fps: Optional[float] = typer.Option(None, "--fps", help="Resample at this rate and measure the error (default: no resample, only the data rules)."),
    method: Optional[Method] = typer.Option(None, "--method", case_sensitive=False,
                                            help="Resampling method with --fps (default slerp)."),
    max_angle: Optional[float] = typer.Option(None, "--max-angle",
                                              help="Fail above this angle error (degrees; needs --fps, which defaults it to 1)."),
    max_distance: Optional[float] = typer.Option(None, "--max-distance",
                                                 help="Fail above this world-space error (scene units; needs --fps)."),
    max_weight: Optional[float] = typer.Option(None, "--max-weight",
                                               help="Fail above this morph-target weight error (absolute; needs --fps)."),
    shell_distance: Optional[float] = typer.Option(None, "--shell-distance",
                                                   help="Virtual-vertex distance (needs --fps)."),
    strict: Optional[bool] = typer.Option(None, "--strict/--no-strict", help="Fail on warnings too."),
    format: CheckFormat = typer.Option(CheckFormat.text, "--format", case_sensitive=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the result here instead of stdout."),
    jobs: Optional[int] = jobs_option(),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("info findings in the text and github formats (they are counted otherwise)"),
    dask_scheduler: Optional[str] = dask_option(),
    html: Optional[Path] = html_option(),
    plot_top: int = plot_top_option(),
    ignore: Optional[str] = typer.Option(None, "--ignore", metavar="CODE,...",
                                         help="Skip these rules: codes or patterns such as 'TWEENKIT_*', "
                                              "comma-separated (`tweenkit rules` lists them)."),
    only: Optional[str] = typer.Option(None, "--only", metavar="CODE,...",
                                       help="Apply only these rules (codes or patterns, comma-separated)."),
    severity: Optional[List[str]] = typer.Option(None, "--severity", metavar="CODE=error|warning|info|off",
                                                 help="Set a rule's severity (off: skip it); repeatable."),
    uri_root: Optional[Path] = uri_root_option(),
    max_samples: Optional[int] = max_samples_option(),
):
    """Apply the animation rules and, with --fps, measure the error of resampling at that rate; exit 1 on
    failures (CI)."""
    from tweenkit.pipelines.check import options_from
    from tweenkit.pipelines.config import load_defaults

    from .render import emit
    from .render_report import CHECK_FORMATS

    opts = options_from(load_defaults(), {
        "fps": fps, "method": method.value if method else None, "max_angle": max_angle,
        "max_distance": max_distance, "max_weight": max_weight, "shell_distance": shell_distance, "strict": strict,
        "ignore": ignore, "only": only, "severity": severity})
    done, bars = run(request(inputs, opts, uri_root=uri_root, max_samples=max_samples, report=output, html=html,
                             plot_top=plot_top, jobs=jobs, scheduler=dask_scheduler), quiet)
    for r in done.results:  # as every batch command: an unreadable file is also an error line
        if r.status == "error":
            error(r.error)
    if done.page is not None:
        messages([f"check: wrote {html}"])
    finished_line("check", done.files, done.stats, bars.enabled)
    emit(CHECK_FORMATS[format.value](worded(done.results), done.summary, flagged_rules(opts.described_rules()),
                                    verbose=verbose), output)
    messages([f"note: {n}" for n in done.notes])
    failed = [f"{r.file} ({exits.listed(_failing_codes(r.findings))})" for r in done.results if r.status == "failed"]
    return exits.batch([r.status for r in done.results], exits.listed(failed))


def _failing_codes(findings) -> list[str]:
    """The codes that failed a file: its errors, or (``--strict``: no error failed it) its warnings."""
    for level in ("error", "warning"):
        codes = [f.code for f in findings if f.severity == level]
        if codes:
            return codes
    return []


def worded(results):
    """Copies of the check results whose error and finding messages name the CLI's flags
    (:func:`tweenkit_cli.flags.as_flags`): the library keeps its field names, the user reads flags."""
    return [replace(r, error=as_flags(r.error),
                    findings=[replace(f, message=as_flags(f.message)) for f in r.findings]) for r in results]
