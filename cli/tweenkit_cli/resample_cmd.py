"""``tweenkit resample INPUT... -o OUTPUT``: one file, or a tree of files below an output folder.

A plain function with Typer-annotated parameters, registered in ``app.py``: the declaration
of the command's flags. Its body is :func:`tweenkit_cli.resample_run.execute`, which the plain
form (:mod:`tweenkit_cli.plain`) calls without Typer.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .batch_options import dask_option, jobs_option, suffix_option
from .options import Method, Order, force_option, max_samples_option, quiet_option, uri_root_option, verbose_option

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
    params = dict(locals())  # the parsed command line, by parameter name (resample_run.execute)
    from .resample_run import execute

    return execute(params)
