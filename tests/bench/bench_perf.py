#!/usr/bin/env python3
"""Performance harness: tweenkit against its peers, side by side, in one run.

    python tests/bench/bench_perf.py [--runs 5] [--p5-runs 3] [--work DIR] [--skip-p5] [--skip-scaling]
                                     [--json FILE] [--this-python]

It generates the cases with shared/bench/make_scene.py, locates or installs the
peers (native gltfpack, Debian's package, installed with apt when missing;
npm's WebAssembly gltfpack 1.3, the Khronos gltf-validator and glTF-Transform
from tests/validator), runs each peer and tweenkit alternately and prints
medians, each ratio beside its target:

* P1 (200 nodes x 5000 keys, 60 s) and P2 (5000 nodes x 100 keys, 10 s,
  translations) resampled to 30 fps: whole-process wall time and peak RSS,
  ``gltfpack -af 30 -noq`` (native, and npm's build as a second column) vs
  ``tweenkit resample --fps 30``, and the "floor" (floor.py);
* the corpus batch: one ``tweenkit resample CORPUS -o DIR --fps 30`` against a
  loop of native gltfpack over the same files, and ``--jobs 2`` / ``--jobs 0``
  against ``--jobs 1``;
* P5 (500 nodes x 2000 keys, 60 s, translations; 32 MB) at the default settings (a refusal is marked and timed with a raised budget) through every
  command: ``check``, ``compare`` (against tweenkit's 30 fps resample) and
  ``gimbal`` against the validator on the same file; ``reduce`` against
  glTF-Transform ``resample`` at the error glTF-Transform's default reaches;
  ``convert`` to .usdc against the validator, with peak RSS against the
  input's size;
* that the timed P1 and P2 outputs pass the validator and lie on the source's
  spec curve;
* ``tweenkit check`` over the corpus vs the validator over the same files;
* the slerp kernel's throughput, ``tweenkit --help`` start-up time;
* a scaling table per command (1x to 1000x keys and channels, in-process).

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


#: Commands (by executable) whose nonzero exits are expected: the shell loop over gltfpack
#: goes on past files gltfpack refuses.
ALLOW_FAIL: dict[str, bool] = {"sh": True}
#: Budget for a P5 command the defaults refuse (``--max-samples``); the table says which were.
P5_SAMPLES = "10000000000"

#: Native gltfpack's command; set by main().
NATIVE: list[str] = []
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
        subprocess.run([str(py), "-m", "pip", "install", "-q", f"{ROOT}[usd]"], check=True, capture_output=True)  # convert needs usd-core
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


def native_gltfpack() -> list[str]:
    """Debian's native gltfpack (package ``gltfpack``), installed with apt when missing."""
    found = shutil.which("gltfpack", path="/usr/bin:/usr/local/bin") or shutil.which("gltfpack")
    if found and "node_modules" not in found:
        return [found]
    if os.geteuid() == 0 and shutil.which("apt-get"):
        subprocess.run(["apt-get", "install", "-y", "-q", "gltfpack"], check=True, capture_output=True)
        return ["/usr/bin/gltfpack"]
    raise SystemExit("bench_perf: native gltfpack is needed: apt-get install gltfpack")


def npm_gltfpack(work: Path) -> list[str]:
    """npm's gltfpack 1.3 (WebAssembly): tests/validator's copy, else installed under ``work``."""
    for local in (VALIDATOR / "node_modules" / ".bin" / "gltfpack",
                  work / "node" / "node_modules" / ".bin" / "gltfpack"):
        if local.exists():
            return [str(local)]
    (work / "node").mkdir(parents=True, exist_ok=True)
    subprocess.run(["npm", "install", "--prefix", str(work / "node"), "--no-audit", "--no-fund",
                    "--no-package-lock", "gltfpack@1.3.0"], check=True, capture_output=True)
    return [str(work / "node" / "node_modules" / ".bin" / "gltfpack")]


def gltf_transform() -> list[str]:
    """glTF-Transform's CLI, pinned in tests/validator (``npm install --prefix tests/validator``)."""
    ensure_validator()
    return [str(VALIDATOR / "node_modules" / ".bin" / "gltf-transform")]


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall seconds and peak RSS (MiB) of one child process."""
    # stderr to a file, not a pipe: a command that writes more than a pipe holds (reduce's
    # per-channel lines on P5) would block until it is read, and it is read after the wait.
    with tempfile.TemporaryFile() as log:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, stdin=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        log.seek(0)
        err = log.read().decode(errors="replace")
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 1) and not ALLOW_FAIL.get(cmd[0]):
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


def verdict(ratio: float, target: float) -> str:
    return f"{ratio:.2f}x (target <= {target:g}x: {'met' if ratio <= target else 'NOT MET'})"


def corpus_batch(work: Path, runs: int) -> dict:
    """One ``tweenkit resample`` over the corpus against a loop of native gltfpack over the same
    files (a shell loop: one process per file, as gltfpack is run), and ``--jobs`` against
    ``--jobs 1``."""
    corpus = SHARED / "corpus" / "gltf"
    files = sorted(str(p) for p in corpus.rglob("*") if p.suffix in (".gltf", ".glb"))
    out = work / "corpus_gp"
    out.mkdir(exist_ok=True)
    loop = ["sh", "-c", 'i=0; for f in "$@"; do i=$((i+1)); "$0" -i "$f" -o "' + str(out) +
            '/$i.glb" -af 30 -noq >/dev/null 2>&1; done', NATIVE[0], *files]
    tk = tweenkit_cmd() + ["resample", str(corpus), "--fps", "30", "--quiet"]
    cases = {"gltfpack loop": loop}
    for jobs in ("1", "2", "0"):
        shutil.rmtree(work / f"corpus_tk{jobs}", ignore_errors=True)
        cases[f"jobs {jobs}"] = tk + ["-o", str(work / f"corpus_tk{jobs}"), "--jobs", jobs, "--force"]
    res = alternate(cases, runs)
    return {"files": len(files), **{k: v[0] for k, v in res.items()}}


def p5_cases(work: Path, runs: int) -> dict:
    """P5 through every command against its peer, alternately, medians (see the module docstring)."""
    p5 = make(work, "p5.glb", "--nodes", "500", "--keys", "2000", "--duration", "60", "--seed", "5",
              "--translations")
    big = ["--max-samples", P5_SAMPLES]
    res30 = work / "p5_30.glb"
    if not res30.exists():
        timed(tweenkit_cmd() + ["resample", str(p5), "-o", str(res30), "--fps", "30"])
    gt = gltf_transform()
    gt_out = work / "p5_gltf-transform.glb"
    gt_rep = work / "p5_gltf-transform.compare.json"
    if not gt_rep.exists():
        timed(gt + ["resample", str(p5), str(gt_out)])
        # The error glTF-Transform's default tolerance reaches, measured as tweenkit measures
        # it (dense max angle against the source); tweenkit reduce is run at that bound.
        subprocess.run(tweenkit_cmd() + ["compare", str(p5), str(gt_out), "--format", "json", "-o", str(gt_rep),
                                         *big], check=True, capture_output=True)
    gt_err = float(json.loads(gt_rep.read_text())["summary"]["max_angle_deg"])
    node = shutil.which("node")
    cases = {
        "validator": [node, str(VALIDATOR / "validate.js"), str(p5)],
        "glTF-Transform resample": gt + ["resample", str(p5), str(work / "p5_gt_timed.glb")],
        "check": tweenkit_cmd() + ["check", str(p5), "--fps", "30", "--format", "json",
                                   "-o", str(work / "p5_check.json")],
        "compare": tweenkit_cmd() + ["compare", str(p5), str(res30), "--format", "json",
                                     "-o", str(work / "p5_compare.json")],
        "gimbal": tweenkit_cmd() + ["gimbal", str(p5), "--format", "csv", "-o", str(work / "p5_gimbal.csv")],
        "reduce": tweenkit_cmd() + ["reduce", str(p5), "-o", str(work / "p5_reduced.glb"),
                                    "--max-angle", repr(gt_err)],
        "convert": tweenkit_cmd() + ["convert", str(p5), str(work / "p5.usdc")],
    }
    # At the default settings: a command the defaults refuse is timed with a raised budget and
    # marked, so the table never hides a refusal.
    refused = {}
    for name, cmd in cases.items():
        if name in ("validator", "glTF-Transform resample"):
            continue
        proc = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
        if proc.returncode == 2:
            refused[name] = (proc.stderr.strip().splitlines() or [""])[-1][:200]
            cases[name] = cmd + big
    res = alternate(cases, runs)
    red = json.loads(subprocess.run(tweenkit_cmd() + ["compare", str(p5), str(work / "p5_reduced.glb"),
                                                      "--format", "json", *big],
                                    check=True, capture_output=True, text=True).stdout)
    usd_alone = timed([floor_python(), "-c", "from pxr import Sdf, Usd, UsdGeom, UsdSkel"])[1]
    return {"input_mib": p5.stat().st_size / 2 ** 20, "gltf_transform_error_deg": gt_err, "refused": refused,
            "usd_import_mib": usd_alone,
            "reduce_error_deg": float(red["summary"]["max_angle_deg"]),
            **{k: {"s": v[0], "mib": v[1]} for k, v in res.items()}}


def meshopt_load(work: Path, runs: int) -> dict:
    """Loading a gltfpack ``-c`` (EXT_meshopt_compression) scene against loading its twin that
    gltfpack wrote the same way without ``-c``: ``tweenkit inspect`` of each, alternately."""
    src = make(work, "p5.glb", "--nodes", "500", "--keys", "2000", "--duration", "60", "--seed", "5",
               "--translations")
    packed, twin = work / "p5_meshopt.glb", work / "p5_meshopt_twin.glb"
    if not packed.exists():
        timed(NATIVE + ["-i", str(src), "-o", str(packed), "-c"])
    if not twin.exists():
        timed(NATIVE + ["-i", str(src), "-o", str(twin)])
    res = alternate({"compressed": tweenkit_cmd() + ["inspect", str(packed)],
                     "twin": tweenkit_cmd() + ["inspect", str(twin)]}, runs)
    return {"compressed_mib": packed.stat().st_size / 2 ** 20, "twin_mib": twin.stat().st_size / 2 ** 20,
            "compressed_s": res["compressed"][0], "twin_s": res["twin"][0]}


#: The scaling cases: (label, channels, keys per channel); every command runs on each.
SCALES = (("keys 1x", 10, 100), ("keys 10x", 10, 1000), ("keys 100x", 10, 10000), ("keys 1000x", 10, 100000),
          ("channels 10x", 100, 100), ("channels 100x", 1000, 100), ("channels 1000x", 10000, 100))

#: One command's work in-process (load included, start-up not), by name: ``go(src, out)``.
SCALING_CODE = {
    "resample": "n,_=tk.resample(tk.load(src), tk.ResampleOptions(fps=30)); tk.save(n, out)",
    "check": "tk.check_file(src)",
    "compare": "tk.measure(tk.load(src), tk.load(ref))",
    "gimbal": "tk.find_gimbal(tk.load(src))",
    "reduce": "tk.reduce_scene(tk.load(src))",
    "convert": "from tweenkit.pipelines.convert import convert; convert(src, out_usd)",
}


def scaling(work: Path, commands=tuple(SCALING_CODE)) -> list[dict]:
    """Seconds per command and case, in one process after a warm-up pass (lazy imports), so
    the work is isolated from start-up; the best of 3."""
    rows = []
    for label, nodes, keys in SCALES:
        src = make(work, f"scale_{nodes}_{keys}.glb", "--nodes", str(nodes), "--keys", str(keys),
                   "--duration", str(max(10.0, keys / 30.0)))
        ref = work / f"scale_{nodes}_{keys}_30.glb"
        if not ref.exists():
            timed(tweenkit_cmd() + ["resample", str(src), "-o", str(ref), "--fps", "30"])
        for cmd in commands:
            # Warm-up on the smallest scene (lazy imports), then the best of 3 runs, or one run
            # when the first takes over 2 s (the big cases; their noise is small beside them).
            code = ("import time,sys; import tweenkit as tk, tweenkit.budget as B\n"
                    "small, src, ref, out, out_usd = sys.argv[1:6]\n"
                    "def go(src, ref):\n"
                    f"    {SCALING_CODE[cmd]}\n"
                    "with B.limit(10**11):\n"
                    "    go(small, small); best=1e9\n"
                    "    for _ in range(3):\n"
                    "        t=time.perf_counter(); go(src, ref); best=min(best, time.perf_counter()-t)\n"
                    "        if best > 2: break\n"
                    "print(best)")
            small = work / "scale_10_100.glb"
            proc = subprocess.run([floor_python(), "-c", code, str(small), str(src), str(ref),
                                   str(work / "scale_out.glb"), str(work / "scale_out.usdc")],
                                  capture_output=True, text=True)
            secs = float(proc.stdout.split()[-1]) if proc.returncode == 0 and proc.stdout.strip() else float("nan")
            rows.append({"command": cmd, "case": label, "channels": nodes, "keys_per_channel": keys,
                         "seconds": secs, "us_per_input_key": 1e6 * secs / (nodes * keys),
                         "error": None if proc.returncode == 0 else proc.stderr.strip().splitlines()[-1:]})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--p5-runs", type=int, default=3, help="alternating runs of the P5 cases (slow)")
    ap.add_argument("--work", type=Path, default=None, help="cache folder for generated scenes and peers")
    ap.add_argument("--skip-p5", action="store_true")
    ap.add_argument("--skip-scaling", action="store_true")
    ap.add_argument("--scaling-commands", default=",".join(SCALING_CODE),
                    help="comma-separated commands of the scaling table")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--this-python", action="store_true",
                    help="time the tweenkit of this interpreter instead of a fresh installed copy")
    a = ap.parse_args(argv)
    work = a.work or Path(tempfile.gettempdir()) / "tweenkit-bench"
    work.mkdir(parents=True, exist_ok=True)
    if not a.this_python:
        TWEENKIT[:] = install_tweenkit(work)
    NATIVE[:] = native_gltfpack()
    npm = npm_gltfpack(work)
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
        pack = ["-i", str(src), "-o", str(work / f"{name}_gp.glb"), "-af", "30", "-noq"]
        res = alternate({"native": NATIVE + pack, "npm": npm + pack, "tweenkit": resample, "floor": floor}, a.runs)
        (gw, gm), (nw, nm), (tw, tm), (fw, _) = res["native"], res["npm"], res["tweenkit"], res["floor"]
        figures[name] = {"native_s": gw, "native_mib": gm, "npm_s": nw, "npm_mib": nm, "tweenkit_s": tw,
                         "tweenkit_mib": tm, "ratio_native": tw / gw, "ratio_npm": tw / nw,
                         "memory_ratio_native": tm / gm, "floor_s": fw, "floor_ratio_native": fw / gw}
        line = (f"{name}: native gltfpack {gw:.3f} s {gm:.0f} MiB | npm gltfpack {nw:.3f} s {nm:.0f} MiB | "
                f"tweenkit {tw:.3f} s {tm:.0f} MiB | floor {fw:.3f} s ({fw / gw:.2f}x native)\n")
        if name == "P1":
            line += (f"  P1 vs npm: {verdict(tw / nw, 1.0)}; P1 vs native: {verdict(tw / gw, 2.0)}; "
                     f"P1 vs the floor: {verdict(tw / fw, 1.25)}")
        else:
            line += f"  P2 vs native: {verdict(tw / gw, 1.0)} (vs npm {tw / nw:.2f}x)"
        print(line)
    ok = verify_outputs({name: (src, work / f"{name}_tk.glb") for name, src in (("P1", p1), ("P2", p2))})
    figures["outputs"] = ok
    for name, v in ok.items():
        print(f"{name} output: {v['validator_errors']} validator errors, {v['validator_warnings']} warnings; "
              f"keys within {v['max_key_angle_deg']:.2e} deg of the source's spec curve")
    cb = corpus_batch(work, a.runs)
    figures["corpus_batch"] = cb
    print(f"corpus batch ({cb['files']} files): native gltfpack loop {cb['gltfpack loop']:.2f} s | tweenkit "
          f"--jobs 1 {cb['jobs 1']:.2f} s, --jobs 2 {cb['jobs 2']:.2f} s, --jobs 0 {cb['jobs 0']:.2f} s\n"
          f"  one run vs native loop: {verdict(cb['jobs 1'] / cb['gltfpack loop'], 1.0)}\n"
          f"  --jobs 2 vs --jobs 1: {verdict(cb['jobs 2'] / cb['jobs 1'], 1.0)}; "
          f"--jobs 0 vs --jobs 1: {verdict(cb['jobs 0'] / cb['jobs 1'], 1.0)}")
    ml = meshopt_load(work, a.runs)
    figures["meshopt_load"] = ml
    print(f"meshopt load: gltfpack -c scene ({ml['compressed_mib']:.1f} MiB) {ml['compressed_s']:.2f} s | its "
          f"uncompressed twin ({ml['twin_mib']:.1f} MiB) {ml['twin_s']:.2f} s: "
          f"{verdict(ml['compressed_s'] / ml['twin_s'], 2.0)}")
    cv = check_vs_validator(a.runs)
    figures["check"] = {**cv, "ratio": cv["tweenkit check"] / cv["validator"]}
    print(f"check over {cv['files']} corpus files: validator {cv['validator']:.2f} s | tweenkit check "
          f"{cv['tweenkit check']:.2f} s | {figures['check']['ratio']:.2f}x")
    if not a.skip_p5:
        p5 = p5_cases(work, a.p5_runs)
        figures["P5"] = p5
        v, g = p5["validator"]["s"], p5["glTF-Transform resample"]["s"]
        print(f"P5 ({p5['input_mib']:.0f} MiB): validator {v:.2f} s | glTF-Transform resample {g:.2f} s "
              f"(reaches {p5['gltf_transform_error_deg']:.4g} deg)")
        for cmd, peer, target in (("check", v, 2.0), ("compare", v, 2.0), ("gimbal", v, 1.0),
                                  ("reduce", g, 1.0), ("convert", v, 2.0)):
            r = p5[cmd]
            extra = ""
            if cmd == "reduce":
                extra = (f"; error {p5['reduce_error_deg']:.4g} deg vs glTF-Transform's "
                         f"{p5['gltf_transform_error_deg']:.4g} deg")
            if cmd == "convert":
                cap = 3 * p5["input_mib"] + p5["usd_import_mib"]
                extra = (f"; peak memory {r['mib']:.0f} MiB against 3x the input + usd-core's own "
                         f"{p5['usd_import_mib']:.0f} MiB = {cap:.0f} MiB: {verdict(r['mib'] / cap, 1.0)}")
            if cmd in p5["refused"]:
                extra += f"; REFUSED at the defaults ({p5['refused'][cmd]}), timed with --max-samples {P5_SAMPLES}"
            print(f"  P5 {cmd}: {r['s']:.2f} s, {r['mib']:.0f} MiB: {verdict(r['s'] / peer, target)}{extra}")
    k = kernel_throughput()
    figures["kernel"] = k
    print(f"slerp kernel {k['slerp_kernel_keys_per_s'] / 1e6:.1f} M keys/s; batched resample "
          f"{k['resample_keys_per_s'] / 1e6:.1f} M output keys/s")
    h = help_time(a.runs)
    figures["help_s"] = h
    print(f"tweenkit --help: {h:.3f} s")
    if not a.skip_scaling:
        rows = scaling(work, tuple(c for c in a.scaling_commands.split(",") if c))
        figures["scaling"] = rows
        print(f"{'command':9} {'case':16} {'channels':>8} {'keys/ch':>8} {'seconds':>9} {'us/key':>8}")
        for r in rows:
            print(f"{r['command']:9} {r['case']:16} {r['channels']:8d} {r['keys_per_channel']:8d} "
                  f"{r['seconds']:9.3f} {r['us_per_input_key']:8.3f}" + (f"  {r['error']}" if r["error"] else ""))
    if a.json:
        a.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
