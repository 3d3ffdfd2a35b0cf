"""tweenkit's numpy meshopt encoder (io/compression/meshopt_track) against the `meshopt`
PyPI wheel (a binding of meshoptimizer's C++ encoder): compressed size per track and
encoding speed, on the animation tracks of a make_scene.py scene and of the glTF corpus.

    python tests/bench/bench_meshopt_encode.py [--meshopt-site DIR] [--runs 7] [--keys 3000] [--nodes 20]

``--meshopt-site``: a site-packages holding the wheel (``pip install meshopt`` into a venv
of its own: it is not a tweenkit dependency); it is appended to ``sys.path`` so this
checkout's numpy is the one imported. Without it only tweenkit's columns are printed.

Per track kind: raw bytes, tweenkit's stream (codec version 0, what EXT_meshopt_compression
loaders read), the wheel's version 0 and version 1 (KHR_meshopt_compression's) streams,
for the same filtered bytes. Speed: filter + attribute codec per track, the two encoders
run alternately ``--runs`` times over all tracks; the ratio of medians is quoted.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from helpers import CORPUS, make_scene  # noqa: E402

from tweenkit.io.compression import meshopt_track as T  # noqa: E402
from tweenkit.io.gltf.document import load_document  # noqa: E402

BITS = {"rotation": 12, "translation": 16, "scale": 12, "weights": 12}


def tracks(path: Path):
    """(path, times, values) of every LINEAR or STEP channel of a glTF file."""
    doc = load_document(path)
    for anim in doc.raw.get("animations") or []:
        for ch in anim.get("channels") or []:
            s = anim["samplers"][ch["sampler"]]
            p = ch.get("target", {}).get("path")
            if p not in T.PATHS or s.get("interpolation", "LINEAR") == "CUBICSPLINE":
                continue
            t = np.asarray(doc.accessor(s["input"], float32=True), np.float64).reshape(-1)
            v = np.asarray(doc.accessor(s["output"], float32=True), np.float64)
            if len(t) < 2 or not np.isfinite(v).all() or (p == "rotation" and (np.linalg.norm(v, axis=1) == 0).any()):
                continue
            yield p, t, v


def ours(track):
    p, t, v = track
    return T.encode_times(t), T.encode_track(p, v, BITS[p])


def theirs(mo, track, version=0):
    """The wheel's filter and codec on the same track: (time stream, value stream)."""
    p, t, v = track
    t_stream = mo.encode_gltf_buffer(t.astype(np.float32).reshape(-1, 1), "ATTRIBUTES", version)
    if p == "rotation":
        q = (v / np.linalg.norm(v, axis=1)[:, None]).astype(np.float32)
        filtered = mo.encode_filter_quat(q, 8, BITS[p])
    else:
        vv = v.reshape(-1, T.PATHS[p][0]).astype(np.float32)
        filtered = mo.encode_filter_exp(vv, BITS[p], "Separate" if p == "weights" else "SharedVector")
    return t_stream, mo.encode_gltf_buffer(filtered, "ATTRIBUTES", version)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshopt-site", type=Path)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--keys", type=int, default=3000)
    ap.add_argument("--nodes", type=int, default=20)
    args = ap.parse_args(argv)
    mo = None
    if args.meshopt_site:
        sys.path.append(str(args.meshopt_site))
        import meshopt as mo
    with tempfile.TemporaryDirectory() as tmp:
        scene = make_scene(Path(tmp), "scene.glb", "--nodes", str(args.nodes), "--keys", str(args.keys),
                           "--translations")
        sets = {f"scene {args.nodes}x{args.keys} keys": list(tracks(scene))}
    corpus = []
    for f in sorted((CORPUS / "gltf").rglob("*")):
        if f.suffix.lower() in (".gltf", ".glb"):
            try:
                corpus += list(tracks(f))
            except Exception:  # an invalid corpus file has no tracks to measure
                continue
    sets["glTF corpus"] = corpus

    print("| tracks | kind | n | raw bytes | tweenkit v0 | wheel v0 | wheel v1 |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, ts in sets.items():
        rows = {}
        for tr in ts:
            tv, vv = ours(tr)
            for kind, view, k in (("time", tv, 0), (tr[0], vv, 1)):
                r = rows.setdefault(kind, [0, 0, 0, 0, 0])
                r[0] += 1
                r[1] += view.count * view.stride
                r[2] += len(view.stream)
                if mo is not None:
                    r[3] += len(theirs(mo, tr, 0)[k])
                    r[4] += len(theirs(mo, tr, 1)[k])
        for kind, (n, raw, mine, w0, w1) in rows.items():
            extra = f"{w0} | {w1}" if mo is not None else "- | -"
            print(f"| {name} | {kind} | {n} | {raw} | {mine} ({mine / raw:.1%}) | {extra} |")

    ts = sets[next(iter(sets))]
    times = {"tweenkit": [], "wheel": []}
    for _ in range(args.runs):
        for who in times:
            if who == "wheel" and mo is None:
                continue
            t0 = time.perf_counter()
            for tr in ts:
                ours(tr) if who == "tweenkit" else theirs(mo, tr)
            times[who].append(time.perf_counter() - t0)
    keys = sum(len(tr[1]) for tr in ts)
    med = {k: statistics.median(v) for k, v in times.items() if v}
    for k, m in med.items():
        print(f"{k}: median {m * 1000:.1f} ms for {len(ts)} tracks, {keys} keys ({keys / m / 1e6:.2f} M keys/s)")
    if len(med) == 2:
        print(f"tweenkit / wheel time: {med['tweenkit'] / med['wheel']:.1f}x (ratio of medians, {args.runs} "
              "alternating runs)")


if __name__ == "__main__":
    main()
