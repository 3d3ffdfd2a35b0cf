#!/usr/bin/env python3
"""The certified largest angle (model.arcs) against the dense 240 Hz reference, over the corpus.

    python tests/bench/arc_vs_dense.py [-k TEXT]

For every corpus glTF file: resample at 30 fps as ``check --fps 30`` does, then per rotation
channel whose curves are arcs, the certified largest angle against the dense set's
(``model.sampling.dense_times``, the reference path). Asserts the documented tolerance,
``dense - 1e-4° <= certified <= dense + v h / 2`` (``v`` the two curves' summed fastest
speed, ``h`` the set's widest step), and prints the largest difference. Not collected by pytest.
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
from tweenkit.model.arcs import is_arc, largest_angles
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
