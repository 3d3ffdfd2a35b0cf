"""tweenkit: exact rotation-keyframe resampling for glTF 2.0 and USD scenes.

Public API::

    scene = tweenkit.load("walk.glb")
    new, summary = tweenkit.resample(scene, tweenkit.ResampleOptions(fps=30))
    tweenkit.save(new, "walk_30.glb")
    gltf = tweenkit.as_gltf2(new)      # a pygltflib.GLTF2; tweenkit.load(gltf) reads one

    # A whole command (read as every command reads, write atomically, report): one request
    # shape for every pipeline; the options' type picks it.
    done = tweenkit.run(tweenkit.Request(("walk.glb",), tweenkit.ResampleJob(), output=Path("walk_30.glb")))

Conventions: quaternions x, y, z, w; seconds; radians inside the library. An option
in another unit says so in its name (``max_angle_deg``, ``margin_deg``). Each job has one
options class whose ``validated()`` checks every field (:mod:`tweenkit.values`):
ResampleOptions, ReduceOptions, CheckOptions, CompareOptions, GimbalOptions; a pipeline's
options (ResampleJob, ReduceOptions, CheckOptions, CompareOptions, GimbalOptions,
ConvertOptions) go in a Request with its inputs, outputs and Loading policy.
See CONTRIBUTING.md. Names are imported on first use, so importing
``tweenkit.errors`` (as the CLI does at start-up) does not load numpy.
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "TweenkitError": "errors", "UsageError": "errors", "InputError": "errors",
    "OutputError": "errors", "MissingDependencyError": "errors",
    "load": "io", "save": "io", "from_gltf2": "io", "as_gltf2": "io",
    "ResampleOptions": "operations.resample", "DEFAULTS": "operations.resample", "METHODS": "operations.resample",
    "frame_times": "operations.resample", "resample": "operations.resample",
    "describe": "measurement.describe",
    "measure": "measurement.metrics", "check_file": "pipelines.check", "CheckOptions": "pipelines.check",
    "compare_files": "pipelines.compare", "CompareOptions": "pipelines.compare",
    "find_gimbal": "measurement.gimbal", "GimbalOptions": "measurement.gimbal",
    # Not "reduce": the module tweenkit.operations.reduce would shadow a function of that name.
    "reduce_scene": "operations.reduce", "ReduceOptions": "operations.reduce",
    # One request shape for every pipeline: the options' type picks the pipeline.
    "Request": "pipelines.request", "Loading": "pipelines.request", "run": "pipelines.request",
    "ResampleJob": "pipelines.resample", "ResampledTree": "pipelines.resample",
    "ConvertOptions": "pipelines.convert",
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
    # The public API only: not the module's own helpers (_EXPORTS, importlib, the
    # ``annotations`` future import) nor a name listed twice once imported.
    return sorted({*__all__, "__version__"})
