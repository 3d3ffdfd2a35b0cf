"""tweenkit: exact rotation-keyframe resampling for glTF (and soon USD) scenes.

Public API::

    scene = tweenkit.load("walk.glb")
    new, summary = tweenkit.resample(scene, tweenkit.ResampleOptions(fps=30))
    tweenkit.save(new, "walk_30.glb")

Conventions: quaternions x, y, z, w; seconds; radians inside the library.
See ``shared/DESIGN.md``. Names are imported on first use, so importing
``tweenkit.errors`` (as the CLI does at start-up) does not load numpy.
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "TweenkitError": "errors", "UsageError": "errors", "InputError": "errors",
    "OutputError": "errors", "MissingDependencyError": "errors",
    "load": "io", "save": "io",
    "ResampleOptions": "resampling", "DEFAULTS": "resampling", "METHODS": "resampling",
    "frame_times": "resampling", "resample": "resampling",
    "describe": "summary",
    "measure": "metrics", "check_file": "check", "CheckOptions": "check",
    "find_gimbal": "gimbal", "GimbalOptions": "gimbal",
    # Not "reduce": the module tweenkit.reduce would shadow a function of that name.
    "reduce_scene": "reduce", "ReduceOptions": "reduce",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'tweenkit' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
