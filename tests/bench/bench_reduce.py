#!/usr/bin/env python3
"""Benchmark: ``tweenkit reduce`` against glTF-Transform's ``resample`` at the same error.

    python tests/bench/bench_reduce.py [--nodes 30] [--keys 1500] [--duration 10] [--seed 0]

For a smooth scene and the same scene with q/-q sign flips (both from
``shared/bench/make_scene.py``), this

1. runs ``gltf-transform resample IN OUT`` with its default tolerance
   (installing ``@gltf-transform/cli`` with npm into a cache folder outside
   the repository if it is missing: ``$TWEENKIT_BENCH_NODE``, default
   ``<tmp>/tweenkit-bench-node``);
2. measures glTF-Transform's achieved dense max angle against the source with
   :func:`tweenkit.measurement.metrics.measure` (every key, midpoints, 240 Hz), and counts
   its rotation keys;
3. runs ``tweenkit reduce --max-angle E`` with ``E`` that same achieved error
   (for the flipped scene also with the smooth scene's ``E``, so both scenes
   are reduced under one bound), measures it the same way, and
4. prints a Markdown table: keys kept, ratio to the source, achieved max error,
   and tweenkit's keys relative to glTF-Transform's.

Not collected by pytest (``tests/bench`` is in ``norecursedirs``). The shared
folder is found as the tests find it: ``$TWEENKIT_SHARED`` or ``../shared``
beside the checkout.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("TWEENKIT_SHARED", ROOT.parent / "shared"))
NODE_PREFIX = Path(os.environ.get("TWEENKIT_BENCH_NODE", Path(tempfile.gettempdir()) / "tweenkit-bench-node"))


def gltf_transform() -> Path:
    """The gltf-transform executable, installed with npm into NODE_PREFIX when missing."""
    exe = NODE_PREFIX / "node_modules" / ".bin" / "gltf-transform"
    if not exe.exists():
        npm = shutil.which("npm")
        if npm is None:
            sys.exit("bench_reduce: npm is needed to install @gltf-transform/cli")
        NODE_PREFIX.mkdir(parents=True, exist_ok=True)
        print(f"installing @gltf-transform/cli into {NODE_PREFIX} ...", file=sys.stderr)
        subprocess.run([npm, "install", "--prefix", str(NODE_PREFIX), "--no-audit", "--no-fund",
                        "@gltf-transform/cli"], check=True, stdout=sys.stderr)
    return exe


def make_scene(out: Path, args: argparse.Namespace, flips: bool) -> Path:
    cmd = [sys.executable, str(SHARED / "bench" / "make_scene.py"), str(out), "--nodes", str(args.nodes),
           "--keys", str(args.keys), "--duration", str(args.duration), "--seed", str(args.seed)]
    subprocess.run(cmd + (["--flips"] if flips else []), check=True)
    return out


def rotation_keys(scene) -> int:
    return sum(c.track.keys for a in scene.animations for c in a.channels if c.path == "rotation")


def achieved(src, cand) -> float:
    from tweenkit.measurement.metrics import measure

    return measure(src, cand, skinned=False).summary["max_angle_deg"]


def run_tweenkit(src_path: Path, out: Path, max_angle: float) -> float:
    """``tweenkit reduce`` through the CLI's main(); returns the wall time."""
    from tweenkit_cli.app import main

    t = time.perf_counter()
    code = main(["reduce", str(src_path), "-o", str(out), "--max-angle", repr(max_angle)])
    if code != 0:
        sys.exit(f"bench_reduce: tweenkit reduce exited {code}")
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=30)
    ap.add_argument("--keys", type=int, default=1500)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", type=Path, default=None, help="write the scenes here instead of a temp folder")
    args = ap.parse_args()

    import tweenkit as tk

    exe = gltf_transform()
    version = subprocess.run([str(exe), "--version"], capture_output=True, text=True).stdout.strip()
    work = args.keep or Path(tempfile.mkdtemp(prefix="tweenkit-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    bound_smooth = None
    for name, flips in (("smooth", False), ("flipped", True)):
        src_path = make_scene(work / f"{name}.glb", args, flips)
        src = tk.load(src_path)
        total = rotation_keys(src)
        gt_path = work / f"{name}_gltf-transform.glb"
        t = time.perf_counter()
        subprocess.run([str(exe), "resample", str(src_path), str(gt_path)], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        gt_time = time.perf_counter() - t
        gt = tk.load(gt_path)
        gt_keys, gt_err = rotation_keys(gt), achieved(src, gt)
        rows.append((name, f"glTF-Transform {version} `resample` (tolerance 1e-4)", None, gt_keys, total,
                     gt_err, gt_time, None))
        bounds = [gt_err]
        if name == "smooth":
            bound_smooth = gt_err
        elif bound_smooth is not None and bound_smooth != gt_err:
            bounds.append(bound_smooth)
        for b in bounds:
            out = work / f"{name}_tweenkit_{b:.3g}.glb"
            tk_time = run_tweenkit(src_path, out, b)
            red = tk.load(out)
            keys, err = rotation_keys(red), achieved(src, red)
            assert err <= b + 1e-12, (name, err, b)  # 1e-14° is the rounding of angle() itself
            rows.append((name, "tweenkit `reduce`", b, keys, total, err, tk_time, keys / gt_keys))

    print()
    print(f"Scene: `make_scene.py --nodes {args.nodes} --keys {args.keys} --duration {args.duration:g} "
          f"--seed {args.seed}` ({args.nodes} rotation channels x {args.keys} keys; `--flips` for the flipped one).")
    print("Errors are dense max angles against the source (every key, midpoints, 240 Hz), "
          "measured with tweenkit.measurement.metrics.measure.\n")
    print("| scene | tool | --max-angle | rotation keys kept | of source | max error | time | keys vs glTF-Transform |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name, tool, b, keys, total, err, secs, rel in rows:
        print(f"| {name} | {tool} | {'-' if b is None else f'{b:.4g}°'} | {keys:,} | {keys / total:.1%} | "
              f"{err:.4g}° | {secs:.1f} s | {'-' if rel is None else f'{rel:.2f}×'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
