#!/usr/bin/env python3
"""Performance harness: tweenkit against its peers, side by side, in one run.

    python tests/bench/bench_perf.py [--runs 5] [--work DIR] [--skip-scaling] [--this-python]

It generates the cases with shared/bench/make_scene.py, installs or locates
the peers (npm gltfpack 1.3 and the Khronos gltf-validator), runs each peer
and tweenkit alternately ``--runs`` times and prints medians and ratios:

* P1 (200 nodes x 5000 keys, 60 s) and P2 (5000 nodes x 100 keys, 10 s,
  translations) resampled to 30 fps: wall time and peak RSS of the whole
  process, ``gltfpack -af 30 -noq`` vs ``tweenkit resample --fps 30``, and
  the "floor" (floor.py: start Python, import numpy, read the input, parse
  its JSON, write tweenkit's output size atomically with fsync; no work);
* that the P1 and P2 outputs pass the validator and that their rotation keys
  lie on the source's spec curve;
* ``tweenkit check`` over the corpus glTF files in one process vs the
  validator over the same files in one node process;
* the slerp kernel's throughput (output keys/s, one core);
* ``tweenkit --help`` start-up time;
* a scaling table (10x, 100x, 1000x keys and channels).

tweenkit is timed as users run it: this checkout ``pip install``-ed into a
venv under the work folder (see :func:`install_tweenkit`); ``--this-python``
times the current interpreter's copy instead. Not collected by pytest
(tests/bench is in norecursedirs). Timings are medians; the machine is
shared, so compare ratios, not seconds.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("TWEENKIT_SHARED", ROOT.parent / "shared"))
VALIDATOR = ROOT / "tests" / "validator"


#: The tweenkit command under test; set by main() (an installed copy unless --this-python).
TWEENKIT: list[str] = []


def tweenkit_cmd() -> list[str]:
    if TWEENKIT:
        return TWEENKIT
    exe = Path(sys.executable).parent / "tweenkit"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "tweenkit_cli"]


def install_tweenkit(work: Path) -> list[str]:
    """tweenkit as users run it: this checkout ``pip install``-ed (not editable) into a venv
    of its own under ``work``, refreshed on every run.

    A pip install compiles the bytecode; a development checkout run with
    ``PYTHONDONTWRITEBYTECODE=1`` (as on these machines) recompiles every module on every
    start (~50 ms), and an editable install adds its import finder (~12 ms). Neither is
    what a pipeline pays, so neither belongs in a whole-process comparison.
    """
    venv = work / "venv"
    py = venv / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", str(ROOT)], check=True, capture_output=True)
    else:
        subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(ROOT)],
                       check=True, capture_output=True)
    return [str(venv / "bin" / "tweenkit")]


def floor_python() -> str:
    """The interpreter (and numpy) tweenkit runs on: the installed copy's venv, or this one."""
    if TWEENKIT:
        py = Path(TWEENKIT[0]).parent / "python"
        if py.exists():
            return str(py)
    return sys.executable


def ensure_gltfpack(work: Path) -> list[str]:
    found = shutil.which("gltfpack")
    if found:
        return [found]
    local = work / "node" / "node_modules" / ".bin" / "gltfpack"
    if not local.exists():
        (work / "node").mkdir(parents=True, exist_ok=True)
        subprocess.run(["npm", "install", "--prefix", str(work / "node"), "--no-audit", "--no-fund",
                        "--no-package-lock", "gltfpack@1.3.0"], check=True, capture_output=True)
    return [str(local)]


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall seconds and peak RSS (MiB) of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)} exited {code}: {err[-500:]}")
    return wall, usage.ru_maxrss / 1024.0


def alternate(cases: dict[str, list[str]], runs: int) -> dict[str, tuple[float, float]]:
    """Run each command ``runs`` times, interleaved; median wall and median peak RSS."""
    walls = {k: [] for k in cases}
    rss = {k: [] for k in cases}
    for _ in range(runs):
        for name, cmd in cases.items():
            w, m = timed(cmd)
            walls[name].append(w)
            rss[name].append(m)
    return {k: (statistics.median(walls[k]), statistics.median(rss[k])) for k in cases}


def make(work: Path, name: str, *args: str) -> Path:
    out = work / name
    if not out.exists():
        subprocess.run([sys.executable, str(SHARED / "bench" / "make_scene.py"), str(out), *args], check=True)
    return out


def kernel_throughput(n: int = 2_000_000, repeat: int = 5) -> dict[str, float]:
    import numpy as np

    from tweenkit.model.kernels import evaluate_linear_many, slerp_inplace
    from tweenkit.model.curves import Track
    from tweenkit.maths import quat as Q

    rng = np.random.default_rng(0)
    # float32, as the resampler runs it on keys read from files.
    a0 = Q.normalize(rng.normal(size=(n, 4))).astype(np.float32)
    b0 = Q.normalize(rng.normal(size=(n, 4))).astype(np.float32)
    s0 = rng.random(n).astype(np.float32)
    best = float("inf")
    for _ in range(repeat):
        a, b = a0.copy(), b0.copy()
        t0 = time.perf_counter()
        slerp_inplace(a, b, s0)
        best = min(best, time.perf_counter() - t0)
    # End to end: 200 channels x 5000 keys onto 60 s at 30 fps (bracket + slerp + clamp).
    tracks = []
    for _ in range(200):
        t = np.sort(rng.uniform(0, 60, 5000))
        t[0], t[-1] = 0, 60
        tracks.append(Track(t, Q.unflip(Q.normalize(rng.normal(size=(5000, 4)))).astype(np.float32), "LINEAR", True))
    grid = np.arange(1801) / 30.0
    e2e = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        evaluate_linear_many(tracks, grid)
        e2e = min(e2e, time.perf_counter() - t0)
    return {"slerp_kernel_keys_per_s": n / best, "resample_keys_per_s": 200 * 1801 / e2e}


def verify_outputs(pairs: dict[str, tuple[Path, Path]]) -> dict[str, dict]:
    """The timed outputs are right, not just fast: validator errors and warnings, and the
    largest angle (degrees) between each written rotation key and the source's spec curve
    (glTF Appendix C) at that key's time."""
    import numpy as np

    import tweenkit as tk
    from tweenkit.maths import quat as Q

    ensure_validator()
    node = shutil.which("node")
    out = {}
    for name, (src, dst) in pairs.items():
        rep = json.loads(subprocess.run([node, str(VALIDATOR / "validate.js"), str(dst)], check=True,
                                        capture_output=True, text=True).stdout)[str(dst)]
        a, b = tk.load(src), tk.load(dst)
        worst = 0.0
        for ca, cb in zip(a.animations[0].channels, b.animations[0].channels):
            if ca.path == "rotation":
                ref = ca.track.evaluate(cb.track.times)
                worst = max(worst, float(np.degrees(Q.angle(ref, cb.track.values.astype(np.float64))).max()))
        out[name] = {"validator_errors": rep["numErrors"], "validator_warnings": rep["numWarnings"],
                     "max_key_angle_deg": worst}
    return out


def ensure_validator() -> None:
    if shutil.which("node") is None:
        raise SystemExit("node is needed for the Khronos validator")
    if not (VALIDATOR / "node_modules" / "gltf-validator").is_dir():
        subprocess.run(["npm", "install", "--prefix", str(VALIDATOR), "--no-audit", "--no-fund"], check=True,
                       capture_output=True)


def help_time(runs: int) -> float:
    return statistics.median(timed(tweenkit_cmd() + ["--help"])[0] for _ in range(runs))


def check_vs_validator(runs: int) -> dict:
    files = sorted(str(p) for p in (SHARED / "corpus" / "gltf").rglob("*") if p.suffix in (".gltf", ".glb"))
    ensure_validator()
    node = shutil.which("node")
    res = alternate({"validator": [node, str(VALIDATOR / "validate.js"), *files],
                     "tweenkit check": tweenkit_cmd() + ["check", *files, "--format", "json"]}, runs)
    return {"files": len(files), **{k: v[0] for k, v in res.items()}}


def scaling(work: Path) -> list[dict]:
    rows = []
    for label, nodes, keys in (("keys 1x", 10, 100), ("keys 10x", 10, 1000), ("keys 100x", 10, 10000),
                               ("keys 1000x", 10, 100000), ("channels 10x", 100, 100),
                               ("channels 100x", 1000, 100), ("channels 1000x", 10000, 100)):
        src = make(work, f"scale_{nodes}_{keys}.glb", "--nodes", str(nodes), "--keys", str(keys),
                   "--duration", str(max(10.0, keys / 30.0)))
        out = work / "scale_out.glb"
        # In-process timing of load + resample + save, after one warm-up pass (lazy imports),
        # isolates the work from start-up.
        code = ("import time,sys; import tweenkit as tk\n"
                "def go():\n"
                "    s=tk.load(sys.argv[1]); n,_=tk.resample(s, tk.ResampleOptions(fps=30)); tk.save(n, sys.argv[2])\n"
                "go(); t=time.perf_counter(); go(); print(time.perf_counter()-t)")
        secs = min(float(subprocess.run([sys.executable, "-c", code, str(src), str(out)], check=True,
                                        capture_output=True, text=True).stdout) for _ in range(3))
        rows.append({"case": label, "channels": nodes, "keys_per_channel": keys,
                     "seconds": secs, "us_per_input_key": 1e6 * secs / (nodes * keys)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--work", type=Path, default=None, help="cache folder for generated scenes and peers")
    ap.add_argument("--skip-scaling", action="store_true")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--this-python", action="store_true",
                    help="time the tweenkit of this interpreter instead of a fresh installed copy")
    a = ap.parse_args(argv)
    work = a.work or Path(tempfile.gettempdir()) / "tweenkit-bench"
    work.mkdir(parents=True, exist_ok=True)
    if not a.this_python:
        TWEENKIT[:] = install_tweenkit(work)
    gltfpack = ensure_gltfpack(work)
    p1 = make(work, "p1.glb", "--nodes", "200", "--keys", "5000", "--duration", "60")
    p2 = make(work, "p2.glb", "--nodes", "5000", "--keys", "100", "--duration", "10", "--translations")
    figures = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
                          f"{platform.platform()}"}
    print(figures["machine"])
    for name, src in (("P1", p1), ("P2", p2)):
        resample = tweenkit_cmd() + ["resample", str(src), "-o", str(work / f"{name}_tk.glb"), "--fps", "30"]
        timed(resample)   # warm-up, and the output size the floor writes
        floor = [floor_python(), str(ROOT / "tests" / "bench" / "floor.py"), str(src),
                 str((work / f"{name}_tk.glb").stat().st_size), str(work / f"{name}_floor.glb")]
        res = alternate({"gltfpack": gltfpack + ["-i", str(src), "-o", str(work / f"{name}_gp.glb"), "-af", "30", "-noq"],
                         "tweenkit": resample, "floor": floor}, a.runs)
        (gw, gm), (tw, tm), (fw, _) = res["gltfpack"], res["tweenkit"], res["floor"]
        figures[name] = {"gltfpack_s": gw, "gltfpack_mib": gm, "tweenkit_s": tw, "tweenkit_mib": tm,
                         "time_ratio": tw / gw, "memory_ratio": tm / gm, "floor_s": fw, "floor_ratio": fw / gw}
        print(f"{name}: gltfpack {gw:.3f} s {gm:.0f} MiB | tweenkit {tw:.3f} s {tm:.0f} MiB | "
              f"time {tw / gw:.2f}x, memory {tm / gm:.2f}x | floor {fw:.3f} s ({fw / gw:.2f}x)")
    ok = verify_outputs({name: (src, work / f"{name}_tk.glb") for name, src in (("P1", p1), ("P2", p2))})
    figures["outputs"] = ok
    for name, v in ok.items():
        print(f"{name} output: {v['validator_errors']} validator errors, {v['validator_warnings']} warnings; "
              f"keys within {v['max_key_angle_deg']:.2e} deg of the source's spec curve")
    cv = check_vs_validator(a.runs)
    figures["check"] = {**cv, "ratio": cv["tweenkit check"] / cv["validator"]}
    print(f"check over {cv['files']} corpus files: validator {cv['validator']:.2f} s | tweenkit check "
          f"{cv['tweenkit check']:.2f} s | {figures['check']['ratio']:.2f}x")
    k = kernel_throughput()
    figures["kernel"] = k
    print(f"slerp kernel {k['slerp_kernel_keys_per_s'] / 1e6:.1f} M keys/s; batched resample "
          f"{k['resample_keys_per_s'] / 1e6:.1f} M output keys/s")
    h = help_time(a.runs)
    figures["help_s"] = h
    print(f"tweenkit --help: {h:.3f} s")
    if not a.skip_scaling:
        rows = scaling(work)
        figures["scaling"] = rows
        print(f"{'case':16} {'channels':>8} {'keys/ch':>8} {'seconds':>9} {'us/key':>8}")
        for r in rows:
            print(f"{r['case']:16} {r['channels']:8d} {r['keys_per_channel']:8d} {r['seconds']:9.3f} "
                  f"{r['us_per_input_key']:8.3f}")
    if a.json:
        a.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
