"""``tweenkit compare`` and ``tweenkit check``: the error report and the CI verdict.

Plain functions with Typer-annotated parameters, registered in ``app.py``.
Heavy modules are imported inside the functions.

Also the batch plumbing the batch commands share (``check``, ``gimbal`` and
``resample DIR -o OUTDIR``): the ``--jobs``/``--quiet``/``--dask-scheduler``
and ``--html``/``--plot-top`` options, the progress bar (rich, on stderr,
only when stderr is a terminal and ``--quiet`` is not given) and the
``--html`` writer. The per-file work itself is :mod:`tweenkit.parallel.batch`.
"""
from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import List, Optional

import typer

from . import exits
from .flags import as_flags, flagged_rules, given
from .options import (
    CheckFormat,
    Method,
    ReportFormat,
    force_option,
    max_samples_option,
    quiet_option,
    sample_budget,
    uri_root_option,
    verbose_option,
)
from .render import error, messages

# batch options (shared with gimbal_cmd and the resample tree) ----------------------------------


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
    return typer.Option(20, "--plot-top", metavar="N",
                        help="Plots on the --html page: the worst N channels (the rest are in a table).")


def check_plot_top(plot_top: int) -> int:
    """``--plot-top`` as a count (the library's check, the flag's name)."""
    from tweenkit.values import count

    return count(plot_top, "--plot-top")


def check_output_targets(html: Path | None, *outputs: Path | None) -> None:
    """Fail before the work when the --html folder does not exist, or when --html and the
    command's other ``outputs`` name one file (the output guard, run early: no page is
    announced that will not land)."""
    from tweenkit.io.files.atomic import guard_targets

    guard_targets([*outputs, html])
    if html is None:
        return
    from tweenkit.errors import UsageError
    from tweenkit.extras import require

    require("plots", "--html")  # before the work, not after it

    folder = html.parent if str(html.parent) else Path(".")
    if html.is_dir():
        raise UsageError(f"--html {html}: is a folder; give a file name")
    if not folder.is_dir():
        raise UsageError(f"--html {html}: folder {folder} does not exist")


def batch_inputs(inputs, dask_scheduler):
    """The inputs as given; for a cluster, relative paths made absolute (its workers do not share our folder)."""
    if dask_scheduler is None:
        return list(inputs)
    from tweenkit.parallel.batch import absolute_inputs

    return absolute_inputs(inputs)


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class BatchProgress:
    """Progress callbacks for :mod:`tweenkit.parallel.batch`, drawn as rich bars on stderr when enabled."""

    def __init__(self, progress=None):
        self._progress = progress
        self._tasks: dict[str, int] = {}

    @property
    def enabled(self) -> bool:
        return self._progress is not None

    def task(self, label: str):
        """A ``progress(done, total, item)`` callback for one phase, or ``None`` when disabled."""
        if self._progress is None:
            return None
        bar = self._progress

        def update(done, total, item):
            if label not in self._tasks:
                self._tasks[label] = bar.add_task(label, total=total)
            bar.update(self._tasks[label], total=total, completed=done)

        return update

    def note(self, text: str) -> None:
        if self._progress is not None:
            self._progress.console.print(text)  # the data console: never markup, controls shown


@contextmanager
def progress_bars(quiet: bool, *, items: int = 2):
    """A :class:`BatchProgress`: live bars on stderr for a batch of ``items`` >= 2 when stderr is a
    terminal and not ``quiet``; otherwise callbacks that are ``None`` (nothing is drawn)."""
    if quiet or items < 2 or not _stderr_is_tty():
        yield BatchProgress(None)
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from .render import text_console

    console = text_console(sys.stderr, soft_wrap=False)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), console=console, transient=True) as bar:
        yield BatchProgress(bar)


def finished_line(command: str, files: int, stats, shown: bool) -> None:
    """``check: 44 file(s) in 5.0 s on 2 worker processes`` on stderr, after a progress bar was shown."""
    if shown:
        messages([f"{command}: {stats.describe(files, 'file')}"])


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
    from tweenkit.pipelines.compare import CompareOptions

    options = given(CompareOptions, shell_distance=shell_distance, max_angle_deg=max_angle,
                    max_distance=max_distance, max_weight=max_weight,
                    ignore_unmatched=tuple(ignore_unmatched or ())).validated()
    plot_top = check_plot_top(plot_top)
    check_output_targets(html, output)
    with sample_budget(max_samples):
        return _compare(reference, candidate, format, output, options, html, plot_top, quiet, force)


def _compare(reference, candidate, format, output, options, html, plot_top, quiet, force) -> int:
    from tweenkit.pipelines.compare import compare_files

    from .render import emit
    from .render_report import REPORT_FORMATS

    with progress_bars(quiet, items=2 if html is not None else 0) as bars:
        done = compare_files(reference, candidate, options, force=force, html=html is not None,
                             plot_top=plot_top, progress=bars.task("plots"))
    data = done.data
    if done.page is not None:
        from tweenkit.pipelines.figures import write_page

        write_page(done.page, html)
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
    from tweenkit.parallel.batch import Runner
    from tweenkit.pipelines.check import check_batch, options_from
    from tweenkit.pipelines.config import load_defaults
    from tweenkit.pipelines.inputs import expand
    from tweenkit.rules import describe_rules

    from .render import emit
    from .render_report import CHECK_FORMATS

    opts = options_from(load_defaults(), {
        "fps": fps, "method": method.value if method else None, "max_angle": max_angle,
        "max_distance": max_distance, "max_weight": max_weight, "shell_distance": shell_distance, "strict": strict,
        "ignore": ignore, "only": only, "severity": severity})
    plot_top = check_plot_top(plot_top)
    check_output_targets(html, output)
    runner = Runner(jobs, dask_scheduler)
    files, missing = expand(batch_inputs(inputs, dask_scheduler))
    with sample_budget(max_samples), runner, progress_bars(quiet, items=len(files)) as bars:
        done = check_batch(files, missing, opts, runner=runner, html=html, plot_top=plot_top, progress=bars.task,
                           wording=as_flags)
    for r in done.results:  # as every batch command: an unreadable file is also an error line
        if r.status == "error":
            error(r.error)
    if done.page is not None:
        messages([f"check: wrote {html}"])
    finished_line("check", len(files), runner.stats, bars.enabled)
    emit(CHECK_FORMATS[format.value](done.results, done.summary, flagged_rules(describe_rules(opts.rules())),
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


# resample DIR -o OUTDIR ------------------------------------------------------------------------


def suffix_option():
    return typer.Option(None, "--suffix", metavar=".glb|.gltf", show_default=False,
                        help="With a folder, a pattern or several inputs: the container of every output "
                             "(default: each input's own extension).")


def is_batch(inputs) -> bool:
    """True when ``resample`` was given a folder, a glob pattern or several inputs (the tree mode).
    A file that exists is a file, even named ``[a].glb``."""
    import glob

    inputs = list(inputs)
    one = Path(inputs[0]) if len(inputs) == 1 else None
    return one is None or one.is_dir() or (glob.has_magic(str(one)) and not one.exists())


def resample_tree(inputs, output: Optional[Path], job, *, in_place: bool = False, report: Optional[Path] = None,
                  suffix: Optional[str] = None, jobs: Optional[int] = None, quiet: bool = False,
                  dask_scheduler: Optional[str] = None) -> int:
    """``tweenkit resample DIR|GLOB|FILE... -o OUTDIR``: mirror the input tree below OUTDIR, doing
    ``job`` (a :class:`tweenkit.pipelines.resample.ResampleJob`) to every file.

    stderr gets the single-file summary line (and its notes) per file, an
    error line per bad file and a total; exit 2 when any file failed, else 1 when a
    reduction missed its bound, else 0.
    """
    from tweenkit.errors import UsageError
    from tweenkit.io import GLTF_SUFFIXES, USD_SUFFIXES
    from tweenkit.parallel.batch import BatchStats, Runner
    from tweenkit.pipelines.resample import check_suffix, plan_tree
    from tweenkit.pipelines.resample import resample_tree as run_tree

    if in_place:
        raise UsageError("--in-place takes one file; for a folder, pattern or several inputs give -o OUTDIR")
    if report is not None:
        raise UsageError("--report takes one file; for a batch, `tweenkit check INPUT... --format json` "
                         "measures every file")
    if output is None:
        raise UsageError("a folder, a pattern or several inputs need -o OUTDIR, the folder to write into")
    if output.exists() and not output.is_dir():
        raise UsageError(f"-o {output}: not a folder; a batch writes into a folder")
    if not output.exists() and output.suffix.lower() in GLTF_SUFFIXES + USD_SUFFIXES:
        raise UsageError(f"-o {output}: a batch writes into a folder; give a folder name "
                         "(--suffix picks the container)")
    suffix = check_suffix(suffix)
    job = job.validated()
    reduce_options = job.reduce
    Runner(jobs, dask_scheduler)  # check --jobs / --dask-scheduler before any work
    inputs = batch_inputs(inputs, dask_scheduler)
    if dask_scheduler is not None:
        from tweenkit.parallel.batch import absolute_inputs

        output = Path(absolute_inputs([output])[0])
    stats = BatchStats()
    planned = len(plan_tree(inputs, output, suffix)[0])
    with progress_bars(quiet, items=planned) as bars:
        results = run_tree(inputs, output, job, suffix=suffix, jobs=jobs, scheduler=dask_scheduler,
                           progress=bars.task("resample"), stats=stats)
    bad, missed = 0, []
    for r in results:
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
    messages([f"resample: {len(results) - bad} of {len(results)} file(s) written below {output}"
              + (f", {bad} error(s)" if bad else "")
              + (f" in {stats.elapsed:.1f} s {stats.where}" if bars.enabled else "")])
    if bad:
        return exits.USAGE  # each bad file's error line says why
    if missed:
        return exits.failed(f"the reduction did not meet --max-angle {reduce_options.max_angle_deg:g}° on "
                            f"every channel of {len(missed)} file(s): {exits.listed(missed)} (see `tweenkit reduce`)")
    return exits.OK
