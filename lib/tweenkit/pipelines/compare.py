"""``tweenkit compare``: load both files as every command loads, measure the candidate against
the reference, and optionally build the ``--html`` page of the worst rotation channels."""
from __future__ import annotations

import fnmatch
import time
from dataclasses import dataclass, field

from tweenkit.io.usd.read import every_clip
from tweenkit.measurement.metrics import geometry_notes, measure
from tweenkit.measurement.ranking import plot_channels_compare
from tweenkit.parallel.batch import BatchStats
from tweenkit.pipelines.figures import pair_figures
from tweenkit.operations.repair import repair_notes
from tweenkit.pipelines.inputs import load_checked
from tweenkit.report.html import compare_page


@dataclass
class Compared:
    """What :func:`compare_files` measured: the report as data (``Report.to_dict()``), the HTML
    page (or None) and the number of plots on it."""

    data: dict
    page: str | None = None
    plots: int = 0
    #: notes on how it was measured (e.g. Draco meshes sized from POSITION min/max), one line each
    notes: list = field(default_factory=list)


def compare_files(reference, candidate, *, shell_distance: float | None = None, force: bool = False,
                  html: bool = False, plot_top: int = 20, progress=None, ignore_unmatched=()) -> Compared:
    """Measure ``candidate`` against ``reference`` (angles, shell distance in scene units, skinned
    vertices); with ``html``, also the page with the worst ``plot_top`` rotation channels drawn
    (``progress(done, total, item)`` after each plot). Channels without a counterpart are listed
    in ``data["unmatched"]``; those of nodes matching a pattern of ``ignore_unmatched`` (fnmatch,
    on the node's name) are marked ``ignored`` and not counted in ``summary["unmatched"]``."""
    t0 = time.perf_counter()
    (ref, fixed), (cand, fixed_c) = (load_checked(p, force=force) for p in (reference, candidate))
    ref, cand = every_clip(ref), every_clip(cand)
    repaired = [f"{p}: {n}" for p, r in ((reference, fixed), (candidate, fixed_c)) for n in repair_notes(r)]
    data = measure(ref, cand, shell_distance=shell_distance).to_dict()
    for u in data["unmatched"]:
        u["ignored"] = any(fnmatch.fnmatchcase(u["node"], p) for p in ignore_unmatched)
    data["summary"]["unmatched"] = sum(not u["ignored"] for u in data["unmatched"])
    notes = repaired + geometry_notes(ref)
    if not html:
        return Compared(data, notes=notes)

    chans = plot_channels_compare(data["channels"], plot_top)  # the channels compare_page plots
    keys = [(c["animation_index"], c["node_index"]) for c in chans]
    figures = pair_figures(ref, cand, keys, worst_times={k: c["worst_time"] for k, c in zip(keys, chans)},
                               progress=progress)
    stats = BatchStats(items=1, elapsed=time.perf_counter() - t0)
    return Compared(data, compare_page(data, figures, plot_top=plot_top, stats=stats), len(figures), notes)
