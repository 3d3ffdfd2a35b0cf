"""The limits that judge a measured error, shared by ``check`` and ``compare``.

:class:`Thresholds` is the base of :class:`~tweenkit.pipelines.check.CheckOptions` and
:class:`~tweenkit.pipelines.compare.CompareOptions`: one name, one unit and one check per
limit. A limit of ``None`` is not applied.

================  =============================================================
field             meaning
================  =============================================================
max_angle_deg     an angle error over this many **degrees** (0 to 180; 180 never
                  fails)
max_distance      a world-space error over this, **scene units**
max_weight        a morph-target weight error over this, absolute
shell_distance    virtual-vertex distance of the world-space metric, **scene
                  units**; ``None``: each node's own size
================  =============================================================

The fields are keyword-only, so a subclass keeps its own fields first.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from tweenkit.values import Options, angle_deg, non_negative, positive


@dataclass(frozen=True, kw_only=True)
class Thresholds(Options):
    """The shared limits (see the module docstring)."""

    max_angle_deg: float | None = None
    max_distance: float | None = None
    max_weight: float | None = None
    shell_distance: float | None = None

    #: How each field is validated (:func:`tweenkit.values.validated`); a subclass adds its own.
    CHECKS: ClassVar[dict] = {
        "max_angle_deg": angle_deg,
        "max_distance": non_negative,
        "max_weight": non_negative,
        "shell_distance": positive,
    }
