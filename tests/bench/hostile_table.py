#!/usr/bin/env python3
"""The hostile cases (tests/hostile/*_cases.py) as a table: exit code, first stderr line, peak memory, time.

    python tests/bench/hostile_table.py [--code DIR] [--cap-mb 4096] [--timeout S] [-k TEXT] [--markdown]

Each case is built in a fresh folder and run as ``python -m tweenkit_cli ARGS`` in its own
process, with ``DIR/lib`` and ``DIR/cli`` first on the path (default: this checkout; give a
``git worktree`` of an older commit for the "before" column). Peak memory is the child's
maximum resident set (``wait4``); the child runs under an address-space cap (``--cap-mb``,
so a case that would take the machine's memory ends in MemoryError instead) and is killed
after ``--timeout`` seconds (then: ``timeout``). Not collected by pytest.
"""
from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))   # tests/: helpers, hostile


def run(case, code: Path, cap_mb: int, timeout: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "case"
        folder.mkdir()
        args = [str(a) for a in case.build(folder)]
        env = dict(os.environ, NO_COLOR="1", **(case.env or {}),
                   PYTHONPATH=os.pathsep.join([str(code / "lib"), str(code / "cli")]))

        def limits():
            os.setsid()
            if cap_mb:
                resource.setrlimit(resource.RLIMIT_AS, (cap_mb << 20, cap_mb << 20))

        start = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "tweenkit_cli", *args], cwd=folder, env=env,
                                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                preexec_fn=limits)
        if case.stdin:
            proc.stdin.write(case.stdin)
        proc.stdin.close()
        deadline, status, usage = start + timeout, None, None
        while status is None:
            pid, st, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                status, usage = st, ru
            elif time.perf_counter() > deadline:
                os.killpg(proc.pid, signal.SIGKILL)
                _, status, usage = os.wait4(proc.pid, 0)
                status = "timeout"
            else:
                time.sleep(0.02)
        seconds = time.perf_counter() - start
        err = proc.stderr.read().decode("utf-8", "replace")
        code_ = status if status == "timeout" else (
            os.waitstatus_to_exitcode(status) if hasattr(os, "waitstatus_to_exitcode") else status >> 8)
        first = next((line for line in err.splitlines() if line.strip()), "")
        prefix = "".join(f"{k}={v} " for k, v in (case.env or {}).items())
        return {"case": case.name, "command": prefix + "tweenkit " + " ".join(args), "exit": code_,
                "stderr": first, "peak_mb": usage.ru_maxrss / 1024 if usage else None, "seconds": seconds,
                "lines": err.count("\n")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--code", type=Path, default=HERE.parents[2], help="checkout whose lib/ and cli/ to run")
    ap.add_argument("--cap-mb", type=int, default=4096, help="address-space cap per case, MiB (0: none)")
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("-k", default="", help="only cases whose name holds this text")
    ap.add_argument("--markdown", action="store_true", help="a Markdown table (default: tab-separated)")
    a = ap.parse_args(argv)
    from hostile.cases import all_cases

    from tweenkit.report.escape import terminal_line   # a case's names are hostile in the table too

    rows = [run(c, a.code.resolve(), a.cap_mb, a.timeout) for c in all_cases() if a.k in c.name]
    head = ["case", "command", "exit", "first stderr line", "peak MB", "s"]
    if a.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
    for r in rows:
        cells = [r["case"], f"`{terminal_line(r['command'][:140])}`", str(r["exit"]),
                 terminal_line(r["stderr"][:160]).replace("|", "\\|"), f"{r['peak_mb']:.0f}" if r["peak_mb"] else "-",
                 f"{r['seconds']:.2f}"]
        print(("| " + " | ".join(cells) + " |") if a.markdown else "\t".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
