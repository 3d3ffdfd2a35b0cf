"""``tweenkit gimbal``: gimbal-lock findings for a batch of files, and their plots.

:func:`gimbal_file` is the per-file work (module level, so that
:mod:`tweenkit.parallel.batch` can run it in worker processes or on a Dask
cluster): load as every command loads, analyse every rotation channel, and with
``plot`` draw each flagged channel with the one lock-zone figure
(curves from :mod:`tweenkit.measurement.plot_curves`, drawn by :mod:`tweenkit.report.figure`). :func:`gimbal_files` maps it over a batch and
returns the results in path order, missing inputs last; a bad file is an
error result and the batch goes on. :func:`run` is the whole command:
that, the plots written into a folder as they arrive, and the HTML page.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from tweenkit.errors import TweenkitError, UsageError
from tweenkit.extras import require
from tweenkit.io.files.atomic import write_atomically
from tweenkit.measurement.gimbal import DEFAULTS, GimbalOptions, find_gimbal
from tweenkit.measurement.plot_curves import gimbal_curves
from tweenkit.parallel.batch import crash_message
from tweenkit.pipelines.figures import gimbal_html_page, write_page
from tweenkit.operations.repair import repair_notes
from tweenkit.pipelines.inputs import expand, load_checked
from tweenkit.pipelines.request import Request
from tweenkit.report.figure import figure_bytes


@dataclass
class GimbalFileResult:
    """What :func:`gimbal_file` found in one file: the findings (without their dense samples)
    and the PNG of each flagged finding, in order; or the one-line error of an unreadable file."""

    path: Path
    findings: list | None
    error: str | None = None
    pngs: list = field(default_factory=list)
    #: what reading repaired (:func:`tweenkit.operations.repair.repair_notes`), one line each
    notes: list = field(default_factory=list)


def gimbal_file(path, options: GimbalOptions = DEFAULTS, plot: bool = False,
                force: bool = False, progress=None) -> GimbalFileResult:
    """The gimbal findings of one file (:class:`~tweenkit.measurement.gimbal.GimbalOptions`:
    the orders, and the margin to lock that flags a channel), and with ``plot`` the PNG of
    each flagged one (drawn here, in the worker; ``progress(done, total, finding)`` after each,
    in this process only). Never raises for a bad input: it comes back as ``error``."""

    try:
        scene, repairs = load_checked(path, force=force)
        findings = find_gimbal(scene, options)
    except TweenkitError as exc:
        return GimbalFileResult(Path(path), None, str(exc))
    pngs = []
    if plot:
        flagged = [f for f in findings if f.flagged]
        for n, f in enumerate(flagged):
            pngs.append(figure_bytes(gimbal_curves(scene, f.animation_index, f.where, f.order,
                                                      lock_margin=options.margin_deg)))
            if progress is not None:
                progress(n + 1, len(flagged), f)
    return GimbalFileResult(Path(path), findings, None, pngs, repair_notes(repairs))


def gimbal_files(files, missing=(), *, runner, options: GimbalOptions = DEFAULTS, plot: bool = False,
                 force: bool = False, progress=None, each=None, progress_plots=None) -> list[GimbalFileResult]:
    """:func:`gimbal_file` over ``files`` on ``runner`` (a :class:`tweenkit.parallel.batch.Runner`),
    in path order, then one error result per ``missing`` input. ``each(result)`` is called as
    each result arrives (e.g. to write its plots and drop them, keeping a large batch's memory
    flat)."""
    # One file in this process: its plots (hundreds for a rig, each a visible wait) get a bar of their own.
    plots = progress_plots if plot and len(files) == 1 and runner.backend == "serial" else None
    work = partial(gimbal_file, options=options, plot=plot, force=force, progress=plots)

    def crashed(path, exc):
        return GimbalFileResult(Path(path), None, crash_message(path, exc))

    results = []
    for r in runner.imap(work, files, progress=progress, on_error=crashed):
        if each is not None:
            each(r)
        results.append(r)
    return results + [GimbalFileResult(Path(e.file), None, str(e)) for e in missing]


def _safe(part: str, limit: int = 60) -> str:
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(part)).strip("._")
    return s[:limit] or "_"


def plot_name(path, finding) -> str:
    """``<file stem>__<animation>__<node>__<order>.png``, each part reduced to ``[A-Za-z0-9._-]``."""
    return "__".join(_safe(p) for p in (Path(path).stem, finding.animation, finding.node, finding.order)) + ".png"


def write_plots(result: GimbalFileResult, folder: Path, taken=()) -> list[Path]:
    """Write the PNGs of ``result`` (drawn by :func:`gimbal_file`, one per flagged finding) into
    ``folder`` (created if missing), named by :func:`plot_name`; a name already in ``taken`` (or
    earlier in this call) gets ``__2``, ``__3``, … Atomic per call."""
    flagged = [f for f in result.findings or [] if f.flagged]
    if not flagged:
        return []
    if len(result.pngs) != len(flagged):
        raise ValueError(f"Expected one PNG per flagged finding ({len(flagged)}), got {len(result.pngs)}.")
    folder = Path(folder)
    taken = set(taken)
    out = []
    for f, png in zip(flagged, result.pngs):
        name = plot_name(result.path, f)
        n = 2
        while name in taken:
            name = plot_name(result.path, f)[:-4] + f"__{n}.png"
            n += 1
        taken.add(name)
        out.append((folder / name, png))
    write_atomically(out)  # missing folders are made, and removed again if the command fails
    return [p for p, _ in out]


@dataclass
class GimbalBatch:
    """What ``tweenkit gimbal`` produced: the per-file results (path order, missing inputs
    last), the plots written (when a ``plot_dir`` was given), the HTML page written, the
    number of files and the batch's stats."""

    results: list[GimbalFileResult]
    plots: list[Path] = field(default_factory=list)
    page: Path | None = None
    #: files judged, and how the batch ran (:class:`~tweenkit.parallel.batch.BatchStats`)
    files: int = 0
    stats: object = None

    @property
    def errors(self) -> list[str]:
        return [r.error for r in self.results if r.error is not None]

    @property
    def flagged(self) -> bool:
        return any(f.flagged for r in self.results for f in r.findings or [])


def run(request: Request, progress=None) -> GimbalBatch:
    """The gimbal pipeline (:func:`tweenkit.pipelines.request.run`): :func:`gimbal_files` over
    every file the inputs name under the request's :class:`GimbalOptions` (validated before any
    file is read); with ``plot_dir`` each flagged channel's PNG written there as its file
    arrives (so a large batch's memory stays flat), and with ``html`` the page
    (:func:`tweenkit.pipelines.figures.gimbal_html_page`, ``plot_top`` plots) written there.
    ``progress(stage)``: a progress task for ``"gimbal"`` and ``"plots"``, or None. The
    results keep the library's messages; the page shows them in the request's ``wording``."""
    plot_dir = request.plot_dir
    if plot_dir is not None:
        plot_dir = Path(plot_dir)
        if plot_dir.exists() and not plot_dir.is_dir():
            raise UsageError(f"`plot_dir` {plot_dir}: not a folder")
        require("plots", "`plot_dir`")  # the workers draw; say it here, once
    options = request.options
    task = progress or (lambda stage: None)
    batch = GimbalBatch([])

    def each(r):
        if plot_dir is not None and r.error is None:
            batch.plots += write_plots(r, plot_dir, taken={p.name for p in batch.plots})
        r.pngs = []

    with request.runner() as runner:
        files, missing = expand(request.inputs)
        request.guard(sources=files)
        batch.files, batch.stats = len(files), runner.stats
        drawn = plot_dir is not None or request.html is not None
        batch.results = gimbal_files(files, missing, runner=runner, options=options,
                                     plot=plot_dir is not None, force=request.loading.force,
                                     progress=task("gimbal") if len(files) >= 2 or drawn else None, each=each,
                                     progress_plots=task("plots"))
        if request.html is not None:
            rows = [(r.path, r.findings, r.error) for r in batch.results]
            page = gimbal_html_page(rows, options.margin_deg, runner,
                                    plot_top=request.plot_top,
                                    progress=task("plots"), wording=request.wording)
            batch.page = write_page(page, request.html)
    return batch
