"""The long fuzz: 10,000+ mutated corpus files through ``tweenkit_cli.app.main``.

Not collected by pytest (``tests/bench`` is in ``norecursedirs``). It uses the
CI fuzz's harness (``tests/test_fuzz.py``: the same seeds, mutations and
checks) with more cases and another seed::

    python tests/bench/fuzz_long.py                         # 10,000 cases, seed 1
    python tests/bench/fuzz_long.py --cases 50000 --seed 7 --save /tmp/fuzz-failures

Every case runs ``check`` and one of ``inspect``, ``resample`` (.glb and
.gltf), ``gimbal`` and ``compare``. A case *fails* when a command raises out
of ``main()``, returns an exit code other than 0/1/2, prints a traceback or
an "internal error", runs longer than ``--timeout`` seconds, changes an input
file, or leaves an output or temporary file behind after failing.

The summary groups failures by where they escaped; crashes the CI fuzz
already expects (``KNOWN`` in tests/test_fuzz.py: reader and writer fixes
proposed, not yet landed) are marked ``known``. ``--save DIR`` writes each
failing case (its files and a ``case.txt`` with the mutations) to
``DIR/<case>/`` for reproduction. Exit code: 0 when no failure is new, 1
otherwise. Cases are deterministic: ``(seed, index)`` always gives the same
mutated files. About 18 ms per case (10,000 cases: 3 minutes on one core).
"""
from __future__ import annotations

import argparse
import collections
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TESTS))

import test_fuzz as F  # noqa: E402  (the harness)


def signature(problem: str) -> str:
    text = problem.split(": ", 1)[1] if ": " in problem else problem
    return text.split(": ", 1)[0] if " escaped " in text else text[:120]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=1, help="the CI fuzz uses seed 0")
    ap.add_argument("--timeout", type=float, default=F.CALL_TIMEOUT, help="seconds per command")
    ap.add_argument("--save", type=Path, help="write failing cases here")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    args = ap.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="tweenkit-fuzz-"))
    os.chdir(work)  # no pyproject.toml above: defaults only
    start = time.monotonic()
    failures = 0
    new = 0
    by_sig: dict[str, list[str]] = collections.defaultdict(list)
    try:
        for case in F.cases(args.cases, args.seed):
            problems = F.run_case(case, work / "case", args.timeout)
            if not args.quiet and case.index % 250 == 0:
                print(f"\r{case.index}/{args.cases} cases, {failures} failing, "
                      f"{time.monotonic() - start:.0f} s", end="", file=sys.stderr, flush=True)
            if not problems:
                continue
            failures += 1
            is_known = F.only_known(problems)
            new += not is_known
            for p in problems:
                if "internal error" not in p or len(problems) == 1:
                    by_sig[("known  " if F.known(p) else "NEW    ") + signature(p)].append(case.describe())
            if args.save:
                folder = args.save / f"seed{args.seed}-case{case.index}"
                if folder.exists():
                    shutil.rmtree(folder)
                for rel, data in case.files.items():
                    (folder / rel).parent.mkdir(parents=True, exist_ok=True)
                    (folder / rel).write_bytes(data)
                (folder / "case.txt").write_text(case.describe() + "\n" + "\n".join(problems) + "\n")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    elapsed = time.monotonic() - start
    print(file=sys.stderr)
    print(f"{args.cases} cases (seed {args.seed}) in {elapsed:.0f} s: {failures} failing, {new} with a new problem")
    for sig, where in sorted(by_sig.items(), key=lambda kv: (-len(kv[1]), kv[0])):
        print(f"{len(where):6}  {sig}\n        e.g. {where[0]}")
    return 1 if new else 0


if __name__ == "__main__":
    sys.exit(main())
