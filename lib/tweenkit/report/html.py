"""One self-contained HTML page for ``check``, ``compare`` and ``gimbal`` results, with curves.

The page needs no network: the style sheet is inline, there is no script,
and every plot is embedded (a base64 PNG, or inline SVG). It has

* a summary of the run (what was asked, the totals, and how long it took);
* a table with one row per file;
* plots of the *worst* channels, worst first (``plot_top``, default
  :data:`DEFAULT_PLOT_TOP`): the source and the candidate rotation as Euler
  angles over time, with their keys marked; the angle between them over
  time; the margin to gimbal lock over time. The lock zone is shaded in all
  three: the middle angle within ``lock_margin`` of ±90° (a band), and the
  times when the source is that close to lock (columns);
* a table of every channel, worst first, linking to its plot when it has one
  (so 1,000 channels make 20 plots and one table).

Data flow: the report data of a command (``check``'s file results,
``compare``'s report, ``gimbal``'s findings) ranks the channels. The curves
of the top ones are sampled again from the scenes, densely
(:func:`tweenkit.model.sampling.dense_times`: every key, the midpoints, a 240 Hz
grid, plus the reported worst time), which needs the scenes; for a batch
that is one small per-file job (:func:`check_figures`,
:func:`gimbal_figures`) that reloads the file, repeats the in-memory
resample, samples the selected channels and draws their figures, and which
:mod:`tweenkit.parallel.batch` runs on the same workers as the batch itself. The
figures come back as HTML fragments; :func:`check_page`,
:func:`compare_page` and :func:`gimbal_page` assemble the page.

Conventions: degrees and seconds on the page; Euler order ``XYZ`` means X
first about fixed axes (``R = Rz·Ry·Rx``); a channel is shown in its
authored order (USD ``rotate*`` ops) when it has one, else in ``XYZ``
(``gimbal``: the order analysed). For order ``ABC`` the lock is at
``B = ±90°``.

matplotlib (Agg, through ``Figure`` and ``FigureCanvasAgg``: no pyplot, no
global state) is imported only to draw. The library never prints; writing
the page is the caller's job (atomically, :func:`write_page`).
"""
from __future__ import annotations

import base64
import io
import os
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from tweenkit import __version__
from tweenkit.budget import animation_where, check, dense_count
from tweenkit.extras import missing
from tweenkit.io import load
from tweenkit.io.files import write_atomically
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.measurement.gimbal import DEFAULTS as GIMBAL_DEFAULTS
from tweenkit.measurement.gimbal import authored_order, check_budget, lock_bands
from tweenkit.measurement.matching import (
    match_animations,
    node_map,
    tracks_in_reference_space,
)
from tweenkit.measurement.metrics import values_at
from tweenkit.measurement.ranking import severity_key, worst_first
from tweenkit.model.pose import channel_map
from tweenkit.model.sampling import dense_times
from tweenkit.model.track_grid import resample_track
from tweenkit.operations.resample import resample
from tweenkit.report.escape import Html
from tweenkit.report.escape import html as escape_html

#: Plots per page unless told otherwise; the other channels are listed in a table.
DEFAULT_PLOT_TOP = 20

#: Degrees: the middle angle this close to ±90° is shaded as the lock zone (gimbal's own margin).
LOCK_MARGIN_DEG = GIMBAL_DEFAULTS.margin_deg

#: A table stops after this many rows (the JSON and CSV reports list everything).
TABLE_MAX_ROWS = 5000

#: Figure size (inches) and resolution of a PNG plot.
FIGURE_SIZE = (9.6, 6.4)
FIGURE_DPI = 80

#: The error and margin axes reach this many times the curve's maximum; their labels sit in the
#: free band above it, so no label covers a curve.
ERROR_HEADROOM = 1.25

#: Keys are marked when a curve has at most this many (else the marks would hide the curve).
MAX_MARKED_KEYS = 600

IMAGE_FORMATS = ("png", "svg")


# curves ------------------------------------------------------------------------------------


@dataclass
class Curves:
    """The dense curves behind one plot. Degrees and seconds.

    ``source`` and ``candidate`` are Euler angles ``(T, 3)`` in ``order``'s
    sequence, unwrapped, the candidate on the same branch as the source;
    ``error`` is the rotation angle between them ``(T,)``; ``margin`` the
    source's distance from lock ``(T,)``. ``source_keys`` and
    ``candidate_keys`` index ``times`` at the key times.
    """

    order: str
    times: np.ndarray
    source: np.ndarray
    margin: np.ndarray
    source_keys: np.ndarray
    candidate: np.ndarray | None = None
    error: np.ndarray | None = None
    candidate_keys: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    lock_margin: float = LOCK_MARGIN_DEG
    source_label: str = "source"
    candidate_label: str = "resampled"
    error_label: str = "angle error"


def _key_indices(t: np.ndarray, keys) -> np.ndarray:
    keys = np.asarray(keys, dtype=np.float64).reshape(-1)
    if not keys.size or not t.size:
        return np.zeros(0, dtype=np.int64)
    idx = np.clip(np.searchsorted(t, keys), 0, len(t) - 1)
    return np.unique(idx[np.isclose(t[idx], keys, rtol=0, atol=1e-9)])


def _align(src: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """The candidate's Euler angles (radians) put next to the source's, sample by sample: of the
    candidate's two solutions, ``(a, b, c)`` and ``(a + π, π - b, c + π)``, each angle shifted by whole
    turns towards the source, the nearer. Where both are the same rotation away from lock, the two
    curves then coincide; near lock the split between first and last angle is arbitrary and they may not."""
    twin = cand + np.array([np.pi, 0.0, np.pi])
    twin[:, 1] = np.pi - cand[:, 1]
    seqs = [seq + 2 * np.pi * np.round((src - seq) / (2 * np.pi)) for seq in (cand, twin)]
    d = [np.abs(seq - src).sum(axis=1) for seq in seqs]
    return np.where((d[1] < d[0])[:, None], seqs[1], seqs[0])


def euler_curves(times, source_q, candidate_q=None, *, order: str = "XYZ", source_keys=(), candidate_keys=(),
                 lock_margin: float = LOCK_MARGIN_DEG, **labels) -> Curves:
    """:class:`Curves` from quaternion samples ``(T, 4)`` (x, y, z, w) at ``times`` (seconds)."""

    t = np.asarray(times, dtype=np.float64)
    q = Q.normalize(np.asarray(source_q, dtype=np.float64), return_mask=True)[0]
    src = E.decompose(q, order)
    cand = err = None
    if candidate_q is not None:
        c = Q.normalize(np.asarray(candidate_q, dtype=np.float64), return_mask=True)[0]
        cand = np.degrees(_align(src.angles, E.decompose(c, order).angles))
        err = np.degrees(Q.angle(q, c))
    return Curves(order=E.check_order(order), times=t, source=np.degrees(src.angles),
                  margin=np.degrees(src.margin), source_keys=_key_indices(t, source_keys),
                  candidate=cand, error=err, candidate_keys=_key_indices(t, candidate_keys),
                  lock_margin=float(lock_margin), **labels)


def _channel_order(scene, animation_index: int, node_index: int) -> str:

    for anim in scene.animations:
        if anim.index == animation_index:
            for ch in anim.channels:
                if ch.node == node_index and ch.path == "rotation":
                    try:
                        return authored_order(ch, scene.path) or "XYZ"
                    except Exception:  # noqa: BLE001  (an odd authored order: show XYZ)
                        return "XYZ"
    return "XYZ"


def rotation_curves(reference, candidate, animation_index: int, node_index: int, *, order: str | None = None,
                    lock_margin: float = LOCK_MARGIN_DEG, extra_times=()) -> Curves:
    """The reference and candidate rotation of one node in one animation, as :func:`tweenkit.measurement.metrics.measure`
    pairs them (animations by name, then index; nodes by index and name; a missing track is the rest pose).

    Sampled on the channel's own dense set over the whole animation's range, plus ``extra_times``
    (the report's worst time, so the plotted maximum is the reported one).
    """

    pair = next(((a, b) for a, b in match_animations(reference, candidate) if a.index == animation_index), None)
    if pair is None:
        raise LookupError(f"animation {animation_index} not in {reference.path}")
    a, b = pair
    ref_tracks = channel_map(a)
    cand_tracks = tracks_in_reference_space(b, node_map(reference, candidate))
    key = (node_index, "rotation")
    everything = [tr.times for tr in ref_tracks.values()] + [tr.times for tr in cand_tracks.values()]
    alltimes = np.concatenate([np.asarray(x, dtype=np.float64).reshape(-1) for x in everything]) \
        if everything else np.zeros(1)
    lo, hi = float(alltimes.min()), float(alltimes.max())
    own = [tr.times for tr in (ref_tracks.get(key), cand_tracks.get(key)) if tr is not None]
    extra = [np.asarray([x for x in extra_times if x is not None and lo <= x <= hi], dtype=np.float64)]

    n_t = dense_count(own + extra, start=lo, end=hi)
    check(reference.path, animation_where(a), 4 * n_t, f"plot of node {node_index}: up to {n_t:,} dense samples "
          "x (2 curves + 2 Euler decompositions)", "plot fewer channels (`plot_top`)", held=True)
    t = dense_times(own + extra, start=lo, end=hi)
    rv = values_at(reference, ref_tracks, key, t)
    cv = values_at(reference, cand_tracks, key, t)
    return euler_curves(t, rv, cv, order=order or _channel_order(reference, animation_index, node_index),
                        source_keys=ref_tracks[key].times if key in ref_tracks else (),
                        candidate_keys=cand_tracks[key].times if key in cand_tracks else (),
                        lock_margin=lock_margin)


def gimbal_curves(scene, animation_index: int, where: str, order: str, *,
                  lock_margin: float = LOCK_MARGIN_DEG) -> Curves:
    """One rotation channel (found by its ``where``) in ``order``, as :func:`tweenkit.measurement.gimbal.analyze` samples it.

    The candidate is what ``resample --method euler`` makes of the same keys
    (LINEAR samplers only; else there is none), and the error is how far it
    strays from the true curve.
    """

    anim = next((a for a in scene.animations if a.index == animation_index), None)
    ch = None if anim is None else next((c for c in anim.channels if c.where == where and c.path == "rotation"), None)
    if ch is None:
        raise LookupError(f"rotation channel {where or '?'} of animation {animation_index} not in {scene.path}")
    track = ch.track

    check_budget(scene.path, ch.where, track, 2)
    t = dense_times([track.times])
    q = Q.normalize(track.evaluate(t), return_mask=True)[0]
    cand = None
    if track.interpolation == "LINEAR":
        cand = resample_track(track, t, "euler", order)[0].values
    return euler_curves(t, q, cand, order=order, source_keys=track.times, lock_margin=lock_margin,
                        source_label="source (glTF slerp)", candidate_label="--method euler",
                        error_label="euler vs slerp")


# figures -----------------------------------------------------------------------------------


def figure(curves: Curves, fmt: str = "png", *, alt: str = "") -> str:
    """One plot as an HTML fragment: ``<img class="plot-img" src="data:image/png;base64,…">`` or inline ``<svg>``."""
    data = figure_bytes(curves, fmt)
    if fmt == "png":
        w, h = (int(round(x * FIGURE_DPI)) for x in FIGURE_SIZE)
        return (f'<img class="plot-img" width="{w}" height="{h}" alt="{_e(alt)}" '
                f'src="data:image/png;base64,{base64.b64encode(data).decode("ascii")}">')
    text = data.decode("utf-8")
    svg = text[text.index("<svg"):]
    return svg.replace("<svg ", f'<svg class="plot-img" role="img" aria-label="{_e(alt)}" ', 1)


#: matplotlib settings for every figure: reproducible SVG, simplified paths.
_RC = {"svg.hashsalt": "tweenkit", "svg.fonttype": "path", "path.simplify": True}


def _matplotlib():
    """matplotlib (imported here, lazily: it is the extra "plots" and costs ~0.5 s)."""
    try:
        import matplotlib
    except ImportError:
        raise missing("plots", "`html`") from None
    return matplotlib


def figure_bytes(curves: Curves, fmt: str = "png") -> bytes:
    """The one plot of Euler curves, error and lock margin (the lock zone shaded), as PNG or SVG
    bytes: the ``--html`` pages embed it, ``gimbal --plot`` writes it as a file."""
    if fmt not in IMAGE_FORMATS:
        raise ValueError(f"Expected fmt among {IMAGE_FORMATS}, got {fmt!r}.")
    with _matplotlib().rc_context(_RC):
        fig = draw_figure(curves)
        buf = io.BytesIO()
        if fmt == "png":
            fig.savefig(buf, format="png", metadata={"Software": None})
        else:
            fig.savefig(buf, format="svg", metadata={"Date": None})
    return buf.getvalue()


def draw_figure(curves: Curves):
    """The matplotlib ``Figure`` (on an Agg canvas, no pyplot) that :func:`figure_bytes` saves.

    Three axes sharing time (s): Euler angles (°) with the legend *above* the axes, the error (°)
    and the margin to lock (°). Each text label sits in a band above its curve's maximum
    (:data:`ERROR_HEADROOM`), so no legend or label covers a curve."""
    matplotlib = _matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazily, with matplotlib
    from matplotlib.figure import Figure

    c = curves
    with matplotlib.rc_context(_RC):
        fig = Figure(figsize=FIGURE_SIZE, dpi=FIGURE_DPI)
        FigureCanvasAgg(fig)
        ax_e, ax_err, ax_m = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.35, 1]})
        t = c.times
        thr = c.lock_margin
        locked = c.margin < thr
        for ax in (ax_e, ax_err, ax_m):
            if np.any(locked):
                ax.fill_between(t, 0, 1, where=locked, transform=ax.get_xaxis_transform(), color="tab:red",
                                alpha=0.10, lw=0, step="mid")
        curves_deg = [c.source] + ([c.candidate] if c.candidate is not None else [])
        lo = min(float(x.min()) for x in curves_deg)
        hi = max(float(x.max()) for x in curves_deg)
        # The bands are about the middle angle: only over the range it spans (at least ±90°).

        bands, b_lo, b_hi = lock_bands([x[:, 1] for x in curves_deg], thr)
        for i, (z0, z1) in enumerate(bands):
            ax_e.axhspan(z0, z1, color="tab:red", alpha=0.12, lw=0,
                         label=f"lock zone (middle angle within {thr:g}° of ±90°)" if i == 0 else None)
        names = ("first", "middle", "last")
        for n, axis in enumerate(c.order):
            colour = f"C{n}"
            ax_e.plot(t, c.source[:, n], color=colour, lw=1.5, label=f"{axis} ({names[n]}) {c.source_label}")
            if 0 < len(c.source_keys) <= MAX_MARKED_KEYS:
                ax_e.plot(t[c.source_keys], c.source[c.source_keys, n], "o", color=colour, ms=4, mfc="white",
                          mew=1.2, label="source keys" if n == 0 else None)
            if c.candidate is not None:
                ax_e.plot(t, c.candidate[:, n], color=colour, lw=1.0, ls="--", label=f"{axis} {c.candidate_label}")
                if 0 < len(c.candidate_keys) <= MAX_MARKED_KEYS:
                    ax_e.plot(t[c.candidate_keys], c.candidate[c.candidate_keys, n], "x", color=colour, ms=3.5,
                              mew=1.0, label=f"{c.candidate_label} keys" if n == 0 else None)
        ax_e.set_ylim(min(lo, b_lo) - 15, max(hi, b_hi) + 15)
        ax_e.set_ylabel(f"{c.order} Euler angle (°)")
        ax_e.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=7, frameon=False,
                    borderaxespad=0.2)
        if c.error is not None and len(c.error):
            i = int(np.argmax(c.error))
            ax_err.plot(t, c.error, color="tab:purple", lw=1.2)
            ax_err.fill_between(t, 0, c.error, color="tab:purple", alpha=0.15, lw=0)
            ax_err.plot([t[i]], [c.error[i]], "o", color="tab:red", ms=4)
            ax_err.set_ylim(0, max(float(c.error[i]) * ERROR_HEADROOM, 1e-6))
            error_label = f"{c.error_label}: max {c.error[i]:.4g}° at {t[i]:.4g} s (red dot)"
        else:
            error_label = c.error_label
            ax_err.text(0.5, 0.5, "no candidate curve", transform=ax_err.transAxes, ha="center", va="center",
                        fontsize=8, color="0.4")
        ax_err.set_ylabel("error (°)", fontsize=8)
        # The labels sit in the band above each curve's maximum (ERROR_HEADROOM), so none covers a curve.
        ax_err.text(0.005, 0.97, error_label, transform=ax_err.transAxes, ha="left", va="top", fontsize=7,
                    color="0.3")
        ax_m.plot(t, c.margin, color="k", lw=1.1)
        ax_m.axhspan(0, thr, color="tab:red", alpha=0.12, lw=0)
        ax_m.axhline(thr, color="tab:red", ls="--", lw=0.8)
        ax_m.set_ylim(0, 90 * ERROR_HEADROOM)   # the margin is at most 90°: its label above that
        ax_m.set_yticks([0, 30, 60, 90])
        ax_m.set_ylabel("margin (°)", fontsize=8)
        ax_m.text(0.005, 0.97, f"margin to lock (source); below {thr:g}° shaded", transform=ax_m.transAxes,
                  ha="left", va="top", fontsize=7, color="0.3")
        ax_m.set_xlabel("time (s)")
        for ax in (ax_e, ax_err, ax_m):
            ax.tick_params(labelsize=7)
            ax.grid(True, lw=0.3, alpha=0.5)
        # A fixed layout: tight_layout would cost a whole extra draw per figure.
        fig.subplots_adjust(left=0.085, right=0.985, top=0.855, bottom=0.075, hspace=0.13)
    return fig


def _figure_or_error(make, alt: str, fmt: str) -> str:
    try:
        return figure(make(), fmt, alt=alt)
    except Exception as exc:  # noqa: BLE001  (one missing plot does not lose the page)
        return f'<p class="plot-error">plot unavailable: {_e(type(exc).__name__)}: {_e(exc)}</p>'


# per-file figure jobs (module level: they run in batch workers) ------------------------------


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


def report_figures(reference, candidate, keys, *, fmt: str = "png", worst_times=None,
                   lock_margin: float = LOCK_MARGIN_DEG, progress=None) -> dict:
    """``{(animation_index, node_index): fragment}`` for two loaded scenes (``compare``);
    ``progress(done, total, key)`` after each figure (a figure takes ~0.1 s)."""
    worst_times = worst_times or {}
    out = {}
    for n, k in enumerate(keys):
        out[k] = _figure_or_error(lambda k=k: rotation_curves(reference, candidate, k[0], k[1],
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
        return {tuple(k[:2]): f'<p class="plot-error">plot unavailable: {_e(exc)}</p>' for k in keys}
    return report_figures(scene, new, [tuple(k[:2]) for k in keys], fmt=fmt, lock_margin=lock_margin,
                          worst_times={tuple(k[:2]): k[2] for k in keys if len(k) > 2})


def gimbal_figures(job, *, fmt: str = "png", lock_margin: float = LOCK_MARGIN_DEG) -> dict:
    """The figures of one file of a ``gimbal`` batch: ``job = (file, ((animation_index, where, order), …))``;
    ``{(animation_index, where, order): fragment}``. Never raises."""

    path, keys = job
    try:
        scene = load(path)
    except Exception as exc:  # noqa: BLE001
        return {tuple(k): f'<p class="plot-error">plot unavailable: {_e(exc)}</p>' for k in keys}
    return {tuple(k): _figure_or_error(lambda k=k: gimbal_curves(scene, k[0], k[1], k[2], lock_margin=lock_margin),
                                       f"animation {k[0]}, {k[1]}, {k[2]}", fmt)
            for k in keys}


def check_html_page(results, summary: dict, options, runner, *, plot_top: int = DEFAULT_PLOT_TOP,
                    progress=None) -> str:
    """The ``check --html`` page of ``results`` and their ``summary``: the worst ``plot_top``
    rotation channels drawn on ``runner``'s workers (a :class:`tweenkit.parallel.batch.Runner`),
    the rest in tables."""

    keys = plot_keys_check(check_ranking(results), plot_top)
    jobs = plot_jobs(keys, plots_per_job(runner.backend, len(keys), max(runner.jobs, runner.stats.workers)))
    done = runner.map(partial(check_figures, options=options), jobs, progress=progress, on_error=lambda job, exc: {})
    figures = {(f, *k): frag for (f, _), figs in zip(jobs, done) for k, frag in figs.items()}  # jobs may split a file
    return check_page(results, summary, figures, plot_top=plot_top, options=options, stats=runner.stats)


def gimbal_html_page(results, threshold: float, runner, *, plot_top: int = DEFAULT_PLOT_TOP, progress=None) -> str:
    """The ``gimbal --html`` page; the plots are drawn on ``runner``'s workers."""

    keys = plot_keys_gimbal(gimbal_ranking(results), plot_top)
    jobs = plot_jobs(keys, plots_per_job(runner.backend, len(keys), max(runner.jobs, runner.stats.workers)))
    done = runner.map(partial(gimbal_figures, lock_margin=threshold), jobs, progress=progress,
                      on_error=lambda job, exc: {})
    figures = {(f, *k): frag for (f, _), figs in zip(jobs, done) for k, frag in figs.items()}  # jobs may split a file
    return gimbal_page(results, threshold, figures, plot_top=plot_top, stats=runner.stats)


# rankings ----------------------------------------------------------------------------------


def check_ranking(results) -> list[tuple[str, dict]]:
    """Every channel of every readable file, worst first (:func:`tweenkit.measurement.ranking.worst_first`'s
    order, files by path within a tie); ``(file, channel)``."""

    rows = [(r.file, c) for r in results if r.status != "error" for c in r.channels]
    return sorted(rows, key=lambda fc: severity_key(fc[1], fc[0]))


def plot_keys_check(ranking, top: int) -> list[tuple]:
    """``(file, animation_index, node_index, worst_time)`` of the ``top`` worst rotation channels."""
    rot = [(f, c) for f, c in ranking if c["path"] == "rotation" and c["max_angle_deg"] is not None]
    return [(f, c["animation_index"], c["node_index"], c["worst_time"]) for f, c in rot[:max(0, int(top))]]


def gimbal_ranking(results) -> list[tuple]:
    """``(file, finding)`` for every channel and order, nearest to lock first."""
    rows = [(str(path), f) for path, fs, _ in results if fs for f in fs]
    return sorted(rows, key=lambda r: (r[1].min_margin_deg, r[0], r[1].animation_index, r[1].node_index,
                                       r[1].where, r[1].order))


def plot_keys_gimbal(ranking, top: int) -> list[tuple]:
    """``(file, animation_index, where, order)`` of the ``top`` channels nearest to lock."""
    return [(f, x.animation_index, x.where, x.order) for f, x in ranking[:max(0, int(top))]]


# the page ----------------------------------------------------------------------------------

_CSS = """
:root { color-scheme: light; --fg: #1d2125; --muted: #5f6b76; --line: #d8dee4; --bg-alt: #f6f8fa;
        --ok: #1a7f37; --bad: #cf222e; --err: #8250df; --warn: #9a6700; }
* { box-sizing: border-box; }
body { margin: 0 auto; max-width: 1500px; padding: 24px 32px 64px; font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto,
       "Helvetica Neue", Arial, sans-serif; color: var(--fg); background: #fff; }
h1 { font-size: 22px; margin: 0 0 4px; } h2 { font-size: 17px; margin: 32px 0 8px;
     border-bottom: 1px solid var(--line); padding-bottom: 4px; }
p.sub, p.note { color: var(--muted); margin: 4px 0; }
dl.summary { display: grid; grid-template-columns: max-content auto; gap: 2px 16px; margin: 12px 0; }
dl.summary dt { color: var(--muted); } dl.summary dd { margin: 0; font-variant-numeric: tabular-nums; }
table { border-collapse: collapse; width: 100%; font-size: 12.5px; }
th, td { border-bottom: 1px solid var(--line); padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: var(--bg-alt); position: sticky; top: 0; font-weight: 600; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tbody tr:nth-child(even) { background: #fbfcfd; }
td.file { overflow-wrap: anywhere; min-width: 16em; }
nav.toc { margin: 8px 0 0; font-size: 13px; } nav.toc a { margin-right: 14px; }
.badge { display: inline-block; padding: 0 6px; border-radius: 8px; font-size: 11.5px; font-weight: 600;
         color: #fff; }
.passed, .ok { background: var(--ok); } .failed, .flagged { background: var(--bad); }
.error { background: var(--err); } .warning { background: var(--warn); } .info { background: var(--muted); }
.scroll { overflow-x: auto; }
.plots { display: flex; flex-direction: column; gap: 24px; }
figure.plot { margin: 0; border: 1px solid var(--line); border-radius: 6px; padding: 8px 12px; max-width: 820px; }
figure.plot figcaption { font-size: 13px; margin-bottom: 6px; }
figure.plot figcaption .rank { font-weight: 700; margin-right: 6px; }
.plot-img { display: block; max-width: 100%; height: auto; }
p.plot-error { color: var(--bad); }
"""


def _e(x) -> Html:
    """``x`` as HTML text (:func:`tweenkit.report.escape.html`); :class:`Html` passes as it is."""
    return escape_html(x)


def _num(v, digits: int = 4) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        return f"{float(v):.{digits}g}"
    except (TypeError, ValueError):
        return _e(v)


def _namer(files):
    """``(folder, name)``: the folder all ``files`` share (or ``""``), and a function giving a file's
    HTML relative to it (the full path in its tooltip)."""

    files = [str(f) for f in files]
    root = ""
    try:
        if files:
            root = os.path.commonpath([os.path.dirname(f) or "." for f in files])
    except ValueError:  # absolute and relative paths mixed
        root = ""
    if root in (".", os.sep):
        root = ""

    def name(f) -> str:
        f = str(f)
        rel = os.path.relpath(f, root) if root and not os.path.relpath(f, root).startswith("..") else f
        return Html(f'<span title="{_e(f)}">{_e(rel)}</span>') if rel != f else _e(f)

    return root, name


def _angle(v) -> str:
    """An angle with its degree sign, or "–" alone when nothing was measured."""
    return "–" if v is None else f"{_num(v)}°"


#: The weight columns of a channel table (absolute morph-target weights; "–" on other paths).
WEIGHT_COLUMNS = ("max_weight_error", "mean_weight_error", "rms_weight_error", "worst_target")


def _weight_cells(c: dict) -> list[str]:
    return [_num(c.get(k)) for k in WEIGHT_COLUMNS]


def _weight_headers() -> list:
    return [Column("max weight", True), Column("mean weight", True), Column("rms weight", True),
            Column("target", True)]


def _worst_weight(s: dict) -> str:
    """The summary's worst weights channel, or "–"."""
    w = s.get("worst_weight")
    if s.get("max_weight_error") is None or not w:
        return "–"
    return _e(f"{_num(s['max_weight_error'])} ({w['animation']} / {w['node']} target {w['target']} "
              f"at {_num(w['time'])} s)")


def _deg(v) -> str:
    """Degrees for people (as the text report): whole degrees from 10° up, else two decimals."""
    if v is None:
        return "–"
    v = float(v)
    return f"{v:.0f}" if abs(v) >= 10 else f"{v:.2f}"


def _badge(status: str) -> Html:
    return Html(f'<span class="badge {_e(status)}">{_e(status)}</span>')


@dataclass
class Column:
    title: str
    numeric: bool = False


def table(columns, rows, *, css: str = "", max_rows: int = TABLE_MAX_ROWS, more: str = "") -> str:
    """An HTML table; ``rows`` are lists of cells: text, escaped here, or :class:`Html` (markup
    tweenkit built, taken as it is). Rows past ``max_rows`` are left out with a note (``more`` says
    where to find them)."""
    cols = [c if isinstance(c, Column) else Column(c) for c in columns]
    head = "".join(f'<th class="num">{_e(c.title)}</th>' if c.numeric else f"<th>{_e(c.title)}</th>" for c in cols)
    body = []
    rows = list(rows)
    for r in rows[:max_rows]:
        cells = []
        for c, v in zip(cols, r):
            v = _e(v)
            cls = "num" if c.numeric else ("file" if c.title in ("file", "reference", "candidate") else "")
            cells.append(f'<td class="{cls}">{v}</td>' if cls else f"<td>{v}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    note = ""
    if len(rows) > max_rows:
        note = f'<p class="note">… {len(rows) - max_rows} more row(s) not shown{"; " + _e(more) if more else ""}.</p>'
    return (f'<div class="scroll"><table class="{_e(css)}"><thead><tr>{head}</tr></thead><tbody>'
            + "".join(body) + "</tbody></table></div>" + note)


def _summary(items) -> str:
    """``items``: ``(term, value)``, the value text or :class:`Html` (as :func:`table`'s cells)."""
    return '<dl class="summary">' + "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items) + "</dl>"


def _stats_text(stats) -> str:
    if stats is None:
        return "–"
    if hasattr(stats, "where"):
        return _e(f"{stats.elapsed:.1f} s {stats.where}")
    return _e(stats)


def page(title: str, subtitle: str, summary_items, sections) -> str:
    """The whole document: a title, a summary list and ``(heading, html)`` sections."""

    shown = [(h, body) for h, body in sections if body]
    ids = [f"s{n}" for n in range(1, len(shown) + 1)]
    parts = [f'<section id="{i}"><h2>{_e(h)}</h2>{body}</section>' for i, (h, body) in zip(ids, shown)]
    toc = '<nav class="toc">' + "".join(f'<a href="#{i}">{_e(h)}</a>' for i, (h, _) in zip(ids, shown)) + "</nav>"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<meta name=\"generator\" content=\"tweenkit {_e(__version__)}\">"
            f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>"
            f"<header><h1>{_e(title)}</h1><p class=\"sub\">{_e(subtitle)}</p>{_summary(summary_items)}{toc}</header>"
            + "".join(parts) + "</body></html>\n")


def _plot_section(entries) -> str:
    """``entries``: ``(anchor, caption_html, fragment)``."""
    if not entries:
        return ""
    figs = [f'<figure class="plot" id="{_e(a)}"><figcaption>{cap}</figcaption>{frag}</figure>'
            for a, cap, frag in entries]
    return '<div class="plots">' + "".join(figs) + "</div>"


def _plot_link(anchor: str | None) -> Html:
    return Html(f'<a href="#{_e(anchor)}">plot</a>' if anchor else "")


# check -------------------------------------------------------------------------------------


def check_page(results, summary: dict, figures: dict | None = None, *, plot_top: int = DEFAULT_PLOT_TOP,
               options=None, stats=None) -> str:
    """The page of a ``check`` batch. ``figures``: ``{(file, animation_index, node_index): fragment}``
    (from :func:`check_figures`); channels without one are in the table only."""
    figures = figures or {}
    ranking = check_ranking(results)
    keys = plot_keys_check(ranking, plot_top)
    anchors = {k[:3]: f"plot-{n}" for n, k in enumerate(keys, 1)}
    opts = ""
    if options is not None:
        opts = (f"--fps {options.resample.fps:g} --method {options.resample.method} --max-angle "
                f"{'off' if options.max_angle_deg is None else format(options.max_angle_deg, 'g')}"
                + (f" --max-distance {options.max_distance:g}" if options.max_distance is not None else "")
                + (f" --max-weight {options.max_weight:g}" if getattr(options, "max_weight", None) is not None else "")
                + (" --strict" if options.strict else ""))
    root, name = _namer([r.file for r in results])
    items = [("files", f"{summary['files']}: {summary['passed']} passed, {summary['failed']} failed, "
                       f"{summary['errors']} error(s)")] + ([("folder", _e(root))] if root else []) + [
             ("max angle error", _angle(summary.get("max_angle_deg"))),
             ("max weight error", _num(summary.get("max_weight_error"))),
             ("channels", str(len(ranking))), ("settings", _e(opts) or "–"), ("run", _stats_text(stats))]
    file_rows = []
    for r in results:
        s = r.summary or {}
        rot = [c for c in r.channels if c["path"] == "rotation"]
        worst = s.get("worst")
        errs = sum(f.severity == "error" for f in r.findings)
        warns = sum(f.severity == "warning" for f in r.findings)
        file_rows.append([name(r.file), _badge(r.status), str(len(r.animations)), str(len(r.channels)), str(len(rot)),
                          _num(s.get("max_angle_deg")),
                          _e(f"{worst['animation']} / {worst['node']} at {_num(worst['time'])} s") if worst else "–",
                          _num(s.get("max_distance")), _num(s.get("max_weight_error")), f"{errs} / {warns}",
                          _e(r.error or "")])
    files_html = table(["file", "status", "animations", Column("channels", True), Column("rotations", True),
                        Column("max °", True), "worst", Column("max distance", True), Column("max weight", True),
                        Column("errors / warnings", True), "error"], file_rows, css="files")
    finding_rows = [[name(r.file), _badge(f.severity), _e(f.code), _e(f.message)]
                    for r in results for f in r.findings]
    findings_html = table(["file", "severity", "code", "message"], finding_rows, css="findings",
                          more="--format json lists them all") if finding_rows else ""
    entries = []
    for n, k in enumerate(keys, 1):
        f, c = next((f, c) for f, c in ranking if (f, c["animation_index"], c["node_index"]) == k[:3]
                    and c["path"] == "rotation")
        cap = (f'<span class="rank">{n}.</span>{name(f)} · {_e(c["animation"])} · {_e(c["node"])} rotation: '
               f'max {_num(c["max_angle_deg"])}° at {_num(c["worst_time"])} s, mean {_num(c["mean_angle_deg"])}°, '
               f'{c["keys_in"]} → {c["keys_out"]} keys')
        entries.append((anchors[k[:3]], cap, figures.get(k[:3], '<p class="plot-error">plot unavailable</p>')))
    chan_rows = []
    for n, (f, c) in enumerate(ranking, 1):
        a = anchors.get((f, c["animation_index"], c["node_index"])) if c["path"] == "rotation" else None
        chan_rows.append([str(n), name(f), _e(c["animation"]), _e(c["node"]), _e(c["path"]),
                          f'{c["keys_in"]} → {c["keys_out"]}', _num(c["max_angle_deg"]), _num(c["mean_angle_deg"]),
                          _num(c["rms_angle_deg"]), _num(c["worst_time"]), _num(c.get("max_distance")),
                          _num(c.get("max_value_error")), *_weight_cells(c), _plot_link(a)])
    chans_html = table([Column("#", True), "file", "animation", "node", "path", Column("keys", True),
                        Column("max °", True), Column("mean °", True), Column("rms °", True), Column("worst s", True),
                        Column("max distance", True), Column("max value error", True), *_weight_headers(), ""],
                       chan_rows,
                       css="channels", more="--format json lists every channel")
    return page("tweenkit check", "resampled in memory and measured against the source curves; "
                "angles in degrees, times in seconds, morph-target weights absolute", items,
                [(f"Worst {len(entries)} rotation channel(s)", _plot_section(entries)), ("Files", files_html),
                 ("All channels, worst first", chans_html), ("Findings", findings_html)])


# compare -----------------------------------------------------------------------------------


def compare_page(report: dict, figures: dict | None = None, *, plot_top: int = DEFAULT_PLOT_TOP, stats=None) -> str:
    """The page of ``compare`` (a report's ``to_dict()``); ``figures``: ``{(animation_index, node_index): fragment}``."""
    figures = figures or {}
    chans = worst_first(report["channels"])
    rot = [c for c in chans if c["path"] == "rotation" and c["max_angle_deg"] is not None][:max(0, int(plot_top))]
    anchors = {(c["animation_index"], c["node_index"]): f"plot-{n}" for n, c in enumerate(rot, 1)}
    s = report["summary"]
    items = [("reference", _e(report["reference"])), ("candidate", _e(report["candidate"])),
             ("channels", str(s["channels"])), ("max angle error", _angle(s["max_angle_deg"])),
             ("max distance", _num(s["max_distance"])), ("max weight error", _worst_weight(s)),
             ("max skinned-vertex error", _num(s.get("max_vertex_error"))), ("run", _stats_text(stats))]
    worst = s.get("worst")
    files_html = table(["reference", "candidate", Column("channels", True), Column("max °", True), "worst",
                        Column("max distance", True), Column("max vertex error", True), Column("max weight", True)],
                       [[_e(report["reference"]), _e(report["candidate"]), str(s["channels"]),
                         _num(s["max_angle_deg"]),
                         _e(f"{worst['animation']} / {worst['node']} at {_num(worst['time'])} s") if worst else "–",
                         _num(s["max_distance"]), _num(s.get("max_vertex_error")),
                         _num(s.get("max_weight_error"))]], css="files")
    skins_html = table(["animation", "node", Column("skin", True), Column("vertices", True),
                        Column("max vertex error", True), Column("at s", True)],
                       [[_e(k["animation"]), _e(k["node"]), str(k["skin"]), str(k["vertices"]),
                         _num(k["max_vertex_error"]), _num(k["time"])] for k in report.get("skins", [])],
                       css="skins") if report.get("skins") else ""
    entries = []
    for n, c in enumerate(rot, 1):
        k = (c["animation_index"], c["node_index"])
        cap = (f'<span class="rank">{n}.</span>{_e(c["animation"])} · {_e(c["node"])} rotation: '
               f'max {_num(c["max_angle_deg"])}° at {_num(c["worst_time"])} s, mean {_num(c["mean_angle_deg"])}°, '
               f'{c["keys_in"]} → {c["keys_out"]} keys')
        entries.append((anchors[k], cap, figures.get(k, '<p class="plot-error">plot unavailable</p>')))
    rows = [[str(n), _e(c["animation"]), _e(c["node"]), _e(c["path"]), f'{c["keys_in"]} → {c["keys_out"]}',
             _num(c["max_angle_deg"]), _num(c["mean_angle_deg"]), _num(c["rms_angle_deg"]), _num(c["worst_time"]),
             _num(c["max_distance"]), _num(c["shell_distance"], 3), _num(c.get("max_value_error")),
             *_weight_cells(c), _plot_link(anchors.get((c["animation_index"], c["node_index"])) if c["path"] == "rotation" else None)]
            for n, c in enumerate(chans, 1)]
    chans_html = table([Column("#", True), "animation", "node", "path", Column("keys", True), Column("max °", True),
                        Column("mean °", True), Column("rms °", True), Column("worst s", True),
                        Column("max distance", True), Column("shell", True), Column("max value error", True),
                        *_weight_headers(), ""],
                       rows, css="channels", more="--format json lists every channel")
    return page("tweenkit compare", "the candidate's curves as a player evaluates them, against the reference's; "
                "angles in degrees, times in seconds, morph-target weights absolute", items,
                [(f"Worst {len(entries)} rotation channel(s)", _plot_section(entries)), ("Files", files_html),
                 ("All channels, worst first", chans_html), ("Skinned meshes", skins_html),
                 ("Channels without a counterpart (not measured)", _unmatched_table(report.get("unmatched") or []))])


def _unmatched_table(rows: list[dict]) -> str:
    """The channels :func:`tweenkit.measurement.matching.unmatched_channels` found, or a line saying
    every channel met its counterpart."""
    if not rows:
        return "<p>none: every channel met its counterpart</p>"
    return table(["side", "animation", "node", "path", "where", "why", "ignored"],
                 [[r["side"], r["animation"], r["node"], r["path"], r["where"], r["reason"],
                   "yes" if r.get("ignored") else ""] for r in rows], css="channels")


# gimbal ------------------------------------------------------------------------------------


def gimbal_page(results, threshold: float, figures: dict | None = None, *, plot_top: int = DEFAULT_PLOT_TOP,
                stats=None) -> str:
    """The page of a ``gimbal`` batch. ``results``: ``(path, findings or None, error or None)`` as the
    command collects them; ``figures``: ``{(file, animation_index, where, order): fragment}``."""
    figures = figures or {}
    ranking = gimbal_ranking(results)
    keys = plot_keys_gimbal(ranking, plot_top)
    anchors = {k: f"plot-{n}" for n, k in enumerate(keys, 1)}
    flagged = sum(f.flagged for _, f in ranking)
    orders = sorted({f.order for _, f in ranking})
    readable = sum(1 for _, fs, e in results if e is None)
    root, name = _namer([p for p, _, _ in results])
    items = [("files", f"{readable} readable, {len(results) - readable} unreadable")] + (
        [("folder", _e(root))] if root else []) + [
             ("channels × orders", f"{len(ranking)}: {flagged} flagged (margin < {threshold:g}°)"),
             ("orders", _e(", ".join(orders)) or "–"), ("run", _stats_text(stats))]
    file_rows = []
    for path, fs, err in results:
        if err is not None:
            file_rows.append([name(path), _badge("error"), "0", "0", "–", "–", _e(" ".join(str(err).split()))])
            continue
        w = min(fs, key=lambda f: f.min_margin_deg, default=None)
        n_flag = sum(f.flagged for f in fs)
        file_rows.append([name(path), _badge("flagged" if n_flag else "ok"), str(len(fs)), str(n_flag),
                          _deg(w.min_margin_deg) if w else "–",
                          _e(f"{w.animation} / {w.node} {w.order} at {_num(w.worst_time)} s") if w else "–", ""])
    files_html = table(["file", "status", Column("channels × orders", True), Column("flagged", True),
                        Column("min margin °", True), "worst", "error"], file_rows, css="files")
    entries = []
    for n, k in enumerate(keys, 1):
        path, f = ranking[n - 1]
        cap = (f'<span class="rank">{n}.</span>{name(path)} · {_e(f.animation)} · {_e(f.node)} · {_e(f.order)}: '
               f'min margin {_deg(f.min_margin_deg)}° at {_num(f.worst_time)} s'
               + (f' {_badge("flagged")}' if f.flagged else "")
               + f'; best order {_e(f.recommended_order)} (margin {_deg(f.recommended_margin_deg)}°)'
               + (f'; --method euler strays {_deg(f.euler_vs_slerp_deg)}°' if f.euler_method_applies else
                  f"; {_e(f.interpolation)} sampler: --method euler does not apply"))
        entries.append((anchors[k], cap, figures.get(k, '<p class="plot-error">plot unavailable</p>')))
    rows = []
    for n, (path, f) in enumerate(ranking, 1):
        k = (path, f.animation_index, f.where, f.order)
        below = ", ".join(f"{_num(a)}–{_num(b)} s" for a, b in f.intervals[:4]) + (
            f", … (+{len(f.intervals) - 4})" if len(f.intervals) > 4 else "")
        rows.append([str(n), name(path), _e(f.animation), _e(f.node), _e(f.order), _deg(f.min_margin_deg),
                     _num(f.worst_time), _badge("flagged") if f.flagged else "", _e(below), str(len(f.euler_flips)),
                     _deg(f.euler_vs_slerp_deg) if f.euler_method_applies else "n/a",
                     _e(f"{f.recommended_order} ({_deg(f.recommended_margin_deg)}°)"), _plot_link(anchors.get(k))])
    chans_html = table([Column("#", True), "file", "animation", "node", "order", Column("min margin °", True),
                        Column("at s", True), "flagged", f"below {threshold:g}°", Column("flips", True),
                        Column("euler vs slerp °", True), "best order", ""], rows, css="channels",
                       more="--format json lists every channel")
    return page("tweenkit gimbal", "distance of each rotation channel from gimbal lock once written as Euler "
                "angles (XYZ: X first, fixed axes); degrees and seconds", items,
                [(f"Nearest {len(entries)} channel(s) to lock", _plot_section(entries)), ("Files", files_html),
                 ("All channels, nearest to lock first", chans_html)])


def write_page(text: str, path) -> Path:
    """Write the page atomically (a temporary file in the target folder, renamed into place)."""

    write_atomically([(Path(path), text.encode("utf-8"))])
    return Path(path)
