"""``tweenkit resample INPUT... -o OUTPUT``: one file, or a tree of files below an output folder.

A plain function with Typer-annotated parameters, registered in ``app.py``. It makes one
:class:`tweenkit.pipelines.request.Request` of the resample pipeline and renders what came
back: the summary line and notes of one file (and its ``--report``), or a line per file of a
tree and a total. Heavy modules are imported inside the function.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from . import exits
from .batch_options import dask_option, jobs_option, suffix_option
from .options import Method, Order, force_option, max_samples_option
from .options import quiet_option, request, run, uri_root_option, verbose_option
from .render import error, messages

WRITE_ORIENT = typer.Option(
    False, "--write-orient",
    help="USD output: write each prim's animated Euler rotate ops as one xformOp:orient (quaternion) "
         "instead of unwrapped angles in their own order.")
FLATTEN = typer.Option(
    False, "--flatten",
    help="USD output: flatten the composed stage (sublayers, references, payloads) into one layer; "
         "by default the new samples are authored in the root layer and everything else is kept as it is.")


def resample(
    inputs: List[Path] = typer.Argument(..., metavar="INPUT", show_default=False,
                                        help="Input .gltf, .glb or .usd/.usda/.usdc/.usdz file; or folders "
                                             "(recursive), glob patterns or several files, with -o OUTDIR."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Output .glb, .gltf (+ .bin) or .usd*; the extension picks the format."),
    fps: Optional[float] = typer.Option(None, "--fps", show_default=False,
                                        help="Target frames per second (default 30)."),
    method: Optional[Method] = typer.Option(None, "--method", case_sensitive=False, show_default=False,
                                            help="auto (the default) follows each sampler's own interpolation; "
                                                 "slerp, lerp and euler shape the in-betweens of LINEAR rotation "
                                                 "samplers."),
    euler_order: Optional[Order] = typer.Option(None, "--euler-order", case_sensitive=False, show_default=False,
                                                help="Euler order for --method euler (XYZ, the default: X first, "
                                                     "fixed axes)."),
    animation: Optional[List[str]] = typer.Option(None, "--animation",
                                                  help="Resample only this animation (name or index); repeatable."),
    in_place: bool = typer.Option(False, "--in-place", help="Replace the input file."),
    report: Optional[Path] = typer.Option(None, "--report",
                                          help="Also write the error report (JSON) of this resample here."),
    shell_distance: Optional[float] = typer.Option(None, "--shell-distance",
                                                   help="Virtual-vertex distance for --report (scene units); "
                                                        "default: the size of what each node moves."),
    write_orient: bool = WRITE_ORIENT,
    flatten: bool = FLATTEN,
    reduce_keys: bool = typer.Option(False, "--reduce",
                                     help="Then drop redundant frames, keeping the error against the SOURCE "
                                          "curve within --max-angle (see `tweenkit reduce`)."),
    max_angle: Optional[float] = typer.Option(None, "--max-angle",
                                              help="Bound for --reduce, degrees (default 0.05)."),
    suffix: Optional[str] = suffix_option(),
    jobs: Optional[int] = jobs_option(),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("each channel that --reduce kept or dropped keys on"),
    dask_scheduler: Optional[str] = dask_option(),
    force: bool = force_option(),
    uri_root: Optional[Path] = uri_root_option(),
    max_samples: Optional[int] = max_samples_option(),
):
    """Re-interpolate every animation onto a uniform frame grid and write the result.

    With a folder, a glob pattern or several inputs, -o names an output folder and the input tree is
    mirrored below it.
    """
    from tweenkit import ResampledTree, ResampleJob, ResampleOptions, UsageError

    from .flags import given

    if max_angle is not None and not reduce_keys:
        raise UsageError("--max-angle applies to --reduce; give --reduce too")
    options = given(ResampleOptions, fps=fps, method=method and method.value,
                    euler_order=euler_order and euler_order.value, animations=tuple(animation) if animation else None)
    reduce = None
    if reduce_keys:
        from tweenkit import ReduceOptions  # only then: a plain resample starts without reduce's imports

        reduce = ReduceOptions.bounded(max_angle, animations=options.animations)
    job = ResampleJob(options, reduce=reduce, shell_distance=shell_distance, write_orient=write_orient,
                      flatten=flatten, suffix=suffix)
    done, bars = run(request(inputs, job, force=force, uri_root=uri_root, max_samples=max_samples, output=output,
                             in_place=in_place, report=report, jobs=jobs, scheduler=dask_scheduler), quiet)
    if isinstance(done, ResampledTree):
        return tree_verdict(done, reduce, bars.enabled)
    from .render import emit, resample_summary

    source = inputs[0]
    target = source if in_place else output
    if done.report is not None:
        from .render_report import report_json

        emit(report_json(done.report.to_dict()), report)
    resample_summary(source, target, done.summary, done.written)
    if done.reduced is not None:
        from .reduce_cmd import summary_lines, verdict

        messages(summary_lines(source, target, done.reduced, list(done.reduced.notes), verbose))
        return verdict(source, target, done.reduced, verbose)
    return exits.OK


def tree_verdict(done, reduce, shown: bool) -> int:
    """The lines of a tree resample (:class:`tweenkit.pipelines.resample.ResampledTree`) on stderr:
    the single-file summary line (and its notes) per file, an error line per bad file and a total;
    exit 2 when any file failed, else 1 when a reduction missed its bound, else 0."""
    bad, missed = 0, []
    for r in done.results:
        if r.status != "ok":
            bad += 1
            error(r.message)
            continue
        if r.bound_met is False:
            missed.append(str(r.input))
        reduced = "" if r.reduced_keys is None else f", reduced to {r.reduced_keys} keys"
        messages([f"{r.input} -> {r.output}: {r.animations} animation(s), {r.channels} channel(s) at "
                  f"{r.fps:g} fps (--method {r.method}), {r.keys_in} keys in, {r.keys_out} keys out{reduced}",
                  *[f"note: {n}" for n in r.notes]])
    stats = done.stats
    messages([f"resample: {len(done.results) - bad} of {len(done.results)} file(s) written below {done.output}"
              + (f", {bad} error(s)" if bad else "")
              + (f" in {stats.elapsed:.1f} s {stats.where}" if shown else "")])
    if bad:
        return exits.USAGE  # each bad file's error line says why
    if missed:
        return exits.failed(f"the reduction did not meet --max-angle {reduce.max_angle_deg:g}° on "
                            f"every channel of {len(missed)} file(s): {exits.listed(missed)} (see `tweenkit reduce`)")
    return exits.OK
