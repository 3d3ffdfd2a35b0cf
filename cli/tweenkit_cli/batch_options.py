"""The options the batch commands share (``check``, ``gimbal``, ``resample DIR -o OUTDIR``, and
``compare`` for its page): ``--jobs``, ``--dask-scheduler``, ``--html``, ``--plot-top`` and
``--suffix``. Each returns a fresh ``typer.Option``; this module imports only typer."""
from __future__ import annotations

import typer


def jobs_option():
    return typer.Option(None, "--jobs", metavar="N", show_default=False,
                        help="Work on N files at once in local worker processes (0: one per CPU). Default 1.")


def dask_option():
    return typer.Option(None, "--dask-scheduler", metavar="tcp://HOST:PORT", show_default=False,
                        help="Run the per-file work on this Dask cluster (needs tweenkit's dask extra); "
                             "its workers need the same tweenkit and the input files at the same paths.")


def html_option():
    return typer.Option(None, "--html", metavar="FILE", show_default=False,
                        help="Also write a self-contained HTML page with plots of the worst channels.")


def plot_top_option():
    from tweenkit.report.ranking import DEFAULT_PLOT_TOP  # no numpy: help stays fast

    return typer.Option(DEFAULT_PLOT_TOP, "--plot-top", metavar="N",
                        help="Plots on the --html page: the worst N channels (the rest are in a table).")


def suffix_option():
    return typer.Option(None, "--suffix", metavar=".glb|.gltf", show_default=False,
                        help="With a folder, a pattern or several inputs: the container of every output "
                             "(default: each input's own extension).")
