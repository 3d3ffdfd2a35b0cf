"""Rendering of ``tweenkit gimbal`` findings: text (rich), JSON, CSV and PNG plots. No analysis here.

``results`` is a list of ``(path, findings, error)``: ``findings`` is the
list of :class:`tweenkit.measurement.gimbal.GimbalFinding` of a readable file (and
``error`` is ``None``), or ``None`` with ``error`` the one-line message of an
unreadable one.
"""
from __future__ import annotations

import io

from .render import CsvWriter, emit, one_line, records_json, text_console  # noqa: F401  (emit: for gimbal_cmd)

#: The CSV columns, in order (stable; documented in the README).
CSV_COLUMNS = ("file", "animation", "node", "order", "min_margin_deg", "worst_time", "flagged",
               "recommended_order", "recommended_margin_deg", "euler_vs_slerp_deg")

#: Decimals written for degrees and for seconds (JSON and CSV).
DEG_DECIMALS, TIME_DECIMALS = 4, 6

#: At most this many intervals or flip times are listed per channel in the text report.
TEXT_LIST_MAX = 4

#: At most this many flagged channels, and this many others, are listed in the text report
#: unless ``verbose``: ``--order all`` on a large rig is thousands of rows, which nobody reads
#: on a terminal. The rest is counted; --verbose and the JSON/CSV formats carry every channel.
TEXT_ROWS_MAX = 20


def _d(x: float) -> float:
    return round(float(x), DEG_DECIMALS) + 0.0  # + 0.0: no -0.0


def _t(x: float) -> float:
    return round(float(x), TIME_DECIMALS) + 0.0


def _entry(f) -> dict:
    e = f.to_dict()
    for k in ("min_margin_deg", "euler_vs_slerp_deg", "recommended_margin_deg"):
        e[k] = _d(e[k])
    e["worst_time"] = _t(e["worst_time"])
    e["intervals"] = [[_t(a), _t(b)] for a, b in e["intervals"]]
    e["euler_flips"] = [_t(x) for x in e["euler_flips"]]
    return e


def gimbal_json(results) -> str:
    files = []
    for path, findings, error in results:
        if error is not None:
            files.append({"file": str(path), "error": one_line(error), "channels": []})
        else:
            files.append({"file": str(path), "channels": [_entry(f) for f in findings]})
    return records_json({"files": files}, depth=4)


def gimbal_csv(results) -> str:
    buf = io.StringIO()
    w = CsvWriter(buf)
    w.writerow(CSV_COLUMNS)
    for path, findings, _ in results:
        for f in findings or ():
            e = _entry(f)
            w.writerow([str(path), e["animation"], e["node"], e["order"], e["min_margin_deg"], e["worst_time"],
                        "true" if e["flagged"] else "false", e["recommended_order"],
                        e["recommended_margin_deg"], e["euler_vs_slerp_deg"]])
    return buf.getvalue()


def _deg(x: float) -> str:
    """Degrees for people: whole degrees from 10° up, else two decimals."""
    return f"{x:.0f}°" if x >= 10 else f"{x:.2f}°"


def _num(x: float) -> str:
    return f"{x:.3f}".rstrip("0").rstrip(".") or "0"


def _sec(x: float) -> str:
    return _num(x) + " s"


def _listed(items, fmt) -> str:
    shown = ", ".join(fmt(x) for x in items[:TEXT_LIST_MAX])
    return shown + (f", … (+{len(items) - TEXT_LIST_MAX} more)" if len(items) > TEXT_LIST_MAX else "")


def suggestion(f) -> str:
    """The one-line advice for a flagged finding."""
    if f.recommended_order != f.order and f.recommended_margin_deg >= f.margin_deg:
        return f"re-key in {f.recommended_order} (margin {_deg(f.recommended_margin_deg)}) or keep quaternions"
    return (f"no Euler order stays {f.margin_deg:g}° clear of lock (best {f.recommended_order}, "
            f"margin {_deg(f.recommended_margin_deg)}): keep quaternions")


def _key(path, f):
    return (str(path), f.animation_index, f.node_index, f.where, f.order)


def _capped(rows, verbose: bool):
    """``rows`` as shown (the first :data:`TEXT_ROWS_MAX` unless ``verbose``) and the count left out."""
    shown = rows if verbose else rows[:TEXT_ROWS_MAX]
    return shown, len(rows) - len(shown)


def _more(hidden: int, what: str) -> str:
    return f"… {hidden} more {what} channel(s) not shown (--verbose shows them; --format json/csv lists all)"


def gimbal_text(results, margin_deg: float, verbose: bool = False) -> str:
    """The summary line, the flagged channels worst first, then a table of the others; each list
    capped at :data:`TEXT_ROWS_MAX` unless ``verbose``."""
    from rich.table import Table

    rows = [(path, f) for path, fs, _ in results if fs for f in fs]
    flagged = sorted((r for r in rows if r[1].flagged), key=lambda r: (r[1].min_margin_deg, _key(*r)))
    others = sorted((r for r in rows if not r[1].flagged), key=lambda r: _key(*r))
    readable = sum(1 for _, fs, e in results if e is None)
    bad = len(results) - readable
    channels = len({(str(p), f.animation_index, f.where) for p, f in rows})
    orders = sorted({f.order for _, f in rows}, key="XYZ XZY YXZ YZX ZXY ZYX".split().index)
    buf = io.StringIO()
    con = text_console(buf, soft_wrap=False, width=120, force_terminal=False)
    head = f"gimbal: {readable} file(s), {channels} rotation channel(s)"
    if len(orders) == 1:
        head += f" in {orders[0]}: {len(flagged)} flagged"
    elif orders:
        head += f" in {len(orders)} orders ({', '.join(orders)}): {len(flagged)} of {len(rows)} flagged"
    head += f" (margin < {margin_deg:g}°)" if rows else ""
    con.print(head + (f"; {bad} unreadable input(s), see stderr" if bad else ""), soft_wrap=True)
    if flagged:
        con.print("\nflagged, worst first", style="bold")
        shown, hidden = _capped(flagged, verbose)
        for n, (path, f) in enumerate(shown, 1):
            con.print(f"{n:>3}. {path} · {f.animation} · {f.node} · {f.order}: "
                      f"min margin {_deg(f.min_margin_deg)} at {_sec(f.worst_time)}", soft_wrap=True)
            details = [f"below {margin_deg:g}°: " + _listed(f.intervals, lambda iv: f"{_num(iv[0])}–{_sec(iv[1])}")]
            if f.euler_flips:
                details.append(f"Euler flips: {len(f.euler_flips)} (" + _listed(f.euler_flips, _sec) + ")")
            if f.euler_method_applies:
                details.append(f"--method euler strays {_deg(f.euler_vs_slerp_deg)} from slerp")
            else:
                details.append(f"{f.interpolation} sampler: --method euler does not apply")
            con.print("     " + " · ".join(details), soft_wrap=True)
            con.print(f"     → {suggestion(f)}", soft_wrap=True)
        if hidden:
            con.print(_more(hidden, "flagged"), soft_wrap=True)
    if others:
        con.print("\nnot flagged", style="bold")
        table = Table(show_edge=False, pad_edge=False)
        for col in ("file", "animation", "node", "order", "min margin", "at", "euler vs slerp", "best order"):
            table.add_column(col, justify="right" if col in ("min margin", "at", "euler vs slerp") else "left")
        shown, hidden = _capped(others, verbose)
        for path, f in shown:
            dev = _deg(f.euler_vs_slerp_deg) if f.euler_method_applies else "n/a"
            table.add_row(str(path), f.animation, f.node, f.order,
                          _deg(f.min_margin_deg), _sec(f.worst_time), dev,
                          f"{f.recommended_order} ({_deg(f.recommended_margin_deg)})")
        con.print(table)
        if hidden:
            con.print(_more(hidden, "other"), soft_wrap=True)
    if not rows and readable:
        con.print("no rotation channels")
    return buf.getvalue()
