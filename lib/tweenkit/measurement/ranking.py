"""The one order in which measured channels are shown, worst first: by largest angle error
(channels with no angle measured last), then by world-space distance, then by morph-target
weight error, then by animation, node and path (and file, across a batch), so that ties never
depend on input order."""
from __future__ import annotations


def severity_key(channel: dict, file: str = "") -> tuple:
    """Sort key of one channel entry of a report (``ErrorReport.to_dict()["channels"]``)."""
    angle = channel.get("max_angle_deg")
    return (-(angle if angle is not None else -1.0), -(channel.get("max_distance") or 0.0),
            -(channel.get("max_weight_error") or 0.0), file,
            channel.get("animation_index", 0), channel.get("node_index", 0), channel.get("path", ""))


def worst_first(channels: list[dict]) -> list[dict]:
    """``channels`` sorted worst first (:func:`severity_key`)."""
    return sorted(channels, key=severity_key)
