"""``tweenkit compare``: load both files as every command loads, measure the candidate against
the reference, and optionally build the ``--html`` page of the worst rotation channels."""
from __future__ import annotations

import fnmatch
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from tweenkit.io.usd.read import every_clip
from tweenkit.measurement.metrics import geometry_notes, measure
from tweenkit.report.ranking import plot_channels_compare
from tweenkit.parallel.batch import BatchStats
from tweenkit.errors import UsageError
from tweenkit.pipelines.figures import pair_figures, write_page
from tweenkit.pipelines.request import Request
from tweenkit.operations.repair import repair_notes
from tweenkit.pipelines.inputs import load_checked
from tweenkit.report.html import compare_page
from tweenkit.report.ranking import DEFAULT_PLOT_TOP
from tweenkit.pipelines.thresholds import Thresholds
from tweenkit.values import strings


def _patterns(value, name: str) -> tuple[str, ...]:
    return tuple(strings(value, name, "node names or patterns"))


@dataclass(frozen=True)
class CompareOptions(Thresholds):
    """Every knob of :func:`compare_files`; :data:`COMPARE_DEFAULTS` holds the defaults.

    ================  =======  ====================================================
    knob              default  meaning
    ================  =======  ====================================================
    shell_distance    None     virtual-vertex distance, **scene units**; ``None``:
                               each node's own size
    max_angle_deg     None     over this many **degrees** of angle error is a finding
                               (0 to 180); ``None``: no limit
    max_distance      None     over this world-space error (scene units) is a finding
    max_weight        None     over this morph-target weight error (absolute) is a finding
    ignore_unmatched  ()       nodes (names or fnmatch patterns) whose channels may
                               lack a counterpart without being a finding
    ================  =======  ====================================================
    """

    ignore_unmatched: tuple = ()

    #: How each field is validated (:func:`tweenkit.values.validated`); the limits as
    #: :class:`~tweenkit.pipelines.thresholds.Thresholds` checks them.
    CHECKS: ClassVar[dict] = {**Thresholds.CHECKS, "ignore_unmatched": _patterns}

    def exceeded(self, summary: dict) -> bool:
        """Whether a figure of a report's ``summary`` is over its limit (:meth:`over`)."""
        return bool(self.over(summary))

    def over(self, summary: dict) -> list[tuple[str, float, str, float]]:
        """The figures of a report's ``summary`` over their limits, as ``(figure, value, field,
        limit)``: ``max_angle_deg``, ``max_distance``, ``max_weight_error`` (the report's names)
        against ``max_angle_deg``, ``max_distance``, ``max_weight``; a figure nothing measured
        (None) is over no limit."""
        limits = {"max_angle_deg": "max_angle_deg", "max_distance": "max_distance", "max_weight_error": "max_weight"}
        return [(name, summary[name], f, getattr(self, f)) for name, f in limits.items()
                if getattr(self, f) is not None and summary.get(name) is not None and summary[name] > getattr(self, f)]


COMPARE_DEFAULTS = CompareOptions()


@dataclass
class Compared:
    """What :func:`compare_files` measured: the report as data (``Report.to_dict()``), the HTML
    page (or None) and the number of plots on it; from :func:`run`, the page's file too."""

    data: dict
    page: str | None = None
    plots: int = 0
    #: notes on how it was measured (e.g. Draco meshes sized from POSITION min/max), one line each
    notes: list = field(default_factory=list)
    #: where :func:`run` wrote the page (the request's ``html``), or None
    written: Path | None = None


def run(request: Request, progress=None) -> Compared:
    """The compare pipeline (:func:`tweenkit.pipelines.request.run`): ``request.inputs`` are
    the reference and the candidate; with ``request.html`` the page is written there
    (``progress("plots")``: a callback after each plot)."""
    if len(request.inputs) != 2:
        raise UsageError(f"Expected two inputs (the reference and the candidate), got {len(request.inputs)}")
    request.guard()
    task = (progress or (lambda stage: None))("plots") if request.html is not None else None
    reference, candidate = request.inputs
    done = compare_files(reference, candidate, request.options, force=request.loading.force,
                         html=request.html is not None,
                         plot_top=request.plot_top,
                         progress=task)
    if done.page is not None:
        done.written = write_page(done.page, request.html)
    return done


def compare_files(reference, candidate, options: CompareOptions = COMPARE_DEFAULTS, *, force: bool = False,
                  html: bool = False, plot_top: int = DEFAULT_PLOT_TOP, progress=None) -> Compared:
    """Measure ``candidate`` against ``reference`` (angles, shell distance in scene units, skinned
    vertices) under ``options``; with ``html``, also the page with the worst ``plot_top`` rotation
    channels drawn (``progress(done, total, item)`` after each plot). Channels without a
    counterpart are listed in ``data["unmatched"]``; those of nodes matching a pattern of
    ``options.ignore_unmatched`` (fnmatch, on the node's name) are marked ``ignored`` and not
    counted in ``summary["unmatched"]``. Animations without a counterpart are in
    ``data["unmatched_animations"]``, ``ignored`` when all their channels are, and counted in
    ``summary["unmatched_animations"]``. Whether the result is over the limits is
    :meth:`CompareOptions.exceeded` of ``data["summary"]``."""
    options = options.validated()
    t0 = time.perf_counter()
    (ref, fixed), (cand, fixed_c) = (load_checked(p, force=force) for p in (reference, candidate))
    ref, cand = every_clip(ref), every_clip(cand)
    repaired = [f"{p}: {n}" for p, r in ((reference, fixed), (candidate, fixed_c)) for n in repair_notes(r)]
    data = measure(ref, cand, shell_distance=options.shell_distance).to_dict()
    for u in data["unmatched"]:
        u["ignored"] = any(fnmatch.fnmatchcase(u["node"], p) for p in options.ignore_unmatched)
    data["summary"]["unmatched"] = sum(not u["ignored"] for u in data["unmatched"])
    # An unmatched animation is ignored when every one of its channels is.
    for u in data["unmatched_animations"]:
        rows = [r for r in data["unmatched"] if r["side"] == u["side"] and r["animation"] == u["animation"]]
        u["ignored"] = bool(rows) and len(rows) == u["channels"] and all(r["ignored"] for r in rows)
    data["summary"]["unmatched_animations"] = sum(not u["ignored"] for u in data["unmatched_animations"])
    notes = repaired + geometry_notes(ref)
    if not html:
        return Compared(data, notes=notes)

    chans = plot_channels_compare(data["channels"], plot_top)  # the channels compare_page plots
    keys = [(c["animation_index"], c["node_index"]) for c in chans]
    figures = pair_figures(ref, cand, keys, worst_times={k: c["worst_time"] for k, c in zip(keys, chans)},
                               progress=progress)
    stats = BatchStats(items=1, elapsed=time.perf_counter() - t0)
    return Compared(data, compare_page(data, figures, plot_top=plot_top, stats=stats), len(figures), notes)
