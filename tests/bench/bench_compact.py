#!/usr/bin/env python3
"""Benchmark of issue #30: ``tweenkit reduce --compact`` against gltfpack and glTF-Transform.

    python tests/bench/bench_compact.py [--work DIR] [--skip-p5] [--keep DIR] [--self-test]

Prints the issue's table in one run: for each input, the peers' outputs and tweenkit's
compact output at the peer's errors, their animation bytes, the ratio, the errors reached,
the target and MET / NOT MET, and the time and peak memory of every run; then the key
counts against glTF-Transform ``resample``; then, for each target not met, the bytes of
both sides broken down by kind.

**Animation bytes**: the bytes of the bufferViews that animation samplers' accessors (input
and output) use; for a meshopt-compressed view its compressed length
(``extensions.EXT_meshopt_compression.byteLength``), else the view's ``byteLength``; each view
counted once; broken down into times / rotations / translations / scales / weights by what
the accessors are used for, a view used by several kinds split **proportionally** to the
bytes each accessor spans in it. Counted from the GLB's JSON chunk by ``glb_bytes.py``, not by
tweenkit's reader.

**Errors**: ``tweenkit compare SOURCE OUTPUT --format json`` (the ``--work`` checkout's):
rotation = ``summary.max_angle_deg`` (dense max angle, degrees), translation = the largest
``max_value_error`` of the translation channels (Euclidean, scene units), world =
``summary.max_distance`` (virtual vertices at the shell distance through the hierarchy).
compare matches channels by node name and structure, so gltfpack's renumbered nodes are
matched (an unmatched channel is reported in the row; none is on these inputs, so ``-kn``
is not needed). "At X's errors" means at or below X's rotation, translation and world
errors together: tweenkit runs with ``--max-angle/--max-translation/--max-distance`` set to
them (``--max-translation`` left out when the source animates no translation) and the row
is MET when its bytes meet the ratio **and** its measured errors are no larger.

**tweenkit's rows**: "≤ 0.05°" rows run ``reduce --compact --max-angle 0.05
--max-translation T`` with T gltfpack ``-cc``'s measured translation error (tweenkit may not
be worse than the peer in translation; tweenkit's default 1e-4 when the source has no
translation channel), the world bound off. Every tweenkit command gets ``--max-samples
10000000000`` (P5 is past the default budget on purpose; the budget changes no result).

**Independent decoder check**: every EXT_meshopt_compression view of each compact output is
decoded by npm meshoptimizer's decoder (tests/validator/meshopt.mjs), written into a plain
.glb without the extension, and ``tweenkit compare SOURCE DECODED`` must stay within the
bounds the output was made with; the check also says whether that twin measures as tweenkit's
own reading of the compressed file does (they can differ: the spec lets a QUATERNION or
OCTAHEDRAL decoder round by one unit either way, and meshoptimizer's and tweenkit's
decoders do on some keys; a difference makes the run exit 1). Every output (peers', tweenkit's and the decoded ones)
goes through the Khronos validator (tests/validator/validate.js): 0 errors.

**Peers**: native ``/usr/bin/gltfpack`` ``-cc`` and ``-cc -af F`` with F the source's key rate
(the median over samplers of (keys - 1) / span, rounded), glTF-Transform ``resample`` then
``meshopt`` (tests/validator/node_modules/.bin/gltf-transform, default options).

**Inputs**: the corpus's Robot, Wizard and Girl (bakes); ``make_scene.py --nodes 60 --keys
241 --duration 10 --translations`` (a bake at a mean 24 keys/s; make_scene jitters the key
times); a dense take ``make_scene.py --nodes 60 --keys 3601 --duration 60 --translations``
(60 keys/s, 60 s); P5 as bench_perf.py makes it (500 nodes x 2000 keys, 60 s,
translations; ``--skip-p5`` leaves it out, it is slow). The take and P5 are "takes", the
rest "bakes".

**Keys row**: tweenkit ``reduce`` (not compact) at glTF-Transform ``resample``'s rotation
error (its other bounds at their defaults, as bench_reduce.py runs it), rotation keys
counted from both files' JSON; target ≤ 0.6× on bakes, ≤ 0.95× on takes. It also has
bench_reduce.py's smooth scene (``make_scene.py --nodes 30 --keys 1500 --duration 10``,
150 keys/s), the scene on which the issue says the target is met today.

``--work DIR`` runs that checkout's tweenkit (``python -m tweenkit_cli`` with
PYTHONPATH=DIR/lib:DIR/cli; default this checkout). When its ``reduce`` has no ``--compact``,
the compact rows say "tweenkit --compact not available" and the rest runs. Times are of one
run each (wall seconds, peak RSS of the process); the machine is shared, so they are
indicative; the targets here are bytes. Not collected by pytest (tests/bench is in
norecursedirs).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path[:0] = [str(HERE), str(ROOT / "tests")]

import glb_bytes as G  # noqa: E402
from bench_perf import SHARED, VALIDATOR, ensure_validator, make, native_gltfpack  # noqa: E402

BIG = ["--max-samples", "10000000000"]
UNAVAILABLE = "tweenkit --compact not available"
#: Slack on "no larger than the peer's error": the JSON's decimal rounding and float64 noise.
REL = 1e-9
#: The corpus inputs (name, path under the corpus) and the generated ones (name, make_scene.py's arguments).
CORPUS_CASES = [("Robot", "gltf/Robot/robot.glb"), ("Wizard", "gltf/Wizard/Wizard.glb"), ("Girl", "gltf/Girl/girl.glb")]
SCENES = {"smooth150": ["--nodes", "30", "--keys", "1500", "--duration", "10", "--seed", "0"],
          "bake24": ["--nodes", "60", "--keys", "241", "--duration", "10", "--seed", "3", "--translations"],
          "take60": ["--nodes", "60", "--keys", "3601", "--duration", "60", "--seed", "4", "--translations"],
          "P5": ["--nodes", "500", "--keys", "2000", "--duration", "60", "--seed", "5", "--translations"]}
#: Inputs of the keys table only: bench_reduce.py's smooth scene (its defaults), where the
#: keys target is "met today".
KEYS_ONLY = {"smooth150"}
#: The takes (the rest are bakes): the issue's "dense take" and P5.
TAKES = {"take60", "P5"}


@dataclass
class Run:
    """One command: exit code, wall seconds, peak RSS (MiB), its last stderr line."""
    code: int
    secs: float
    mib: float
    err: str = ""


@dataclass
class Output:
    """A file some tool wrote, what it took, and how far it is from the source."""
    label: str
    path: Path | None
    run: Run | None = None
    bytes: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    keys: int = 0
    note: str = ""
    #: the bounds tweenkit was run with (command-line names), for the decoder check
    bounds: dict = field(default_factory=dict)
    decoded: Path | None = None
    decoded_errors: dict = field(default_factory=dict)


#: Address-space cap of tweenkit's processes (bytes). Not the peers': node's WebAssembly
#: reserves more address space than that up front.
TWEENKIT_AS = 6_000_000 * 1024


def _cap_memory() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (TWEENKIT_AS, TWEENKIT_AS))


def run(cmd: list, env: dict | None = None, capped: bool = False) -> Run:
    """Run ``cmd`` (stdout dropped, stderr kept to a file: a pipe could fill and block);
    ``capped``: under :data:`TWEENKIT_AS`."""
    with tempfile.TemporaryFile() as log:
        t0 = time.perf_counter()
        proc = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.DEVNULL, stderr=log,
                                stdin=subprocess.DEVNULL, env=env, preexec_fn=_cap_memory if capped else None)
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        except BaseException:
            proc.kill()
            raise
        wall = time.perf_counter() - t0
        log.seek(0)
        lines = log.read().decode(errors="replace").strip().splitlines()
    return Run(os.waitstatus_to_exitcode(status), wall, usage.ru_maxrss / 1024.0, lines[-1][:300] if lines else "")


class Tweenkit:
    """The ``--work`` checkout's CLI."""

    def __init__(self, work: Path):
        self.env = {**os.environ, "PYTHONPATH": f"{work}/lib:{work}/cli", "OPENBLAS_NUM_THREADS": "1"}
        self.cmd = [sys.executable, "-m", "tweenkit_cli"]
        helptext = subprocess.run(self.cmd + ["reduce", "--help"], env=self.env, capture_output=True, text=True,
                                  stdin=subprocess.DEVNULL).stdout
        self.compact = "--compact" in helptext

    def __call__(self, *args) -> Run:
        return run(self.cmd + list(args), env=self.env, capped=True)

    def errors(self, src: Path, out: Path, report: Path) -> dict:
        """The errors of ``out`` against ``src`` (see the module docstring), from compare's JSON."""
        r = self("compare", src, out, "--format", "json", "-o", report, *BIG)
        if r.code not in (0, 1) or not report.exists():
            raise RuntimeError(f"compare {out} failed ({r.code}): {r.err}")
        rep = json.loads(report.read_text())
        s = rep["summary"]
        trans = [c["max_value_error"] for c in rep["channels"]
                 if c["path"] == "translation" and c["max_value_error"] is not None]
        return {"rot": float(s["max_angle_deg"] or 0.0), "trans": float(max(trans, default=0.0)),
                "dist": float(s["max_distance"] or 0.0), "has_trans": bool(trans),
                "unmatched": int(s.get("unmatched") or 0) + int(s.get("unmatched_animations") or 0)}


def measure(tk: Tweenkit, src: Path, o: Output) -> Output:
    """Fill ``o``'s bytes, errors and keys from its file."""
    doc, _ = G.read_glb(o.path)
    o.bytes = G.animation_bytes(doc)
    o.keys = G.rotation_keys(doc)
    o.errors = tk.errors(src, o.path, o.path.with_suffix(".compare.json"))
    return o


def peers(src: Path, d: Path, fps: int, gltfpack: list[str], gt: str) -> dict[str, Output]:
    """The peers' outputs of ``src`` (each timed)."""
    outs = {}
    for label, extra in (("gltfpack -cc", ["-cc"]), (f"gltfpack -cc -af {fps}", ["-cc", "-af", str(fps)])):
        p = d / (label.replace(" ", "_").replace("-", "") + ".glb")
        outs[label] = Output(label, p, run([*gltfpack, "-i", src, "-o", p, *extra]))
    mid, p = d / "gt_resample.glb", d / "gt_resample_meshopt.glb"
    r1 = run([gt, "resample", src, mid])
    r2 = run([gt, "meshopt", mid, p])
    outs["glTF-T resample"] = Output("glTF-T resample", mid, r1)
    outs["glTF-T resample+meshopt"] = Output("glTF-T resample+meshopt", p,
                                             Run(max(r1.code, r2.code), r1.secs + r2.secs, max(r1.mib, r2.mib),
                                                 r2.err or r1.err))
    for o in outs.values():
        if o.run.code != 0:
            raise RuntimeError(f"{o.label} failed on {src} ({o.run.code}): {o.run.err}")
    return outs


def bounds_at(e: dict) -> dict:
    """tweenkit's bounds at a peer's errors ``e``."""
    b = {"--max-angle": e["rot"], "--max-distance": e["dist"]}
    if e["has_trans"]:
        b["--max-translation"] = e["trans"]
    return b


def tweenkit_row(tk: Tweenkit, src: Path, path: Path, bounds: dict, compact: bool = True) -> Output:
    label = "tweenkit reduce" + (" --compact" if compact else "")
    if compact and not tk.compact:
        return Output(label, None, note=UNAVAILABLE)
    args = [a for k, v in bounds.items() for a in (k, repr(float(v)))]
    r = tk("reduce", src, "-o", path, *(["--compact"] if compact else []), *args, "--quiet", *BIG)
    o = Output(label, path, r)
    if r.code != 0 or not path.exists():
        o.note = f"exit {r.code}: {r.err}"
        o.path = None
        return o
    o.bounds = bounds
    return measure(tk, src, o)


def within(e: dict, bounds: dict) -> bool:
    """Are the errors ``e`` within ``bounds`` (command-line names)?"""
    key = {"--max-angle": "rot", "--max-translation": "trans", "--max-distance": "dist"}
    return all(e[key[k]] <= v * (1 + REL) + 1e-15 for k, v in bounds.items() if k in key)


def decoder_check(tk: Tweenkit, src: Path, o: Output, oracle) -> str:
    """Decode ``o``'s meshopt views with meshoptimizer's decoder into a plain .glb; compare it
    with the source: 'holds' when its errors are within the bounds ``o`` was made with."""
    plain = o.path.with_name(o.path.stem + ".decoded.glb")
    n = G.decode_to_plain(o.path, plain, oracle)
    e = tk.errors(src, plain, plain.with_suffix(".compare.json"))
    o.decoded, o.decoded_errors = plain, e
    ok = within(e, o.bounds)
    # tweenkit reads the compressed file with its own decoder: the two readings must agree
    same = all(abs(e[k] - o.errors[k]) <= 1e-9 * max(1.0, o.errors[k]) for k in ("rot", "trans", "dist"))
    return (f"{'holds' if ok else 'BROKEN'} ({n} views; {fmt_err(e)}; "
            f"{'the same as' if same else 'NOT the same as'} tweenkit's reading of the compressed file)")


def fmt_err(e: dict) -> str:
    if not e:
        return "-"
    extra = f", {e['unmatched']} unmatched" if e.get("unmatched") else ""
    return f"{e['rot']:.4g}° / {e['trans']:.3g} / {e['dist']:.3g}{extra}"


def fmt_run(r: Run | None) -> str:
    return "-" if r is None else f"{r.secs:.2f} s, {r.mib:.0f} MiB"


def self_test(work: Path, gltfpack: list[str], oracle, tk: "Tweenkit") -> int:
    """The byte counter on a hand-built document and on gltfpack -cc's Robot against a hand
    count, and the decoder harness on that file (its decoded twin measures as the file)."""
    doc = {"accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 10, "type": "SCALAR"},        # times, 40 B
        {"bufferView": 0, "componentType": 5126, "count": 10, "type": "SCALAR", "byteOffset": 40},  # times
        {"bufferView": 1, "componentType": 5122, "count": 10, "type": "VEC4", "normalized": True},  # rotations
        {"bufferView": 2, "componentType": 5126, "count": 10, "type": "VEC3"},          # translations, 120 B
        {"bufferView": 2, "componentType": 5126, "count": 5, "type": "VEC3", "byteOffset": 120},   # scales, 60 B
        {"componentType": 5126, "count": 10, "type": "SCALAR"},                          # weights, no view
        {"bufferView": 3, "componentType": 5126, "count": 99, "type": "VEC3"}],          # a mesh: not counted
        "bufferViews": [{"buffer": 0, "byteLength": 80},
                        {"buffer": 1, "byteLength": 80, "extensions": {"EXT_meshopt_compression": {
                            "buffer": 0, "byteOffset": 80, "byteLength": 33, "byteStride": 8, "count": 10,
                            "mode": "ATTRIBUTES", "filter": "QUATERNION"}}},
                        {"buffer": 0, "byteLength": 180}, {"buffer": 0, "byteLength": 1188}],
        "animations": [{"samplers": [{"input": 0, "output": 2}, {"input": 1, "output": 3}, {"input": 0, "output": 4},
                                     {"input": 1, "output": 5}],
                        "channels": [{"sampler": 0, "target": {"path": "rotation"}},
                                     {"sampler": 1, "target": {"path": "translation"}},
                                     {"sampler": 2, "target": {"path": "scale"}},
                                     {"sampler": 3, "target": {"path": "weights"}}]}]}
    b = G.animation_bytes(doc)
    want = {"total": 80 + 33 + 180, "times": 80, "rotations": 33, "translations": 120, "scales": 60, "weights": 0}
    bad = {k: (b[k], v) for k, v in want.items() if abs(b[k] - v) > 1e-9}
    print(f"hand-built document: {'ok' if not bad else f'WRONG {bad}'}")
    failures = bool(bad)

    d = work / "selftest"
    d.mkdir(parents=True, exist_ok=True)
    src = SHARED / "corpus" / "gltf" / "Robot" / "robot.glb"
    out = d / "robot_cc.glb"
    version = subprocess.run([*gltfpack, "-v"], capture_output=True, text=True).stdout.strip()
    run([*gltfpack, "-i", src, "-o", out, "-cc"])
    doc, _ = G.read_glb(out)
    b = G.animation_bytes(doc)
    # Hand count (gltfpack 0.18 -cc of robot.glb): the samplers use views 6 (times, compressed
    # 1972 B), 7 (translations, EXPONENTIAL, 4315 B) and 8 (rotations, QUATERNION, 16769 B);
    # gltfpack drops the constant scale tracks.
    if version.startswith("gltfpack 0.18"):
        want = {"total": 1972 + 4315 + 16769, "times": 1972, "rotations": 16769, "translations": 4315, "scales": 0}
        bad = {k: (b[k], v) for k, v in want.items() if abs(b[k] - v) > 1e-6}
        print(f"gltfpack -cc robot.glb against the hand count: {'ok' if not bad else f'WRONG {bad}'}")
        failures |= bool(bad)
    else:
        print(f"gltfpack -cc robot.glb: the hand count is for gltfpack 0.18, not {version!r}: skipped")
    o = measure(tk, src, Output("gltfpack -cc", out))
    o.bounds = bounds_at(o.errors)
    check = decoder_check(tk, src, o, oracle)
    rep = validate([out, o.decoded])
    nerr = {Path(p).name: r["numErrors"] for p, r in rep.items()}
    print(f"decoded twin of gltfpack -cc robot.glb: {check}; validator errors {nerr}")
    failures |= any(nerr.values()) or not check.startswith("holds") or "NOT the same" in check
    print("self-test", "FAILED" if failures else "passed")
    return 1 if failures else 0


def validate(paths) -> dict:
    ensure_validator()
    proc = subprocess.run([shutil.which("node"), str(VALIDATOR / "validate.js"), *map(str, paths)],
                          capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-1000:])
    return json.loads(proc.stdout)


def verdict(ratio: float | None, target: float, errors_ok: bool) -> str:
    """MET, or NOT MET saying which: the ratio, the errors or both."""
    if ratio is None:
        return "-"
    why = [w for w, bad in (("ratio", ratio > target), ("errors", not errors_ok)) if bad]
    return "MET" if not why else f"**NOT MET** ({', '.join(why)})"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=ROOT, help="the checkout whose tweenkit runs (default: this one)")
    ap.add_argument("--keep", type=Path, default=None, help="write scenes and outputs here (default: a temp folder)")
    ap.add_argument("--skip-p5", action="store_true", help="leave out P5 (slow)")
    ap.add_argument("--only", default=None, help="run only the inputs whose name contains this")
    ap.add_argument("--self-test", action="store_true", help="check the byte counter and the decoder harness, then exit")
    args = ap.parse_args()
    work_checkout = args.work.resolve()
    tk = Tweenkit(work_checkout)
    scratch = args.keep or Path(tempfile.mkdtemp(prefix="tweenkit-compact-"))
    scratch.mkdir(parents=True, exist_ok=True)
    from helpers import meshopt_oracle

    gltfpack = native_gltfpack()
    if args.self_test:
        return self_test(scratch, gltfpack, meshopt_oracle, tk)
    ensure_validator()
    gt = str(VALIDATOR / "node_modules" / ".bin" / "gltf-transform")
    cases = [(n, "bake", SHARED / "corpus" / p) for n, p in CORPUS_CASES]
    for name, scene_args in SCENES.items():
        if name == "P5" and args.skip_p5:
            continue
        cases.append((name, "take" if name in TAKES else "bake", make(scratch, f"{name}.glb", *scene_args)))
    if args.only:
        cases = [c for c in cases if args.only.lower() in c[0].lower()]

    rows, keyrows, breakdowns, checks, outputs = [], [], [], [], []
    for name, kind, src in cases:
        print(f"{name}: peers ...", file=sys.stderr)
        d = scratch / name
        d.mkdir(exist_ok=True)
        fps = round(G.key_rate(*G.read_glb(src)))
        ps = peers(src, d, fps, gltfpack, gt)
        for o in ps.values():
            measure(tk, src, o)
            outputs.append(o.path)
        cc, af, gtr, gtm = ps["gltfpack -cc"], ps[f"gltfpack -cc -af {fps}"], ps["glTF-T resample"], \
            ps["glTF-T resample+meshopt"]
        todo = []
        if kind == "bake":
            b = {"--max-angle": 0.05}
            b["--max-translation"] = cc.errors["trans"] if cc.errors["has_trans"] and cc.errors["trans"] > 0 else 1e-4
            todo.append((cc, b, 1.0, "rotation ≤ 0.05°", "tk_005.glb"))
        else:
            todo.append((cc, bounds_at(cc.errors), 1.0, "at its errors", "tk_at_cc.glb"))
        todo.append((af, bounds_at(af.errors), 1.0, "at its errors", "tk_at_af.glb"))
        todo.append((gtm, bounds_at(gtm.errors), 0.75, "at its errors", "tk_at_gt.glb"))
        if name in KEYS_ONLY:
            todo = []
        for peer, b, target, how, fname in todo:
            print(f"{name}: tweenkit at {peer.label} ...", file=sys.stderr)
            t = tweenkit_row(tk, src, d / fname, b)
            ratio = t.bytes["total"] / peer.bytes["total"] if t.bytes else None
            if t.path is not None:
                err_ok = within(t.errors, b)  # b: 0.05° and gltfpack's translation error, or the peer's errors
                outputs.append(t.path)
                check = decoder_check(tk, src, t, meshopt_oracle)
                outputs.append(t.decoded)
                checks.append((name, peer.label, check))
            else:
                err_ok = False
            v = verdict(ratio, target, err_ok)
            rows.append((name, f"{peer.label} ({how})", peer, t, ratio, f"≤ {target:g}×", v))
            if v != "MET":
                breakdowns.append((name, peer, t))
        # keys: tweenkit reduce (not compact) at glTF-Transform resample's rotation error
        kt = tweenkit_row(tk, src, d / "tk_reduce_at_gt.glb", {"--max-angle": gtr.errors["rot"]}, compact=False)
        target = 0.6 if kind == "bake" else 0.95
        kr = kt.keys / gtr.keys if kt.path is not None and gtr.keys else None
        keyrows.append((name, kind, gtr, kt, kr, target,
                        verdict(kr, target, kt.path is not None and kt.errors["rot"] <= gtr.errors["rot"] * (1 + REL))))
        if kt.path is not None:
            outputs.append(kt.path)

    print("validating every output ...", file=sys.stderr)
    report = validate(outputs)
    bad = {Path(p).parent.name + "/" + Path(p).name: r["numErrors"] for p, r in report.items() if r["numErrors"]}

    print(f"\n`bench_compact.py`: tweenkit {work_checkout} (--compact {'available' if tk.compact else 'NOT available'}), "
          f"{' '.join(gltfpack)} ({subprocess.run([*gltfpack, '-v'], capture_output=True, text=True).stdout.strip()}), "
          f"glTF-Transform {subprocess.run([gt, '--version'], capture_output=True, text=True).stdout.strip()}.")
    print("Errors: rotation ° / translation / world distance (tweenkit compare against the source). "
          "Bytes: animation bytes (compressed views at their compressed length).\n")
    print("| input | peer | peer bytes | peer errors | peer run | tweenkit bytes | ratio | tweenkit errors | "
          "tweenkit run | target | |")
    print("| --- | --- | ---: | --- | --- | ---: | ---: | --- | --- | --- | --- |")
    for name, peer_label, peer, t, ratio, target, v in rows:
        tb = f"{t.bytes['total']:,}" if t.bytes else t.note
        print(f"| {name} | {peer_label} | {peer.bytes['total']:,} | {fmt_err(peer.errors)} | {fmt_run(peer.run)} | "
              f"{tb} | {'-' if ratio is None else f'{ratio:.3f}×'} | {fmt_err(t.errors)} | {fmt_run(t.run)} | "
              f"{target} | {v} |")
    print("\nKeys: rotation keys of tweenkit `reduce` (not compact) at glTF-Transform `resample`'s rotation error.\n")
    print("| input | kind | glTF-T keys | glTF-T rotation error | tweenkit keys | tweenkit rotation error | "
          "tweenkit run | ratio | target | |")
    print("| --- | --- | ---: | ---: | ---: | ---: | --- | ---: | --- | --- |")
    for name, kind, gtr, kt, kr, target, v in keyrows:
        tkeys = f"{kt.keys:,}" if kt.path is not None else kt.note
        terr = f"{kt.errors['rot']:.4g}°" if kt.errors else "-"
        print(f"| {name} | {kind} | {gtr.keys:,} | {gtr.errors['rot']:.4g}° | {tkeys} | {terr} | {fmt_run(kt.run)} | "
              f"{'-' if kr is None else f'{kr:.3f}×'} | ≤ {target:g}× | {v} |")
    print(f"\nValidator: {len(report)} outputs (peers', tweenkit's, decoded twins), "
          f"{'0 errors' if not bad else f'ERRORS in {bad}'}.")
    if checks:
        print("Independent decoder (npm meshoptimizer) on tweenkit's compact outputs:")
        for name, label, check in checks:
            print(f"- {name}, at {label}: {check}")
    elif not tk.compact:
        print(f"Independent decoder: {UNAVAILABLE}.")
    if breakdowns:
        print("\nTargets not met, bytes by kind (times / rotations / translations / scales / weights; "
              "container = the animation's JSON, not counted):\n")
        print("| input | file | total | times | rotations | translations | scales | weights | container |")
        print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
        for name, peer, t in breakdowns:
            for o in (peer, t):
                if not o.bytes:
                    print(f"| {name} | {o.label} | {o.note} | | | | | | |")
                    continue
                b = o.bytes
                print(f"| {name} | {o.label} | {b['total']:,} | " + " | ".join(
                    f"{b[k]:,.0f}" for k in ("times", "rotations", "translations", "scales", "weights", "container"))
                      + " |")
    met = (all(r[-1] == "MET" for r in rows) and all(r[-1] == "MET" for r in keyrows) and not bad
           and all(c.startswith("holds") and "NOT the same" not in c for _, _, c in checks))
    print(f"\nscratch: {scratch}")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
