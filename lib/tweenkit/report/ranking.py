"""The one order in which measured channels are shown, worst first: by largest angle error
(channels with no angle measured last), then by world-space distance, then by morph-target
weight error, then by animation, node and path (and file, across a batch), so that ties never
depend on input order. The rankings of the ``--html`` pages (:func:`check_ranking`,
:func:`gimbal_ranking`) and the channels they plot (:func:`plot_keys_check`,
:func:`plot_keys_gimbal`) live here too: the pipeline that draws the plots and the page that
lists them must agree on them."""
from __future__ import annotations

#: Plots per page unless told otherwise: the worst N channels; the others are listed in a table.
DEFAULT_PLOT_TOP = 20


def severity_key(channel: dict, file: str = "") -> tuple:
    """Sort key of one channel entry of a report (``ErrorReport.to_dict()["channels"]``)."""
    angle = channel.get("max_angle_deg")
    return (-(angle if angle is not None else -1.0), -(channel.get("max_distance") or 0.0),
            -(channel.get("max_weight_error") or 0.0), file,
            channel.get("animation_index", 0), channel.get("node_index", 0), channel.get("path", ""))


def worst_first(channels: list[dict]) -> list[dict]:
    """``channels`` sorted worst first (:func:`severity_key`)."""
    return sorted(channels, key=severity_key)


# what the --html pages plot and list, in the pages' order -----------------------------------


def check_ranking(results) -> list[tuple[str, dict]]:
    """Every channel of every readable file, worst first (:func:`tweenkit.report.ranking.worst_first`'s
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


def plot_channels_compare(channels: list[dict], top: int) -> list[dict]:
    """The ``top`` worst measured rotation channels of a ``compare`` report (its ``to_dict()``
    channels), worst first: the ones its page plots."""
    return [c for c in worst_first(channels) if c["path"] == "rotation"
            and c["max_angle_deg"] is not None][:max(0, int(top))]
