#!/usr/bin/env python3
"""Check a differential run (tests/bench/differential.py) of the closed-form gimbal change.

    python tests/bench/gimbal_tolerance.py BASE_RECORD CHANGE_RECORD

Both arguments are the ``rec-*`` folders a ``differential.py --base REV --work DIR`` run leaves
in DIR. It asserts that only gimbal commands differ (``gimbal-json``, ``gimbal-csv`` and the
gimbal HTML pages and plots) with the same exit codes, and, for every ``gimbal-json``, that
each channel's figures moved as the closed form allows (see
tests/lib/measurement/test_gimbal_arcs.py, which checks the same bounds against the dense
reference on every corpus channel, unrounded):

* ``min_margin_deg`` and ``recommended_margin_deg`` no higher than before (plus the report's
  rounding) and no more than ``--miss`` degrees lower (default 1°: the grid's own bound at
  the corpus' rotation speeds; the exact per-channel bound, ``Arcs.dense_miss``, is asserted
  unrounded by test_every_corpus_channel_is_within_the_tolerance);
* the same flips, euler-vs-slerp figures and, unless the margins tie, the same recommendation;
* ``flagged`` the same unless the minimum sits within that bound of the threshold.

Prints one line per changed command and a summary; exits 1 on any violation. Not collected by
pytest (tests/bench is in norecursedirs).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: Rounding of the JSON report's degrees (4 decimals).
ROUND = 1e-4
GIMBAL = ("gimbal-json", "gimbal-csv", "gimbal-html", "gimbal-plot")


def _json(rec: Path, result: dict):
    text = result["stdout"]
    return json.loads(text) if text.strip() else None


def check_channels(key: str, a: dict, b: dict, miss: float, thr: float = 10.0) -> list[str]:
    bad = []
    for fa, fb in zip(a["files"], b["files"]):
        for ca, cb in zip(fa.get("channels", []), fb.get("channels", [])):
            where = f"{key} {ca['node']} {ca['order']}"
            for name in ("min_margin_deg", "recommended_margin_deg"):
                x, y = ca[name], cb[name]
                if not (x - miss - ROUND <= y <= x + ROUND):
                    bad.append(f"{where}: {name} {x} -> {y}")
            for name in ("euler_flips", "euler_vs_slerp_deg", "node", "order", "animation"):
                if ca[name] != cb[name]:
                    bad.append(f"{where}: {name} {ca[name]} -> {cb[name]}")
            if ca["recommended_order"] != cb["recommended_order"] and \
                    abs(ca["recommended_margin_deg"] - cb["recommended_margin_deg"]) > miss + ROUND:
                bad.append(f"{where}: recommended {ca['recommended_order']} -> {cb['recommended_order']}")
            if ca["flagged"] != cb["flagged"] and abs(ca["min_margin_deg"] - thr) > miss + ROUND:
                bad.append(f"{where}: flagged {ca['flagged']} -> {cb['flagged']}")
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", type=Path)
    ap.add_argument("change", type=Path)
    ap.add_argument("--miss", type=float, default=1.0, help="degrees a minimum may drop (the grid's bound)")
    a = ap.parse_args(argv)
    ra = json.loads((a.base / "results.json").read_text())
    rb = json.loads((a.change / "results.json").read_text())
    bad, changed, figures = [], 0, 0
    for key in sorted(set(ra) | set(rb)):
        x, y = ra.get(key), rb.get(key)
        if x is None or y is None:
            bad.append(f"{key}: only on one side")
            continue
        if (x["exit"], x["stdout"], x["stderr"], x["files"]) == (y["exit"], y["stdout"], y["stderr"], y["files"]):
            continue
        changed += 1
        name = key.rsplit("::", 1)[1]
        if name not in GIMBAL:
            bad.append(f"{key}: a non-gimbal command changed")
        elif x["exit"] != y["exit"]:
            bad.append(f"{key}: exit {x['exit']} -> {y['exit']}")
        elif name == "gimbal-json":
            ja, jb = _json(a.base, x), _json(a.change, y)
            if ja is not None and jb is not None:
                figures += sum(len(f.get("channels", [])) for f in ja["files"])
                bad += check_channels(key, ja, jb, a.miss)
        print(f"changed: {key}")
    for line in bad:
        print("VIOLATION", line)
    print(f"{len(set(ra) | set(rb))} commands, {changed} changed, {figures} gimbal channel-orders checked, "
          f"{len(bad)} violations")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
