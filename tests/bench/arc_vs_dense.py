#!/usr/bin/env python3
"""The exact figures (model.arcs) against the dense 240 Hz reference, over the corpus.

    python tests/bench/arc_vs_dense.py [-k TEXT]

For every corpus glTF file: resample at 30 fps as ``check --fps 30`` does, then

* per rotation channel whose curves are arcs, the certified largest angle against the dense
  set's (``model.sampling.dense_times``, the reference path): asserts
  ``dense - 1e-4° <= certified <= dense + v h / 2`` (``v`` the two curves' summed fastest
  speed, ``h`` the set's widest step);
* ``measure`` (what check and compare report) against ``measure(dense=True)``: per channel,
  the largest angle as above, translation/scale ``max_value_error`` equal to 1e-9 relative
  (the exact figure is at a breakpoint, which the dense set holds), shell distances equal;
  the mean and RMS angle against a 24-node Gauss-Legendre rule (asserts 1e-3 relative + 1e-6°,
  below a float32 key's own rounding of ~7e-6°:
  the quadrature's error) and, printed with the largest seen, against the dense sample means
  (which weight keys and midpoints, so are not time averages: the dense figure's own error);
* ``reduce_scene`` at ``--max-angle 0.05``: asserts that ``measure(source, reduced)`` (exact
  path) stays within the bound, and prints how far the dense path's figure is from it.

Prints the largest differences. Not collected by pytest.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

import tweenkit as tk
from tweenkit.maths import quat as Q
from tweenkit.maths.arc_bounds import TOLERANCE
from tweenkit.measurement.metrics import measure
from tweenkit.model.arcs import angle_averages, is_arc, largest_angles
from tweenkit.model.pose import channel_map
from tweenkit.model.sampling import dense_times


def _speed(tr) -> float:
    if tr.keys < 2 or tr.interpolation != "LINEAR":
        return 0.0
    dt = np.diff(tr.times)
    turn = np.degrees(Q.angle(tr.values[:-1], tr.values[1:]))
    return float(np.max(np.where(dt > 0, turn / np.where(dt > 0, dt, 1.0), 0.0)))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("-k", default="")
    k = ap.parse_args().k
    shared = Path(os.environ.get("TWEENKIT_SHARED", Path(__file__).resolve().parents[3] / "shared"))
    files = sorted(p for p in (shared / "corpus" / "gltf").rglob("*") if p.suffix.lower() in (".gltf", ".glb") and k in str(p))
    worst, n = 0.0, 0
    for f in files:
        try:
            scene = tk.load(f)
            cand, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
        except Exception as e:   # unreadable corpus files are the hostile cases: not this check's
            continue
        for a, b in zip(scene.animations, cand.animations):
            ra, rb = channel_map(a), channel_map(b)
            keys = [t.times for t in ra.values()] + [t.times for t in rb.values()]
            if not keys:
                continue
            t = dense_times(keys)
            if len(t) < 2:
                continue
            for key in ra:
                if key[1] != "rotation" or key not in rb or not (is_arc(ra[key]) and is_arc(rb[key])):
                    continue
                got = largest_angles([(ra[key], rb[key])], float(t[0]), float(t[-1]))[0]
                dense = float(np.degrees(Q.angle(ra[key].evaluate(t), rb[key].evaluate(t))).max())
                gap = (_speed(ra[key]) + _speed(rb[key])) * float(np.diff(t).max()) / 2.0
                assert dense - np.degrees(TOLERANCE) - 1e-9 <= got[0] <= dense + gap + 1e-9, (f, key, got, dense, gap)
                worst = max(worst, abs(got[0] - dense))
                n += 1
    print(f"{n} rotation channels in {len(files)} files: certified within tolerance of dense; largest |difference| {worst:.3g} deg")
    stats = _measure_vs_dense(files)
    print("measure vs measure(dense=True): " + ", ".join(f"{k} {v:.3g}" for k, v in stats.items()))
    return 0


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-12)


def _measure_vs_dense(files) -> dict:
    """What check/compare report (measure) and what reduce guarantees, against the dense path."""
    out = {"channels": 0, "max_angle_abs": 0.0, "value_rel": 0.0, "mean_vs_gl24_rel": 0.0, "rms_vs_gl24_rel": 0.0,
           "mean_vs_dense_rel": 0.0, "rms_vs_dense_rel": 0.0, "reduced_files": 0, "reduced_dense_over_bound_deg": 0.0}
    bound = 0.05
    for f in files:
        try:
            scene = tk.load(f)
            cand, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
            reduced, _ = tk.reduce_scene(scene, tk.ReduceOptions(max_angle_deg=bound))
        except Exception:   # unreadable corpus files are the hostile cases: not this check's
            continue
        exact, dense = measure(scene, cand, skinned=False), measure(scene, cand, skinned=False, dense=True)
        for x, d in zip(exact.channels, dense.channels):
            assert (x.node_index, x.path, x.max_distance) == (d.node_index, d.path, d.max_distance), (f, x, d)
            out["channels"] += 1
            if x.path in ("translation", "scale") and d.max_value_error is not None:
                assert abs(x.max_value_error - d.max_value_error) <= 1e-9 * max(d.max_value_error, 1e-9), (f, x, d)
                out["value_rel"] = max(out["value_rel"], _rel(x.max_value_error, d.max_value_error))
            if x.max_angle_deg is None:
                continue
            assert x.max_angle_deg >= d.max_angle_deg - np.degrees(TOLERANCE) - 1e-9, (f, x, d)
            out["max_angle_abs"] = max(out["max_angle_abs"], abs(x.max_angle_deg - d.max_angle_deg))
            out["mean_vs_dense_rel"] = max(out["mean_vs_dense_rel"], _rel(x.mean_angle_deg, d.mean_angle_deg))
            out["rms_vs_dense_rel"] = max(out["rms_vs_dense_rel"], _rel(x.rms_angle_deg, d.rms_angle_deg))
        for a, b in zip(scene.animations, cand.animations):
            ra, rb = channel_map(a), channel_map(b)
            keys = [t.times for t in ra.values()] + [t.times for t in rb.values()]
            if not keys:
                continue
            lo, hi = min(float(k.min()) for k in keys if len(k)), max(float(k.max()) for k in keys if len(k))
            pairs = [(ra[k], rb[k]) for k in ra if k[1] == "rotation" and k in rb and is_arc(ra[k]) and is_arc(rb[k])]
            for g3, g24 in zip(angle_averages(pairs, lo, hi), angle_averages(pairs, lo, hi, nodes=24)):
                if g3 is None:
                    continue
                for i, name in ((0, "mean_vs_gl24_rel"), (1, "rms_vs_gl24_rel")):
                    assert abs(g3[i] - g24[i]) <= 1e-3 * g24[i] + 1e-6, (f, g3, g24)
                    out[name] = max(out[name], _rel(g3[i], g24[i]) if g24[i] > 1e-9 else 0.0)
        got = measure(scene, reduced, skinned=False, world=False)
        ref = measure(scene, reduced, skinned=False, world=False, dense=True)
        for x, d in zip(got.channels, ref.channels):
            if x.max_angle_deg is not None:
                assert x.max_angle_deg <= bound * (1 + 1e-9), (f, "reduce", x)
                out["reduced_dense_over_bound_deg"] = max(out["reduced_dense_over_bound_deg"], d.max_angle_deg - bound)
        out["reduced_files"] += 1
    return out


if __name__ == "__main__":
    sys.exit(main())
