"""``tweenkit compare`` and ``tweenkit check``: the error report and the CI verdict.

Plain functions with Typer-annotated parameters, registered in ``app.py``.
Heavy modules are imported inside the functions.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .options import CheckFormat, Method, ReportFormat

EXIT_OK, EXIT_FINDINGS, EXIT_USAGE = 0, 1, 2


def compare(
    reference: Path = typer.Argument(..., help="The source (.gltf/.glb).", show_default=False),
    candidate: Path = typer.Argument(..., help="The result to judge against it.", show_default=False),
    format: ReportFormat = typer.Option(ReportFormat.text, "--format", case_sensitive=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the report here instead of stdout."),
    shell_distance: Optional[float] = typer.Option(None, "--shell-distance",
                                                   help="Virtual-vertex distance (scene units)."),
    max_angle: Optional[float] = typer.Option(None, "--max-angle", help="Exit 1 above this angle (degrees)."),
    max_distance: Optional[float] = typer.Option(None, "--max-distance",
                                                 help="Exit 1 above this world-space distance (scene units)."),
):
    """Measure how far CANDIDATE's animation is from REFERENCE's: angles, shell distance, skinned vertices."""
    from tweenkit import load
    from tweenkit.metrics import measure

    from .render import emit
    from .render_report import REPORT_FORMATS

    ref = load(reference)
    cand = load(candidate)
    report = measure(ref, cand, shell_distance=shell_distance)
    data = report.to_dict()
    emit(REPORT_FORMATS[format.value](data), output)
    s = data["summary"]
    over = (max_angle is not None and s["max_angle_deg"] > max_angle) or \
        (max_distance is not None and s["max_distance"] > max_distance)
    return EXIT_FINDINGS if over else EXIT_OK


def check(
    inputs: List[Path] = typer.Argument(..., help="Files, folders (recursive) or glob patterns.", show_default=False),
    fps: Optional[float] = typer.Option(None, "--fps", help="Resample at this rate (default 30)."),
    method: Optional[Method] = typer.Option(None, "--method", case_sensitive=False,
                                            help="Resampling method (default slerp)."),
    max_angle: Optional[float] = typer.Option(None, "--max-angle",
                                              help="Fail above this angle error (degrees, default 1)."),
    max_distance: Optional[float] = typer.Option(None, "--max-distance",
                                                 help="Fail above this world-space error (scene units)."),
    shell_distance: Optional[float] = typer.Option(None, "--shell-distance", help="Virtual-vertex distance."),
    strict: Optional[bool] = typer.Option(None, "--strict/--no-strict", help="Fail on warnings too."),
    format: CheckFormat = typer.Option(CheckFormat.text, "--format", case_sensitive=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the result here instead of stdout."),
):
    """Resample in memory, measure the error and apply the animation rules; exit 1 on failures (CI)."""
    from tweenkit.check import CHECK_DEFAULTS, CheckOptions, check_files, exit_code, summarize
    from tweenkit.config import load_defaults
    from tweenkit.inputs import expand

    from .render import emit
    from .render_report import CHECK_FORMATS

    conf = load_defaults()
    given = {"fps": fps, "method": method.value if method else None, "max_angle": max_angle,
             "max_distance": max_distance, "shell_distance": shell_distance, "strict": strict}
    fields = {k: getattr(CHECK_DEFAULTS, k) for k in given}
    fields.update({k: conf[k] for k in given if k in conf})
    fields.update({k: v for k, v in given.items() if v is not None})
    fields["euler_order"] = conf.get("euler_order", CHECK_DEFAULTS.euler_order)
    opts = CheckOptions(**fields)
    from tweenkit.resampling import ResampleOptions

    ResampleOptions(fps=opts.fps, method=opts.method, euler_order=opts.euler_order).validated()
    files, missing = expand(inputs)
    results = check_files(files, opts, missing)
    emit(CHECK_FORMATS[format.value](results, summarize(results)), output)
    return exit_code(results)
