"""``tweenkit gimbal``: gimbal-lock findings for a batch of files, and their plots.

:func:`gimbal_file` is the per-file work (module level, so that
:mod:`tweenkit.parallel.batch` can run it in worker processes or on a Dask
cluster): load as every command loads, analyse every rotation channel, and with
``plot`` draw each flagged channel with the one lock-zone figure of
:mod:`tweenkit.report.html`. :func:`gimbal_files` maps it over a batch and
returns the results in path order, missing inputs last; a bad file is an
error result and the batch goes on.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from tweenkit.errors import TweenkitError
from tweenkit.measurement.gimbal import analyze
from tweenkit.operations.repair import load_checked
from tweenkit.parallel.batch import crash_message


@dataclass
class GimbalFileResult:
    """What :func:`gimbal_file` found in one file: the findings (without their dense samples)
    and the PNG of each flagged finding, in order; or the one-line error of an unreadable file."""

    path: Path
    findings: list | None
    error: str | None = None
    pngs: list = field(default_factory=list)


def gimbal_file(path, orders=None, threshold: float = 10.0, plot: bool = False,
                force: bool = False) -> GimbalFileResult:
    """The gimbal findings of one file (``orders``: Euler orders, None for each channel's own;
    ``threshold``: the margin to lock that flags a channel, degrees), and with ``plot`` the PNG of
    each flagged one (drawn here, in the worker). Never raises for a bad input: it comes back
    as ``error``."""

    try:
        scene = load_checked(path, force=force)[0]
        findings = analyze(scene, orders, threshold)
    except TweenkitError as exc:
        return GimbalFileResult(Path(path), None, str(exc))
    pngs = []
    if plot:
        from tweenkit.report.html import figure_bytes, gimbal_curves

        pngs = [figure_bytes(gimbal_curves(scene, f.animation_index, f.where, f.order, lock_margin=threshold))
                for f in findings if f.flagged]
    return GimbalFileResult(Path(path), findings, None, pngs)


def gimbal_files(files, missing=(), *, runner, orders=None, threshold: float = 10.0, plot: bool = False,
                 force: bool = False, progress=None, each=None) -> list[GimbalFileResult]:
    """:func:`gimbal_file` over ``files`` on ``runner`` (a :class:`tweenkit.parallel.batch.Runner`),
    in path order, then one error result per ``missing`` input. ``each(result)`` is called as
    each result arrives (e.g. to write its plots and drop them, keeping a large batch's memory
    flat)."""
    work = partial(gimbal_file, orders=orders, threshold=threshold, plot=plot, force=force)

    def crashed(path, exc):
        return GimbalFileResult(Path(path), None, crash_message(path, exc))

    results = []
    for r in runner.imap(work, files, progress=progress, on_error=crashed):
        if each is not None:
            each(r)
        results.append(r)
    return results + [GimbalFileResult(Path(e.file), None, str(e)) for e in missing]
