"""``tweenkit compare REFERENCE CANDIDATE``: the error report of one file against another.

A plain function with Typer-annotated parameters, registered in ``app.py``: one request of
the compare pipeline (:func:`tweenkit.pipelines.compare.run`), then the report in the chosen
format and the exit code (1 when a figure is over its limit or a channel has no counterpart).
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from . import exits
from .batch_options import html_option, plot_top_option
from .options import ReportFormat, force_option, max_samples_option, quiet_option, request, run, uri_root_option
from .render import messages


def compare(
    reference: Path = typer.Argument(..., help="The source (.gltf, .glb or .usd*).", show_default=False),
    candidate: Path = typer.Argument(..., help="The result to judge against it.", show_default=False),
    format: ReportFormat = typer.Option(ReportFormat.text, "--format", case_sensitive=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the report here instead of stdout."),
    shell_distance: Optional[float] = typer.Option(None, "--shell-distance",
                                                   help="Virtual-vertex distance (scene units)."),
    max_angle: Optional[float] = typer.Option(None, "--max-angle", help="Exit 1 above this angle (degrees)."),
    max_distance: Optional[float] = typer.Option(None, "--max-distance",
                                                 help="Exit 1 above this world-space distance (scene units)."),
    max_weight: Optional[float] = typer.Option(None, "--max-weight",
                                               help="Exit 1 above this morph-target weight error (absolute)."),
    html: Optional[Path] = html_option(),
    plot_top: int = plot_top_option(),
    ignore_unmatched: Optional[List[str]] = typer.Option(
        None, "--ignore-unmatched", metavar="NODE",
        help="A node (name or pattern, e.g. 'mixamorig:*') whose channels may lack a counterpart without "
             "failing; repeatable. Any other unmatched channel exits 1."),
    quiet: bool = quiet_option(),
    force: bool = force_option(),
    uri_root: Optional[Path] = uri_root_option(),
    max_samples: Optional[int] = max_samples_option(),
):
    """Measure how far CANDIDATE's animation is from REFERENCE's: angles, shell distance, skinned
    vertices, morph-target weights."""
    from tweenkit import CompareOptions

    from .flags import given
    from .render import emit
    from .render_report import REPORT_FORMATS

    options = given(CompareOptions, shell_distance=shell_distance, max_angle_deg=max_angle,
                    max_distance=max_distance, max_weight=max_weight,
                    ignore_unmatched=tuple(ignore_unmatched or ())).validated()
    done, _ = run(request([reference, candidate], options, force=force, uri_root=uri_root, max_samples=max_samples,
                          html=html, plot_top=plot_top, report=output), quiet)
    data = done.data
    if done.written is not None:
        messages([f"compare: wrote {html} ({done.plots} plot(s))"])
    emit(REPORT_FORMATS[format.value](data), output)
    messages([f"note: {n}" for n in done.notes])
    s = data["summary"]
    why = [f"{name.replace('_deg', '').replace('_', ' ')} {value:.4g}{'°' if name.endswith('_deg') else ''} exceeds "
           f"`{field}` {limit:g}{'°' if field.endswith('_deg') else ''}" for name, value, field, limit in options.over(s)]
    if s.get("unmatched"):  # a finding too: a channel that could not be measured
        why.append(f"{s['unmatched']} channel(s) have no counterpart (--ignore-unmatched NODE allows them)")
    if s.get("unmatched_animations"):  # a whole animation the other side does not have
        why.append(f"{s['unmatched_animations']} animation(s) have no counterpart")
    return exits.failed(f"{candidate} against {reference}: {'; '.join(why)}") if why else exits.OK
