#!/usr/bin/env python3
"""The differences of a differential run (differential.py) that the exact figures (issue #29)
may make, asserted within their documented tolerance, not eyeballed.

    python tests/bench/differential_tolerance.py BASE_RECORD CHANGE_RECORD

The two folders are differential.py's records (``rec-REV`` and ``rec-change`` under its work
folder). For every command whose exit code must not change, and every JSON output (stdout or
a recorded file) that differs, each channel row is compared field by field:

* ``max_angle_deg`` (and reduce's ``max_error``, the same figure for rotations; other paths
  are unchanged, so equal): the certified one is never below the dense one by more than 1e-4°, and
  above it by at most 5% + 1e-4° (the grid's miss; tests/bench/arc_vs_dense.py asserts the
  tight speed-based bound on the library figures);
* ``mean_angle_deg``, ``rms_angle_deg``: within 15% + 1e-6° (time averages against the dense
  sample means, which were up to 14% off on the corpus);
* ``max_value_error`` (translation, scale): equal to 1e-9 relative;
* ``max_distance``: equal, or null in check's outputs (no shell distance without --max-distance);
* times (``worst_time``, ``distance_time``, reduce's ``error_time``): free, a tie between
  equal maxima may move;
* every other field: equal.

Text, Markdown and other outputs are counted, not parsed (they print the same figures).
Prints a count; exits 1 with the first violations. Not collected by pytest.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

FREE = {"worst_time", "distance_time", "time", "error_time"}


def _close(old, new, rel, ab) -> bool:
    return abs(new - old) <= rel * abs(old) + ab


def _field(key: str, old, new, where: str, bad: list) -> None:
    """Append to ``bad`` what of ``old`` -> ``new`` (field ``key`` at ``where``) is outside the tolerance."""
    if old == new or key in FREE:
        return
    num = isinstance(old, (int, float)) and isinstance(new, (int, float))
    if key in ("max_angle_deg", "max_error") and num:
        if not (new >= old - 1e-4 and new <= old * 1.05 + 1e-4):
            bad.append(f"{where}: max_angle_deg {old} -> {new}")
    elif key in ("mean_angle_deg", "rms_angle_deg") and num:
        if not _close(old, new, 0.15, 1e-6):
            bad.append(f"{where}: {key} {old} -> {new}")
    elif key == "max_value_error" and num:
        if not _close(old, new, 1e-9, 1e-12):
            bad.append(f"{where}: max_value_error {old} -> {new}")
    elif key == "max_distance" and new is None and "::check" in where:
        return
    elif isinstance(old, dict) and isinstance(new, dict):
        _walk(old, new, f"{where}.{key}", bad)
    elif isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new)):
            if isinstance(a, dict) and isinstance(b, dict):
                _walk(a, b, f"{where}.{key}[{i}]", bad)
            elif a != b:
                bad.append(f"{where}.{key}[{i}]: {a!r} -> {b!r}")
    else:
        bad.append(f"{where}.{key}: {str(old)[:80]} -> {str(new)[:80]}")


def _walk(old: dict, new: dict, where: str, bad: list) -> None:
    for key in sorted(set(old) | set(new)):
        _field(key, old.get(key), new.get(key), where, bad)


def _json(text: str):
    try:
        return json.loads(text)
    except (ValueError, TypeError):
        return None


def main(argv: list[str]) -> int:
    base, change = (Path(a) for a in argv[1:3])
    ra = json.loads((base / "results.json").read_text())
    rb = json.loads((change / "results.json").read_text())
    bad: list[str] = []
    counted = {"commands": 0, "differ": 0, "json checked": 0, "other outputs": 0}
    for key in sorted(set(ra) | set(rb)):
        counted["commands"] += 1
        x, y = ra.get(key), rb.get(key)
        if x is None or y is None:
            bad.append(f"{key}: only on one side")
            continue
        if x == y:
            continue
        counted["differ"] += 1
        if x["exit"] != y["exit"]:
            bad.append(f"{key}: exit {x['exit']} -> {y['exit']}")
        pairs = [("stdout", x["stdout"], y["stdout"])]
        for name in sorted(set(x["files"]) | set(y["files"])):
            ha, hb = x["files"].get(name), y["files"].get(name)
            if ha == hb:
                continue
            fa, fb = base / "files" / str(ha), change / "files" / str(hb)
            if name.endswith(".json") and fa.exists() and fb.exists():
                pairs.append((name, fa.read_text(), fb.read_text()))
            else:
                counted["other outputs"] += 1
        for name, a, b in pairs:
            if a == b:
                continue
            ja, jb = _json(a), _json(b)
            if isinstance(ja, dict) and isinstance(jb, dict):
                counted["json checked"] += 1
                _walk(ja, jb, f"{key}:{name}", bad)
            else:
                counted["other outputs"] += 1
    print(", ".join(f"{v} {k}" for k, v in counted.items()) + f"; {len(bad)} outside the tolerance")
    for line in bad[:20]:
        print("  " + line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
