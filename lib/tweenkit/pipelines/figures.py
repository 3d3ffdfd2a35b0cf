"""The plots of the ``--html`` pages: which channels, their curves computed, drawn, on the batch's workers.

The pipeline owns the figure jobs; the report only draws and assembles. A
page plots the channels :mod:`tweenkit.report.ranking` ranks first. For
a batch, the plots of one file are one small job (:func:`check_figures`,
:func:`gimbal_figures`, module level so that :mod:`tweenkit.parallel.batch`
runs them on the same workers as the batch itself, processes or Dask): it
reloads the file (``check``: and repeats its in-memory resample), computes
the dense curves of the selected channels
(:mod:`tweenkit.measurement.plot_curves`) and draws them
(:func:`tweenkit.report.figure.figure`). The figures come back as HTML
fragments keyed by channel, and :mod:`tweenkit.report.html` puts them on the
page, which :func:`write_page` writes atomically.

A figure that cannot be made (the file unreadable by now, a budget, a
missing extra) becomes a "plot unavailable" fragment saying why: one
missing plot does not lose the page. Units: degrees and seconds on the page.
"""
from __future__ import annotations

from functools import partial
from pathlib import Path

from tweenkit.io import load
from tweenkit.io.files.atomic import write_atomically
from tweenkit.measurement.plot_curves import LOCK_MARGIN_DEG, gimbal_curves, rotation_curves
from tweenkit.report.ranking import DEFAULT_PLOT_TOP, check_ranking, gimbal_ranking, plot_keys_check, plot_keys_gimbal
from tweenkit.operations.resample import resample
from tweenkit.report.figure import figure, unavailable
from tweenkit.report.html import check_page, gimbal_page


def _drawn(make, alt: str, fmt: str) -> str:
    """``make()``'s curves drawn as a page fragment, or the reason there is none."""
    try:
        return figure(make(), fmt, alt=alt)
    except Exception as exc:  # noqa: BLE001  (one missing plot does not lose the page)
        return unavailable(f"{type(exc).__name__}: {exc}")


def plot_jobs(keys, per_job: int | None = None) -> list[tuple[str, tuple]]:
    """``[(file, (rest of key, …)), …]`` sorted by file, from keys ``(file, …)``: one job per file, or
    with ``per_job`` at most that many plots per job (a file with many of the worst channels is then
    drawn by several workers, each loading it again)."""
    by_file: dict[str, list] = {}
    for k in keys:
        by_file.setdefault(k[0], []).append(tuple(k[1:]))
    step = max(1, int(per_job)) if per_job else None
    out = []
    for f in sorted(by_file):
        ks = by_file[f]
        for lo in range(0, len(ks), step or len(ks)):
            out.append((f, tuple(ks[lo:lo + (step or len(ks))])))
    return out


def plots_per_job(backend: str, plots: int, workers: int) -> int | None:
    """How many plots one figure job draws: all of a file's in this process; spread over the workers
    otherwise (each job reloads its file, so not fewer than 2)."""
    if backend == "serial" or workers <= 1:
        return None
    return max(2, -(-plots // (2 * workers)))


def pair_figures(reference, candidate, keys, *, fmt: str = "png", worst_times=None,
                   lock_margin: float = LOCK_MARGIN_DEG, progress=None) -> dict:
    """``{(animation_index, node_index): fragment}`` for two loaded scenes (``compare``);
    ``progress(done, total, key)`` after each figure (a figure takes ~0.1 s)."""
    worst_times = worst_times or {}
    out = {}
    for n, k in enumerate(keys):
        out[k] = _drawn(lambda k=k: rotation_curves(reference, candidate, k[0], k[1],
                                                              lock_margin=lock_margin,
                                                              extra_times=[worst_times.get(k)]),
                                  f"animation {k[0]}, node {k[1]}", fmt)
        if progress is not None:
            progress(n + 1, len(keys), k)
    return out


def check_figures(job, options, *, fmt: str = "png", lock_margin: float = LOCK_MARGIN_DEG) -> dict:
    """The figures of one file of a ``check`` batch: ``job = (file, ((animation_index, node_index,
    worst_time), …))``; repeats ``check_file``'s load and in-memory resample with ``options`` (its
    :class:`~tweenkit.pipelines.check.CheckOptions`). Never raises: a file that cannot be read any
    more gives error fragments."""
    path, keys = job
    try:
        scene = load(path)
        new, _ = resample(scene, options.resample)
    except Exception as exc:  # noqa: BLE001
        return {tuple(k[:2]): unavailable(exc) for k in keys}
    return pair_figures(scene, new, [tuple(k[:2]) for k in keys], fmt=fmt, lock_margin=lock_margin,
                          worst_times={tuple(k[:2]): k[2] for k in keys if len(k) > 2})


def gimbal_figures(job, *, fmt: str = "png", lock_margin: float = LOCK_MARGIN_DEG) -> dict:
    """The figures of one file of a ``gimbal`` batch: ``job = (file, ((animation_index, where, order), …))``;
    ``{(animation_index, where, order): fragment}``. Never raises."""

    path, keys = job
    try:
        scene = load(path)
    except Exception as exc:  # noqa: BLE001
        return {tuple(k): unavailable(exc) for k in keys}
    return {tuple(k): _drawn(lambda k=k: gimbal_curves(scene, k[0], k[1], k[2], lock_margin=lock_margin),
                                       f"animation {k[0]}, {k[1]}, {k[2]}", fmt)
            for k in keys}


def check_html_page(results, summary: dict, options, runner, *, plot_top: int = DEFAULT_PLOT_TOP,
                    progress=None, wording=None) -> str:
    """The ``check --html`` page of ``results`` and their ``summary``: the worst ``plot_top``
    rotation channels drawn on ``runner``'s workers (a :class:`tweenkit.parallel.batch.Runner`),
    the rest in tables."""

    keys = plot_keys_check(check_ranking(results), plot_top)
    jobs = plot_jobs(keys, plots_per_job(runner.backend, len(keys), max(runner.jobs, runner.stats.workers)))
    done = runner.map(partial(check_figures, options=options), jobs, progress=progress, on_error=lambda job, exc: {})
    figures = {(f, *k): frag for (f, _), figs in zip(jobs, done) for k, frag in figs.items()}  # jobs may split a file
    return check_page(results, summary, figures, plot_top=plot_top, options=options, stats=runner.stats,
                      wording=wording)


def gimbal_html_page(results, threshold: float, runner, *, plot_top: int = DEFAULT_PLOT_TOP, progress=None,
                     wording=None) -> str:
    """The ``gimbal --html`` page; the plots are drawn on ``runner``'s workers."""

    keys = plot_keys_gimbal(gimbal_ranking(results), plot_top)
    jobs = plot_jobs(keys, plots_per_job(runner.backend, len(keys), max(runner.jobs, runner.stats.workers)))
    done = runner.map(partial(gimbal_figures, lock_margin=threshold), jobs, progress=progress,
                      on_error=lambda job, exc: {})
    figures = {(f, *k): frag for (f, _), figs in zip(jobs, done) for k, frag in figs.items()}  # jobs may split a file
    return gimbal_page(results, threshold, figures, plot_top=plot_top, stats=runner.stats, wording=wording)


def write_page(text: str, path) -> Path:
    """Write the page atomically (a temporary file in the target folder, renamed into place)."""

    write_atomically([(Path(path), text.encode("utf-8"))])
    return Path(path)
